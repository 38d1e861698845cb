#pragma once
// Internal to the hand-held methods (docs/method-handheld.md HH11-HH14): the readings balanced over the
// field's directions, the candidates judged on readings they were not fitted to (time-blocked
// cross-validation), the uncertainty that the field's own variation over the session adds, and the
// magnetometer's lag behind the accelerometer.

#include "handheld_fit.hpp"

#include <Eigen/Core>

#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace compasscal::handheld_detail {

/// HH11: the readings kept so that every direction of the field counts alike. The directions (any non-zero
/// vectors, in file order) fall in the cells of a cube map of per_face x per_face cells per face; a cell
/// holding more than the mean count of the occupied cells keeps that many, evenly spaced in file order.
/// Returns the kept indices, ascending. A reading held still for a minute no longer outweighs the turn.
std::vector<std::size_t> balance_by_direction(const std::vector<Vec3>& directions, int per_face = 4);

/// A fitted candidate: h = L (m - b) has |h| = 1 on average; I the dip (radians) where it was estimated.
struct CandidateFit {
  Mat3 L = Mat3::Identity();
  Vec3 b = Vec3::Zero();
  double I = 0.0;
};
/// Fits a candidate to some readings; nullopt where it cannot (too few, not determined).
using CandidateFitter = std::function<std::optional<CandidateFit>(const std::vector<FitSample>&)>;

/// HH12: a candidate's score on the readings it was not fitted to.
struct CrossValidation {
  int blocks = 0;                ///< blocks held out in turn (contiguous in file order)
  double magnitude_rms = NAN;    ///< RMS of |h| / mean - 1 over the held-out readings (relative)
  std::vector<double> block_ms;  ///< each block's mean square of that residual
  double dip_rms_deg = NAN;      ///< RMS of the held-out field-gravity angle about the fitted dip (at rest)
  int dip_readings = 0;          ///< held-out readings at rest that scored the dip
  bool ok = false;               ///< every fold could be fitted
};
/// HH12: fits on all blocks but one, scores the one held out, for each of `blocks` contiguous blocks.
CrossValidation cross_validate(const std::vector<FitSample>& samples, const CandidateFitter& fit,
                               int blocks = 10);
/// The standard error of the difference of two candidates' mean square scores, from their paired blocks.
double paired_standard_error(const CrossValidation& a, const CrossValidation& b);

/// HH13: the covariance of [vec(L) row by row, b, I] (13 x 13) that the field's unmodelled variation over
/// the session adds: the fit absorbs the variation's low-order part (spherical harmonics of the field's
/// direction up to degree 2, which an offset and a shape cannot tell from a correction), assumed as large
/// in all as the variation the model leaves, sigma_rel (relative RMS). The 9 harmonics' effects on the
/// estimate are the linearised refit of the problem's rows to each one.
Eigen::MatrixXd systematic_covariance(const MlProblem& problem, const std::vector<FitSample>& samples,
                                      const MlSolution& solution, double sigma_rel);

/// HH13: the variance inflation for residuals correlated in time: (1 + rho) / (1 - rho) with rho the lag-1
/// autocorrelation of the residuals in file order (an AR(1) process's ratio of N to the effective number of
/// independent readings), at least 1, at most n / 10.
double correlation_inflation(const std::vector<double>& residuals_in_file_order);

/// HH14: the magnetometer's lag behind the accelerometer, in seconds, where readings in motion show it: the
/// shift of the magnetometer's readings (linearly interpolated in time; a multiple of an eighth of the
/// sampling interval within +-max_lag_s) that makes the field-gravity angle most constant (robust spread)
/// over the readings whose accelerometer is near 1 g (down non-zero). Searched coarse to fine (whole
/// sampling intervals, then the half intervals either side of the best, then the eighths around the better
/// of those); a lag whose spread over kLagScreenReadings evenly spaced readings exceeds the least such
/// spread by more than kLagScreenMargin is not evaluated over all. nullopt without times or motion.
inline constexpr std::size_t kLagScreenReadings = 256;
inline constexpr double kLagScreenMargin = 1.25;
struct LagEstimate {
  double lag_s = 0.0;          ///< positive: the magnetometer's readings are late
  double angle_std_deg = 0.0;  ///< the angle's spread at that lag
  double angle_std_at_zero_deg = 0.0;
  int readings = 0;
};
std::optional<LagEstimate> estimate_lag(const std::vector<double>& t_s, const std::vector<Vec3>& mag_h,
                                        const std::vector<Vec3>& down, double max_lag_s = 0.1);

/// The chi-square quantile of `dof` degrees of freedom at probability p (Wilson-Hilferty).
double chi2_quantile(int dof, double p);

}  // namespace compasscal::handheld_detail
