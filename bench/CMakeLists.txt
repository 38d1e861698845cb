# Explicit source list (no GLOB), as for the library and the tests.
add_executable(compasscal_bench calibration_bench.cpp apply_bench.cpp handheld_bench.cpp)
target_link_libraries(compasscal_bench PRIVATE compasscal benchmark::benchmark benchmark::benchmark_main)
# The internal headers of src/ (handheld_bench.cpp times calibration/handheld_checks.hpp's coverage).
target_include_directories(compasscal_bench PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_compile_options(compasscal_bench PRIVATE ${COMPASSCAL_WARNINGS})
if(TARGET compasscal_cli)  # apply_bench.cpp runs the tool end to end
  target_compile_definitions(compasscal_bench PRIVATE COMPASSCAL_CLI="$<TARGET_FILE:compasscal_cli>")
  add_dependencies(compasscal_bench compasscal_cli)
endif()
