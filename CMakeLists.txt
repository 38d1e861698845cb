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
# One component per layer, each exported to a targets file of its own (compasscal-<layer>-targets.cmake) with
# the table the package config reads: the layers each one links and the packages its static library needs at
# link time, read from the targets so that the two cannot drift apart. find_package(compasscal COMPONENTS
# core) thus loads compasscal::core and finds Eigen alone (cmake/compasscalConfig.cmake.in).
set(COMPASSCAL_PACKAGE_OF_Eigen3::Eigen "Eigen3 3.3 NO_MODULE")
set(COMPASSCAL_PACKAGE_OF_Ceres::ceres Ceres)
set(COMPASSCAL_PACKAGE_OF_fmt::fmt fmt)
set(COMPASSCAL_PACKAGE_OF_Threads::Threads Threads)
set(COMPASSCAL_PACKAGE_TABLE "")
set(COMPASSCAL_LAYER_NAMES "")
foreach(target IN LISTS COMPASSCAL_LAYERS)
  string(REGEX REPLACE "^compasscal_" "" layer ${target})
  set(below "")
  set(packages "")
  get_target_property(links ${target} LINK_LIBRARIES)
  foreach(link IN LISTS links)
    if(link MATCHES "^compasscal_(.*)$")
      if(NOT CMAKE_MATCH_1 IN_LIST COMPASSCAL_LAYER_NAMES)
        message(FATAL_ERROR "layer ${layer} links ${link}, which COMPASSCAL_LAYERS does not list before it")
      endif()
      list(APPEND below ${CMAKE_MATCH_1})
    elseif(DEFINED COMPASSCAL_PACKAGE_OF_${link})
      list(APPEND packages "\"${COMPASSCAL_PACKAGE_OF_${link}}\"")
    elseif(NOT link MATCHES "^(serialport|cpp-httplib)$")  # linked by name (src/CMakeLists.txt)
      message(FATAL_ERROR "layer ${layer} links ${link}: tell the package how to find it (CMakeLists.txt)")
    endif()
  endforeach()
  list(JOIN below " " below)
  list(JOIN packages " " packages)
  string(APPEND COMPASSCAL_PACKAGE_TABLE
         "set(_compasscal_below_${layer} ${below})\nset(_compasscal_packages_${layer} ${packages})\n")
  list(APPEND COMPASSCAL_LAYER_NAMES ${layer})
endforeach()
string(REPLACE ";" " " COMPASSCAL_LAYER_NAMES_TEXT "${COMPASSCAL_LAYER_NAMES}")
string(PREPEND COMPASSCAL_PACKAGE_TABLE "set(_compasscal_layers ${COMPASSCAL_LAYER_NAMES_TEXT})\n")

# The build tree is a package too (find_package(compasscal) with compasscal_DIR=<build>), as fmt exports it.
foreach(layer IN LISTS COMPASSCAL_LAYER_NAMES)
  export(TARGETS compasscal_${layer} NAMESPACE compasscal::
         FILE ${PROJECT_BINARY_DIR}/compasscal-${layer}-targets.cmake)
endforeach()
export(TARGETS compasscal NAMESPACE compasscal:: FILE ${PROJECT_BINARY_DIR}/compasscal-targets.cmake)
configure_package_config_file(cmake/compasscalConfig.cmake.in
  ${PROJECT_BINARY_DIR}/compasscalConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/compasscal)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/compasscalConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
if(COMPASSCAL_INSTALL)
foreach(layer IN LISTS COMPASSCAL_LAYER_NAMES)
  install(TARGETS compasscal_${layer} EXPORT compasscal-${layer}-targets
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
          LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
          RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  install(EXPORT compasscal-${layer}-targets NAMESPACE compasscal::
          DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/compasscal)
endforeach()
install(TARGETS compasscal EXPORT compasscal-targets)
install(EXPORT compasscal-targets NAMESPACE compasscal:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/compasscal)
# The public headers: include/compasscal holds those alone (internal ones live in src/).
install(DIRECTORY include/compasscal DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(FILES ${PROJECT_BINARY_DIR}/include/compasscal/version.hpp
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/compasscal)
if(COMPASSCAL_BUILD_APPS)
  install(TARGETS compasscal_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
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
