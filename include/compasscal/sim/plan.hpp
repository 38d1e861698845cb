#pragma once
// The calibration protocol: the platform positions an operator sets (docs/method-error-separation.md).

#include "compasscal/core/phases.hpp"
#include "compasscal/core/session.hpp"

#include <string>
#include <vector>

namespace compasscal {

/// The protocol (docs/method-joint.md J7). The default: the case in three mountings (0, z180, x180), 20
/// readings per position; in mounting 0 the error-separation protocol (three sweeps and the accel six, 42
/// positions), in z180 and x180 the 48 positions of designed_mounting_positions() (90 calibration positions
/// in all). Today's protocol, one mounting and 5 readings per position: one_mounting_protocol().
struct PlanOptions {
  double sweep_step_deg = 30.0;       ///< step of the three calibration sweeps (360 / step positions each)
  double sweep_y_azimuth_deg = 0.0;   ///< enc_z during the pitch sweep
  double sweep_x_azimuth_deg = 90.0;  ///< enc_z during the roll sweep
  bool evaluation = true;             ///< append the evaluation set
  double eval_step_deg = 30.0;        ///< heading step of the evaluation set
  bool eval_full_grid = false;  ///< all 25 (pitch, roll) pairs in {0, +-30, +-60} instead of the paper's 9
  int repeats = 20;             ///< readings per position, written as "# repeats: N" (simulate follows it)
  /// The mountings of the case in its fixture (mounting_turn() names), "0" first. Mounting 0 holds the
  /// sweeps, the accel six and the eval phase. The further mountings make the fixture's mount observable to
  /// the joint method (after z180 its tilt, after x180 also its yaw): with exactly 0, z180, x180 they get the
  /// designed positions (phase design) unless `mounting_sweeps`; otherwise, each further mounting a pitch and
  /// a roll sweep at `mounting_sweep_step_deg` (phases mounting_sweep_y, mounting_sweep_x).
  std::vector<std::string> mountings = {"0", "z180", "x180"};
  bool mounting_sweeps = false;
  double mounting_sweep_step_deg = 45.0;

  bool validate(std::string* error) const;
};

/// Today's protocol (before the mountings): the case in one mounting, 5 readings per position (42
/// calibration positions). Sessions recorded with it calibrate as they always did.
PlanOptions one_mounting_protocol();

/// The 48 positions of the default protocol in mountings z180 and x180 (phase design, numbered from 43):
/// chosen D-optimally (evaluation/design.hpp augment_design: greedy, then exchange, over the candidate grid
/// in z180 and x180) to add most to the information of mounting 0's 42 error-separation positions, at the
/// design point `paper` with 20 readings per position. A table here (the planner sits below the design
/// code); tests/evaluation/design_test.cpp recomputes it. Sorted by mounting (z180 first), then enc_z,
/// enc_y, enc_x, so that the case is turned in its fixture twice.
std::vector<PlanPosition> designed_mounting_positions();

/// Whether `mountings` are those of designed_mounting_positions() (0, z180, x180).
bool has_designed_mountings(const std::vector<std::string>& mountings);

/// Calibration positions (outside the eval phase) that a plan in all mountings may have.
inline constexpr int kMaxCalibrationPositions = 90;
/// Of them, in mounting 0 (the error-separation protocol).
inline constexpr int kMaxFirstMountingPositions = 60;
inline constexpr int kMaxRepeats = 100;

/// The protocol: in mounting 0 sweep_z, sweep_y, sweep_x, accel; then the further mountings' positions
/// (designed, or a mounting_sweep_y and a mounting_sweep_x per mounting); then (optionally) eval, in
/// mounting 0.
Plan default_plan(const PlanOptions& options = {});

/// Number of positions of `plan` that are not in the evaluation phase.
int calibration_position_count(const Plan& plan);

}  // namespace compasscal
