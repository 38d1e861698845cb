#include "compasscal/io/calibration_json.hpp"

#include "compasscal/io/compass_json.hpp"
#include "compasscal/io/errors.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <algorithm>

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

}  // namespace

std::string calibration_to_json(const CalibrationResult& r,
                                const std::map<std::string, std::string>& source) {
  const CalibrationQuality& q = r.quality;
  json extra;
  extra["method"] = r.method;
  extra["axis_angles_deg"] = mat(angles_deg_from_axes(r.compass.mag.axes));
  json quality;
  quality["positions_used"] = q.positions_used;
  quality["readings_used"] = q.readings_used;
  quality["repeats_averaged"] = {{"min", q.repeats_min}, {"max", q.repeats_max}};
  quality["mag_noise_lsb"] = q.mag_noise_lsb;
  quality["acc_noise_lsb"] = q.acc_noise_lsb;
  json axes = json::array();
  for (int i = 0; i < 3; ++i) {
    const LinearFit& f = q.response[i];
    axes.push_back({{"axis", kAxis[i]},
                    {"sensitivity_lsb_per_unit", f.slope},
                    {"sensitivity_std", f.slope_std},
                    {"bias_lsb", f.intercept},
                    {"bias_std", f.intercept_std},
                    {"residual_std_lsb", f.residual_std},
                    {"positions", f.n},
                    {"axis_std_deg", q.axis_std_deg[i]},
                    {"harmonic_gain_lsb_per_unit", q.harmonic_gain_lsb[i]}});
  }
  quality["magnetometer"] = {{"axes", axes}, {"harmonic_chi2_per_dof", q.harmonic_chi2_dof}};
  quality["field"] = {{"declination_std_deg", q.declination_std_deg},
                      {"inclination_std_deg", q.inclination_std_deg}};
  json sweeps = json::array();
  for (const SweepReport& s : q.sweeps) {
    json ax = json::array();
    for (int i = 0; i < 3; ++i) {
      const HarmonicFit& h = s.axes[i];
      ax.push_back({{"axis", kAxis[i]},
                    {"max_output_angle_deg", h.max_angle_deg()},
                    {"amplitude_lsb", h.amplitude()},
                    {"mean_lsb", h.c0},
                    {"residual_std_lsb", h.residual_std}});
    }
    json fixed = json::object();
    for (int k = 0; k < 3; ++k)
      if (k != s.sweep.turning_axis) fixed[fmt::format("enc_{}_deg", "xyz"[k])] = s.sweep.fixed_enc_deg[k];
    sweeps.push_back({{"turning_axis", platform_axis_name(s.sweep.turning_axis)},
                      {"fixed", fixed},
                      {"phases", s.sweep.phases},
                      {"positions", s.sweep.members.size()},
                      {"axes", ax}});
  }
  quality["sweeps"] = sweeps;
  if (q.acc) {
    quality["accelerometer"] = {{"positions_used", q.acc->positions_used},
                                {"accel_phase_positions", q.acc->accel_phase_positions},
                                {"residual_rms_g", q.acc->residual_rms_g},
                                {"matrix_std", mat(q.acc->matrix_std)},
                                {"offset_std_g", vec(q.acc->offset_std_g)}};
  }
  json reps = json::array();
  for (const RepeatSpread& s : q.repeats)
    reps.push_back({{"position", s.position},
                    {"phase", s.phase},
                    {"repeats", s.repeats},
                    {"mag_std_lsb", vec(s.mag_std_lsb)},
                    {"acc_std_lsb", vec(s.acc_std_lsb)}});
  quality["repeat_disagreement"] = {{"worst_ratio_to_noise", q.worst_repeat_ratio},
                                    {"worst_position", q.worst_repeat_position},
                                    {"positions", reps}};
  extra["quality"] = quality;
  extra["assumptions"] = r.assumptions;
  extra["notes"] = r.notes;
  extra["source"] = source;
  return compass_to_json(r.compass, extra.dump());
}

std::optional<CalibrationUncertainty> uncertainty_from_calibration_json(const std::string& text,
                                                                        const std::string& source) {
  json doc;
  try {
    doc = json::parse(text);
  } catch (const json::exception& e) {
    throw InputError(fmt::format("{}: not valid JSON: {}", source, e.what()));
  }
  CalibrationUncertainty u;
  auto num = [](const json& j, const char* key) {
    return j.is_object() && j.contains(key) && j[key].is_number() ? j[key].get<double>() : 0.0;
  };
  if (!doc.is_object() || !doc.contains("quality") || !doc["quality"].is_object()) return std::nullopt;
  try {
    const json& q = doc["quality"];
    u.mag_noise_lsb = num(q, "mag_noise_lsb");
    u.acc_noise_lsb = num(q, "acc_noise_lsb");
    if (q.contains("field")) u.declination_std_deg = num(q["field"], "declination_std_deg");
    if (q.contains("magnetometer") && q["magnetometer"].contains("axes") &&
        q["magnetometer"]["axes"].is_array()) {
      const json& axes = q["magnetometer"]["axes"];
      for (std::size_t i = 0; i < std::min<std::size_t>(3, axes.size()); ++i) {
        u.bias_std_lsb[i] = num(axes[i], "bias_std");
        u.sensitivity_std[i] = num(axes[i], "sensitivity_std");
        u.axis_std_deg[i] = num(axes[i], "axis_std_deg");
      }
    }
    if (q.contains("accelerometer") && q["accelerometer"].is_object()) {
      const json& a = q["accelerometer"];
      if (a.contains("matrix_std") && a["matrix_std"].is_array())
        for (std::size_t i = 0; i < std::min<std::size_t>(3, a["matrix_std"].size()); ++i)
          for (std::size_t j = 0; j < std::min<std::size_t>(3, a["matrix_std"][i].size()); ++j)
            if (a["matrix_std"][i][j].is_number())
              u.acc_matrix_std(i, j) = a["matrix_std"][i][j].get<double>();
      if (a.contains("offset_std_g") && a["offset_std_g"].is_array())
        for (std::size_t i = 0; i < std::min<std::size_t>(3, a["offset_std_g"].size()); ++i)
          if (a["offset_std_g"][i].is_number()) u.acc_offset_std_g[i] = a["offset_std_g"][i].get<double>();
    }
  } catch (const json::exception& e) {
    throw InputError::at_path(source, "quality",
                              fmt::format("not of the calibration file's form: {}", e.what()));
  }
  return u;
}

std::string calibration_summary(const CalibrationResult& r) {
  const CalibrationQuality& q = r.quality;
  const Compass& c = r.compass;
  std::string s = fmt::format("{}: {}\n", r.method, r.message);
  s += "  (+- : 1-sigma from the noise alone; a platform's own errors, unknown to the method, add to it)\n";
  s += fmt::format("  field: D = {:.3f} +- {:.3f} deg, I = {:.3f} +- {:.3f} deg (relative to the platform)\n",
                   c.field.declination_deg, q.declination_std_deg, c.field.inclination_deg,
                   q.inclination_std_deg);
  s += "  axis   k (LSB/He)            b (LSB)            residual  axis angles to x_b y_b z_b (deg)\n";
  const Mat3 ang = angles_deg_from_axes(c.mag.axes);
  for (int i = 0; i < 3; ++i) {
    const LinearFit& f = q.response[i];
    s += fmt::format(
        "  {}  {:9.3f} +- {:<6.3f}  {:9.3f} +- {:<6.3f}  {:6.2f}    {:8.4f} {:8.4f} {:8.4f}  (+- {:.4f})\n",
        kAxis[i], f.slope, f.slope_std, f.intercept, f.intercept_std, f.residual_std, ang(i, 0), ang(i, 1),
        ang(i, 2), q.axis_std_deg[i]);
  }
  s += fmt::format(
      "  noise: magnetometer {:.2f} LSB, accelerometer {:.2f} LSB per reading; {}-{} readings averaged per "
      "position",
      q.mag_noise_lsb, q.acc_noise_lsb, q.repeats_min, q.repeats_max);
  s += q.repeats_max > 1 ? fmt::format("; worst repeat spread {:.1f} x noise (position {})\n",
                                       q.worst_repeat_ratio, q.worst_repeat_position)
                         : "; no repeats to check for disturbances\n";
  for (const auto& n : r.notes) s += "  note: " + n + "\n";
  return s;
}

}  // namespace compasscal::io
