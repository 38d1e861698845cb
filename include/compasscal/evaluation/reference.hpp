#pragma once
// Evaluation of a calibration against reference attitudes (docs/reference-attitudes.md): the heading error of
// any calibration, from any method, on a session whose rows carry a reference attitude R_r_b (motion capture,
// a navigation-grade INS; Reading::R_ref_b, docs/formats.md).
//
// The reference's north is not magnetic north. The magnetic heading the compass should show is
//   psi_ref_m = psi_ref - delta                                                            (R1)
// with psi_ref the yaw of R_r_b (C3) and delta the constant angle from the reference's north to magnetic
// north, clockwise seen from above (a declination, C6, with the reference's north as the azimuth zero).
// delta is given (a declination), or estimated per stage of correction by least squares over the points:
//   delta = argmin sum_i wrap(psi_i - psi_ref_i + delta)^2                                  (R2)
// (started from the circular mean of psi_ref_i - psi_i), so that each stage is judged at its best constant.
// The error of point i is e_i = wrap(psi_i - psi_ref_m,i) in [-180, 180) deg.
//
// The tilt that compensates the heading (H1-H3) comes from the calibrated accelerometer (the compass as it
// will be used; dynamic acceleration during motion tilts it) or from the reference's pitch and roll,
// f_b = -R_r_b^T e_z (M4 at rest), so that only the magnetometer's calibration is judged.
//
// Rows are grouped by position (a hand-held session: every row is its own point; a platform session: the
// repeats of a position are averaged, their references by the chordal mean). A point whose reference pitch is
// within 1 deg of +-90 deg, where heading is undefined, is left out and counted.

#include "compasscal/calibration/calibration.hpp"
#include "compasscal/core/model.hpp"
#include "compasscal/core/session.hpp"
#include "compasscal/evaluation/evaluation.hpp"

#include <array>
#include <optional>
#include <string>
#include <vector>

namespace compasscal {

/// Where the tilt that compensates the heading comes from.
enum class ReferenceTilt {
  kAccelerometer,  ///< the calibrated accelerometer (needs accelerometer columns)
  kReference,      ///< the reference attitude's pitch and roll: only the magnetometer is judged
};
const char* to_string(ReferenceTilt tilt);
std::optional<ReferenceTilt> reference_tilt_from_string(const std::string& name);

struct ReferenceEvaluationOptions {
  ReferenceTilt tilt = ReferenceTilt::kAccelerometer;
  /// delta of R1 (deg): given, or (nullopt) estimated per stage by R2.
  std::optional<double> declination_deg;
  /// Only the rows of this phase (e.g. "moving"); empty: every row with a reference.
  std::string phase;
  /// The deviation card is fitted over the points tilted at most this much from level (deg).
  double level_tilt_deg = 10.0;
};

/// One evaluated point.
struct ReferencePoint {
  int position = 0;
  std::string phase;
  std::size_t line = 0;  ///< of its first reading
  double t_s = 0.0;      ///< of its first reading (NaN without times)
  int readings = 1;
  double ref_heading_deg = 0.0;  ///< yaw of R_r_b, from the reference's north, [0, 360)
  double ref_pitch_deg = 0.0, ref_roll_deg = 0.0;
  double tilt_deg = 0.0;  ///< the angle between z_b and the reference's vertical, [0, 180]: acos(cos p cos r)
  std::array<double, kStageCount> heading_deg{};        ///< magnetic heading per MagStage
  std::array<double, kStageCount> heading_error_deg{};  ///< per MagStage: heading - (ref - delta), wrapped
  double pitch_deg = 0.0, roll_deg = 0.0;  ///< the tilt used (from the accelerometer or reference)
  double pitch_error_deg = 0.0, roll_error_deg = 0.0;  ///< the accelerometer's against the reference's
  std::size_t attitude = 0;                            ///< index in ReferenceEvaluation::attitudes
};

/// The points of one band of tilt.
struct TiltBand {
  double tilt_min_deg = 0.0, tilt_max_deg = 0.0;  ///< [min, max)
  int n = 0;
  std::array<ErrorStats, kStageCount> heading;
};

struct ReferenceEvaluation {
  bool ok = false;
  std::string message;  ///< why there is nothing to evaluate, or a one-line summary
  ReferenceTilt tilt = ReferenceTilt::kAccelerometer;
  bool offset_estimated = true;  ///< delta estimated (R2) rather than given
  // Stage all (the calibration as it is applied):
  double rms_deg = 0.0, max_deg = 0.0;
  double offset_deg = 0.0;      ///< delta (R1) at stage all: given, or estimated
  double offset_std_deg = 0.0;  ///< its standard error when estimated: rms / sqrt(n) (independent points)
  int n = 0;
  std::vector<double> errors_deg;  ///< stage all, per point (in the order of `points`)
  // Every stage:
  std::array<double, kStageCount> stage_offset_deg{};
  std::array<ErrorStats, kStageCount> heading;
  ErrorStats pitch, roll;  ///< the accelerometer's tilt against the reference's (kAccelerometer only)
  std::vector<ReferencePoint> points;
  std::vector<TiltBand> attitudes;  ///< bands of tilt with points, in order of tilt
  std::optional<std::array<DeviationCard, kStageCount>> deviation;  ///< over points tilted <= level_tilt_deg
  double level_tilt_deg = 10.0;
  int skipped_no_reference = 0;   ///< positions without a reference attitude
  int skipped_other_phase = 0;    ///< positions of another phase than ReferenceEvaluationOptions::phase
  int skipped_near_vertical = 0;  ///< reference pitch within 1 deg of +-90 deg
};

/// The bands of tilt of ReferenceEvaluation::attitudes (deg): [0, 10), [10, 20), [20, 30), [30, 45),
/// [45, 60), [60, 180].
inline constexpr double kTiltBandEdgesDeg[] = {0.0, 10.0, 20.0, 30.0, 45.0, 60.0, 180.0 + 1e-9};

/// Evaluates the calibration `cal` on the rows of `session` that carry a reference attitude. Never throws;
/// ok = false with the reason when there is no point to evaluate, or when the tilt is to come from an
/// accelerometer the session does not have.
ReferenceEvaluation evaluate_against_reference(const Compass& cal, const Session& session,
                                               const ReferenceEvaluationOptions& options = {});
/// The same for a calibration result (its compass); ok = false when the calibration failed.
ReferenceEvaluation evaluate_against_reference(const CalibrationResult& cal, const Session& session,
                                               const ReferenceEvaluationOptions& options = {});

}  // namespace compasscal
