# The library in layers, each a target of its own that depends only on the layers below it
# (docs/architecture.md):
#   core         rotations, the forward models, sessions and plans, heading      Eigen
#   io           the files of sessions, plans and compasses, exports, atomic     core
#                writes, input errors
#   sim          the protocol (plan) and the simulator                           core
#   calibration  the calibration methods                                         core, Ceres
#   evaluation   evaluation, error budget, comparison of calibrations            calibration, sim
#   results      the calibration file and the evaluation's JSON and tables       io, evaluation
#   report       the HTML report: its figures, tables and view of the file       io, evaluation
#   station      the calibration station: sources, the line protocol, the        io, evaluation (libserialport,
#                session writer, live views, verdicts, batches                   cpp-httplib)
# `compasscal` is all of them. Each layer is a component of the installed package: the package config finds
# the packages of the requested layers only (cmake/compasscalConfig.cmake.in).

# HEADER_ONLY: header-only packages used inside the layer (nlohmann_json): their headers and definitions for
# the build alone, no link dependency, so that the package does not need them.
function(compasscal_layer name)
  cmake_parse_arguments(L "" "" "SOURCES;PUBLIC;PRIVATE;HEADER_ONLY" ${ARGN})
  add_library(compasscal_${name} ${L_SOURCES})
  add_library(compasscal::${name} ALIAS compasscal_${name})
  set_target_properties(compasscal_${name} PROPERTIES EXPORT_NAME ${name})
  target_include_directories(compasscal_${name} PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
    $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_link_libraries(compasscal_${name} PUBLIC ${L_PUBLIC} PRIVATE ${L_PRIVATE})
  foreach(lib IN LISTS L_HEADER_ONLY)
    target_include_directories(compasscal_${name} SYSTEM PRIVATE
                               $<TARGET_PROPERTY:${lib},INTERFACE_INCLUDE_DIRECTORIES>)
    target_compile_definitions(compasscal_${name} PRIVATE $<TARGET_PROPERTY:${lib},INTERFACE_COMPILE_DEFINITIONS>)
  endforeach()
  target_compile_options(compasscal_${name} PRIVATE ${COMPASSCAL_WARNINGS})
  target_compile_features(compasscal_${name} PUBLIC cxx_std_20)
endfunction()

compasscal_layer(core
  SOURCES core/rotation.cpp core/model.cpp core/session.cpp core/heading.cpp core/batch.cpp core/ensure.cpp core/lag.cpp
  PUBLIC Eigen3::Eigen)
compasscal_layer(io
  SOURCES io/errors.cpp io/files.cpp io/csv.cpp io/json_input.cpp io/compass_json.cpp io/csv_stream.cpp
          io/columns.cpp io/export.cpp
  PUBLIC compasscal_core PRIVATE fmt::fmt
  HEADER_ONLY nlohmann_json::nlohmann_json)
compasscal_layer(sim
  SOURCES sim/plan.cpp sim/simulator.cpp sim/handheld.cpp sim/station_sim.cpp
  PUBLIC compasscal_core PRIVATE fmt::fmt)
compasscal_layer(calibration
  SOURCES calibration/calibration.cpp calibration/accelerometer.cpp calibration/harmonic.cpp calibration/response.cpp
          calibration/error_separation.cpp calibration/joint.cpp calibration/joint_covariance.cpp
          calibration/joint_linear_start.cpp calibration/joint_internal.cpp calibration/joint_reference.cpp
          calibration/methods.cpp calibration/checks.cpp
          calibration/handheld_checks.cpp calibration/handheld.cpp calibration/handheld_fit.cpp
          calibration/handheld_run.cpp calibration/handheld_run_fit.cpp calibration/handheld_run_result.cpp
          calibration/handheld_select.cpp calibration/log_thinning.cpp calibration/robust_loss.cpp
  PUBLIC compasscal_core PRIVATE Ceres::ceres fmt::fmt)
compasscal_layer(evaluation
  SOURCES evaluation/evaluation.cpp evaluation/reference.cpp evaluation/error_budget.cpp evaluation/calibration_diff.cpp
          evaluation/method_study.cpp evaluation/design.cpp evaluation/peer_fits.cpp
  PUBLIC compasscal_calibration compasscal_sim PRIVATE Ceres::ceres fmt::fmt Threads::Threads)
# The files of results sit beside io's in io/ (include/compasscal/io/calibration_json.hpp, evaluation_json.hpp,
# namespace compasscal::io), a layer above evaluation because they write its types.
compasscal_layer(results
  SOURCES io/calibration_json.cpp io/calibration_record.cpp io/evaluation_json.cpp
  PUBLIC compasscal_io compasscal_evaluation PRIVATE fmt::fmt
  HEADER_ONLY nlohmann_json::nlohmann_json)
compasscal_layer(report
  SOURCES report/svg_plot.cpp report/calibration_view.cpp report/report_context.cpp report/figures.cpp
          report/tables.cpp report/html_report.cpp
  PUBLIC compasscal_results PRIVATE fmt::fmt
  HEADER_ONLY nlohmann_json::nlohmann_json)

# The station's I/O: libserialport and cpp-httplib (Debian: libserialport-dev, libcpp-httplib-dev, which
# ships it compiled), linked by name so that the exported package names no build path.
find_library(COMPASSCAL_SERIALPORT_LIBRARY serialport REQUIRED)
find_library(COMPASSCAL_HTTPLIB_LIBRARY cpp-httplib REQUIRED)
find_path(COMPASSCAL_SERIALPORT_INCLUDE libserialport.h REQUIRED)
find_path(COMPASSCAL_HTTPLIB_INCLUDE httplib.h REQUIRED)
compasscal_layer(station
  SOURCES station/channel.cpp station/stream_format.cpp station/session_writer.cpp station/controller.cpp
          station/station.cpp station/sim_device.cpp station/view.cpp station/verdict.cpp station/batch.cpp
  PUBLIC compasscal_io compasscal_evaluation
  PRIVATE serialport cpp-httplib fmt::fmt Threads::Threads
  HEADER_ONLY nlohmann_json::nlohmann_json)
target_include_directories(compasscal_station SYSTEM PRIVATE ${COMPASSCAL_SERIALPORT_INCLUDE}
                                                             ${COMPASSCAL_HTTPLIB_INCLUDE})

# In order, each layer after the layers it links (the package config loads them so).
set(COMPASSCAL_LAYERS compasscal_core compasscal_io compasscal_sim compasscal_calibration compasscal_evaluation
                      compasscal_results compasscal_report compasscal_station)
add_library(compasscal INTERFACE)
add_library(compasscal::compasscal ALIAS compasscal)
target_link_libraries(compasscal INTERFACE ${COMPASSCAL_LAYERS})
set(COMPASSCAL_LAYERS ${COMPASSCAL_LAYERS} PARENT_SCOPE)
