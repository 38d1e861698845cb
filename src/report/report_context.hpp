#pragma once
// What every figure and table of the report reads: the inputs, the typed view of the calibration file and
// what is derived from the session and the evaluation once.

#include "calibration_view.hpp"

#include "compasscal/report/html_report.hpp"

#include <fmt/format.h>

#include <string>
#include <vector>

namespace compasscal::report::detail {

/// Evaluated positions of one attitude group, sorted by reference heading.
struct AttitudeSeries {
  double pitch_deg = 0.0, roll_deg = 0.0;
  std::vector<const EvaluatedPosition*> positions;
};

/// Holds pointers into itself: neither copied nor moved.
struct Context {
  Context(const ReportInput& input, const std::string& file_stem);
  Context(const Context&) = delete;
  Context& operator=(const Context&) = delete;

  const ReportInput& in;
  const Compass& cal;
  const Session& session;
  const Evaluation& ev;
  const Compass* truth;
  std::string stem;
  CalibrationView file;  ///< the calibration file
  std::string unit;      ///< the calibration's field unit
  std::vector<PositionGroup> groups;
  bool session_has_eval = false;
  std::vector<AttitudeSeries> attitudes;  ///< one per ev.attitudes
  const AttitudeSeries* level = nullptr;  ///< the level attitude, or null
  const AttitudeGroup* level_group = nullptr;
  std::string reference_html;  ///< what the errors are computed against, for captions

  std::string csv_name(const char* figure) const { return fmt::format("{}_{}.csv", stem, figure); }
};

}  // namespace compasscal::report::detail
