#pragma once
// The report's tables, each an HTML <table> (in its scrolling <div>), with the short notes that belong to
// it. A table of the calibration file's figures shows what the file has (docs/formats.md) and returns an
// empty string when the file has none of it.

#include "report_context.hpp"

#include <array>
#include <string>
#include <vector>

namespace compasscal::report::detail {

// ---- the evaluation
/// Heading error by stage, at level and over all attitudes.
std::string stage_summary_table(const Context& c);
std::string heading_by_attitude_table(const Evaluation& ev);
std::string pitch_roll_by_attitude_table(const Evaluation& ev);
/// The noise floor and the calibration error, for an evaluation against the truth.
std::string against_truth_table(const Evaluation& ev);
std::string deviation_card_table(const std::array<DeviationCard, kStageCount>& cards);

// ---- the parameters (with the truth's beside them when there is a truth)
/// The sensitivities and biases (paper eq. 8, Table 3).
std::string magnetometer_table(const Context& c);
/// The sensor axes in the form of paper Table 1, and the soft-iron matrix when there is one.
std::string axes_table(const Context& c);
std::string field_table(const Context& c);
/// The accelerometer (paper eq. 12, Table 4) and its fit.
std::string accelerometer_table(const Context& c);
/// The data and fit quality every method writes, when the file has a quality section.
std::string quality_table(const Context& c);
/// The error-separation method's step (a), when the file has its sweeps.
std::string sweeps_table(const Context& c);
/// The parameter correlations (a heading, a note and the table), when the file has the covariance.
std::string correlation_note(const Context& c);
/// The parameters a method appends to the core (kCoreParameterCount): the joint method's platform errors.
std::string extra_parameters_table(const Context& c);

// ---- the joint fit, the error budget, the files
/// The texts, escaped, as "<code>a</code>, <code>b</code>"; `none` when there are none.
std::string code_list(const std::vector<std::string>& list, const char* none);
std::string joint_summary_table(const JointView& joint);
/// The positions the robust loss down-weighted, or a sentence saying there are none.
std::string outliers_table(const std::vector<OutlierView>& outliers);
/// Predicted against measured heading error per attitude.
std::string budget_table(const ErrorBudget& budget);
/// Each error group's predicted RMS contribution per attitude.
std::string budget_groups_table(const ErrorBudget& budget);
/// The files and programs the report was made from; `csv_names` the figures' data files.
std::string files_table(const Context& c, const std::vector<std::string>& csv_names);

}  // namespace compasscal::report::detail
