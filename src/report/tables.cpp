#include "tables.hpp"

#include "html_format.hpp"

#include "compasscal/calibration/calibration.hpp"
#include "compasscal/version.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <optional>
#include <string_view>

namespace compasscal::report::detail {

namespace {

/// The parameter correlation note lists the pairs of largest |correlation|, at most this many.
constexpr int kTopCorrelations = 5;

struct Correlation {
  int i = 0, j = 0;
  double rho = 0.0;
};

/// The pairs of parameters with the largest |correlation| rho_ij = C_ij / (sigma_i sigma_j), at most `count`,
/// largest first; parameters held fixed (zero variance) and uncorrelated pairs are left out.
std::vector<Correlation> largest_correlations(const Eigen::MatrixXd& C, int count) {
  std::vector<Correlation> all;
  for (Eigen::Index i = 0; i < C.rows(); ++i)
    for (Eigen::Index j = i + 1; j < C.cols(); ++j) {
      const double vi = C(i, i), vj = C(j, j);
      if (!(vi > 0.0 && vj > 0.0) || C(i, j) == 0.0) continue;
      all.push_back({int(i), int(j), C(i, j) / std::sqrt(vi * vj)});
    }
  std::stable_sort(all.begin(), all.end(), [](const Correlation& a, const Correlation& b) {
    return std::abs(a.rho) > std::abs(b.rho);
  });
  if (int(all.size()) > count) all.resize(std::size_t(count));
  return all;
}

/// The truth's value of a parameter beyond the core, when it is one of the platform's errors
/// ("platform_<name>", kPlatformErrorNames, in deg).
std::optional<double> true_extra_parameter(const Compass* truth, const std::string& name,
                                           const std::string& unit) {
  constexpr std::string_view kPrefix = "platform_";
  if (!truth || !name.starts_with(kPrefix) || unit != "deg") return std::nullopt;
  const std::array<double, kPlatformErrorCount> e = truth->platform.errors_rad();
  for (int k = 0; k < kPlatformErrorCount; ++k)
    if (name.substr(kPrefix.size()) == kPlatformErrorNames[k]) return rad2deg(e[std::size_t(k)]);
  return std::nullopt;
}

/// "eval 24, cal 42": the session's positions per phase, in order of first appearance.
std::string positions_per_phase(const std::vector<PositionGroup>& groups) {
  std::map<std::string, int> phase_count;
  std::vector<std::string> order;
  for (const auto& g : groups) {
    if (!phase_count.count(g.phase)) order.push_back(g.phase);
    ++phase_count[g.phase];
  }
  std::string phases;
  for (const auto& p : order)
    phases +=
        (phases.empty() ? "" : ", ") + esc(p.empty() ? "(no phase)" : p) + fmt::format(" {}", phase_count[p]);
  return phases;
}

}  // namespace

std::string stage_summary_table(const Context& c) {
  const Evaluation& ev = c.ev;
  Html h;
  h << "<div class=\"wide\"><table><caption>Heading error by stage of magnetometer correction "
       "(deg)</caption><thead><tr><th>stage</th>"
       "<th class=\"num\">level max</th><th class=\"num\">level RMS</th><th class=\"num\">all attitudes "
       "max</th>"
       "<th class=\"num\">all attitudes RMS</th></tr></thead><tbody>";
  for (int s = 0; s < kStageCount; ++s)
    h << "<tr>" << td(kStageLabel[s])
      << num_td(c.level_group ? fixed(c.level_group->heading[s].max, kDegDecimals) : kDash)
      << num_td(c.level_group ? fixed(c.level_group->heading[s].rms, kDegDecimals) : kDash)
      << num_td(fixed(ev.heading[s].max, kDegDecimals)) << num_td(fixed(ev.heading[s].rms, kDegDecimals))
      << "</tr>";
  h << "</tbody></table></div>\n";
  return std::move(h.s);
}

std::string heading_by_attitude_table(const Evaluation& ev) {
  Html h;
  h << "<div class=\"wide\"><table><caption>Heading error by attitude and stage (deg)</caption><thead><tr>"
       "<th rowspan=\"2\">attitude</th><th rowspan=\"2\" class=\"num\">n</th>";
  for (int s = 0; s < kStageCount; ++s) h << "<th colspan=\"2\">" << kStageLabel[s] << "</th>";
  h << "</tr><tr>";
  for (int s = 0; s < kStageCount; ++s) h << "<th class=\"num\">max</th><th class=\"num\">RMS</th>";
  h << "</tr></thead><tbody>";
  for (const AttitudeGroup& a : ev.attitudes) {
    h << "<tr>" << td(esc(attitude_label(a.pitch_deg, a.roll_deg))) << num_td(fmt::format("{}", a.n));
    for (int s = 0; s < kStageCount; ++s)
      h << num_td(fixed(a.heading[s].max, kDegDecimals)) << num_td(fixed(a.heading[s].rms, kDegDecimals));
    h << "</tr>";
  }
  h << "<tr class=\"total\">" << td("all attitudes") << num_td(fmt::format("{}", ev.heading[0].n));
  for (int s = 0; s < kStageCount; ++s)
    h << num_td(fixed(ev.heading[s].max, kDegDecimals)) << num_td(fixed(ev.heading[s].rms, kDegDecimals));
  h << "</tr></tbody></table></div>\n";
  return std::move(h.s);
}

std::string pitch_roll_by_attitude_table(const Evaluation& ev) {
  Html h;
  h << "<div class=\"wide\"><table><caption>Pitch and roll errors by attitude "
       "(deg)</caption><thead><tr><th>attitude</th>"
       "<th class=\"num\">n</th><th class=\"num\">pitch max</th><th class=\"num\">pitch RMS</th>"
       "<th class=\"num\">roll max</th><th class=\"num\">roll RMS</th></tr></thead><tbody>";
  for (const AttitudeGroup& a : ev.attitudes)
    h << "<tr>" << td(esc(attitude_label(a.pitch_deg, a.roll_deg))) << num_td(fmt::format("{}", a.n))
      << num_td(fixed(a.pitch.max, kDegDecimals)) << num_td(fixed(a.pitch.rms, kDegDecimals))
      << num_td(fixed(a.roll.max, kDegDecimals)) << num_td(fixed(a.roll.rms, kDegDecimals)) << "</tr>";
  h << "<tr class=\"total\">" << td("all attitudes") << num_td(fmt::format("{}", ev.pitch.n))
    << num_td(fixed(ev.pitch.max, kDegDecimals)) << num_td(fixed(ev.pitch.rms, kDegDecimals))
    << num_td(fixed(ev.roll.max, kDegDecimals)) << num_td(fixed(ev.roll.rms, kDegDecimals))
    << "</tr></tbody></table></div>\n";
  return std::move(h.s);
}

std::string against_truth_table(const Evaluation& ev) {
  Html h;
  h << "<div class=\"wide\"><table><caption>Against the simulated truth "
       "(deg)</caption><thead><tr><th>quantity</th>"
       "<th class=\"num\">max</th><th class=\"num\">RMS</th><th class=\"num\">n</th></tr></thead><tbody>";
  auto row = [&](const char* what, const std::optional<ErrorStats>& st) {
    if (st)
      h << "<tr>" << td(what) << num_td(fixed(st->max, kDegFineDecimals))
        << num_td(fixed(st->rms, kDegFineDecimals)) << num_td(fmt::format("{}", st->n)) << "</tr>";
  };
  row("noise floor: heading error of the true calibration on the same readings", ev.noise_floor);
  row("calibration error: heading of this calibration minus the true calibration's", ev.calibration_error);
  row("calibration error: pitch", ev.calibration_pitch_error);
  row("calibration error: roll", ev.calibration_roll_error);
  h << "</tbody></table></div>\n";
  return std::move(h.s);
}

std::string deviation_card_table(const std::array<DeviationCard, kStageCount>& cards) {
  Html h;
  h << "<div class=\"wide\"><table><caption>Deviation card per stage "
       "(deg)</caption><thead><tr><th>stage</th><th class=\"num\">A</th>"
       "<th class=\"num\">B</th><th class=\"num\">C</th><th class=\"num\">D</th><th class=\"num\">E</th>"
       "<th class=\"num\">one-cycle \u221a(B\u00b2+C\u00b2)</th><th class=\"num\">two-cycle "
       "\u221a(D\u00b2+E\u00b2)</th>"
       "<th class=\"num\">residual RMS</th><th class=\"num\">n</th></tr></thead><tbody>";
  for (int s = 0; s < kStageCount; ++s) {
    const DeviationCard& d = cards[std::size_t(s)];
    h << "<tr>" << td(kStageLabel[s]) << num_td(fixed(d.A, kDegDecimals)) << num_td(fixed(d.B, kDegDecimals))
      << num_td(fixed(d.C, kDegDecimals)) << num_td(fixed(d.D, kDegDecimals))
      << num_td(fixed(d.E, kDegDecimals)) << num_td(fixed(std::hypot(d.B, d.C), kDegDecimals))
      << num_td(fixed(std::hypot(d.D, d.E), kDegDecimals)) << num_td(fixed(d.residual_rms_deg, kDegDecimals))
      << num_td(fmt::format("{}", d.n)) << "</tr>";
  }
  h << "</tbody></table></div>\n";
  return std::move(h.s);
}

// ---- the Parameters section
// ------------------------------------------------------------------------------

std::string magnetometer_table(const Context& c) {
  const Compass& cal = c.cal;
  const Compass* truth = c.truth;
  const double t_scale = truth ? truth->field.magnitude / cal.field.magnitude : 1.0;
  // The residual of each axis's line and its number of positions: only a method that fits the lines (error
  // separation's step (c)) writes them.
  bool has_line_fit = false;
  for (const AxisQualityView& a : c.file.axes) has_line_fit |= a.residual_std_lsb || a.positions;
  Html h;
  h << fmt::format(
      "<div class=\"wide\"><table><caption>Magnetometer response (paper eq. 8, Table "
      "3)</caption><thead><tr><th>axis</th>"
      "<th class=\"num\">sensitivity k (LSB/{0})</th><th class=\"num\">bias b (LSB)</th>",
      esc(c.unit));
  if (has_line_fit) h << "<th class=\"num\">residual (LSB)</th><th class=\"num\">n</th>";
  if (truth)
    h << "<th class=\"num\">true k</th><th class=\"num\">\u0394k/\u03c3</th><th class=\"num\">true b</th>"
         "<th class=\"num\">\u0394b/\u03c3</th>";
  h << "</tr></thead><tbody>";
  for (int i = 0; i < 3; ++i) {
    const double k = cal.mag.sensitivity_lsb_per_unit[i], b = cal.mag.bias_lsb[i];
    const AxisQualityView& q = c.file.axes[std::size_t(i)];
    const auto ks = q.sensitivity_std, bs = q.bias_std;
    h << "<tr>" << td(kAxisHtml[i]) << num_td(with_std(k, ks, kLsbDecimals))
      << num_td(with_std(b, bs, kLsbDecimals));
    if (has_line_fit)
      h << num_td(fixed_or_dash(q.residual_std_lsb, kLsbDecimals)) << num_td(count_or_dash(q.positions));
    if (truth) {
      const double kt = truth->mag.sensitivity_lsb_per_unit[i] * t_scale, bt = truth->mag.bias_lsb[i];
      h << num_td(fixed(kt, kLsbDecimals))
        << num_td(ks && *ks > 0 ? fixed((k - kt) / *ks, kRatioDecimals) : kDash)
        << num_td(fixed(bt, kLsbDecimals))
        << num_td(bs && *bs > 0 ? fixed((b - bt) / *bs, kRatioDecimals) : kDash);
    }
    h << "</tr>";
  }
  h << "</tbody></table></div>\n";
  if (truth && t_scale != 1.0)
    h << fmt::format(
        "<p>The true k is the truth's sensitivity times its field magnitude ({} {}), since the "
        "calibration's unit is the field's own magnitude.</p>\n",
        general(truth->field.magnitude), esc(truth->field.unit));
  return std::move(h.s);
}

std::string axes_table(const Context& c) {
  const Compass& cal = c.cal;
  const Compass* truth = c.truth;
  std::optional<Mat3> ang = c.file.axis_angles_deg;
  const bool ang_from_file = ang.has_value();
  if (!ang) ang = angles_deg_from_axes(cal.mag.axes);
  Html h;
  h << "<div class=\"wide\"><table><caption>Sensor axes: angles to the body axes (deg, paper Table "
       "1)</caption><thead><tr><th>axis</th>";
  for (int j = 0; j < 3; ++j) h << "<th class=\"num\">\u2220 " << kBodyHtml[j] << "</th>";
  h << "<th class=\"num\">axis std (deg)</th>";
  if (truth)
    for (int j = 0; j < 3; ++j) h << "<th class=\"num\">true \u2220 " << kBodyHtml[j] << "</th>";
  if (truth) h << "<th class=\"num\">angle to true axis (deg)</th>";
  h << "</tr></thead><tbody>";
  const Mat3 t_ang = truth ? angles_deg_from_axes(truth->mag.axes) : Mat3::Zero();
  for (int i = 0; i < 3; ++i) {
    h << "<tr>" << td(kAxisHtml[i]);
    for (int j = 0; j < 3; ++j) h << num_td(fixed((*ang)(i, j), kDegFineDecimals));
    h << num_td(fixed_or_dash(c.file.axes[std::size_t(i)].axis_std_deg, kDegFineDecimals));
    if (truth) {
      for (int j = 0; j < 3; ++j) h << num_td(fixed(t_ang(i, j), kDegFineDecimals));
      const Vec3 u = cal.mag.axes.row(i).transpose().normalized(),
                 ut = truth->mag.axes.row(i).transpose().normalized();
      h << num_td(fixed(rad2deg(std::atan2(u.cross(ut).norm(), u.dot(ut))), kDegFineDecimals));
    }
    h << "</tr>";
  }
  h << "</tbody></table></div>\n";
  if (!ang_from_file) h << "<p>(Angles computed from the file's <code>magnetometer.axes</code>.)</p>\n";
  if (!cal.mag.soft_iron.isIdentity(0.0)) {
    h << "<div class=\"wide\"><table><caption>Soft-iron matrix S</caption><tbody>";
    for (int i = 0; i < 3; ++i) {
      h << "<tr>";
      for (int j = 0; j < 3; ++j) h << num_td(general(cal.mag.soft_iron(i, j)));
      h << "</tr>";
    }
    h << "</tbody></table></div>\n";
  }
  return std::move(h.s);
}

std::string field_table(const Context& c) {
  const Compass& cal = c.cal;
  const Compass* truth = c.truth;
  const auto d_std = c.file.declination_std_deg, i_std = c.file.inclination_std_deg;
  Html h;
  h << "<div class=\"wide\"><table><caption>Field (relative to the "
       "platform)</caption><thead><tr><th>quantity</th>"
       "<th class=\"num\">value</th>"
    << (truth ? "<th class=\"num\">truth</th><th class=\"num\">error/\u03c3</th>" : "")
    << "</tr></thead><tbody>";
  auto field_row = [&](const char* what, double v, std::optional<double> sd, std::optional<double> t) {
    h << "<tr>" << td(what) << num_td(with_std(v, sd, kDegFineDecimals));
    if (truth)
      h << num_td(t ? fixed(*t, kDegFineDecimals) : kDash)
        << num_td(t && sd && *sd > 0 ? fixed((v - *t) / *sd, kRatioDecimals) : kDash);
    h << "</tr>";
  };
  field_row("declination D (deg)", cal.field.declination_deg, d_std,
            truth ? std::optional<double>(truth->field.declination_deg) : std::nullopt);
  field_row("inclination I (deg)", cal.field.inclination_deg, i_std,
            truth ? std::optional<double>(truth->field.inclination_deg) : std::nullopt);
  h << "<tr>" << td("magnitude (" + esc(c.unit) + ")") << num_td(general(cal.field.magnitude));
  if (truth) h << num_td(general(truth->field.magnitude) + " " + esc(truth->field.unit)) << num_td(kDash);
  h << "</tr></tbody></table></div>\n";
  return std::move(h.s);
}

std::string accelerometer_table(const Context& c) {
  const Compass& cal = c.cal;
  const Compass* truth = c.truth;
  const std::optional<AccelerometerQualityView>& acc_q = c.file.accelerometer;
  const auto a_std = acc_q ? acc_q->matrix_std : std::nullopt;
  const auto a0_std = acc_q ? acc_q->offset_std_g : std::nullopt;
  Html h;
  h << "<div class=\"wide\"><table><caption>Accelerometer f<sub>b</sub> = A\u00b7raw + A<sub>0</sub> "
       "(paper eq. 12, "
       "Table 4)</caption><thead><tr><th>row</th><th class=\"num\">A, column x (g/LSB)</th>"
       "<th class=\"num\">A, column y (g/LSB)</th><th class=\"num\">A, column z (g/LSB)</th>"
       "<th class=\"num\">A<sub>0</sub> (g)</th></tr></thead><tbody>";
  for (int i = 0; i < 3; ++i) {
    h << "<tr>" << td(kBodyHtml[i]);
    for (int j = 0; j < 3; ++j)
      h << num_td(with_std_general(cal.acc.matrix(i, j),
                                   a_std ? std::optional<double>((*a_std)(i, j)) : std::nullopt));
    h << num_td(with_std_general(cal.acc.offset_g[i],
                                 a0_std ? std::optional<double>((*a0_std)[i]) : std::nullopt))
      << "</tr>";
    if (truth) {
      h << "<tr class=\"truth\">" << td(std::string(kBodyHtml[i]) + ", truth");
      for (int j = 0; j < 3; ++j) h << num_td(general(truth->acc.matrix(i, j)));
      h << num_td(general(truth->acc.offset_g[i])) << "</tr>";
    }
  }
  h << "</tbody></table></div>\n";
  if (acc_q)
    h << fmt::format(
        "<p>Accelerometer fit: {} static positions ({} of the accel phase), residual RMS {} g.</p>\n",
        count_or_dash(acc_q->positions_used), count_or_dash(acc_q->accel_phase_positions),
        acc_q->residual_rms_g ? general(*acc_q->residual_rms_g, kResidualGDigits) : kDash);
  return std::move(h.s);
}

std::string quality_table(const Context& c) {
  if (!c.file.has_quality) return {};
  const CalibrationView& f = c.file;
  Html h;
  h << "<div class=\"wide\"><table><caption>Data and fit quality</caption><tbody>";
  auto qrow = [&](const std::string& what, const std::string& v) {
    h << "<tr><th>" << what << "</th>" << num_td(v) << "</tr>";
  };
  qrow("positions used for fitting", fixed_or_dash(f.positions_used, 0));
  qrow("readings used", fixed_or_dash(f.readings_used, 0));
  qrow("readings averaged per position",
       fixed_or_dash(f.repeats_averaged_min, 0) + "\u2013" + fixed_or_dash(f.repeats_averaged_max, 0));
  qrow("magnetometer noise per reading (LSB)", fixed_or_dash(f.mag_noise_lsb, kLsbDecimals));
  qrow("accelerometer noise per reading (LSB)", fixed_or_dash(f.acc_noise_lsb, kLsbDecimals));
  qrow("worst repeat spread / noise (position)",
       fixed_or_dash(f.worst_repeat_ratio_to_noise, kRatioDecimals) + " (" +
           fixed_or_dash(f.worst_repeat_position, 0) + ")");
  if (f.harmonic_chi2_per_dof)  // error separation's step (b)
    qrow("harmonic fit \u03c7\u00b2 per degree of freedom",
         fixed_or_dash(f.harmonic_chi2_per_dof, kChi2Decimals));
  h << "</tbody></table></div>\n";
  return std::move(h.s);
}

std::string sweeps_table(const Context& c) {
  if (c.file.sweeps.empty()) return {};
  Html h;
  h << "<div class=\"wide\"><table><caption>Sweeps (step (a)): for each sensor axis, the turning angle "
       "of its "
       "maximum output (deg) / the amplitude of its output (LSB)</caption><thead><tr><th>turning "
       "axis</th>"
       "<th>fixed encoders (deg)</th><th class=\"num\">positions</th>";
  for (int i = 0; i < 3; ++i) h << "<th class=\"num\">" << kAxisHtml[i] << "</th>";
  h << "</tr></thead><tbody>";
  for (const SweepView& s : c.file.sweeps) {
    std::string encoders;
    for (const SweepView::Fixed& e : s.fixed)
      encoders += fmt::format("{}{} {}", encoders.empty() ? "" : ", ", esc(e.encoder),
                              e.value ? general(*e.value) : esc(e.text));
    h << "<tr>" << td(esc(s.turning_axis.value_or(kDash))) << td(encoders.empty() ? kDash : encoders)
      << num_td(count_or_dash(s.positions));
    for (const SweepView::Axis& a : s.axes)
      h << num_td(fixed_or_dash(a.max_output_angle_deg, kDegDecimals) + " / " +
                  fixed_or_dash(a.amplitude_lsb, kAmplitudeDecimals));
    h << "</tr>";
  }
  h << "</tbody></table></div>\n";
  return std::move(h.s);
}

// ---- the parameter vector: correlations and the parameters beyond the core
// ----------------------------------------------

std::string correlation_note(const Context& c) {
  const std::optional<ParametersView>& fp = c.file.parameters;
  if (!fp || !fp->covariance) return {};
  const std::vector<Correlation> top = largest_correlations(*fp->covariance, kTopCorrelations);
  Html h;
  h << fmt::format(
      "<h3>Parameter correlations</h3>\n<p>From the covariance of the {} parameters in the calibration "
      "file, the correlation \u03c1<sub>ij</sub> = C<sub>ij</sub> / (\u03c3<sub>i</sub> \u03c3<sub>j</sub>) "
      "of the pairs with the largest |\u03c1| (parameters held fixed left out). A |\u03c1| near 1 means the "
      "session determines a combination of the two much better than either alone. Correlations a method "
      "does not estimate are 0 in its file (error separation solves in steps and leaves those between its "
      "steps 0).</p>\n",
      fp->names.size());
  if (top.empty()) {
    h << "<p>The covariance has no correlation between any two parameters.</p>\n";
    return std::move(h.s);
  }
  h << "<div class=\"wide\"><table><caption>Largest parameter correlations</caption><thead><tr>"
       "<th>parameter</th><th>parameter</th><th class=\"num\">correlation</th></tr></thead><tbody>";
  for (const Correlation& r : top)
    h << "<tr>" << td("<code>" + esc(fp->names[std::size_t(r.i)].value_or(kDash)) + "</code>")
      << td("<code>" + esc(fp->names[std::size_t(r.j)].value_or(kDash)) + "</code>")
      << num_td(fixed(r.rho, kCorrelationDecimals)) << "</tr>";
  h << "</tbody></table></div>\n";
  return std::move(h.s);
}

std::string extra_parameters_table(const Context& c) {
  const std::optional<ParametersView>& fp = c.file.parameters;
  if (!fp || int(fp->names.size()) <= kCoreParameterCount) return {};
  const Compass* truth = c.truth;
  Html h;
  h << "<div class=\"wide\"><table><caption>Parameters beyond the core (the platform's errors and any others "
       "of the method), with their standard errors (1\u03c3); held ones at their assumed "
       "value</caption><thead><tr><th>parameter</th><th>unit</th>"
       "<th class=\"num\">value</th>"
    << (truth ? "<th class=\"num\">truth</th><th class=\"num\">error/\u03c3</th>" : "")
    << "</tr></thead><tbody>";
  for (std::size_t i = std::size_t(kCoreParameterCount); i < fp->names.size(); ++i) {
    const double v = fp->value[i], sd = fp->std[i];
    const std::string name = fp->names[i].value_or(kDash);
    h << "<tr>" << td("<code>" + esc(name) + "</code>") << td(esc(fp->units[i]))
      << num_td(sd == 0.0 ? fixed(v, kDegFineDecimals) + " (held)"  // a held parameter has zero variance (P1)
                          : with_std(v, std::isfinite(sd) ? std::optional<double>(sd) : std::nullopt,
                                     kDegFineDecimals));
    if (truth) {
      const auto t = true_extra_parameter(truth, name, fp->units[i]);
      h << num_td(t ? fixed(*t, kDegFineDecimals) : kDash)
        << num_td(t && sd > 0 ? fixed((v - *t) / sd, kRatioDecimals) : kDash);
    }
    h << "</tr>";
  }
  h << "</tbody></table></div>\n";
  return std::move(h.s);
}

// ---- the joint fit (quality.joint), the error budget, the files
// ---------------------------------------------------------------------------

std::string code_list(const std::vector<std::string>& list, const char* none) {
  std::string s;
  for (const std::string& v : list) s += (s.empty() ? "" : ", ") + ("<code>" + esc(v) + "</code>");
  return s.empty() ? std::string(none) : s;
}

std::string joint_summary_table(const JointView& j) {
  Html h;
  h << "<div class=\"wide\"><table class=\"kv\"><caption>Solver summary</caption><tbody>";
  auto row = [&](const char* what, const std::string& v_html) {
    h << "<tr><th>" << what << "</th>" << td(v_html) << "</tr>";
  };
  row("termination", esc(j.termination.value_or(kDash)));
  row("iterations", fixed_or_dash(j.iterations, 0));
  row("\u03c7\u00b2 per degree of freedom", fixed_or_dash(j.chi2_per_dof, kChi2Decimals));
  row("residuals / free parameters",
      fixed_or_dash(j.residuals, 0) + " / " + fixed_or_dash(j.free_parameters, 0));
  row("robust loss", esc(j.loss.value_or(kDash)));
  row("soft iron", !j.soft_iron   ? std::string(kDash)
                   : *j.soft_iron ? "fitted: T a general 3\u00d73 matrix"
                                  : "not fitted: T = Mk\u00b7Mo");
  row("solve time (s)", fixed_or_dash(j.solve_seconds, kSecondsDecimals));
  h << "</tbody></table></div>\n";
  return std::move(h.s);
}

std::string outliers_table(const std::vector<OutlierView>& outliers) {
  if (outliers.empty()) return "<p>No position was down-weighted by the robust loss.</p>\n";
  Html h;
  h << "<div class=\"wide\"><table><caption>Outliers: positions the robust loss "
       "down-weighted</caption><thead>"
       "<tr><th class=\"num\">position</th><th>phase</th><th>mounting</th><th class=\"num\">line</th>"
       "<th class=\"num\">normalised residual</th><th class=\"num\">weight</th></tr></thead><tbody>";
  for (const OutlierView& o : outliers)
    h << "<tr>" << num_td(fixed_or_dash(o.position, 0)) << td(esc(o.phase.value_or(kDash)))
      << td(esc(o.mounting.value_or(kDash))) << num_td(fixed_or_dash(o.line, 0))
      << num_td(fixed_or_dash(o.normalised_residual, kRatioDecimals))
      << num_td(fixed_or_dash(o.weight, kWeightDecimals)) << "</tr>";
  h << "</tbody></table></div>\n";
  return std::move(h.s);
}

std::string budget_table(const ErrorBudget& b) {
  Html h;
  h << "<div class=\"wide\"><table><caption>Predicted and measured heading error (deg)</caption><thead><tr>"
       "<th>attitude</th><th class=\"num\">n</th><th class=\"num\">predicted RMS</th>"
       "<th class=\"num\">measured RMS</th><th class=\"num\">predicted max</th><th class=\"num\">measured "
       "max</th>"
       "<th>dominant group</th></tr></thead><tbody>";
  for (const BudgetRow& r : b.rows)
    h << "<tr>" << td(esc(attitude_label(r.pitch_deg, r.roll_deg))) << num_td(fmt::format("{}", r.n))
      << num_td(fixed(r.predicted_rms_deg, kDegDecimals)) << num_td(fixed(r.measured_rms_deg, kDegDecimals))
      << num_td(fixed(r.predicted_max_deg, kDegDecimals)) << num_td(fixed(r.measured_max_deg, kDegDecimals))
      << td(esc(to_string(r.dominant))) << "</tr>";
  h << "<tr class=\"total\">" << td("all positions") << num_td(kDash)
    << num_td(fixed(b.predicted_rms_deg, kDegDecimals)) << num_td(fixed(b.measured_rms_deg, kDegDecimals))
    << num_td(kDash) << num_td(kDash) << td(esc(to_string(b.dominant))) << "</tr></tbody></table></div>\n";
  return std::move(h.s);
}

std::string budget_groups_table(const ErrorBudget& b) {
  Html h;
  h << "<div class=\"wide\"><table><caption>Predicted RMS contribution of each error group "
       "(deg)</caption><thead><tr>"
       "<th>attitude</th>";
  for (int g = 0; g < kBudgetGroupCount; ++g)
    h << "<th class=\"num\">" << esc(to_string(BudgetGroup(g))) << "</th>";
  h << "</tr></thead><tbody>";
  for (const BudgetRow& r : b.rows) {
    h << "<tr>" << td(esc(attitude_label(r.pitch_deg, r.roll_deg)));
    for (int g = 0; g < kBudgetGroupCount; ++g)
      h << num_td(fixed(r.group_rms_deg[std::size_t(g)], kDegFineDecimals));
    h << "</tr>";
  }
  h << "</tbody></table></div>\n";
  return std::move(h.s);
}

std::string files_table(const Context& c, const std::vector<std::string>& csv_names) {
  const ReportInput& in = c.in;
  Html h;
  h << "<div class=\"wide\"><table "
       "class=\"kv\"><caption>Files and programs</caption><tbody>";
  auto prow = [&](const std::string& k, const std::string& v_html) {
    h << "<tr><th>" << k << "</th>" << td(v_html) << "</tr>";
  };
  prow("report made by", "compasscal " + esc(kVersion));
  prow("calibration file", "<code>" + esc(in.cal_source.empty() ? "(unnamed)" : in.cal_source) + "</code>");
  if (!c.cal.name.empty()) prow("calibration name", esc(c.cal.name));
  prow("calibration method", c.file.method.empty() ? std::string(kDash) : esc(c.file.method));
  for (const auto& [k, v] : c.file.source) prow("calibration source: " + esc(k), esc(v));
  prow("session file",
       "<code>" + esc(in.session_source.empty() ? "(unnamed)" : in.session_source) + "</code>");
  prow("session contents",
       fmt::format("{} readings at {} positions; positions per phase: {}", c.session.readings.size(),
                   c.groups.size(), positions_per_phase(c.groups)));
  for (const auto& [k, v] : c.session.metadata) prow("session metadata: " + esc(k), esc(v));
  prow("truth",
       in.truth_source.empty() ? (c.truth ? "given" : "none") : "<code>" + esc(in.truth_source) + "</code>");
  prow("evaluation", fmt::format("{} positions, {}; reference: {}", c.ev.positions.size(),
                                 c.ev.used_eval_phase ? "the session's eval phase (never used for fitting)"
                                                      : "every position of the session in mounting 0",
                                 c.reference_html));
  std::string links;
  for (const std::string& name : csv_names)
    links += (links.empty() ? "" : ", ") + fmt::format("<a href=\"{0}\">{0}</a>", esc(name));
  prow("figure data", links);
  h << "</tbody></table></div>\n";
  return std::move(h.s);
}

}  // namespace compasscal::report::detail
