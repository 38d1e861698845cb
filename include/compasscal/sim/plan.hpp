#pragma once
// The calibration protocol: the platform positions an operator sets (docs/method-error-separation.md).

#include "compasscal/core/phases.hpp"
#include "compasscal/core/session.hpp"

#include <string>

namespace compasscal {

struct PlanOptions {
  double sweep_step_deg = 30.0;       ///< step of the three calibration sweeps (360 / step positions each)
  double sweep_y_azimuth_deg = 0.0;   ///< enc_z during the pitch sweep
  double sweep_x_azimuth_deg = 90.0;  ///< enc_z during the roll sweep
  bool evaluation = true;             ///< append the evaluation set
  double eval_step_deg = 30.0;        ///< heading step of the evaluation set
  bool eval_full_grid = false;  ///< all 25 (pitch, roll) pairs in {0, +-30, +-60} instead of the paper's 9

  bool validate(std::string* error) const;
};

/// The default protocol: sweep_z, sweep_y, sweep_x, accel, then (optionally) eval.
Plan default_plan(const PlanOptions& options = {});

/// Number of positions of `plan` that are not in the evaluation phase.
int calibration_position_count(const Plan& plan);

}  // namespace compasscal
