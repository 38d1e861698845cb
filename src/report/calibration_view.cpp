#include "calibration_view.hpp"

#include "compasscal/calibration/method_report.hpp"
#include "compasscal/io/calibration_json.hpp"

#include <cmath>

namespace compasscal::report::detail {

namespace {

/// The error-separation method's figures: its response fits, harmonic misfit, field, sweeps, accelerometer.
void error_separation_figures(const ErrorSeparationReport& es, CalibrationView& view) {
  for (int i = 0; i < 3; ++i) {
    const LinearFit& f = es.response[std::size_t(i)];
    view.axes[std::size_t(i)] = {f.slope_std, f.intercept_std, f.residual_std, double(f.n),
                                 es.axis_std_deg[i]};
  }
  view.harmonic_chi2_per_dof = es.harmonic_chi2_dof;
  view.declination_std_deg = es.declination_std_deg;
  view.inclination_std_deg = es.inclination_std_deg;
  for (const SweepSummary& s : es.sweep_summaries) {
    SweepView& sv = view.sweeps.emplace_back();
    sv.turning_axis = platform_axis_name(s.turning_axis);
    for (int k = 0; k < 3; ++k)
      if (k != s.turning_axis)
        sv.fixed.push_back({std::string("enc_") + "xyz"[k] + "_deg", s.fixed_enc_deg[k], {}});
    sv.positions = s.positions;
    for (std::size_t i = 0; i < 3; ++i)
      sv.axes[i] = {s.axes[i].max_output_angle_deg, s.axes[i].amplitude_lsb};
  }
  if (es.acc)
    view.accelerometer =
        AccelerometerQualityView{es.acc->matrix_std, es.acc->offset_std_g, es.acc->residual_rms_g,
                                 es.acc->positions_used, es.acc->accel_phase_positions};
}

/// Any other method's figures, from the covariance (io::covariance_figures, as the calibration file states
/// them).
void covariance_figures(const CalibrationResult& r, CalibrationView& view) {
  if (r.parameters.size() < kCoreParameterCount) return;
  const io::CovarianceFigures f = io::covariance_figures(r);
  for (std::size_t i = 0; i < 3; ++i)
    view.axes[i] = {f.axes[i].gain_std, f.bias_std[Eigen::Index(i)], std::nullopt, std::nullopt,
                    f.axes[i].direction_std_deg};
  view.declination_std_deg = f.declination_std_deg;
  view.inclination_std_deg = f.inclination_std_deg;
  AccelerometerQualityView acc;
  acc.matrix_std = f.acc_matrix_std;
  acc.offset_std_g = f.acc_offset_std_g;
  view.accelerometer = acc;
}

ParametersView parameters_view(const ParameterVector& pv) {
  ParametersView view;
  for (int i = 0; i < pv.size(); ++i) {
    view.names.push_back(pv.names[std::size_t(i)]);
    view.units.push_back(std::size_t(i) < pv.units.size() ? pv.units[std::size_t(i)] : std::string());
    view.value.push_back(pv.value[i]);
    view.std.push_back(pv.std_dev(i));
  }
  if (pv.covariance.allFinite()) view.covariance = pv.covariance;
  return view;
}

JointView joint_view(const JointReport& j) {
  JointView view;
  view.termination = j.termination;
  view.loss = to_string(j.loss);
  view.iterations = j.iterations;
  view.chi2_per_dof = j.chi2_dof;
  view.residuals = j.residuals;
  view.free_parameters = j.free_parameters;
  view.solve_seconds = j.solve_seconds;
  view.soft_iron = j.soft_iron;
  view.platform_freed = j.platform_freed;
  view.platform_held = j.platform_held;
  view.mountings = j.mountings;
  for (const Outlier& o : j.outliers)
    view.outliers.push_back(
        {double(o.position), o.phase, o.mounting, double(o.line), o.normalised_residual, o.weight});
  return view;
}

}  // namespace

CalibrationView calibration_view(const io::CalibrationRecord* record) {
  CalibrationView view;
  if (!record) return view;
  const CalibrationResult& r = record->result;
  view.method = r.method;
  for (const auto& [key, value] : record->source) view.source.emplace_back(key, value);
  view.assumptions = r.assumptions;
  view.notes = r.notes;
  if (!record->has_quality) return view;
  view.has_quality = true;
  view.axis_angles_deg = angles_deg_from_axes(r.compass.mag.axes);
  const CalibrationQuality& q = r.quality;
  view.positions_used = q.positions_used;
  view.readings_used = q.readings_used;
  view.repeats_averaged_min = q.repeats_min;
  view.repeats_averaged_max = q.repeats_max;
  view.mag_noise_lsb = q.mag_noise_lsb;
  view.acc_noise_lsb = q.acc_noise_lsb;
  view.worst_repeat_ratio_to_noise = q.worst_repeat_ratio;
  view.worst_repeat_position = q.worst_repeat_position;
  if (r.parameters.size() > 0) view.parameters = parameters_view(r.parameters);
  std::visit(Overloaded{[&](std::monostate) { covariance_figures(r, view); },
                        [&](const ErrorSeparationReport& es) { error_separation_figures(es, view); },
                        [&](const JointReport& j) {
                          covariance_figures(r, view);
                          view.joint = joint_view(j);
                        },
                        [&](const HandheldReport&) { covariance_figures(r, view); }},
             *r.report);
  return view;
}

}  // namespace compasscal::report::detail
