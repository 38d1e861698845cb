# Explicit source list (no GLOB), as for the library and the tests.
add_executable(compasscal_bench calibration_bench.cpp)
target_link_libraries(compasscal_bench PRIVATE compasscal benchmark::benchmark benchmark::benchmark_main)
target_compile_options(compasscal_bench PRIVATE ${COMPASSCAL_WARNINGS})
