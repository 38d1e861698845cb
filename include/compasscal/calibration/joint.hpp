#pragma once
// The joint maximum-likelihood calibration (docs/method-joint.md): one non-linear least-squares problem in
// Ceres over every static position of a platform session (the eval phase excepted), on the forward model of
// core/forward_model.hpp:
//   mag_p = T h_b,p + b,        h_b,p = R_p^T H_l(D, I)
//   acc_p = A^-1 (f_b,p - A0),  f_b,p = -R_p^T e_z
//   R_p   = platform_attitude(enc_p, platform errors, turn of the mounting of p)
// with each position's averaged outputs weighted by sqrt(n_p) / sigma (sigma: the pooled noise of one
// reading from the repeats), a robust loss on each position's six residuals, and the standard errors of
// every parameter from the covariance of the solution (Ceres covariance estimation), correlations included.
//
// Parameters: T (without soft iron as Mk Mo: three gains and three unit axes on the sphere; with soft iron
// a general 3x3 matrix, whose split into sensitivities, axes and soft iron the data cannot tell), b, A, A0,
// D and I, and the platform's own errors (PlatformError) where the session makes them observable.
//
// Assumptions: static positions; the field and the sensors constant over the session; the field unit is
// the field's own magnitude (|H| = 1); the encoder angles exact (their errors are the platform's); a
// right-handed triad with positive sensitivities, det T > 0 (the readings cannot tell (T, H) from (-T, -H):
// the model fixes the sign, not the start); a held platform error is as given (by default 0). It is started
// from the error-separation result on the session's mounting-0 positions, never from a truth.
//
// What one mounting cannot tell: the case's mount on the roll stage (mount_x, mount_y, mount_z) is exactly
// confounded with the rotation of both triads relative to the case. Turned 180 deg about z_b in its fixture
// (mounting "z180"), the mount's tilt becomes observable but not its yaw; a further turn ("x180") completes
// it. With `auto` the method frees each platform error the session determines (a rank test on the
// Jacobian at the start) and says which it held and why.

#include "compasscal/calibration/calibration.hpp"
#include "compasscal/calibration/error_separation.hpp"
#include "compasscal/calibration/method_report.hpp"

#include <optional>
#include <string>
#include <vector>

namespace compasscal {

/// Which platform errors the joint fit estimates: those the session determines (kAuto), none, or a list, each
/// of which must be determined (else the calibration is refused naming it).
struct PlatformErrorChoice {
  enum class Mode { kAuto, kNone, kListed };
  Mode mode = Mode::kAuto;
  std::vector<PlatformError> listed;  ///< kListed: the errors, in the order given
};
/// "auto", "none", or a comma list of kPlatformErrorNames ("base_tilt_x,mount_z"); nullopt for another
/// text, with the name that is not one in *error.
std::optional<PlatformErrorChoice> platform_errors_from_string(const std::string& text,
                                                               std::string* error = nullptr);
/// "auto", "none", or the comma list.
std::string to_string(const PlatformErrorChoice& choice);

struct JointOptions {
  bool soft_iron = false;               ///< fit T as a general 3x3 matrix (soft iron fixed to the body)
  PlatformErrorChoice platform_errors;  ///< which platform errors to estimate
  Loss loss = Loss::kHuber;
  double loss_scale = 5.0;     ///< where the loss leaves the quadratic, in RMS residual per noise sigma
  double outlier_sigma = 4.0;  ///< a position whose RMS normalised residual exceeds this is named
  int max_iterations = 200;
  /// Smallest singular value / largest of the column-scaled Jacobian for a parameter to count as determined.
  double min_identifiability = 1e-7;
  /// Residual Jacobians by automatic differentiation of the whole model instead of the chain rule (slower;
  /// the reference the chain rule is tested against).
  bool autodiff = false;
  ErrorSeparationOptions start;  ///< the start's options; its platform is the assumed platform (held values)
  /// A session with reference attitudes and no encoders (J8): the reference's attitude noise, 1 sigma per
  /// axis, deg (optical motion capture: a few tenths).
  double reference_std_deg = 0.3;

  bool validate(std::string* error) const;
};

/// On a session with reference attitudes and no platform columns (docs/method-joint.md J8) the method fits
/// the magnetometer alone, m_p = T R_p^T H_r + b with R_p the reference attitude (R_r_b), T a general 3x3
/// matrix (so the triad's rotation against the reference's body frame is estimated), b and the field's
/// direction in the reference's level frame: its D is the angle from the reference's north to the field's
/// horizontal component, one constant, not a declination unless the reference's north is true north.
class JointCalibrator final : public Calibrator {
 public:
  explicit JointCalibrator(JointOptions options = {}) : options_(std::move(options)) {}
  std::string name() const override { return "joint"; }
  CalibrationResult calibrate(const Session& session) const override;

 private:
  JointOptions options_;
};

}  // namespace compasscal
