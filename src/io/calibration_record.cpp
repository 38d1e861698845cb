#include "compasscal/io/calibration_record.hpp"

#include "compasscal/calibration/error_separation.hpp"
#include "compasscal/calibration/method_report.hpp"
#include "compasscal/calibration/methods.hpp"
#include "compasscal/io/calibration_json.hpp"
#include "compasscal/io/compass_json.hpp"
#include "compasscal/io/errors.hpp"
#include "json_input.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <initializer_list>
#include <type_traits>
#include <utility>

namespace compasscal::io {

using nlohmann::json;

namespace {

/// The entry `key` of `j` when j is an object that has it, else nullptr.
const json* entry(const json& j, const char* key) {
  if (!j.is_object()) return nullptr;
  const auto it = j.find(key);
  return it == j.end() ? nullptr : &*it;
}

/// Reads the value `v` into *out when it is of the field's type; leaves *out as it is otherwise (read as
/// absent).
template <class T>
void read_value(const json& v, T* out) {
  if constexpr (std::is_same_v<T, bool>) {
    if (v.is_boolean()) *out = v.get<bool>();
  } else if constexpr (std::is_same_v<T, std::string>) {
    if (v.is_string()) *out = v.get<std::string>();
  } else if constexpr (std::is_floating_point_v<T>) {
    if (v.is_number()) *out = v.get<T>();
    if (v.is_null()) *out = NAN;  // the writer's NaN (JSON has none)
  } else if constexpr (std::is_arithmetic_v<T>) {
    if (v.is_number()) *out = v.get<T>();
  } else if constexpr (std::is_same_v<T, Vec3>) {
    if (v.is_array() && v.size() == 3)
      for (int i = 0; i < 3; ++i) read_value(v[std::size_t(i)], &(*out)[i]);
  } else if constexpr (std::is_same_v<T, Mat3>) {
    if (v.is_array() && v.size() == 3)
      for (int i = 0; i < 3; ++i) {
        Vec3 row = out->row(i).transpose();
        read_value(v[std::size_t(i)], &row);
        out->row(i) = row.transpose();
      }
  } else {
    static_assert(std::is_same_v<T, std::vector<std::string>>);
    if (v.is_array()) {
      out->clear();
      for (const json& s : v)
        if (s.is_string()) out->push_back(s.get<std::string>());
    }
  }
}

/// Reads `key` of `j` into *out when it is there and of the field's type (an entry an older version did not
/// write, or one of another type, is read as absent).
template <class T>
void read(const json& j, const char* key, T* out) {
  if (const json* v = entry(j, key)) read_value(*v, out);
}

/// The array `key` of `j`, or an empty one.
const json& array_of(const json& j, const char* key) {
  static const json kEmpty = json::array();
  const json* v = entry(j, key);
  return v && v->is_array() ? *v : kEmpty;
}

/// An uncertainty: a finite number >= 0; anything else in its place is refused, not taken as 0. Absent: 0.
double uncertainty(const json& j, const char* key, const std::string& source) {
  const json* v = entry(j, key);
  if (!v) return 0.0;
  if (!v->is_number() || !std::isfinite(v->get<double>()) || v->get<double>() < 0.0)
    throw InputError::at_path(
        source, "quality",
        fmt::format("'{}': an uncertainty must be a finite number >= 0, not {}", key, describe_json(*v)));
  return v->get<double>();
}

/// quality.parameters: the parameter vector with its dense covariance (every method since the joint one).
ParameterVector read_parameters(const json& p, const Compass& cal, const std::string& source) {
  ParameterVector pv;
  try {
    const json& names = p.at("names");
    const json& value = p.at("value");
    const json& cov = p.at("covariance");
    const std::size_t n = names.size();
    if (n < std::size_t(kCoreParameterCount) || value.size() != n || cov.size() != n)
      throw InputError::at_path(source, "quality.parameters",
                                fmt::format("names, value and covariance must have the same length, at "
                                            "least {}",
                                            kCoreParameterCount));
    pv.value.resize(Eigen::Index(n));
    pv.covariance.resize(Eigen::Index(n), Eigen::Index(n));
    for (std::size_t i = 0; i < n; ++i) {
      pv.names.push_back(names[i].get<std::string>());
      pv.value[Eigen::Index(i)] = value[i].get<double>();
      if (cov[i].size() != n)
        throw InputError::at_path(source, fmt::format("quality.parameters.covariance[{}]", i),
                                  fmt::format("a row of {} numbers is needed", n));
      for (std::size_t j = 0; j < n; ++j)
        pv.covariance(Eigen::Index(i), Eigen::Index(j)) = cov[i][j].get<double>();
    }
    if (const json* units = entry(p, "units"); units && units->is_array() && units->size() == n)
      for (const json& u : *units) pv.units.push_back(u.is_string() ? u.get<std::string>() : std::string());
  } catch (const json::exception& e) {
    throw InputError::at_path(source, "quality",
                              fmt::format("not of the calibration file's form: {}", e.what()));
  }
  const ParameterVector expected = core_parameters(cal.mag, cal.acc, cal.field);
  for (int i = 0; i < kCoreParameterCount; ++i)
    if (pv.names[std::size_t(i)] != expected.names[std::size_t(i)])
      throw InputError::at_path(source, fmt::format("quality.parameters.names[{}]", i),
                                fmt::format("expected \"{}\" (the core parameters come first, in order)",
                                            expected.names[std::size_t(i)]));
  if (!pv.covariance.allFinite() || !pv.value.allFinite())
    throw InputError::at_path(source, "quality.parameters", "a value or covariance is not finite");
  // A covariance is symmetric with variances >= 0 on its diagonal; anything else is not one.
  for (Eigen::Index i = 0; i < pv.covariance.rows(); ++i)
    if (pv.covariance(i, i) < 0.0)
      throw InputError::at_path(source, fmt::format("quality.parameters.covariance[{}][{}]", i, i),
                                "a variance must not be negative");
  if (!pv.covariance.isApprox(pv.covariance.transpose(), 1e-9))
    throw InputError::at_path(source, "quality.parameters.covariance", "not symmetric");
  return pv;
}

/// The figures every method reports of its data (CalibrationQuality).
CalibrationQuality read_quality(const json& q, const std::string& source) {
  CalibrationQuality out;
  read(q, "positions_used", &out.positions_used);
  read(q, "readings_used", &out.readings_used);
  if (const json* r = entry(q, "repeats_averaged"))
    read(*r, "min", &out.repeats_min), read(*r, "max", &out.repeats_max);
  out.mag_noise_lsb = uncertainty(q, "mag_noise_lsb", source);
  out.acc_noise_lsb = uncertainty(q, "acc_noise_lsb", source);
  if (const json* r = entry(q, "repeat_disagreement")) {
    read(*r, "worst_ratio_to_noise", &out.worst_repeat_ratio);
    read(*r, "worst_position", &out.worst_repeat_position);
    for (const json& p : array_of(*r, "positions")) {
      RepeatSpread s;
      read(p, "position", &s.position);
      read(p, "phase", &s.phase);
      read(p, "repeats", &s.repeats);
      read(p, "mag_std_lsb", &s.mag_std_lsb);
      read(p, "acc_std_lsb", &s.acc_std_lsb);
      out.repeats.push_back(std::move(s));
    }
  }
  return out;
}

/// The error-separation method's figures: quality.magnetometer.axes (the response fits), field, sweeps and
/// accelerometer. `strict`: the standard errors are the file's only uncertainties (a file without
/// parameters), refused when not finite numbers >= 0.
ErrorSeparationReport read_error_separation(const json& q, bool strict, const std::string& source) {
  ErrorSeparationReport es;
  auto std_of = [&](const json& j, const char* key, double* out) {
    if (strict)
      *out = uncertainty(j, key, source);
    else
      read(j, key, out);
  };
  if (const json* m = entry(q, "magnetometer")) {
    const json& axes = array_of(*m, "axes");
    for (std::size_t i = 0; i < std::min<std::size_t>(3, axes.size()); ++i) {
      LinearFit& f = es.response[i];
      read(axes[i], "sensitivity_lsb_per_unit", &f.slope);
      std_of(axes[i], "sensitivity_std", &f.slope_std);
      read(axes[i], "bias_lsb", &f.intercept);
      std_of(axes[i], "bias_std", &f.intercept_std);
      read(axes[i], "residual_std_lsb", &f.residual_std);
      read(axes[i], "positions", &f.n);
      std_of(axes[i], "axis_std_deg", &es.axis_std_deg[Eigen::Index(i)]);
      read(axes[i], "harmonic_gain_lsb_per_unit", &es.harmonic_gain_lsb[Eigen::Index(i)]);
    }
    read(*m, "harmonic_chi2_per_dof", &es.harmonic_chi2_dof);
  }
  if (const json* f = entry(q, "field")) {
    std_of(*f, "declination_std_deg", &es.declination_std_deg);
    std_of(*f, "inclination_std_deg", &es.inclination_std_deg);
  }
  for (const json& s : array_of(q, "sweeps")) {
    SweepSummary& sw = es.sweep_summaries.emplace_back();
    std::string axis;
    read(s, "turning_axis", &axis);
    for (int k = 0; k < 3; ++k)
      if (axis == platform_axis_name(k)) sw.turning_axis = k;
    if (const json* fixed = entry(s, "fixed"))
      for (int k = 0; k < 3; ++k)
        read(*fixed, fmt::format("enc_{}_deg", "xyz"[k]).c_str(), &sw.fixed_enc_deg[k]);
    read(s, "phases", &sw.phases);
    read(s, "positions", &sw.positions);
    const json& axes = array_of(s, "axes");
    for (std::size_t i = 0; i < std::min<std::size_t>(3, axes.size()); ++i) {
      read(axes[i], "max_output_angle_deg", &sw.axes[i].max_output_angle_deg);
      read(axes[i], "amplitude_lsb", &sw.axes[i].amplitude_lsb);
      read(axes[i], "mean_lsb", &sw.axes[i].mean_lsb);
      read(axes[i], "residual_std_lsb", &sw.axes[i].residual_std_lsb);
    }
  }
  if (const json* a = entry(q, "accelerometer"); a && a->is_object()) {
    AccelCalibrationResult& acc = es.acc.emplace();
    acc.ok = true;
    read(*a, "positions_used", &acc.positions_used);
    read(*a, "accel_phase_positions", &acc.accel_phase_positions);
    read(*a, "residual_rms_g", &acc.residual_rms_g);
    read(*a, "matrix_std", &acc.matrix_std);
    read(*a, "offset_std_g", &acc.offset_std_g);
  }
  return es;
}

/// quality.joint.
JointReport read_joint(const json& j, const std::string& source) {
  JointReport jr;
  read(j, "termination", &jr.termination);
  read(j, "iterations", &jr.iterations);
  read(j, "initial_cost", &jr.initial_cost);
  read(j, "final_cost", &jr.final_cost);
  read(j, "chi2_per_dof", &jr.chi2_dof);
  read(j, "residuals", &jr.residuals);
  read(j, "free_parameters", &jr.free_parameters);
  read(j, "balanced_points", &jr.balanced_points);
  if (entry(j, "loss")) {
    std::string name, why;
    read(j, "loss", &name);
    const std::optional<Loss> loss = loss_from_string(name, &why);
    if (!loss) throw InputError::at_path(source, "quality.joint.loss", why);
    jr.loss = *loss;
  }
  if (const json* v = entry(j, "soft_iron")) {
    if (!v->is_boolean())
      throw InputError::at_path(source, "quality.joint.soft_iron",
                                fmt::format("true or false is needed, not {}", describe_json(*v)));
    jr.soft_iron = v->get<bool>();
  }
  read(j, "reference_attitudes", &jr.reference_attitudes);
  read(j, "platform_freed", &jr.platform_freed);
  read(j, "platform_held", &jr.platform_held);
  read(j, "mountings", &jr.mountings);
  for (const json& o : array_of(j, "outliers")) {
    Outlier& out = jr.outliers.emplace_back();
    read(o, "position", &out.position);
    read(o, "phase", &out.phase);
    read(o, "mounting", &out.mounting);
    read(o, "line", &out.line);
    read(o, "normalised_residual", &out.normalised_residual);
    read(o, "weight", &out.weight);
  }
  read(j, "solve_seconds", &jr.solve_seconds);
  return jr;
}

/// quality.handheld: its figures, its poses and its candidates.
HandheldReport read_handheld(const json& h, const std::string& source) {
  HandheldReport r;
  r.dip_deg = r.dip_spread_deg = r.dip_sigma_deg = NAN;  // absent unless measured
  for (const auto& [key, field] : std::initializer_list<std::pair<const char*, double*>>{
           {"pose_residual_rms_g", &r.pose_residual_rms_g},
           {"coverage", &r.coverage},
           {"sphere_radius_lsb", &r.radius_lsb},
           {"field_magnitude_spread", &r.magnitude_spread},
           {"dip_deg", &r.dip_deg},
           {"dip_spread_deg", &r.dip_spread_deg},
           {"mag_sigma_lsb", &r.mag_sigma_lsb},
           {"dip_sigma_deg", &r.dip_sigma_deg},
           {"chi2_per_dof", &r.chi2_dof},
           {"solve_seconds", &r.solve_seconds},
           {"systematic_sigma", &r.systematic_sigma},
           {"correlation_inflation", &r.correlation_inflation},
           {"offset_significance_chi2", &r.offset_significance},
           {"offset_significance_limit", &r.offset_significance_limit},
           {"mag_lag_s", &r.mag_lag_s},
           {"surface_tilt_deg", &r.surface_tilt_deg},
           {"down_coverage", &r.down_coverage}})
    read(h, key, field);
  for (const auto& [key, field] :
       std::initializer_list<std::pair<const char*, int*>>{{"samples", &r.samples},
                                                           {"static_readings", &r.static_readings},
                                                           {"static_segments", &r.static_segments},
                                                           {"coverage_cells", &r.coverage_cells},
                                                           {"coverage_cells_total", &r.coverage_cells_total},
                                                           {"magnitude_outliers", &r.magnitude_outliers},
                                                           {"dip_outliers", &r.dip_outliers},
                                                           {"downweighted", &r.downweighted},
                                                           {"iterations", &r.iterations},
                                                           {"balanced_samples", &r.balanced_samples}})
    read(h, key, field);
  for (const auto& [key, field] : std::initializer_list<std::pair<const char*, std::string*>>{
           {"model", &r.model},
           {"auto_reason", &r.auto_reason},
           {"align_reason", &r.align_reason},
           {"accel_protocol", &r.accel_protocol},
           {"termination", &r.termination},
           {"magnitude_worst_span", &r.magnitude_worst_span},
           {"dip_worst_span", &r.dip_worst_span}})
    read(h, key, field);
  if (entry(h, "heading_frame")) {
    std::string name, why;
    read(h, "heading_frame", &name);
    const std::optional<HeadingFrame> frame = heading_frame_from_string(name, &why);
    if (!frame) throw InputError::at_path(source, "quality.handheld.heading_frame", why);
    r.heading_frame = *frame;
  }
  read(h, "aligned", &r.aligned);
  read(h, "regularised", &r.regularised);
  // A file before "dip_measured" always had the dip.
  r.dip_measured = true;
  read(h, "dip_measured", &r.dip_measured);
  read(h, "missing_directions", &r.missing_directions);
  for (const json& p : array_of(h, "poses")) {
    PoseSegment& g = r.poses.emplace_back();
    read(p, "pose", &g.pose);
    read(p, "placement", &g.placement);
    read(p, "first_line", &g.first_line);
    read(p, "readings", &g.readings);
    read(p, "mean_acc_lsb", &g.mean_acc);
    read(p, "mean_mag_lsb", &g.mean_mag);
  }
  for (const json& c : array_of(h, "candidates")) {
    HandheldReport::Candidate& k = r.candidates.emplace_back();
    read(c, "model", &k.model);
    read(c, "chosen", &k.chosen);
    read(c, "cv_magnitude_rms", &k.magnitude_rms);
    read(c, "cv_dip_rms_deg", &k.dip_rms_deg);
  }
  return r;
}

/// The method's report: the registry's type for the method's name, read from the file's entries for it.
MethodReport read_report(const std::string& method, const json& q, bool has_parameters,
                         const std::string& source) {
  const MethodInfo* info = find_method(method);
  // A file of a method this build does not know, or of none, has no report it can read.
  if (!info) return has_parameters ? MethodReport{} : read_error_separation(q, true, source);
  return std::visit(
      Overloaded{[](std::monostate) { return MethodReport{}; },
                 [&](const ErrorSeparationReport&) {
                   return MethodReport{read_error_separation(q, !has_parameters, source)};
                 },
                 [&](const JointReport&) {
                   const json* j = entry(q, "joint");
                   return j && j->is_object() ? MethodReport{read_joint(*j, source)} : MethodReport{};
                 },
                 [&](const HandheldReport&) {
                   const json* h = entry(q, "handheld");
                   return h && h->is_object() ? MethodReport{read_handheld(*h, source)} : MethodReport{};
                 }},
      info->report);
}

std::optional<CalibrationStatus> status_named(const std::string& name) {
  for (int s = int(CalibrationStatus::kOk); s <= int(CalibrationStatus::kNotConverged); ++s)
    if (name == to_string(CalibrationStatus(s))) return CalibrationStatus(s);
  return std::nullopt;
}

}  // namespace

std::string to_json(const CalibrationRecord& record) {
  return calibration_to_json(record.result, record.source);
}

CalibrationRecord calibration_record_from_json(const std::string& text, const std::string& source,
                                               std::vector<std::string>* warnings) {
  const json doc = parse_json_input(text, source);
  CalibrationRecord rec;
  CalibrationResult& r = rec.result;
  r.compass = compass_from_json(text, source, warnings);
  read(doc, "method", &r.method);
  std::string status = "ok";  // a file before "status" was written only for a usable calibration
  read(doc, "status", &status);
  r.status = status_named(status).value_or(CalibrationStatus::kOk);
  read(doc, "assumptions", &r.assumptions);
  read(doc, "notes", &r.notes);
  if (const json* s = entry(doc, "source"); s && s->is_object())
    for (const auto& [key, value] : s->items())
      if (value.is_string()) rec.source[key] = value.get<std::string>();
  const json* q = entry(doc, "quality");
  if (!q || !q->is_object()) return rec;
  rec.has_quality = true;
  r.quality = read_quality(*q, source);
  const json* p = entry(*q, "parameters");
  *r.report = read_report(r.method, *q, p != nullptr, source);
  if (p) {
    r.parameters = read_parameters(*p, r.compass, source);
  } else {
    // An older file: independent standard errors per axis, as the error-separation method reports them.
    const ErrorSeparationReport* es = report_of<ErrorSeparationReport>(r);
    r.parameters = error_separation_parameters(r.compass, es ? *es : read_error_separation(*q, true, source));
  }
  return rec;
}

std::optional<CalibrationUncertainty> uncertainty_of(const CalibrationRecord& record) {
  if (!record.has_quality) return std::nullopt;
  return compasscal::uncertainty_of(record.result);
}

bool fitted_general_T(const CalibrationRecord& record) {
  const JointReport* j = report_of<JointReport>(record.result);
  return j && j->soft_iron;
}

}  // namespace compasscal::io
