#pragma once
// The calibration methods' own reports (docs/architecture.md, "Adding a method"): MethodReport, the one
// variant of them a CalibrationResult holds. Code that reads a method's report visits the variant with an
// overloaded set and no default branch (std::visit(Overloaded{...}, *result.report)), so that a report type
// added here is a compile error at every place that must handle it (the calibration file's writer and reader,
// the summary, the report).

#include "compasscal/calibration/accelerometer.hpp"
#include "compasscal/calibration/calibration.hpp"
#include "compasscal/calibration/harmonic.hpp"
#include "compasscal/calibration/response.hpp"
#include "compasscal/calibration/robust_loss.hpp"

#include <array>
#include <cmath>
#include <optional>
#include <string>
#include <variant>
#include <vector>

namespace compasscal {

/// Step (a) per sweep: the harmonic fit of each sensor axis.
struct SweepReport {
  Sweep sweep;
  std::array<HarmonicFit, 3> axes;
};

/// Step (a) per sweep as the calibration file holds it: the sweep's setting and each axis's harmonic in
/// figures.
struct SweepSummary {
  int turning_axis = 2;               ///< 0: x_p (roll), 1: y_p (pitch), 2: z_p (azimuth)
  Vec3 fixed_enc_deg = Vec3::Zero();  ///< the turning one is 0
  std::vector<std::string> phases;
  int positions = 0;
  struct Axis {
    double max_output_angle_deg = 0.0, amplitude_lsb = 0.0, mean_lsb = 0.0, residual_std_lsb = 0.0;
  };
  std::array<Axis, 3> axes;
};
SweepSummary summarise(const SweepReport& sweep);

/// The error-separation method's own report: its steps' fits.
struct ErrorSeparationReport {
  std::array<LinearFit, 3> response;  ///< step (c): k, b per axis with standard errors
  Vec3 axis_std_deg = Vec3::Zero();   ///< step (b): 1-sigma angular uncertainty of each sensor axis
  double declination_std_deg = 0.0, inclination_std_deg = 0.0;
  Vec3 harmonic_gain_lsb = Vec3::Zero();  ///< |k_i u_i| from the harmonics: a cross-check of k from step (c)
  std::vector<SweepReport> sweeps;        ///< the fits (empty in a report read from a file)
  std::vector<SweepSummary> sweep_summaries;  ///< summarise(sweeps): what the calibration file holds of them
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
  Loss loss = Loss::kNone;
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

/// The frame heading is relative to after a hand-held calibration: the case's (the accelerometer calibrated
/// against the case from the poses), the accelerometer's own axes (calibrated from readings at rest, or used
/// as given), or the magnetometer's (no accelerometer calibration).
enum class HeadingFrame { kCase, kAccelerometerAxes, kMagnetometer };
const char* to_string(HeadingFrame frame);  ///< "case", "accelerometer-axes", "magnetometer"
/// The frame of a name; nullopt for another, with the names in *error.
std::optional<HeadingFrame> heading_frame_from_string(const std::string& name, std::string* error = nullptr);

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
  std::string model;           ///< none (as recorded), sphere, ellipsoid, ellipsoid-ml
  std::string auto_reason;     ///< auto: which model and why
  bool aligned = false;        ///< HH5: the rotation to the accelerometer estimated
  std::string align_reason;    ///< why aligned or not
  std::string accel_protocol;  ///< six-poses(-twice), static-segments, static-readings, none
  HeadingFrame heading_frame = HeadingFrame::kMagnetometer;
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

/// What a method reports of its own beyond the parameters and the quality: std::monostate for a method with
/// nothing of its own (or a failure before the method got to it).
struct MethodReport : std::variant<std::monostate, ErrorSeparationReport, JointReport, HandheldReport> {
  using variant::variant;
  using variant::operator=;
};

/// A set of callables as one overloaded callable, for std::visit.
template <class... F>
struct Overloaded : F... {
  using F::operator()...;
};
template <class... F>
Overloaded(F...) -> Overloaded<F...>;

/// The result's report if it is an R, else nullptr.
template <class R>
const R* report_of(const CalibrationResult& result) {
  return std::get_if<R>(&*result.report);
}
template <class R>
R* report_of(CalibrationResult& result) {
  return std::get_if<R>(&*result.report);
}

}  // namespace compasscal
