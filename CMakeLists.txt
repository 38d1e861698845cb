cmake_minimum_required(VERSION 3.25)
project(compasscal VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Calibration of tilt-compensated magnetic compasses")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

string(COMPARE EQUAL "${CMAKE_SOURCE_DIR}" "${PROJECT_SOURCE_DIR}" COMPASSCAL_TOP_LEVEL)
option(COMPASSCAL_BUILD_TESTS "Build the test suite (needs nothing else on; the CLI tests need the apps)"
       ${COMPASSCAL_TOP_LEVEL})
option(COMPASSCAL_BUILD_BENCH "Build the benchmarks" ${COMPASSCAL_TOP_LEVEL})
option(COMPASSCAL_BUILD_APPS "Build the compasscal command-line tool" ${COMPASSCAL_TOP_LEVEL})
option(COMPASSCAL_INSTALL "Generate the install target and the installed package" ${COMPASSCAL_TOP_LEVEL})
option(COMPASSCAL_BUILD_FUZZERS "Build the libFuzzer harnesses under fuzz/ (clang, -fsanitize=fuzzer)" OFF)
option(COMPASSCAL_UNITY_BUILD "Compile the tests in groups of sources, one translation unit each (cmake/unity.cmake)"
       OFF)

# Only a top-level build sets the build type and the output directory; a parent project keeps its own.
if(COMPASSCAL_TOP_LEVEL)
  if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
    set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
  endif()
  set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
endif()
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
include(${PROJECT_SOURCE_DIR}/cmake/unity.cmake)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Ceres REQUIRED)
find_package(fmt REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)

set(COMPASSCAL_WARNINGS -Wall -Wextra -Wpedantic)

# ---- the library, in layers (src/CMakeLists.txt) ---------------------------
add_subdirectory(src)
configure_file(cmake/version.hpp.in ${PROJECT_BINARY_DIR}/include/compasscal/version.hpp @ONLY)

# ---- the command-line tool --------------------------------------------------
# The subcommands, compiled once for the tool and the option-parsing fuzzer (fuzz/fuzz_options.cpp), which
# compiles main.cpp again without its main().
set(COMPASSCAL_CLI_COMMAND_SOURCES
  apps/compasscal/cmd_plan.cpp apps/compasscal/cmd_simulate.cpp apps/compasscal/cmd_calibrate.cpp
  apps/compasscal/cmd_evaluate.cpp apps/compasscal/cmd_report.cpp apps/compasscal/cmd_apply.cpp
  apps/compasscal/cmd_response.cpp apps/compasscal/cmd_diff.cpp apps/compasscal/cmd_demo.cpp
  apps/compasscal/cmd_export.cpp apps/compasscal/cmd_compare.cpp apps/compasscal/cmd_station.cpp)
if(COMPASSCAL_BUILD_APPS OR COMPASSCAL_BUILD_FUZZERS)
  find_package(CLI11 REQUIRED)
  add_library(compasscal_cli_commands OBJECT ${COMPASSCAL_CLI_COMMAND_SOURCES})
  target_link_libraries(compasscal_cli_commands PUBLIC compasscal CLI11::CLI11 fmt::fmt
                                                       nlohmann_json::nlohmann_json)
  target_compile_options(compasscal_cli_commands PRIVATE ${COMPASSCAL_WARNINGS})
endif()
if(COMPASSCAL_BUILD_APPS)
  add_executable(compasscal_cli apps/compasscal/main.cpp)
  set_target_properties(compasscal_cli PROPERTIES OUTPUT_NAME compasscal)
  target_link_libraries(compasscal_cli PRIVATE compasscal_cli_commands)
  target_compile_options(compasscal_cli PRIVATE ${COMPASSCAL_WARNINGS})
endif()

# ---- install and package ----------------------------------------------------
# The build tree is a package too (find_package(compasscal) with compasscal_DIR=<build>), as fmt exports it.
export(TARGETS compasscal ${COMPASSCAL_LAYERS} NAMESPACE compasscal::
       FILE ${PROJECT_BINARY_DIR}/compasscalTargets.cmake)
configure_package_config_file(cmake/compasscalConfig.cmake.in
  ${PROJECT_BINARY_DIR}/compasscalConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/compasscal)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/compasscalConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
if(COMPASSCAL_INSTALL)
install(TARGETS compasscal ${COMPASSCAL_LAYERS} EXPORT compasscalTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/compasscal DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(FILES ${PROJECT_BINARY_DIR}/include/compasscal/version.hpp
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/compasscal)
if(COMPASSCAL_BUILD_APPS)
  install(TARGETS compasscal_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
install(EXPORT compasscalTargets NAMESPACE compasscal::
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/compasscal)
install(FILES ${PROJECT_BINARY_DIR}/compasscalConfig.cmake
              ${PROJECT_BINARY_DIR}/compasscalConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/compasscal)
endif()

# ---- tests and benchmarks ---------------------------------------------------
if(COMPASSCAL_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
  add_subdirectory(examples)
endif()
if(COMPASSCAL_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()
if(COMPASSCAL_BUILD_BENCH)
  find_package(benchmark QUIET)
  if(benchmark_FOUND)
    add_subdirectory(bench)
  endif()
endif()
