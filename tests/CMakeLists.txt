find_package(GTest REQUIRED)
include(GoogleTest)

# Explicit source lists (no GLOB): a new test file is added here, and a file left out is seen in review.
set(COMPASSCAL_TEST_SOURCES
  calibration/accelerometer_test.cpp
  calibration/error_separation_acceptance_test.cpp
  calibration/error_separation_refusal_test.cpp
  calibration/error_separation_test.cpp
  calibration/response_test.cpp
  calibration/checks_test.cpp
  calibration/handheld_checks_test.cpp
  calibration/joint_test.cpp
  calibration/joint_acceptance_test.cpp
  calibration/joint_reference_test.cpp
  calibration/joint_sign_test.cpp
  calibration/handheld_test.cpp
  calibration/handheld_acceptance_test.cpp
  calibration/handheld_fit_test.cpp
  calibration/handheld_refusal_message_test.cpp
  evaluation/evaluation_test.cpp
  evaluation/reference_test.cpp
  evaluation/error_budget_joint_test.cpp
  evaluation/design_test.cpp
  evaluation/compare_test.cpp
  evaluation/compare_study_test.cpp
  heading/heading_test.cpp
  heading/batch_test.cpp
  io/compass_json_test.cpp
  io/csv_test.cpp
  io/csv_handheld_test.cpp
  io/csv_mounting_test.cpp
  io/csv_stream_test.cpp
  io/export_test.cpp
  io/remount_json_test.cpp
  io/files_test.cpp
  io/hostile_input_test.cpp
  model/forward_model_test.cpp
  model/model_test.cpp
  model/rotation_test.cpp
  report/report_test.cpp
  report/svg_plot_test.cpp
  sim/plan_test.cpp
  sim/simulator_golden_test.cpp
  sim/mountings_test.cpp
  sim/handheld_test.cpp)
# The tests that run the command-line tool, built only with it (COMPASSCAL_BUILD_APPS).
set(COMPASSCAL_CLI_TEST_SOURCES
  cli/cli_calibrate_test.cpp
  cli/cli_io_test.cpp
  cli/cli_session_input_test.cpp
  cli/cli_compare_test.cpp
  cli/cli_hostile_test.cpp
  cli/cli_apply_test.cpp
  cli/cli_mountings_test.cpp
  cli/cli_handheld_test.cpp
  cli/cli_reference_test.cpp
  cli/response_cli_test.cpp
  report/report_render_test.cpp)
if(COMPASSCAL_BUILD_APPS)
  list(APPEND COMPASSCAL_TEST_SOURCES ${COMPASSCAL_CLI_TEST_SOURCES})
endif()

add_executable(compasscal_tests ${COMPASSCAL_TEST_SOURCES})
# The internal headers of src/ (handheld_fit_test.cpp tests calibration/handheld_fit.hpp).
target_include_directories(compasscal_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(compasscal_tests PRIVATE compasscal GTest::gtest GTest::gmock GTest::gtest_main fmt::fmt
                                               nlohmann_json::nlohmann_json Ceres::ceres)
target_compile_options(compasscal_tests PRIVATE ${COMPASSCAL_WARNINGS})
target_compile_definitions(compasscal_tests PRIVATE COMPASSCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
if(COMPASSCAL_BUILD_APPS)
  target_compile_definitions(compasscal_tests PRIVATE COMPASSCAL_CLI="$<TARGET_FILE:compasscal_cli>")
  add_dependencies(compasscal_tests compasscal_cli)
endif()
# The statistical tests over many seeds carry the label `seeds`: they run the code paths of their single-seed
# tests 50 to 400 times, which the sanitizer run (scripts/sanitize.sh) leaves to the Release run.
set(COMPASSCAL_SEEDS_TESTS
    "*.FiftySeeds*:ErrorBudget.*Over50Seeds:AccelCalibration.*OverManySeeds:HandheldCovariance.*:HandheldAuto.*")
gtest_discover_tests(compasscal_tests TEST_FILTER "-${COMPASSCAL_SEEDS_TESTS}" DISCOVERY_TIMEOUT 60
                     PROPERTIES TIMEOUT 600)
gtest_discover_tests(compasscal_tests TEST_FILTER "${COMPASSCAL_SEEDS_TESTS}" DISCOVERY_TIMEOUT 60
                     PROPERTIES TIMEOUT 600 LABELS seeds)

# The package, consumed by a separate project in the two ways fmt tests: installed, through find_package
# (needs COMPASSCAL_INSTALL), and as a subproject, through add_subdirectory.
if(COMPASSCAL_INSTALL)
  add_test(NAME package.installed_consumer
           COMMAND ${CMAKE_COMMAND}
                   -DBUILD_DIR=${PROJECT_BINARY_DIR}
                   -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
                   -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/package
                   -DCMAKE_BUILD_TYPE=${CMAKE_BUILD_TYPE}
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/package/consumer_test.cmake)
  set_tests_properties(package.installed_consumer PROPERTIES TIMEOUT 600 LABELS package)
endif()
add_test(NAME package.subdirectory_consumer
         COMMAND ${CMAKE_COMMAND}
                 -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
                 -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/package-subdirectory
                 -DCMAKE_BUILD_TYPE=${CMAKE_BUILD_TYPE}
                 -DCXX_COMPILER=${CMAKE_CXX_COMPILER}
                 -DCXX_LAUNCHER=${CMAKE_CXX_COMPILER_LAUNCHER}
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/package/subdirectory_test.cmake)
set_tests_properties(package.subdirectory_consumer PROPERTIES TIMEOUT 900 LABELS package)

# The published figures, derived without compasscal's code (docs/paper-figures.md).
find_package(Python3 COMPONENTS Interpreter QUIET)
if(Python3_Interpreter_FOUND)
  add_test(NAME docs.paper_figures
           COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/derive_paper_figures.py --check)
  set_tests_properties(docs.paper_figures PROPERTIES LABELS docs)
endif()
