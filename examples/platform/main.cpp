// Calibrating on a rotation platform: the paper's compass on the default protocol (three mountings, 90
// calibration positions, 20 readings each), simulated, calibrated by the joint method and evaluated against
// the simulator's truth. Exits 1 when the method refuses or its heading error is far from the noise floor.
#include <compasscal/calibration/methods.hpp>
#include <compasscal/core/model.hpp>
#include <compasscal/evaluation/evaluation.hpp>
#include <compasscal/sim/plan.hpp>
#include <compasscal/sim/simulator.hpp>

#include <cstdio>
#include <string>

int main() {
  using namespace compasscal;
  const Compass truth = paper_compass();
  const PlanOptions protocol;  // the default: mountings 0, z180, x180, 20 readings per position
  const Session session = simulate(truth, default_plan(protocol), {protocol.repeats, /*seed=*/1});

  std::string error;
  const auto calibrator = make_calibrator("joint", MethodOptions{}, &error);
  if (!calibrator) return std::fprintf(stderr, "%s\n", error.c_str()), 1;
  const CalibrationResult result = calibrator->calibrate(session);
  if (!result.ok()) return std::fprintf(stderr, "refused: %s\n", result.message.c_str()), 1;

  EvaluationOptions against_truth;
  against_truth.truth = &truth;
  const Evaluation ev = evaluate(result.compass, session, against_truth);
  const double rms = ev.heading.back().rms, floor_rms = ev.noise_floor->rms;
  std::printf("joint: heading error rms %.4f deg, noise floor %.4f deg (%.2f x), own error max %.4f deg\n",
              rms, floor_rms, rms / floor_rms, ev.calibration_error->max);
  // The joint fit is within a few per cent of the floor on this protocol (docs/validation.md): 1.5 x would
  // be a broken calibration, not noise.
  constexpr double kMaxRatioToFloor = 1.5;
  return rms / floor_rms < kMaxRatioToFloor ? 0 : 1;
}
