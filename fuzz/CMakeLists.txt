# libFuzzer harnesses (COMPASSCAL_BUILD_FUZZERS, clang only). scripts/fuzz.sh configures the build: the
# library, instrumented for coverage (-fsanitize=fuzzer-no-link) with ASan and UBSan, and these harnesses
# linked with -fsanitize=fuzzer. Seed corpora and dictionaries: fuzz/corpus/<harness>/, fuzz/dict/.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "COMPASSCAL_BUILD_FUZZERS needs clang (libFuzzer), not ${CMAKE_CXX_COMPILER_ID}")
endif()
foreach(harness session_csv compass_json options export)
  add_executable(fuzz_${harness} fuzz_${harness}.cpp)
  target_link_libraries(fuzz_${harness} PRIVATE compasscal)
  target_compile_options(fuzz_${harness} PRIVATE ${COMPASSCAL_WARNINGS} -fsanitize=fuzzer)
  target_link_options(fuzz_${harness} PRIVATE -fsanitize=fuzzer)
endforeach()
# Each harness over its seed corpus once (-runs=0), as ctest cases with the label `fuzz`: a regression test
# for whatever a seed once crashed (fuzz_options did, on its first seed). scripts/fuzz.sh runs them after it
# builds the harnesses; scripts/sanitize.sh, which runs before, leaves them out.
foreach(harness session_csv compass_json options export)
  add_test(NAME fuzz.${harness}.seeds
           COMMAND fuzz_${harness} -runs=0 -dict=${CMAKE_CURRENT_SOURCE_DIR}/dict/${harness}.dict
                   ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${harness})
  set_tests_properties(fuzz.${harness}.seeds PROPERTIES LABELS fuzz
                       ENVIRONMENT "ASAN_OPTIONS=detect_leaks=1;UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1")
endforeach()
target_sources(fuzz_options PRIVATE ${PROJECT_SOURCE_DIR}/apps/compasscal/main.cpp)
target_include_directories(fuzz_options PRIVATE ${PROJECT_SOURCE_DIR}/apps/compasscal)
target_compile_definitions(fuzz_options PRIVATE COMPASSCAL_NO_MAIN)
target_link_libraries(fuzz_options PRIVATE compasscal_cli_commands)
# The export harness parses each export back with the test suite's strict readers.
target_include_directories(fuzz_export PRIVATE ${PROJECT_SOURCE_DIR}/tests)
target_link_libraries(fuzz_export PRIVATE nlohmann_json::nlohmann_json)
