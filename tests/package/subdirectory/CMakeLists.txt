# A project that builds compasscal as a subproject (add_subdirectory), as fmt's add-subdirectory test does:
# compasscal must not force its cache values on it (build type, output directories), must leave tests,
# benchmarks and installing off, and must give the package's targets.
cmake_minimum_required(VERSION 3.25)
project(compasscal_subdirectory_consumer LANGUAGES CXX)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/my-bin)
add_subdirectory(${COMPASSCAL_SOURCE_DIR} ${COMPASSCAL_BINARY_DIR} EXCLUDE_FROM_ALL)
foreach(opt COMPASSCAL_BUILD_TESTS COMPASSCAL_BUILD_BENCH COMPASSCAL_INSTALL)
  if(${opt})
    message(FATAL_ERROR "${opt} is on in a subproject")
  endif()
endforeach()
get_property(type_in_cache CACHE CMAKE_BUILD_TYPE PROPERTY VALUE)
if(NOT "${type_in_cache}" STREQUAL "${EXPECTED_BUILD_TYPE}")
  message(FATAL_ERROR "compasscal changed CMAKE_BUILD_TYPE to '${type_in_cache}'")
endif()
foreach(t compasscal::compasscal compasscal::core compasscal::io compasscal::sim compasscal::calibration
          compasscal::evaluation compasscal::results compasscal::report compasscal::station)
  if(NOT TARGET ${t})
    message(FATAL_ERROR "no target ${t} from add_subdirectory")
  endif()
endforeach()
# The example uses the core and sim layers only; linking those keeps the test to a few files' build (the
# whole library is built and consumed by package.installed_consumer).
add_executable(consumer ${COMPASSCAL_SOURCE_DIR}/examples/consumer/main.cpp)
target_link_libraries(consumer PRIVATE compasscal::sim)
