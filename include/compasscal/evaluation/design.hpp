#pragma once
// The design of a calibration protocol for the joint method (docs/method-joint.md J6): which platform
// positions, out of a candidate set, tell the joint fit most. D-optimal: the positions maximise
// log det of the Fisher information of the joint model's parameters (T general, b, A, A0, D, I and the
// eight platform errors) at a design point (a nominal compass on a perfect platform), from the one forward
// model (core/forward_model.hpp, M1-M4) differentiated exactly, each position's six outputs weighted by
// sqrt(repeats) / noise. A prior keeps the information invertible while few positions are chosen: the
// platform errors at the assumed 1-sigma (what the session does not determine stays at it), the sensors'
// parameters weakly (1e3 of their size). Greedy forward selection, then exchange passes (each chosen
// position taken out and the best candidate put in) until no exchange gains.
//
// The predicted heading error of a design is the error budget (B1-B3) on its covariance, the inverse of the
// information: the calibration's own error (no reading noise) at the evaluation positions.
//
// Assumptions: static positions; the noise white, per reading as the design point's noise spec; the
// platform errors small (the Jacobian at zero errors); the design point near the compass to be calibrated
// (the information depends on it only weakly: through T, A and the field direction).

#include "compasscal/core/model.hpp"
#include "compasscal/core/session.hpp"
#include "compasscal/evaluation/error_budget.hpp"

#include <string>
#include <vector>

namespace compasscal {

struct DesignOptions {
  Compass design_point;                  ///< nominal sensors, field and noise spec (its platform is ignored)
  int repeats = 20;                      ///< readings averaged per position
  double platform_prior_std_deg = 0.03;  ///< the platform errors' assumed 1-sigma (the prior)
  std::vector<std::string> mountings = {"0", "z180", "x180"};  ///< the mountings candidates may be in
  double azimuth_step_deg = 45.0;                              ///< candidate enc_z: 0, step, ... < 360
  double pitch_step_deg = 30.0;                                ///< candidate enc_y: -90 .. 90
  double roll_step_deg = 45.0;                                 ///< candidate enc_x: -180 < x <= 180
  int max_exchange_passes = 3;

  bool validate(std::string* error) const;
};

/// One design: the chosen positions and what the budget predicts for them.
struct Design {
  std::vector<PlanPosition> positions;  ///< phase "design", numbered from 1, in the order chosen
  double log_det = 0.0;                 ///< log det of the Fisher information (with the prior)
  double predicted_rms_deg = 0.0;       ///< the calibration's own heading error, RMS over the eval positions
  double predicted_max_deg = 0.0;       ///< ... the largest expected maximum of an eval attitude (B3)
  ParameterVector parameters;           ///< the design point's parameters with the design's covariance (P1)
};

/// The D-optimal design of `n` positions; `eval` the evaluation positions (mounting 0) the prediction is on.
Design design_positions(int n, const std::vector<PlanPosition>& eval, const DesignOptions& options);

/// The same figures for given positions (e.g. the default protocol's), as if they had been designed.
Design assess_design(const std::vector<PlanPosition>& positions, const std::vector<PlanPosition>& eval,
                     const DesignOptions& options);

/// `given` (e.g. the error-separation protocol's positions, which stay) and `n` more positions chosen
/// D-optimally (greedy forward, then exchange of the chosen ones only); the figures are those of all of them.
Design augment_design(const std::vector<PlanPosition>& given, int n, const std::vector<PlanPosition>& eval,
                      const DesignOptions& options);

/// The designs of every n from `n_min` to `n_max` (greedy forward, then exchange at each reported n), and
/// the first whose predicted_max_deg <= target_deg; its index in the result, or -1 when none reaches it.
struct DesignSearch {
  std::vector<Design> designs;  ///< for n_min, n_min + 1, ... up to the one found (or n_max)
  int found = -1;
};
DesignSearch design_for_target(double target_deg, int n_min, int n_max, const std::vector<PlanPosition>& eval,
                               const DesignOptions& options);

/// The smallest number of positions a design may have: the joint fit's 34 parameters need 6 outputs of
/// 12 positions (twice as many residuals as parameters).
inline constexpr int kMinDesignPositions = 12;

}  // namespace compasscal
