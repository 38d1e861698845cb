#pragma once
// The error budget: the heading error predicted at each attitude from a calibration's covariance and the
// sensors' noise, by linear propagation with exact derivatives of the forward model and H1-H3 (docs/model.md,
// B1-B3), beside the measured one, with the contribution of each error group.

#include "compasscal/calibration/calibration.hpp"
#include "compasscal/core/model.hpp"
#include "compasscal/evaluation/evaluation.hpp"

#include <array>
#include <string>
#include <vector>

namespace compasscal {

/// The uncertainties of a calibration: its parameter vector with the dense covariance (correlations
/// included), the sensors' noise, and the platform's attitude uncertainty the user assumes.
struct CalibrationUncertainty {
  ParameterVector parameters;  ///< calibration.hpp; at least the kCoreParameterCount core parameters
  double mag_noise_lsb =
      0.0;  ///< per reading (divided by the root of the readings averaged at each position)
  double acc_noise_lsb = 0.0;  ///< per reading
  /// 1-sigma error, deg, of the platform's own errors (its axes' non-perpendicularity, levelling and the
  /// case's mounting) that the calibration did not estimate. The paper's platform, perpendicular to better
  /// than 0.05 deg, is about 0.03 deg. When the parameter vector carries the platform errors (P1
  /// `platform_<name>`, the joint method), it applies to each error the calibration held (zero variance),
  /// through the chain (M2); the estimated ones enter through the covariance. Otherwise (error separation,
  /// older files) it is a turn of the case about each body axis.
  double platform_std_deg = 0.0;
};

/// The uncertainties of a calibration result.
CalibrationUncertainty uncertainty_of(const CalibrationResult& result);

/// The error groups of the budget.
enum class BudgetGroup {
  kBias,
  kScale,
  kAxes,
  kDeclination,
  kAccelerometer,
  kMagNoise,
  kAccNoise,
  kPlatform
};
inline constexpr int kBudgetGroupCount = 8;
const char* to_string(BudgetGroup g);

struct BudgetRow {
  double pitch_deg = 0.0, roll_deg = 0.0;
  int n = 0;
  double predicted_rms_deg = 0.0;
  double predicted_max_deg = 0.0;  ///< expected largest |error| over the n headings
  double measured_rms_deg = 0.0, measured_max_deg = 0.0;
  std::array<double, kBudgetGroupCount> group_rms_deg{};  ///< each group's own RMS contribution
  BudgetGroup dominant = BudgetGroup::kMagNoise;
};

struct ErrorBudget {
  std::vector<BudgetRow> rows;                             ///< one per attitude of the evaluation
  double predicted_rms_deg = 0.0, measured_rms_deg = 0.0;  ///< over all evaluated positions
  BudgetGroup dominant = BudgetGroup::kMagNoise;
  double platform_std_deg = 0.0;  ///< the platform attitude uncertainty assumed (CalibrationUncertainty)
  bool platform_in_covariance = false;  ///< the calibration carries the platform errors (P1)
  /// With platform_in_covariance: the errors whose uncertainty is the covariance's, and those held, which
  /// get platform_std_deg.
  std::vector<std::string> platform_estimated, platform_held;
};

/// Predicts the heading error of `cal` at the evaluated positions of `ev` (their reference attitudes and
/// headings), with the measured figures of `ev` beside. `against_platform`: the reference is the platform's
/// yaw - D, so D's uncertainty counts.
ErrorBudget predict_error_budget(const Compass& cal, const CalibrationUncertainty& u, const Evaluation& ev,
                                 bool against_platform);

}  // namespace compasscal
