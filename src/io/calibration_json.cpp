#include "compasscal/io/calibration_json.hpp"

#include "compasscal/calibration/error_separation.hpp"
#include "compasscal/calibration/method_report.hpp"

#include "compasscal/io/compass_json.hpp"
#include "json_input.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>

namespace compasscal::io {

using nlohmann::json;

namespace {

const char* kAxis[] = {"x_m", "y_m", "z_m"};

json vec(const Vec3& v) {
  return json::array({v.x(), v.y(), v.z()});
}
json mat(const Mat3& m) {
  json a = json::array();
  for (int i = 0; i < 3; ++i) a.push_back(vec(m.row(i).transpose()));
  return a;
}

/// The error-separation method's figures: per axis from the response fits, the sweeps, the accelerometer.
void add_error_separation_quality(const ErrorSeparationReport& es, json* quality_out) {
  json& quality = *quality_out;
  json axes = json::array();
  for (int i = 0; i < 3; ++i) {
    const LinearFit& f = es.response[i];
    axes.push_back({{"axis", kAxis[i]},
                    {"sensitivity_lsb_per_unit", f.slope},
                    {"sensitivity_std", f.slope_std},
                    {"bias_lsb", f.intercept},
                    {"bias_std", f.intercept_std},
                    {"residual_std_lsb", f.residual_std},
                    {"positions", f.n},
                    {"axis_std_deg", es.axis_std_deg[i]},
                    {"harmonic_gain_lsb_per_unit", es.harmonic_gain_lsb[i]}});
  }
  quality["magnetometer"] = {{"axes", axes}, {"harmonic_chi2_per_dof", es.harmonic_chi2_dof}};
  quality["field"] = {{"declination_std_deg", es.declination_std_deg},
                      {"inclination_std_deg", es.inclination_std_deg}};
  json sweeps = json::array();
  for (const SweepSummary& s : es.sweep_summaries) {
    json ax = json::array();
    for (std::size_t i = 0; i < 3; ++i) {
      const SweepSummary::Axis& h = s.axes[i];
      ax.push_back({{"axis", kAxis[i]},
                    {"max_output_angle_deg", h.max_output_angle_deg},
                    {"amplitude_lsb", h.amplitude_lsb},
                    {"mean_lsb", h.mean_lsb},
                    {"residual_std_lsb", h.residual_std_lsb}});
    }
    json fixed = json::object();
    for (int k = 0; k < 3; ++k)
      if (k != s.turning_axis) fixed[fmt::format("enc_{}_deg", "xyz"[k])] = s.fixed_enc_deg[k];
    sweeps.push_back({{"turning_axis", platform_axis_name(s.turning_axis)},
                      {"fixed", fixed},
                      {"phases", s.phases},
                      {"positions", s.positions},
                      {"axes", ax}});
  }
  quality["sweeps"] = sweeps;
  if (es.acc) {
    quality["accelerometer"] = {{"positions_used", es.acc->positions_used},
                                {"accel_phase_positions", es.acc->accel_phase_positions},
                                {"residual_rms_g", es.acc->residual_rms_g},
                                {"matrix_std", mat(es.acc->matrix_std)},
                                {"offset_std_g", vec(es.acc->offset_std_g)}};
  }
}

/// Any other method's per-axis figures, from the covariance, in the same keys.
void add_covariance_quality(const CalibrationResult& r, json* quality_out) {
  json& quality = *quality_out;
  const CovarianceFigures f = covariance_figures(r);
  json axes = json::array();
  for (int i = 0; i < 3; ++i) {
    const AxisUncertainty& a = f.axes[std::size_t(i)];
    axes.push_back({{"axis", kAxis[i]},
                    {"sensitivity_lsb_per_unit", a.gain},
                    {"sensitivity_std", a.gain_std},
                    {"bias_lsb", r.compass.mag.bias_lsb[i]},
                    {"bias_std", f.bias_std[i]},
                    {"axis_std_deg", a.direction_std_deg}});
  }
  quality["magnetometer"] = {{"axes", axes}};
  quality["field"] = {{"declination_std_deg", f.declination_std_deg},
                      {"inclination_std_deg", f.inclination_std_deg}};
  quality["accelerometer"] = {{"matrix_std", mat(f.acc_matrix_std)},
                              {"offset_std_g", vec(f.acc_offset_std_g)}};
}

/// The parameter vector: names, units, values, standard deviations and covariance.
json parameters_json(const ParameterVector& pv) {
  json cov = json::array();
  for (int i = 0; i < pv.size(); ++i) {
    json row = json::array();
    for (int j = 0; j < pv.size(); ++j) row.push_back(pv.covariance(i, j));
    cov.push_back(row);
  }
  json stds = json::array(), vals = json::array();
  for (int i = 0; i < pv.size(); ++i) stds.push_back(pv.std_dev(i)), vals.push_back(pv.value[i]);
  return {{"names", pv.names}, {"units", pv.units}, {"value", vals}, {"std", stds}, {"covariance", cov}};
}

/// The joint fit's figures.
json joint_json(const JointReport& jr) {
  json outliers = json::array();
  for (const Outlier& o : jr.outliers)
    outliers.push_back({{"position", o.position},
                        {"phase", o.phase},
                        {"mounting", o.mounting},
                        {"line", o.line},
                        {"normalised_residual", o.normalised_residual},
                        {"weight", o.weight}});
  json j = {{"termination", jr.termination},
            {"iterations", jr.iterations},
            {"initial_cost", jr.initial_cost},
            {"final_cost", jr.final_cost},
            {"chi2_per_dof", jr.chi2_dof},
            {"residuals", jr.residuals},
            {"free_parameters", jr.free_parameters},
            {"loss", to_string(jr.loss)},
            {"soft_iron", jr.soft_iron},
            {"reference_attitudes", jr.reference_attitudes},
            {"platform_freed", jr.platform_freed},
            {"platform_held", jr.platform_held},
            {"mountings", jr.mountings},
            {"outliers", outliers},
            {"solve_seconds", jr.solve_seconds}};
  if (jr.reference_attitudes) j["balanced_points"] = jr.balanced_points;
  return j;
}

/// The hand-held fit's figures.
json handheld_json(const HandheldReport& h) {
  json poses = json::array();
  for (const PoseSegment& g : h.poses)
    poses.push_back({{"pose", g.pose},
                     {"placement", g.placement},
                     {"first_line", g.first_line},
                     {"readings", g.readings},
                     {"mean_acc_lsb", vec(g.mean_acc)},
                     {"mean_mag_lsb", vec(g.mean_mag)}});
  json hh = {{"model", h.model},
             {"aligned", h.aligned},
             {"align_reason", h.align_reason},
             {"accel_protocol", h.accel_protocol},
             {"heading_frame", to_string(h.heading_frame)},
             {"regularised", h.regularised},
             {"samples", h.samples},
             {"static_readings", h.static_readings},
             {"static_segments", h.static_segments},
             {"poses", poses},
             {"pose_residual_rms_g", h.pose_residual_rms_g},
             {"coverage", h.coverage},
             {"coverage_cells", h.coverage_cells},
             {"coverage_cells_total", h.coverage_cells_total},
             {"missing_directions", h.missing_directions},
             {"magnitude_outliers", h.magnitude_outliers},
             {"dip_outliers", h.dip_outliers},
             {"sphere_radius_lsb", h.radius_lsb},
             {"field_magnitude_spread", h.magnitude_spread},
             {"dip_deg", h.dip_deg},
             {"dip_spread_deg", h.dip_spread_deg},
             {"mag_sigma_lsb", h.mag_sigma_lsb},
             {"dip_sigma_deg", h.dip_sigma_deg},
             {"downweighted", h.downweighted},
             {"termination", h.termination},
             {"iterations", h.iterations},
             {"chi2_per_dof", h.chi2_dof},
             {"solve_seconds", h.solve_seconds}};
  if (!h.auto_reason.empty()) hh["auto_reason"] = h.auto_reason;
  hh["dip_measured"] = h.dip_measured;
  if (!h.dip_measured) hh.erase("dip_deg"), hh.erase("dip_spread_deg"), hh.erase("dip_sigma_deg");
  hh["balanced_samples"] = h.balanced_samples;
  hh["systematic_sigma"] = h.systematic_sigma;
  hh["correlation_inflation"] = h.correlation_inflation;
  if (std::isfinite(h.offset_significance)) {
    hh["offset_significance_chi2"] = h.offset_significance;
    hh["offset_significance_limit"] = h.offset_significance_limit;
  }
  if (std::isfinite(h.mag_lag_s)) hh["mag_lag_s"] = h.mag_lag_s;
  if (!h.candidates.empty()) {
    json cands = json::array();
    for (const HandheldReport::Candidate& c : h.candidates) {
      json j = {{"model", c.model}, {"chosen", c.chosen}};
      if (std::isfinite(c.magnitude_rms)) j["cv_magnitude_rms"] = c.magnitude_rms;
      if (std::isfinite(c.dip_rms_deg)) j["cv_dip_rms_deg"] = c.dip_rms_deg;
      cands.push_back(j);
    }
    hh["candidates"] = cands;
  }
  if (h.surface_tilt_deg >= 0.0) hh["surface_tilt_deg"] = h.surface_tilt_deg;
  if (h.down_coverage >= 0.0) hh["down_coverage"] = h.down_coverage;
  if (!h.magnitude_worst_span.empty()) hh["magnitude_worst_span"] = h.magnitude_worst_span;
  if (!h.dip_worst_span.empty()) hh["dip_worst_span"] = h.dip_worst_span;
  return hh;
}

/// How far the repeats of a position disagree, against the noise.
json repeat_disagreement_json(const CalibrationQuality& q) {
  json reps = json::array();
  for (const RepeatSpread& s : q.repeats)
    reps.push_back({{"position", s.position},
                    {"phase", s.phase},
                    {"repeats", s.repeats},
                    {"mag_std_lsb", vec(s.mag_std_lsb)},
                    {"acc_std_lsb", vec(s.acc_std_lsb)}});
  return {{"worst_ratio_to_noise", q.worst_repeat_ratio},
          {"worst_position", q.worst_repeat_position},
          {"positions", reps}};
}

}  // namespace

std::string calibration_to_json(const CalibrationResult& r,
                                const std::map<std::string, std::string>& source) {
  const CalibrationQuality& q = r.quality;
  json extra;
  extra["method"] = r.method;
  extra["status"] = to_string(r.status);
  extra["axis_angles_deg"] = mat(angles_deg_from_axes(r.compass.mag.axes));
  json quality;
  quality["positions_used"] = q.positions_used;
  quality["readings_used"] = q.readings_used;
  quality["repeats_averaged"] = {{"min", q.repeats_min}, {"max", q.repeats_max}};
  quality["mag_noise_lsb"] = q.mag_noise_lsb;
  quality["acc_noise_lsb"] = q.acc_noise_lsb;
  const auto add_common = [&] {
    if (r.parameters.size() >= kCoreParameterCount) add_covariance_quality(r, &quality);
    if (r.parameters.size() > 0) quality["parameters"] = parameters_json(r.parameters);
  };
  std::visit(Overloaded{[&](std::monostate) { add_common(); },
                        [&](const ErrorSeparationReport& es) {
                          add_error_separation_quality(es, &quality);
                          if (r.parameters.size() > 0) quality["parameters"] = parameters_json(r.parameters);
                        },
                        [&](const JointReport& jr) {
                          add_common();
                          quality["joint"] = joint_json(jr);
                        },
                        [&](const HandheldReport& h) {
                          add_common();
                          quality["handheld"] = handheld_json(h);
                        }},
             *r.report);
  quality["repeat_disagreement"] = repeat_disagreement_json(q);
  extra["quality"] = quality;
  extra["assumptions"] = r.assumptions;
  extra["notes"] = r.notes;
  extra["source"] = source;
  return compass_to_json(r.compass, dump_json(extra, -1));
}

CovarianceFigures covariance_figures(const CalibrationResult& r) {
  const ParameterVector& pv = r.parameters;
  auto std_of = [&](const std::string& name) { return pv.std_dev(pv.index(name)); };
  const Mat3 T = r.compass.mag.matrix();
  CovarianceFigures f;
  for (int i = 0; i < 3; ++i) {
    f.axes[std::size_t(i)] = axis_uncertainty(pv, T, i);
    f.bias_std[i] = pv.std_dev(kParamMagB + i);
    for (int j = 0; j < 3; ++j) f.acc_matrix_std(i, j) = pv.std_dev(kParamAccA + 3 * i + j);
    f.acc_offset_std_g[i] = pv.std_dev(kParamAccA0 + i);
  }
  f.declination_std_deg = std_of("field_D");
  f.inclination_std_deg = std_of("field_I");
  return f;
}

namespace {

/// The method's report as the summary reads it: at most one set.
struct SummaryReports {
  const ErrorSeparationReport* error_separation = nullptr;
  const JointReport* joint = nullptr;
  const HandheldReport* handheld = nullptr;
};

SummaryReports summary_reports(const MethodReport& report) {
  SummaryReports s;
  std::visit(
      Overloaded{[](std::monostate) {}, [&](const ErrorSeparationReport& es) { s.error_separation = &es; },
                 [&](const JointReport& j) { s.joint = &j; },
                 [&](const HandheldReport& h) { s.handheld = &h; }},
      report);
  return s;
}

/// The first lines: the method and its message, what the +- mean, and the field.
std::string summary_heading(const CalibrationResult& r, const SummaryReports& m, const std::string& unit) {
  const Compass& c = r.compass;
  const ParameterVector& pv = r.parameters;
  std::string s = fmt::format("{}: {}\n", r.method, r.message);
  if (m.joint)
    s +=
        "  (+- : 1-sigma from the fit's covariance, with the platform errors it estimated; those it held add "
        "to it)\n";
  else
    s += "  (+- : 1-sigma from the noise alone; a platform's own errors, unknown to the method, add to it)\n";
  if (m.handheld)
    s += m.handheld->dip_measured
             ? fmt::format(
                   "  field: I = {:.3f} +- {:.3f} deg from the field-gravity angle (D not observable "
                   "by hand: held at 0); T in {} per local field magnitude\n",
                   c.field.inclination_deg, pv.std_dev(kParamI), unit)
             : fmt::format(
                   "  field: I not measured (no reading at rest with a calibrated accelerometer), D not "
                   "observable by hand; T in {} per local field magnitude\n",
                   unit);
  else
    s += fmt::format("  field: D = {:.3f} +- {:.3f} deg, I = {:.3f} +- {:.3f} deg (relative to the {})\n",
                     c.field.declination_deg, pv.std_dev(kParamD), c.field.inclination_deg,
                     pv.std_dev(kParamI),
                     m.joint && m.joint->reference_attitudes ? "reference's north" : "platform");
  return s;
}

/// The magnetometer's axes: a heading line, then each axis's k (or T's row norm), b, residual and direction.
std::string summary_axes(const CalibrationResult& r, const SummaryReports& m, const std::string& unit) {
  const Compass& c = r.compass;
  const ParameterVector& pv = r.parameters;
  std::string s;
  const bool soft = m.joint && m.joint->soft_iron;
  s += soft ? "  axis   row norm of T         b (LSB)            residual  unit row of T against x_b y_b z_b "
              "(deg)\n"
       : m.handheld
           ? fmt::format(
                 "  axis   k ({} per |H|)       b ({})            residual  axis angles to x_b y_b "
                 "z_b (deg)\n"
                 "  (a hand-held session does not see the field's strength: k is in {} per local "
                 "field magnitude, not per He of the platform's field)\n",
                 unit, unit, unit)
           : "  axis   k (LSB/He)            b (LSB)            residual  axis angles to x_b y_b z_b (deg)\n";
  const Mat3 T = c.mag.matrix();
  Mat3 unit_rows;
  for (int i = 0; i < 3; ++i) unit_rows.row(i) = T.row(i).normalized();
  const Mat3 ang = angles_deg_from_axes(unit_rows);
  for (int i = 0; i < 3; ++i) {
    const AxisUncertainty a = axis_uncertainty(pv, T, i);
    const double k = a.gain, k_std = a.gain_std, axis_std = a.direction_std_deg;
    // Decimals for two significant digits of the smaller standard error (at least 3, at most 8).
    const double smallest = std::min(k_std > 0 ? k_std : INFINITY,
                                     pv.std_dev(kParamMagB + i) > 0 ? pv.std_dev(kParamMagB + i) : INFINITY);
    const int dec = std::isfinite(smallest) ? std::clamp(1 - int(std::floor(std::log10(smallest))), 3, 8) : 3;
    const std::string resid =
        m.error_separation ? fmt::format("{:6.2f}", m.error_separation->response[std::size_t(i)].residual_std)
                           : std::string("     -");
    s += fmt::format(
        "  {}  {:9.{}f} +- {:<6.{}f}  {:9.{}f} +- {:<6.{}f}  {}    {:8.4f} {:8.4f} {:8.4f}  (+- {:.4f})\n",
        kAxis[i], k, dec, k_std, dec, c.mag.bias_lsb[i], dec, pv.std_dev(kParamMagB + i), dec, resid,
        ang(i, 0), ang(i, 1), ang(i, 2), axis_std);
  }
  if (soft)
    s += "  soft iron: T fitted as a general matrix; its split into sensitivities, axis directions and soft "
         "iron "
         "cannot be told from magnetometer data, so the rows above are T's, not the sensor's own axes\n";
  return s;
}

/// The parameters beyond the core 26 (the platform's errors, the alignment), one a line.
std::string extra_parameters_text(const ParameterVector& pv) {
  std::string s;
  for (int e = kCoreParameterCount; e < pv.size(); ++e)
    s += fmt::format("  {} = {:+.4f} +- {:.4f} {}\n", pv.names[std::size_t(e)], pv.value[e], pv.std_dev(e),
                     pv.units[std::size_t(e)]);
  return s;
}

/// The joint fit: its solve, the platform errors it estimated, and its outliers.
std::string summary_joint(const JointReport& j, const ParameterVector& pv) {
  std::string s;
  s += fmt::format(
      "  joint fit: {} after {} iterations, chi2 per dof {:.3f} ({} residuals, {} free parameters, "
      "loss {})\n",
      j.termination, j.iterations, j.chi2_dof, j.residuals, j.free_parameters, to_string(j.loss));
  s += extra_parameters_text(pv);
  for (const Outlier& o : j.outliers)
    s += fmt::format(
        "  outlier: position {} (phase {}, mounting {}{}): residual {:.1f} x noise, weight {:.3f}\n",
        o.position, o.phase, o.mounting, o.line ? fmt::format(", line {}", o.line) : "",
        o.normalised_residual, o.weight);
  return s;
}

/// The hand-held fit: its model and coverage, the candidates, the parameters beyond the core and the
/// directions missing.
std::string summary_handheld(const HandheldReport& h, const ParameterVector& pv) {
  std::string s;
  s += fmt::format(
      "  hand-held: {} ({}), heading frame: {}; accelerometer: {}{}; coverage {:.0f} % of 80 cells; "
      "field magnitude spread {:.2f} %{}\n",
      h.model, h.aligned ? "aligned to the accelerometer" : "not aligned", to_string(h.heading_frame),
      h.accel_protocol,
      h.surface_tilt_deg >= 0.0 ? fmt::format(" (surface tilt {:.3f} deg fitted)", h.surface_tilt_deg) : "",
      100 * h.coverage, 100 * h.magnitude_spread,
      h.dip_measured && std::isfinite(h.dip_spread_deg)
          ? fmt::format(", field-gravity angle spread {:.3f} deg", h.dip_spread_deg)
          : std::string(", field-gravity angle not measured (no reading at rest)"));
  for (const HandheldReport::Candidate& c : h.candidates)
    s += fmt::format("  candidate {:<13} held-out |h| RMS {:.3f} %{}{}\n", c.model, 100 * c.magnitude_rms,
                     std::isfinite(c.dip_rms_deg)
                         ? fmt::format(", field-gravity angle RMS {:.3f} deg", c.dip_rms_deg)
                         : std::string(),
                     c.chosen ? "  <- chosen" : "");
  s += extra_parameters_text(pv);
  for (const std::string& m : h.missing_directions) s += "  missing: " + m + "\n";
  return s;
}

/// The noise: the fit's for a hand-held session or reference attitudes, else the repeats'.
std::string summary_noise(const CalibrationResult& r, const SummaryReports& m, const std::string& unit) {
  const CalibrationQuality& q = r.quality;
  std::string s;
  if (m.handheld) {
    // A hand-held session has no repeated positions: the noise is the fit's (the pose segments' repeats,
    // where there are poses, are given beside it).
    const HandheldReport& h = *m.handheld;
    s += fmt::format(
        "  noise: magnetometer {:.3g} {} from the fit's residuals (robust sigma of the readings' geometric "
        "distance to the fitted {}){}{}\n",
        h.mag_sigma_lsb, unit, h.model == "sphere" ? "sphere" : "ellipsoid",
        h.poses.empty()
            ? std::string()
            : fmt::format(", {:.3g} {} from the pose segments' repeats (accelerometer {:.3g} LSB)",
                          q.mag_noise_lsb, unit, q.acc_noise_lsb),
        h.aligned ? fmt::format("; dip residual {:.3f} deg", h.dip_sigma_deg) : std::string());
    if (h.systematic_sigma > 0)
      s += fmt::format(
          "  the field varies by {:.3f} % (relative RMS) beyond the noise over the session: that part of the "
          "misfit enters the uncertainty (and the residuals' correlation in time x {:.3g} its variance)\n",
          100 * h.systematic_sigma, h.correlation_inflation);
    return s;
  }
  if (m.joint && m.joint->reference_attitudes) {
    s += fmt::format("  noise: magnetometer {:.3g} LSB per reading from the fit's robust scatter\n",
                     q.mag_noise_lsb);
    return s;
  }
  s += fmt::format(
      "  noise: magnetometer {:.2f} LSB, accelerometer {:.2f} LSB per reading; {}-{} readings averaged per "
      "position",
      q.mag_noise_lsb, q.acc_noise_lsb, q.repeats_min, q.repeats_max);
  s += q.repeats_max > 1 ? fmt::format("; worst repeat spread {:.1f} x noise (position {})\n",
                                       q.worst_repeat_ratio, q.worst_repeat_position)
                         : "; no repeats to check for disturbances\n";
  return s;
}

}  // namespace

std::string calibration_summary(const CalibrationResult& r, const std::string& mag_unit) {
  const std::string unit = mag_unit.empty() ? std::string("LSB") : mag_unit;
  const SummaryReports m = summary_reports(*r.report);
  std::string s = summary_heading(r, m, unit) + summary_axes(r, m, unit);
  if (m.joint) s += summary_joint(*m.joint, r.parameters);
  if (m.handheld) s += summary_handheld(*m.handheld, r.parameters);
  s += summary_noise(r, m, unit);
  for (const auto& n : r.notes) s += "  note: " + n + "\n";
  return s;
}

}  // namespace compasscal::io
