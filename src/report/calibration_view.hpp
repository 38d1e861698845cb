#pragma once
// The report's view of a calibration record (io/calibration_record.hpp): the figures the tables and figures
// show, each as the calibration file states it (the method's own from its report, visited; the others' from
// the covariance, io::covariance_figures). What the record does not have (no record, a compass file without
// quality, a method without sweeps) leaves its field empty (nullopt, an empty list), and the report shows it
// as not available or leaves its section out.

#include "compasscal/core/model.hpp"
#include "compasscal/io/calibration_record.hpp"

#include <Eigen/Core>

#include <array>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace compasscal::report::detail {

/// quality.magnetometer.axes[i]: the per-axis figures of the fit.
struct AxisQualityView {
  std::optional<double> sensitivity_std, bias_std;
  std::optional<double> residual_std_lsb,
      positions;  ///< a method that fits each axis's line (error separation)
  std::optional<double> axis_std_deg;
};

/// quality.accelerometer.
struct AccelerometerQualityView {
  std::optional<Mat3> matrix_std;
  std::optional<Vec3> offset_std_g;
  std::optional<double> residual_rms_g, positions_used, accel_phase_positions;
};

/// quality.sweeps[k]: error separation's step (a).
struct SweepView {
  /// One entry of "fixed": the encoder's name and its value, a number or (otherwise) the value's text.
  struct Fixed {
    std::string encoder;
    std::optional<double> value;
    std::string text;
  };
  std::optional<std::string> turning_axis;
  std::vector<Fixed> fixed;
  std::optional<double> positions;
  struct Axis {
    std::optional<double> max_output_angle_deg, amplitude_lsb;
  };
  std::array<Axis, 3> axes;
};

/// quality.parameters: names, units, values, standard errors and, when given, the dense covariance. Entries
/// that are missing or of the wrong type are NaN (shown as a dash).
struct ParametersView {
  std::vector<std::optional<std::string>> names;  ///< nullopt where not a string
  std::vector<std::string> units;
  std::vector<double> value, std;
  std::optional<Eigen::MatrixXd> covariance;  ///< when an n x n array of finite numbers
};

/// quality.joint[.outliers[k]]: a position the robust loss down-weighted.
struct OutlierView {
  std::optional<double> position;
  std::optional<std::string> phase, mounting;
  std::optional<double> line, normalised_residual, weight;
};

/// quality.joint: the joint method's solver summary.
struct JointView {
  std::optional<std::string> termination, loss;
  std::optional<double> iterations, chi2_per_dof, residuals, free_parameters, solve_seconds;
  std::optional<bool> soft_iron;
  /// The texts of the lists' entries; empty when absent.
  std::vector<std::string> platform_freed, platform_held, mountings;
  std::vector<OutlierView> outliers;
};

/// The calibration file as the report reads it.
struct CalibrationView {
  std::string method;                           ///< "method", or empty
  std::optional<Mat3> axis_angles_deg;          ///< "axis_angles_deg"
  bool has_quality = false;                     ///< the file has a "quality" entry
  std::array<AxisQualityView, 3> axes;          ///< quality.magnetometer.axes
  std::optional<double> harmonic_chi2_per_dof;  ///< quality.magnetometer: error separation's step (b)
  std::optional<double> declination_std_deg, inclination_std_deg;  ///< quality.field
  std::optional<AccelerometerQualityView> accelerometer;           ///< when quality has "accelerometer"
  std::optional<double> positions_used, readings_used, repeats_averaged_min, repeats_averaged_max;
  std::optional<double> mag_noise_lsb, acc_noise_lsb;
  std::optional<double> worst_repeat_ratio_to_noise, worst_repeat_position;  ///< quality.repeat_disagreement
  std::vector<SweepView> sweeps;
  std::optional<ParametersView> parameters;  ///< when quality.parameters has names
  std::optional<JointView> joint;            ///< when quality.joint is an object
  /// "source": (key, value), in the order of the keys.
  std::vector<std::pair<std::string, std::string>> source;
  std::vector<std::string> assumptions, notes;
};

/// The view of a calibration record; nullptr gives an empty view.
CalibrationView calibration_view(const io::CalibrationRecord* record);

}  // namespace compasscal::report::detail
