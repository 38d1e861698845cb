# Small programs, one idea each, built and run by the tests (label `examples`): calibrating on a platform,
# calibrating by hand, and the library's dozen lines (read, calibrate, check, headings in a batch) that the
# README shows. examples/consumer/ is the installed package's consumer (tests/package/).
foreach(example platform handheld headings)
  add_executable(example_${example} ${example}/main.cpp)
  target_link_libraries(example_${example} PRIVATE compasscal::compasscal)
  target_compile_options(example_${example} PRIVATE ${COMPASSCAL_WARNINGS})
endforeach()
add_test(NAME examples.platform COMMAND example_platform)
add_test(NAME examples.handheld COMMAND example_handheld)
# The demo's one-mounting session (the fuzz corpus's seed), by error separation and by the joint method.
foreach(method error-separation joint)
  add_test(NAME examples.headings.${method}
           COMMAND example_headings ${PROJECT_SOURCE_DIR}/fuzz/corpus/session_csv/demo_session.csv ${method})
endforeach()
set_tests_properties(examples.platform examples.handheld examples.headings.error-separation
                     examples.headings.joint PROPERTIES LABELS examples TIMEOUT 120)
