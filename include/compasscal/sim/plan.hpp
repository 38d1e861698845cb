#pragma once
// The calibration protocol: the platform positions an operator sets (docs/method-error-separation.md).

#include "compasscal/core/phases.hpp"
#include "compasscal/core/session.hpp"

#include <string>
#include <vector>

namespace compasscal {

struct PlanOptions {
  double sweep_step_deg = 30.0;       ///< step of the three calibration sweeps (360 / step positions each)
  double sweep_y_azimuth_deg = 0.0;   ///< enc_z during the pitch sweep
  double sweep_x_azimuth_deg = 90.0;  ///< enc_z during the roll sweep
  bool evaluation = true;             ///< append the evaluation set
  double eval_step_deg = 30.0;        ///< heading step of the evaluation set
  bool eval_full_grid = false;  ///< all 25 (pitch, roll) pairs in {0, +-30, +-60} instead of the paper's 9
  int repeats = 5;              ///< readings per position, written as "# repeats: N" (simulate follows it)
  /// The mountings of the case in its fixture (mounting_turn() names), "0" first. Mounting 0 holds the
  /// sweeps, the accel six and the eval phase; each further mounting adds a pitch and a roll sweep at
  /// `mounting_sweep_step_deg` (phases mounting_sweep_y, mounting_sweep_x), which make the fixture's mount
  /// observable to the joint method: after z180 its tilt, after x180 also its yaw.
  std::vector<std::string> mountings = {"0"};
  double mounting_sweep_step_deg = 45.0;

  bool validate(std::string* error) const;
};

/// Calibration positions (outside the eval phase) that a plan in all mountings may have.
inline constexpr int kMaxCalibrationPositions = 90;
/// Of them, in mounting 0 (the error-separation protocol).
inline constexpr int kMaxFirstMountingPositions = 60;
inline constexpr int kMaxRepeats = 100;

/// The default protocol: in mounting 0 sweep_z, sweep_y, sweep_x, accel; then for each further mounting
/// mounting_sweep_y and mounting_sweep_x; then (optionally) eval, in mounting 0.
Plan default_plan(const PlanOptions& options = {});

/// Number of positions of `plan` that are not in the evaluation phase.
int calibration_position_count(const Plan& plan);

}  // namespace compasscal
