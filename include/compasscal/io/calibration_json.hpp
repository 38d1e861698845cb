#pragma once
// The calibration file: the compass file schema (compass_json.hpp) with "method", "axis_angles_deg" (the
// paper's Table 1 form), "quality", "assumptions", "notes" and "source" added (docs/formats.md); it is read
// back whole as a CalibrationRecord (calibration_record.hpp).

#include "compasscal/calibration/calibration.hpp"

#include <array>
#include <map>
#include <string>

namespace compasscal::io {

/// The calibration file's text. `source` is written as the "source" object (e.g. session file name).
std::string calibration_to_json(const CalibrationResult& result,
                                const std::map<std::string, std::string>& source);

/// The uncertainties a calibration file's quality states, from the covariance, for a method without error
/// separation's own fits (its quality.magnetometer.axes, quality.field and quality.accelerometer).
/// Precondition: result.parameters holds the core parameters.
struct CovarianceFigures {
  std::array<AxisUncertainty, 3> axes;  ///< each magnetometer axis's gain and direction
  Vec3 bias_std = Vec3::Zero();
  double declination_std_deg = 0.0, inclination_std_deg = 0.0;
  Mat3 acc_matrix_std = Mat3::Zero();
  Vec3 acc_offset_std_g = Vec3::Zero();
};
CovarianceFigures covariance_figures(const CalibrationResult& result);

/// The short human summary printed by `compasscal calibrate`.
/// `mag_unit`: the unit of the session's magnetometer columns ("LSB" when not given); numbers are printed
/// with as many decimals as their standard errors carry.
std::string calibration_summary(const CalibrationResult& result, const std::string& mag_unit = "LSB");

}  // namespace compasscal::io
