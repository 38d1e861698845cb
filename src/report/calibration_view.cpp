#include "calibration_view.hpp"

#include <nlohmann/json.hpp>

#include <cmath>
#include <initializer_list>
#include <limits>

namespace compasscal::report::detail {

namespace {

using nlohmann::json;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// ---- lookups tolerant of missing keys and wrong types
// ------------------------------------------------------------

const json* get(const json* j, std::initializer_list<const char*> keys) {
  for (const char* k : keys) {
    if (!j || !j->is_object()) return nullptr;
    const auto it = j->find(k);
    if (it == j->end()) return nullptr;
    j = &*it;
  }
  return j;
}
const json* item(const json* j, std::size_t i) {
  if (!j || !j->is_array() || i >= j->size()) return nullptr;
  return &(*j)[i];
}
std::optional<double> number(const json* j) {
  if (j && j->is_number()) return j->get<double>();
  return std::nullopt;
}
std::optional<std::string> text(const json* j) {
  if (j && j->is_string()) return j->get<std::string>();
  return std::nullopt;
}
/// A [3] array of numbers, or nullopt.
std::optional<Vec3> vec3(const json* j) {
  if (!j || !j->is_array() || j->size() != 3) return std::nullopt;
  Vec3 v;
  for (int i = 0; i < 3; ++i) {
    const auto x = number(item(j, std::size_t(i)));
    if (!x) return std::nullopt;
    v[i] = *x;
  }
  return v;
}
std::optional<Mat3> mat3(const json* j) {
  if (!j || !j->is_array() || j->size() != 3) return std::nullopt;
  Mat3 m;
  for (int i = 0; i < 3; ++i) {
    const auto r = vec3(item(j, std::size_t(i)));
    if (!r) return std::nullopt;
    m.row(i) = r->transpose();
  }
  return m;
}
/// A string as it is, any other value as compact JSON.
std::string scalar_text(const json& j) {
  if (j.is_string()) return j.get<std::string>();
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}
/// The texts of an array's entries; empty when `list` is not an array.
std::vector<std::string> texts(const json* list) {
  std::vector<std::string> out;
  if (list && list->is_array())
    for (const json& v : *list) out.push_back(scalar_text(v));
  return out;
}

// ---- the parts of the view
// ---------------------------------------------------------------------------------------

AxisQualityView axis_quality(const json* axes, int i) {
  const json* axis = item(axes, std::size_t(i));
  AxisQualityView a;
  a.sensitivity_std = number(get(axis, {"sensitivity_std"}));
  a.bias_std = number(get(axis, {"bias_std"}));
  a.residual_std_lsb = number(get(axis, {"residual_std_lsb"}));
  a.positions = number(get(axis, {"positions"}));
  a.axis_std_deg = number(get(axis, {"axis_std_deg"}));
  return a;
}

AccelerometerQualityView accelerometer_quality(const json* acc) {
  AccelerometerQualityView a;
  a.matrix_std = mat3(get(acc, {"matrix_std"}));
  a.offset_std_g = vec3(get(acc, {"offset_std_g"}));
  a.residual_rms_g = number(get(acc, {"residual_rms_g"}));
  a.positions_used = number(get(acc, {"positions_used"}));
  a.accel_phase_positions = number(get(acc, {"accel_phase_positions"}));
  return a;
}

SweepView sweep(const json& s) {
  SweepView view;
  view.turning_axis = text(get(&s, {"turning_axis"}));
  if (const json* f = get(&s, {"fixed"}); f && f->is_object())
    for (const auto& [encoder, v] : f->items())
      view.fixed.push_back({encoder, number(&v), v.is_number() ? std::string() : scalar_text(v)});
  view.positions = number(get(&s, {"positions"}));
  for (int i = 0; i < 3; ++i) {
    const json* axis = item(get(&s, {"axes"}), std::size_t(i));
    view.axes[std::size_t(i)] = {number(get(axis, {"max_output_angle_deg"})),
                                 number(get(axis, {"amplitude_lsb"}))};
  }
  return view;
}

/// The dense covariance, when it is an n x n array of finite numbers.
std::optional<Eigen::MatrixXd> covariance(const json* cov, std::size_t n) {
  if (!cov || !cov->is_array() || cov->size() != n) return std::nullopt;
  const Eigen::Index size = Eigen::Index(n);
  Eigen::MatrixXd C(size, size);
  for (std::size_t i = 0; i < n; ++i) {
    const json* row = item(cov, i);
    if (!row || !row->is_array() || row->size() != n) return std::nullopt;
    for (std::size_t j = 0; j < n; ++j) {
      const auto v = number(item(row, j));
      if (!v || !std::isfinite(*v)) return std::nullopt;
      C(Eigen::Index(i), Eigen::Index(j)) = *v;
    }
  }
  return C;
}

std::optional<ParametersView> parameters(const json* p) {
  const json* names = get(p, {"names"});
  if (!names || !names->is_array() || names->empty()) return std::nullopt;
  ParametersView view;
  const std::size_t n = names->size();
  for (std::size_t i = 0; i < n; ++i) {
    view.names.push_back(text(item(names, i)));
    view.units.push_back(text(item(get(p, {"units"}), i)).value_or(""));
    view.value.push_back(number(item(get(p, {"value"}), i)).value_or(kNaN));
    view.std.push_back(number(item(get(p, {"std"}), i)).value_or(kNaN));
  }
  view.covariance = covariance(get(p, {"covariance"}), n);
  return view;
}

OutlierView outlier(const json& o) {
  OutlierView view;
  view.position = number(get(&o, {"position"}));
  view.phase = text(get(&o, {"phase"}));
  view.mounting = text(get(&o, {"mounting"}));
  view.line = number(get(&o, {"line"}));
  view.normalised_residual = number(get(&o, {"normalised_residual"}));
  view.weight = number(get(&o, {"weight"}));
  return view;
}

JointView joint(const json& j) {
  JointView view;
  view.termination = text(get(&j, {"termination"}));
  view.loss = text(get(&j, {"loss"}));
  view.iterations = number(get(&j, {"iterations"}));
  view.chi2_per_dof = number(get(&j, {"chi2_per_dof"}));
  view.residuals = number(get(&j, {"residuals"}));
  view.free_parameters = number(get(&j, {"free_parameters"}));
  view.solve_seconds = number(get(&j, {"solve_seconds"}));
  if (const json* s = get(&j, {"soft_iron"}); s && s->is_boolean()) view.soft_iron = s->get<bool>();
  view.platform_freed = texts(get(&j, {"platform_freed"}));
  view.platform_held = texts(get(&j, {"platform_held"}));
  view.mountings = texts(get(&j, {"mountings"}));
  if (const json* outliers = get(&j, {"outliers"}); outliers && outliers->is_array())
    for (const json& o : *outliers) view.outliers.push_back(outlier(o));
  return view;
}

void read_quality(const json* quality, CalibrationView& view) {
  view.has_quality = quality != nullptr;
  const json* axes = get(quality, {"magnetometer", "axes"});
  for (int i = 0; i < 3; ++i) view.axes[std::size_t(i)] = axis_quality(axes, i);
  view.harmonic_chi2_per_dof = number(get(quality, {"magnetometer", "harmonic_chi2_per_dof"}));
  view.declination_std_deg = number(get(quality, {"field", "declination_std_deg"}));
  view.inclination_std_deg = number(get(quality, {"field", "inclination_std_deg"}));
  if (const json* acc = get(quality, {"accelerometer"})) view.accelerometer = accelerometer_quality(acc);
  view.positions_used = number(get(quality, {"positions_used"}));
  view.readings_used = number(get(quality, {"readings_used"}));
  view.repeats_averaged_min = number(get(quality, {"repeats_averaged", "min"}));
  view.repeats_averaged_max = number(get(quality, {"repeats_averaged", "max"}));
  view.mag_noise_lsb = number(get(quality, {"mag_noise_lsb"}));
  view.acc_noise_lsb = number(get(quality, {"acc_noise_lsb"}));
  view.worst_repeat_ratio_to_noise = number(get(quality, {"repeat_disagreement", "worst_ratio_to_noise"}));
  view.worst_repeat_position = number(get(quality, {"repeat_disagreement", "worst_position"}));
  if (const json* sweeps = get(quality, {"sweeps"}); sweeps && sweeps->is_array())
    for (const json& s : *sweeps) view.sweeps.push_back(sweep(s));
  view.parameters = parameters(get(quality, {"parameters"}));
  if (const json* j = get(quality, {"joint"}); j && j->is_object()) view.joint = joint(*j);
}

}  // namespace

CalibrationView calibration_view(const std::string& calibration_json) {
  json file = calibration_json.empty() ? json::object() : json::parse(calibration_json, nullptr, false);
  if (file.is_discarded() || !file.is_object()) file = json::object();
  CalibrationView view;
  view.method = text(get(&file, {"method"})).value_or("");
  view.axis_angles_deg = mat3(get(&file, {"axis_angles_deg"}));
  read_quality(get(&file, {"quality"}), view);
  if (const json* src = get(&file, {"source"}); src && src->is_object())
    for (const auto& [k, v] : src->items()) view.source.emplace_back(k, scalar_text(v));
  view.assumptions = texts(get(&file, {"assumptions"}));
  view.notes = texts(get(&file, {"notes"}));
  return view;
}

}  // namespace compasscal::report::detail
