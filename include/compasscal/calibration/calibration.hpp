#pragma once
// One interface for every calibration method (house style 3): Options with defaults and validate(); a factory
// by method name; calibrate(const Session&) returning the parameters plus a summary of what was done, what
// was assumed and how good it is. Data that cannot determine the parameters is an expected outcome: ok =
// false and a message that says what is missing and which phase of the protocol would supply it.

#include "compasscal/calibration/accelerometer.hpp"
#include "compasscal/calibration/harmonic.hpp"
#include "compasscal/calibration/response.hpp"
#include "compasscal/core/model.hpp"
#include "compasscal/core/session.hpp"

#include <array>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace compasscal {

/// The spread of the repeated readings at one position.
struct RepeatSpread {
  int position = 0;
  std::string phase;
  int repeats = 0;
  Vec3 mag_std_lsb = Vec3::Zero();  ///< sample standard deviation of the repeats, per axis
  Vec3 acc_std_lsb = Vec3::Zero();
};

/// Step (a) per sweep: the harmonic fit of each sensor axis.
struct SweepReport {
  Sweep sweep;
  std::array<HarmonicFit, 3> axes;
};

/// What became of a calibration (as Ceres's Solver::Summary reports a solve): the CLI maps it to the exit
/// code (kBadOptions: 2, every other failure: 1), tests assert it.
enum class CalibrationStatus {
  kOk,                ///< a usable calibration
  kBadOptions,        ///< the method's options are invalid
  kInsufficientData,  ///< too few positions or readings, or a phase the method needs is missing
  kSaturated,         ///< a sensor output reached its saturation level
  kDisturbed,         ///< repeated readings disagree far beyond the noise, or a fit's misfit is too large
  kNotIdentifiable,  ///< the data cannot determine a parameter (a rank deficiency, an unobservable direction)
  kNotConverged,     ///< the solver stopped without converging (e.g. Ceres's NO_CONVERGENCE)
};
const char* to_string(CalibrationStatus status);

/// The refusal of a platform method for a session without encoder columns (every platform method says it
/// alike).
inline constexpr const char* kNeedsPlatformColumns =
    "the session has no platform columns (position, enc_x_deg, enc_y_deg, enc_z_deg): the method needs the "
    "platform's encoder angles at every reading";

/// Where a refusal points: the phase, position, source line and parameter concerned (empty / 0 when none).
struct StatusHint {
  std::string phase;
  int position = 0;
  std::size_t line = 0;
  std::string parameter;
};

/// The calibration parameter vector (docs/model.md P1): every estimated quantity under a documented name,
/// with its dense covariance. The first kCoreParameterCount entries are always present, in this order:
///   mag_T_<row><col>  (9, LSB per field unit)  T = Mk Mo S, rows x_m y_m z_m, columns x_b y_b z_b
///   mag_b_<axis>      (3, LSB)
///   acc_A_<row><col>  (9, g per LSB)
///   acc_A0_<axis>     (3, g)
///   field_D, field_I  (2, deg)
/// Methods append their own (the joint method the platform's errors, `platform_<name>` in deg). A parameter
/// a method held fixed has zero variance.
struct ParameterVector {
  std::vector<std::string> names;
  std::vector<std::string> units;
  Eigen::VectorXd value;
  Eigen::MatrixXd covariance;

  int size() const { return int(names.size()); }
  /// Index of a name, or -1.
  int index(const std::string& name) const;
  double std_dev(int i) const;
};
inline constexpr int kParamMagT = 0, kParamMagB = 9, kParamAccA = 12, kParamAccA0 = 21, kParamD = 24,
                     kParamI = 25, kCoreParameterCount = 26;
/// The core parameters of a compass (its magnetometer T and b, accelerometer A and A0, field D and I) with a
/// zero covariance.
ParameterVector core_parameters(const MagnetometerModel& mag, const AccelerometerModel& acc,
                                const Field& field);

/// One sensor axis's figures from the covariance of T's row i (T = the magnetometer's matrix): its gain
/// |T_i| with the standard error along the row, and the 1-sigma cone of the row's direction.
struct AxisUncertainty {
  double gain = 0.0, gain_std = 0.0;  ///< LSB per field unit
  double direction_std_deg = 0.0;
};
AxisUncertainty axis_uncertainty(const ParameterVector& p, const Mat3& T, int i);

/// What every method reports of its data.
struct CalibrationQuality {
  int positions_used = 0;  ///< static positions used for fitting (the evaluation phase never is)
  int readings_used = 0;
  int repeats_min = 0, repeats_max = 0;  ///< readings averaged per position
  double mag_noise_lsb = 0.0;            ///< pooled within-position standard deviation of one reading
  double acc_noise_lsb = 0.0;
  double worst_repeat_ratio = 0.0;  ///< largest per-position repeat std / the median one (per axis)
  int worst_repeat_position = 0;
  std::vector<RepeatSpread> repeats;
};

/// The error-separation method's own report: its steps' fits.
struct ErrorSeparationReport {
  std::array<LinearFit, 3> response;  ///< step (c): k, b per axis with standard errors
  Vec3 axis_std_deg = Vec3::Zero();   ///< step (b): 1-sigma angular uncertainty of each sensor axis
  double declination_std_deg = 0.0, inclination_std_deg = 0.0;
  Vec3 harmonic_gain_lsb = Vec3::Zero();  ///< |k_i u_i| from the harmonics: a cross-check of k from step (c)
  std::vector<SweepReport> sweeps;
  double harmonic_chi2_dof = 0.0;  ///< step (b) misfit per degree of freedom (about 1 when the model holds)
  std::optional<AccelCalibrationResult> acc;
};

/// A position the joint fit's robust loss down-weighted.
struct Outlier {
  int position = 0;
  std::string phase;
  std::string mounting;
  std::size_t line = 0;
  double normalised_residual = 0.0;  ///< RMS residual of the position in units of its noise
  double weight = 1.0;               ///< the robust loss's weight at the solution (1: a normal position)
};

/// The joint maximum-likelihood method's own report: the solve and what it found.
struct JointReport {
  std::string termination;  ///< Ceres's termination type
  int iterations = 0;
  double initial_cost = 0.0, final_cost = 0.0;
  double chi2_dof = 0.0;  ///< sum of squared normalised residuals per degree of freedom (about 1)
  int residuals = 0, free_parameters = 0;
  std::string loss;        ///< huber, cauchy or none
  bool soft_iron = false;  ///< T fitted as a general matrix
  /// Fitted on reference attitudes in place of encoders (docs/method-joint.md J8): D is then the angle from
  /// the reference's north to the field's horizontal component; the accelerometer is not estimated.
  bool reference_attitudes = false;
  /// J8: the readings kept after balancing a log over the field's directions; 0 when not balanced.
  int balanced_points = 0;
  std::vector<std::string> platform_freed;  ///< platform errors estimated (kPlatformErrorNames)
  std::vector<std::string> platform_held;   ///< held at the assumed value, with the reason in notes
  std::vector<std::string> mountings;       ///< the mountings in the session
  std::vector<Outlier> outliers;
  double solve_seconds = 0.0;
};

/// The hand-held methods (calibration/handheld.hpp, docs/method-handheld.md).
/// A static pose segment: consecutive readings of one pose name.
struct PoseSegment {
  std::string pose;
  int placement = 0;  ///< 0 for the first segment of that pose, 1 for the second, ...
  std::size_t first_line = 0;
  int readings = 0;
  Vec3 mean_acc = Vec3::Zero(), mean_mag = Vec3::Zero();
};

/// The hand-held method's own report (`quality.handheld` in the calibration file).
struct HandheldReport {
  std::string model;                 ///< none (as recorded), sphere, ellipsoid, ellipsoid-ml
  std::string auto_reason;           ///< auto: which model and why
  bool aligned = false;              ///< HH5: the rotation to the accelerometer estimated
  std::string align_reason;          ///< why aligned or not
  std::string accel_protocol;        ///< six-poses(-twice), static-segments, static-readings, none
  std::string heading_frame;         ///< case, accelerometer-axes, magnetometer
  bool regularised = false;          ///< HH8: the shape held toward the sphere by a prior
  int samples = 0;                   ///< readings fitted
  int static_readings = 0;           ///< HH7: readings at rest (the dip constraint's)
  int static_segments = 0;           ///< HH7: static segments (K6) among the readings outside the poses
  std::vector<PoseSegment> poses;    ///< HH6
  double surface_tilt_deg = -1.0;    ///< HH6: fitted tilt of the resting surface; -1 when not fitted
  double pose_residual_rms_g = 0.0;  ///< HH6: RMS misfit of the pose means
  double coverage = 0.0;             ///< K1: fraction of the 80 cells with a field direction
  int coverage_cells = 0, coverage_cells_total = 0;  ///< K1: cells of the field's direction hit, of 80
  double down_coverage = -1.0;  ///< K1: fraction of the 80 cells of the down direction; -1 without acc
  std::vector<std::string> missing_directions;       ///< K1: the uncovered regions, advice in words
  int magnitude_outliers = 0, dip_outliers = 0;      ///< K3, K4: readings beyond 5 robust sigma
  std::string magnitude_worst_span, dip_worst_span;  ///< K3, K4: the worst segment's time and line span
  double radius_lsb = 0.0;                           ///< HH2: the sphere's radius
  double magnitude_spread = 0.0;                     ///< std / mean of the calibrated |h_b| over the readings
  double dip_deg = 0.0, dip_std_deg = 0.0;           ///< the field's inclination from the field-gravity angle
  double dip_spread_deg = 0.0;  ///< std of the field-gravity angle over the readings (at rest)
  double mag_sigma_lsb = 0.0;   ///< HH4: noise of the geometric residual used (robust, from the fit)
  double dip_sigma_deg = 0.0;   ///< HH5: noise of the angle residual used
  int downweighted = 0;         ///< readings the robust loss weighed below 0.5
  std::string termination;      ///< Ceres's termination type (ellipsoid-ml)
  int iterations = 0;
  double chi2_dof = 0.0;
  double solve_seconds = 0.0;
  bool dip_measured = false;  ///< the dip was estimated from readings at rest (false: dip_deg means nothing)
  /// HH12: every candidate's score on readings it was not fitted to (time-blocked cross-validation).
  struct Candidate {
    std::string model;           ///< none (as recorded), sphere, ellipsoid, ellipsoid-ml
    double magnitude_rms = NAN;  ///< held-out |h| relative to its mean, RMS (a fraction)
    double dip_rms_deg = NAN;  ///< held-out field-gravity angle about the fitted dip, RMS; NaN: none at rest
    bool chosen = false;
  };
  std::vector<Candidate> candidates;
  int balanced_samples = 0;            ///< HH11: readings kept after balancing over the field's directions
  double systematic_sigma = 0.0;       ///< HH13: the field's unmodelled variation, relative RMS
  double correlation_inflation = 1.0;  ///< HH13: variance factor for residuals correlated in time
  double offset_significance = NAN;    ///< HH13: chi^2 of the correction against the readings as recorded
  double offset_significance_limit = NAN;  ///< its 0.999 quantile
  double mag_lag_s = NAN;  ///< HH14: magnetometer's lag behind the accelerometer; NaN: not seen
};

struct CalibrationResult {
  CalibrationStatus status = CalibrationStatus::kInsufficientData;
  StatusHint hint;
  std::string message;  ///< why it failed, or a one-line summary
  std::string method;
  Compass compass;             ///< the estimated parameters (field: D and I as estimated, magnitude 1 unit)
  ParameterVector parameters;  ///< every estimate with its covariance (empty when the method failed)
  CalibrationQuality quality;
  std::optional<ErrorSeparationReport> error_separation;
  std::optional<JointReport> joint;
  std::optional<HandheldReport> handheld;
  std::vector<std::string> assumptions;
  std::vector<std::string> notes;  ///< what was done beyond the minimum (e.g. extra accelerometer positions)

  bool ok() const { return status == CalibrationStatus::kOk; }
};

/// Every calibration method.
class Calibrator {
 public:
  virtual ~Calibrator() = default;
  virtual std::string name() const = 0;
  virtual CalibrationResult calibrate(const Session& session) const = 0;
};

}  // namespace compasscal
