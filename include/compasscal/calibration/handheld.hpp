#pragma once
// The hand-held methods (docs/method-handheld.md, HH1-HH9): the magnetometer from readings taken in many
// orientations of the case, without a platform, behind the one Calibrator interface.
//
//   sphere        HH2  |m - b| = r: offset and radius by linear least squares; T = r I.
//   ellipsoid     HH3  (m - b)^T Q (m - b) = 1 by algebraic least squares with the ellipsoid constraint
//                      4 J - I^2 = 1 (Li and Griffiths 2004); T = Q^(-1/2), symmetric.
//   ellipsoid-ml  HH4  the same model refined by maximum likelihood on geometric (first-order, Sampson)
//                      residuals in Ceres, robust loss, covariance; with alignment (HH5) T^-1 = U Q^(1/2) is
//                      a general matrix whose rotation U puts the magnetometer in the accelerometer's frame,
//                      from the constant angle between field and gravity, the dip I estimated with it.
//   auto          HH8, HH12-HH13  the candidates (the readings as recorded, sphere, ellipsoid, ellipsoid-ml)
//                      judged on readings they were not fitted to; the best that predicts no worse than a
//                      simpler one, and a correction only where it is larger than what the session's own
//                      field variation could make.
// The accelerometer (HH6, HH7): from the six static poses (kPoseNames) its 12 parameters against the case,
// the surface's tilt fitted when each pose was placed twice; without poses, its offset and scale from the
// readings at rest, heading then relative to the accelerometer's own axes.
//
// Units: a hand-held session cannot see the field's magnitude, so T is in LSB per local field magnitude (the
// unit He: the calibrated |h_b| is 1). Heading needs T only up to scale. The declination is not observable
// without an azimuth reference: the result holds D = 0 fixed (zero variance) and says so.

#include "compasscal/calibration/calibration.hpp"
#include "compasscal/calibration/method_report.hpp"

#include <optional>
#include <string>
#include <vector>

namespace compasscal {

enum class HandheldModel { kSphere, kEllipsoid, kEllipsoidMl, kAuto };
const char* to_string(HandheldModel model);
/// The model of a method name: "sphere", "ellipsoid", "ellipsoid-ml", "auto"; nullopt otherwise.
std::optional<HandheldModel> handheld_model_from_string(const std::string& name);

/// HH5: whether the magnetometer is rotated into the accelerometer's frame. kAccel: it is; kNone: not;
/// kDefault: when the session has accelerometer columns and its gravity directions vary enough (HH5's rule).
enum class HandheldAlign { kDefault, kAccel, kNone };
const char* to_string(HandheldAlign align);  ///< "default", "accel", "none"
/// The alignment of a name; nullopt for another, with the names in *error.
std::optional<HandheldAlign> handheld_align_from_string(const std::string& name,
                                                        std::string* error = nullptr);

/// HH7: which readings may be at rest. kSegments: those of the static segments (K6) among the readings
/// outside the poses, and the poses; kReadings: any reading, by |f| alone; kAuto: segments where they hold 12
/// readings or more, else readings.
enum class AtRest { kAuto, kSegments, kReadings };
const char* to_string(AtRest at_rest);  ///< "auto", "segments", "readings"
/// The rule of a name; nullopt for another, with the names in *error.
std::optional<AtRest> at_rest_from_string(const std::string& name, std::string* error = nullptr);

struct HandheldCalibrationOptions {
  HandheldModel model = HandheldModel::kEllipsoidMl;
  HandheldAlign align = HandheldAlign::kDefault;
  Loss loss = Loss::kCauchy;  ///< robust loss of ellipsoid-ml's residuals
  double loss_scale = 3.0;    ///< where the loss leaves the quadratic, in noise sigmas
  int max_iterations = 100;
  int min_samples = 12;  ///< fewest readings any model is fitted to
  /// auto (HH8): the coverage below which the ellipsoid is regularised toward the
  /// sphere, and below which only the sphere is fitted.
  /// These are fractions of the 80 cells of the field's directions (handheld_checks.hpp K1); sphere,
  /// ellipsoid and ellipsoid-ml refuse below min_sphere_coverage (sphere, auto) or min_ellipsoid_coverage.
  double full_coverage = 0.85, min_ellipsoid_coverage = 0.3, min_sphere_coverage = 0.1;
  /// K3/K4's rule: a disturbance of at most this fraction of the readings is a note, more a refusal.
  double max_disturbed_fraction = 0.1;
  /// auto's regularisation: the prior standard deviation of the ellipsoid's shape (T r^-1 - I, each element).
  double shape_prior = 0.05;
  double static_tolerance_g = 0.02;  ///< HH7: a reading is at rest when ||f| - 1 g| is within this
  AtRest at_rest = AtRest::kAuto;    ///< HH7: which readings may be at rest
  /// HH7: "auto": the accelerometer calibrated from the poses or the readings at rest; "given": used as
  /// given, already in g (an accelerometer in m/s^2 read with its unit), heading relative to its axes.
  std::string acc_calibration = "auto";
  /// K5: saturation levels (LSB); 0: the session's metadata lines, if any.
  double mag_saturation_lsb = 0.0, acc_saturation_lsb = 0.0;
  /// HH12: blocks of the time-blocked cross-validation; HH13: the probability at which auto leaves the
  /// readings as recorded rather than take a correction that the session does not show to be real.
  int cv_blocks = 10;
  double significance = 0.999;

  bool validate(std::string* error) const;
};

/// HH2: offset b and radius r of the sphere |m - b| = r through the readings (linear least squares on
/// |m|^2 = 2 b.m + (r^2 - |b|^2)). False when fewer than 4 readings or they are coplanar.
bool fit_sphere(const std::vector<Vec3>& m, Vec3* b, double* r);
/// HH3b: the ellipsoid with its axes along the magnetometer's, (m - b)^T diag(q) (m - b) = 1 (offset and a
/// scale per axis, 6 parameters), by linear least squares on a x^2 + b y^2 + c z^2 + 2 p x + 2 q y + 2 r z
/// = 1. False when fewer than 6 readings, the system is singular, or the fit is not an ellipsoid.
bool fit_diagonal(const std::vector<Vec3>& m, Vec3* b, Vec3* q);
/// HH3: the ellipsoid (m - b)^T Q (m - b) = 1 by algebraic least squares with the constraint 4J - I^2 = 1.
/// False when fewer than 9 readings or the fit is not an ellipsoid (Q not positive definite).
bool fit_ellipsoid(const std::vector<Vec3>& m, Vec3* b, Mat3* Q);
/// Q^(-1/2), the symmetric T of an ellipsoid (|T^-1 (m - b)| = 1 on its surface).
Mat3 ellipsoid_matrix(const Mat3& Q);

class HandheldCalibrator final : public Calibrator {
 public:
  explicit HandheldCalibrator(HandheldCalibrationOptions options = {}) : options_(std::move(options)) {}
  std::string name() const override { return to_string(options_.model); }
  CalibrationResult calibrate(const Session& session) const override;

 private:
  HandheldCalibrationOptions options_;
};

}  // namespace compasscal
