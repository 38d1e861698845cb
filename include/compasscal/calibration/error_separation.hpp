#pragma once
// The error-separation method of the paper (section 3.3 and 4; docs/method-error-separation.md), step by
// step:
//   (a) sweeps about the platform axes and the harmonic fit of each sensor axis's output (harmonic.hpp);
//   (b) the sensor axes as unit vectors in b and the field's D and I relative to the platform, jointly from
//   the
//       harmonic coefficients (E4): in a level z_p sweep only D - (azimuth of an axis) is seen, so neither
//       can be found alone; turns about a horizontal axis separate them;
//   (c) the true field component on each sensor axis at every position from the whole kinematic chain,
//       H_i = u_i^T R_l_b(enc)^T H_l (not the paper's eq. 7, which holds for one mounting only), and the
//       per-axis line of averaged output against it (paper eq. 8): sensitivity k, bias b;
//   (d) Mk, Mo, b assembled into a compass file; eq. 11 and each error group alone apply (model.hpp
//   MagStage).
// The accelerometer is calibrated by the six-position method (accelerometer.hpp) on every static position.
//
// Assumptions: no soft iron (S = I); static positions; the field constant over the session; the platform's
// kinematic chain known (by default perfect: R_l_b = Rz(enc_z) Ry(enc_y) Rx(enc_x)); each sensor axis within
// 90 deg of the body axis of the same name (this fixes the sign that the harmonics cannot: reversing all axes
// and the field together gives the same outputs); the field unit is the field's own magnitude (|H| = 1).

#include "compasscal/calibration/calibration.hpp"
#include "compasscal/calibration/method_report.hpp"

namespace compasscal {

struct ErrorSeparationOptions {
  PlatformModel platform;           ///< kinematic chain used for R_l_b (default: a perfect platform)
  double mag_saturation_lsb = 0.0;  ///< 0: from the session's "mag_saturation_lsb" metadata; none: unchecked
  double acc_saturation_lsb = 0.0;  ///< 0: from "acc_saturation_lsb"
  double max_repeat_ratio = 10.0;   ///< refuse when a position's repeats spread more than this x the noise
  /// ... and more than this fraction of the output's swing over the positions (quantisation, noise-free data;
  /// relative, so that outputs in any unit are judged alike: 1.5e-3 is 5 LSB on a 3300 LSB swing)
  double min_repeat_spread_fraction = 1.5e-3;
  double min_field_range = 0.5;  ///< step (c): each axis must see a true-component range of this (|H| = 1)
  double min_identifiability = 1e-7;  ///< step (b): smallest / largest singular value of the scaled Jacobian
  SweepSearchOptions sweeps;

  bool validate(std::string* error) const;
};

/// Step (b)'s result.
struct AxesAndField {
  bool ok = false;
  std::string message;
  Mat3 gains = Mat3::Identity();  ///< rows g_i = k_i u_i, LSB per field unit
  Mat3 axes = Mat3::Identity();   ///< rows u_i, unit vectors in b
  double declination_deg = 0.0, inclination_deg = 0.0;
  Vec3 axis_std_deg = Vec3::Zero();
  double declination_std_deg = 0.0, inclination_std_deg = 0.0;
  double chi2_dof = 0.0;
};

/// Step (b): sensor axes and field direction from the harmonic fits of step (a). Refuses, with the reason,
/// data whose sweeps cannot determine them (every sweep about one body axis; D not separable from a turn of
/// the triad).
AxesAndField separate_axes_and_field(const std::vector<SweepReport>& sweeps,
                                     const ErrorSeparationOptions& options);

/// The parameter vector of an error-separation result with the covariance its steps give: each row of T from
/// k's standard error along the axis and the axis's cone across it (sigma / sqrt 2 in each direction), b and
/// the accelerometer's parameters from their fits, D and I from step (b). The steps are solved in sequence,
/// so their cross-correlations are not known and are left 0 (the joint method estimates them).
ParameterVector error_separation_parameters(const Compass& c, const ErrorSeparationReport& es);

class ErrorSeparationCalibrator final : public Calibrator {
 public:
  explicit ErrorSeparationCalibrator(ErrorSeparationOptions options = {}) : options_(std::move(options)) {}
  std::string name() const override { return "error-separation"; }
  CalibrationResult calibrate(const Session& session) const override;

 private:
  ErrorSeparationOptions options_;
};

}  // namespace compasscal
