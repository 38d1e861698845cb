find_package(GTest REQUIRED)
include(GoogleTest)

file(GLOB_RECURSE COMPASSCAL_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
add_executable(compasscal_tests ${COMPASSCAL_TEST_SOURCES})
target_include_directories(compasscal_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(compasscal_tests PRIVATE compasscal GTest::gtest GTest::gmock GTest::gtest_main fmt::fmt
                                               nlohmann_json::nlohmann_json Ceres::ceres)
target_compile_options(compasscal_tests PRIVATE ${COMPASSCAL_WARNINGS})
get_filename_component(COMPASSCAL_SHARED_DIR ${PROJECT_SOURCE_DIR}/../shared ABSOLUTE)
target_compile_definitions(compasscal_tests PRIVATE
  COMPASSCAL_CLI="$<TARGET_FILE:compasscal_cli>"
  COMPASSCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  COMPASSCAL_SHARED_DIR="${COMPASSCAL_SHARED_DIR}")
add_dependencies(compasscal_tests compasscal_cli)
gtest_discover_tests(compasscal_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)

# The installed package, consumed through find_package by a separate project.
add_test(NAME package.installed_consumer
         COMMAND ${CMAKE_COMMAND}
                 -DBUILD_DIR=${PROJECT_BINARY_DIR}
                 -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
                 -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/package
                 -DCMAKE_BUILD_TYPE=${CMAKE_BUILD_TYPE}
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/package/consumer_test.cmake)
set_tests_properties(package.installed_consumer PROPERTIES TIMEOUT 600)
