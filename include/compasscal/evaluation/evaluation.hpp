#pragma once
// Evaluation of a calibration by error separation (paper section 5, Figs. 4-6): the heading error at four
// stages of magnetometer correction (raw, bias, bias_scale, all; the accelerometer always corrected), grouped
// by attitude, and the pitch and roll errors. Readings at one position are averaged first (paper eq. 5).
//
// The reference is the platform — the attitude its chain gives for the encoders (the calibration's platform
// model; for a perfect platform and |enc_y| <= 90 deg: heading enc_z - D with D as calibrated, pitch enc_y,
// roll enc_x) — or, given the simulated truth, the true attitude of the case (truth.platform's chain) and the
// true field. Positions within 1 deg of pitch +-90 deg, where heading is undefined, are left out and counted;
// so are positions in mountings other than 0 (the case turned in its fixture): the case is judged as first
// fixed.

#include "compasscal/core/model.hpp"
#include "compasscal/core/session.hpp"

#include <array>
#include <optional>
#include <vector>

namespace compasscal {

/// Maximum absolute value and RMS of a set of errors (degrees).
struct ErrorStats {
  double max = 0.0;
  double rms = 0.0;
  int n = 0;
  void add(double e);
  /// Turns the running sum of squares into the RMS; call once after the last add().
  void finish();

 private:
  double sum_sq_ = 0.0;
};

inline constexpr int kStageCount = 4;

/// One evaluated position (readings averaged).
struct EvaluatedPosition {
  int position = 0;
  std::string phase;
  double pitch_ref_deg = 0.0, roll_ref_deg = 0.0, heading_ref_deg = 0.0;
  Vec3 enc_deg = Vec3::Zero();  ///< the platform's encoders (x, y, z) at the position
  double nominal_pitch_deg = 0.0,
         nominal_roll_deg = 0.0;                        ///< of its attitude group (perfect chain, to 0.1 deg)
  std::size_t attitude = 0;                             ///< index of its group in Evaluation::attitudes
  int readings = 1;                                     ///< readings averaged
  std::array<double, kStageCount> heading_deg{};        ///< per MagStage
  std::array<double, kStageCount> heading_error_deg{};  ///< wrapped to [-180, 180)
  double pitch_deg = 0.0, roll_deg = 0.0, pitch_error_deg = 0.0, roll_error_deg = 0.0;
  double true_cal_heading_error_deg = 0.0;     ///< with the truth: the true calibration's error (noise alone)
  double calibration_heading_error_deg = 0.0;  ///< with the truth: estimated minus true calibration's heading
  double calibration_pitch_error_deg = 0.0;    ///< with the truth: estimated minus true calibration's pitch
  double calibration_roll_error_deg = 0.0;     ///< with the truth: estimated minus true calibration's roll
};

struct AttitudeGroup {
  double pitch_deg = 0.0, roll_deg = 0.0;  ///< nominal (perfect chain), rounded to 0.1 deg
  bool is_level() const { return pitch_deg == 0.0 && roll_deg == 0.0; }
  int n = 0;
  std::array<ErrorStats, kStageCount> heading;
  ErrorStats pitch, roll;
};

/// The classical deviation card: delta_psi = A + B sin psi + C cos psi + D sin 2 psi + E cos 2 psi (degrees),
/// fitted by least squares over the level positions, psi the reference heading. Its D is not the declination.
/// Only the terms the headings determine are fitted (`terms`: 5, or 3 for A, B, C, or 1 for A alone); the
/// others are 0 and not estimated.
struct DeviationCard {
  double A = 0, B = 0, C = 0, D = 0, E = 0;
  double residual_rms_deg = 0.0;
  int n = 0;
  int terms = 5;
};

struct Evaluation {
  bool used_eval_phase = false;   ///< the session's eval phase (true), or all its positions (false)
  int skipped_near_vertical = 0;  ///< positions left out: pitch within 1 deg of +-90 deg
  int skipped_other_mountings =
      0;  ///< positions left out: in a mounting other than 0 (the case is judged in 0)
  bool against_truth = false;
  std::vector<EvaluatedPosition> positions;
  std::vector<AttitudeGroup> attitudes;  ///< in order of first appearance
  std::array<ErrorStats, kStageCount> heading;
  ErrorStats pitch, roll;
  std::optional<ErrorStats> noise_floor;                                      ///< with the truth
  std::optional<ErrorStats> calibration_error;                                ///< with the truth
  std::optional<ErrorStats> calibration_pitch_error, calibration_roll_error;  ///< with the truth
  std::optional<std::array<DeviationCard, kStageCount>> deviation;            ///< when >= 5 level headings
};

struct EvaluationOptions {
  const Compass* truth = nullptr;  ///< reference: the simulated truth instead of the platform
  bool eval_phase_only = true;     ///< use the eval phase when the session has one
};

/// The index in ev.attitudes of the attitude group of nominal (pitch, roll) in degrees, each rounded to 0.1
/// deg (roll +-180 one attitude), the group added when new.
std::size_t attitude_group(Evaluation& ev, double pitch_deg, double roll_deg);

/// Evaluates `cal` on a platform session. Precondition: session.has_platform and session.has_acc.
Evaluation evaluate(const Compass& cal, const Session& session, const EvaluationOptions& options = {});

/// The smallest singular value over the largest of a deviation card's design matrix (columns 1, sin psi,
/// cos psi, ... scaled to unit norm) for its terms to count as determined by the headings: below it the fit
/// would amplify the errors' noise beyond 1 / kDeviationCardMinConditioning (headings a few thousandths of a
/// degree apart are one heading).
inline constexpr double kDeviationCardMinConditioning = 0.05;

/// Least-squares deviation card of (reference heading, error) pairs with the most terms (5, 3 or 1) the
/// headings determine (kDeviationCardMinConditioning); nullopt when there is no pair.
std::optional<DeviationCard> fit_deviation_card(const std::vector<double>& heading_ref_deg,
                                                const std::vector<double>& error_deg);

}  // namespace compasscal
