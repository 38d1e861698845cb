#pragma once
// A batch of units watched (docs/station.md, "Batch"): the batch log's figures summarised, the failures
// counted by cause, and the platform's own errors — which the joint fit estimates on every unit, with their
// standard errors — tested for a trend across the units. The platform's errors (base tilt, the axes'
// non-perpendicularity) belong to the table and stay constant while it is undisturbed; each unit's mount in
// the fixture is its own and is not watched.
//
// The trend test, per watched error: the weighted least-squares line e_k = a + s k over the units k = 0..n-1
// with weights 1 / sigma_k^2 (sigma_k the unit's standard error); an alarm when |s| / se(s) > z_alarm. It is
// run on the first n units for every n from min_units on, and the first n that alarms is reported: the unit
// after which the drift was seen.

#include <map>
#include <optional>
#include <string>
#include <vector>

namespace compasscal::station {

struct BatchOptions {
  double z_alarm = 4.0;  ///< standard errors of the slope (5 errors watched, tested after every unit)
  int min_units = 5;
};

/// The batch log as read: one row per unit, by column name.
struct BatchLog {
  std::string source;
  std::vector<std::string> header;
  std::vector<std::map<std::string, std::string>> rows;
};
/// Reads batch.csv. Throws io::InputError naming the file and line (the header, a wrong field count, a
/// figure that is not a number).
BatchLog read_batch_log(const std::string& path);

struct FigureSummary {
  std::string name;
  int n = 0;
  double min = 0, median = 0, max = 0, mean = 0, std = 0;
};

struct Trend {
  std::string error;  ///< base_tilt_x, ...
  int n = 0;          ///< units with the error estimated
  std::vector<double> value_deg, std_deg;
  double slope_deg_per_unit = 0.0, slope_se = 0.0, z = 0.0, intercept_deg = 0.0;
  double chi2_dof_constant = 0.0;  ///< misfit of a constant error, per degree of freedom
  bool alarm = false;
  int first_alarm_units = -1;  ///< the smallest n of units whose trend alarms; -1 none
};

struct BatchSummary {
  int units = 0, passed = 0, failed = 0;
  std::map<std::string, int> failures_by_figure;
  std::vector<FigureSummary> figures;
  std::vector<Trend> trends;
  double z_alarm = 0.0;
};

/// The weighted line through (k, value_k) with standard errors std_k, k = 0..n-1. Precondition: n >= 2 and
/// every std > 0.
Trend fit_trend(const std::vector<double>& value_deg, const std::vector<double>& std_deg);
BatchSummary summarise_batch(const BatchLog& log, const BatchOptions& options = {});
std::string batch_text(const BatchSummary& s);
std::string batch_json(const BatchSummary& s);
/// A self-contained page with one plot per watched error (the units' estimates with their 1-sigma bars and
/// the fitted line).
std::string batch_html(const BatchLog& log, const BatchSummary& s);

}  // namespace compasscal::station
