#pragma once
// The calibration report (`compasscal report`): one self-contained HTML5 page (inline CSS and SVG; no
// scripts, no network) with the figures of the paper's evaluation, computed for a calibration on a session:
//   Figure 1, the response of each sensor axis against its true field component (paper Fig. 3, eq. 8);
//   Figure 2, the level heading error at each stage of correction (paper Fig. 5);
//   Figure 3, the heading error at each attitude (paper Fig. 6);
//   Figure 4, the pitch and roll errors (paper Fig. 4);
//   Figure 5, the deviation card of the corrected compass;
// and tables of the error separation (each error group's effect on the heading, paper section 3.3 (d)), the
// parameters with their standard errors and their largest correlations (when the file has the covariance),
// the error budget and the provenance. Every figure's data is also returned as CSV, to be written beside the
// page.
//
// The report depends on no calibration method by name: a method's own results appear when the record's report
// has them (its alternative visited): error separation's sweeps, harmonic fit and per-axis line residuals;
// the joint method's solver summary, platform errors, mountings and outliers (a "Joint fit" section).
//
// The report only formats what it is given: every number it prints is computed from the inputs.

#include "compasscal/core/model.hpp"
#include "compasscal/core/session.hpp"
#include "compasscal/evaluation/error_budget.hpp"
#include "compasscal/evaluation/evaluation.hpp"
#include "compasscal/io/calibration_record.hpp"

#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace compasscal::report {

/// A unit's verdict against its specification (the calibration station's certificate,
/// station/verdict.hpp), shown first when given: each figure with its 1-sigma uncertainty and its limit.
struct ReportVerdict {
  struct Row {
    std::string name;
    double value = 0.0, uncertainty = 0.0;
    std::optional<double> limit;
    bool pass = true;
  };
  std::string unit, time;
  bool pass = true;
  std::vector<std::string> failures;  ///< "heading_max_level_deg 0.03344 > 0.01 (+-0.038)"
  std::vector<Row> rows;
};

struct ReportInput {
  const Compass* cal = nullptr;  ///< the calibration (compass schema); required
  /// The calibration's record, for the quality tables (the method, its quality and report, the assumptions,
  /// notes and source); without one (nullptr, or a compass file's) they are shown as not available, a
  /// method's own figures (sweeps, line residuals, the joint fit) only when its report has them.
  const io::CalibrationRecord* record = nullptr;
  std::string cal_source, session_source, truth_source;  ///< file names, for the provenance
  const Session* session = nullptr;                      ///< required: a platform session with accelerometer
  const Evaluation* evaluation = nullptr;  ///< required: evaluate(*cal, *session, {truth, true})
  const Compass* truth = nullptr;          ///< optional: the simulated truth
  const ErrorBudget* budget = nullptr;     ///< optional
  const ReportVerdict* verdict = nullptr;  ///< optional: a "Certificate" section first
};

struct ReportFiles {
  std::string html;
  std::vector<std::pair<std::string, std::string>> csv;  ///< (file name, content)
};

/// Names of the CSV files, "<stem>_<figure>.csv", in the order of ReportFiles::csv.
inline constexpr const char* kReportFigureNames[] = {"response", "heading_stages", "heading_attitudes",
                                                     "pitch_roll", "deviation"};

/// The report page and the data of its figures; `stem` is the HTML file's name without extension (the CSV
/// names are "<stem>_response.csv", "<stem>_heading_stages.csv", "<stem>_heading_attitudes.csv",
/// "<stem>_pitch_roll.csv", "<stem>_deviation.csv"). Preconditions: in.cal, in.session and in.evaluation set.
ReportFiles make_report(const ReportInput& in, const std::string& stem);

}  // namespace compasscal::report
