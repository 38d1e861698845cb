// Calibrating by hand, without a platform: a log of the paper's compass turned through 300 orientations plus
// the six static poses on a level surface, simulated, calibrated by `ellipsoid-ml` with the alignment to the
// accelerometer (the default with accelerometer columns), and evaluated against the truth on the platform
// protocol's eval positions. Exits 1 when the method refuses or its heading error is far from the floor.
#include <compasscal/calibration/methods.hpp>
#include <compasscal/core/model.hpp>
#include <compasscal/evaluation/evaluation.hpp>
#include <compasscal/sim/handheld.hpp>
#include <compasscal/sim/plan.hpp>
#include <compasscal/sim/simulator.hpp>

#include <cstdio>
#include <string>

int main() {
  using namespace compasscal;
  const Compass truth = paper_compass();
  HandheldOptions log;  // 300 free orientations, one reading each; the six poses, 20 readings each
  log.seed = 1;
  const Session session = simulate_handheld(truth, log).session;

  std::string error;
  const auto calibrator = make_calibrator("ellipsoid-ml", MethodOptions{}, &error);
  if (!calibrator) return std::fprintf(stderr, "%s\n", error.c_str()), 1;
  const CalibrationResult result = calibrator->calibrate(session);
  if (!result.ok()) return std::fprintf(stderr, "refused: %s\n", result.message.c_str()), 1;
  std::printf("%s\n", result.message.c_str());

  // Heading on the platform's eval positions (one mounting, 5 readings each), against the truth.
  const PlanOptions protocol = one_mounting_protocol();
  const Session eval = simulate(truth, default_plan(protocol), {protocol.repeats, /*seed=*/2});
  EvaluationOptions against_truth;
  against_truth.truth = &truth;
  const Evaluation ev = evaluate(result.compass, eval, against_truth);
  const double rms = ev.heading.back().rms, floor_rms = ev.noise_floor->rms;
  std::printf("ellipsoid-ml: heading error rms %.4f deg, noise floor %.4f deg (%.2f x)\n", rms, floor_rms,
              rms / floor_rms);
  // The aligned fit with the poses reaches 1.04-1.10 x the floor (docs/validation.md); without the alignment
  // it is tens of times the floor.
  constexpr double kMaxRatioToFloor = 1.5;
  return rms / floor_rms < kMaxRatioToFloor ? 0 : 1;
}
