// Timings of the main job on the paper's compass: simulating a session, calibrating it by error separation,
// evaluating the calibration, one heading solution, and the whole demo-like pipeline.

#include "compasscal/calibration/error_separation.hpp"
#include "compasscal/calibration/joint.hpp"
#include "compasscal/core/heading.hpp"
#include "compasscal/evaluation/evaluation.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"

#include <benchmark/benchmark.h>

#include <cstdint>
#include <stdexcept>

namespace compasscal {
namespace {

const Compass& truth() {
  static const Compass c = paper_compass();
  return c;
}

/// The one-mounting protocol (42 calibration positions, read 5 times), the figures' reference since stop 5.
const Plan& plan() {
  static const Plan p = default_plan(one_mounting_protocol());
  return p;
}

const Session& session() {
  static const Session s = simulate(truth(), plan(), {5, 1});
  return s;
}

const CalibrationResult& calibration() {
  static const CalibrationResult r = [] {
    CalibrationResult c = ErrorSeparationCalibrator().calibrate(session());
    if (!c.ok()) throw std::runtime_error("bench: calibration failed: " + c.message);
    return c;
  }();
  return r;
}

void BM_Simulate(benchmark::State& state) {
  std::uint64_t seed = 1;
  for (auto _ : state) {
    Session s = simulate(truth(), plan(), {5, seed++});
    benchmark::DoNotOptimize(s.readings.data());
  }
  state.counters["readings"] = double(session().readings.size());
  state.SetItemsProcessed(state.iterations() * std::int64_t(session().readings.size()));
}
BENCHMARK(BM_Simulate)->Unit(benchmark::kMillisecond);

/// The joint method on the one-mounting protocol (42 positions, 5 repeats) and on the default protocol (three
/// mountings, 90 positions, 20 repeats).
void BM_Joint(benchmark::State& state) {
  const PlanOptions po = state.range(0) == 1 ? PlanOptions{} : one_mounting_protocol();
  const Session s = simulate(truth(), default_plan(po), {po.repeats, 1});
  const JointCalibrator cal;
  for (auto _ : state) {
    CalibrationResult r = cal.calibrate(s);
    if (!r.ok()) state.SkipWithError(r.message.c_str());
    benchmark::DoNotOptimize(r.compass.mag.bias_lsb.data());
  }
}
BENCHMARK(BM_Joint)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

void BM_ErrorSeparation(benchmark::State& state) {
  const Session& s = session();
  const ErrorSeparationCalibrator cal;
  for (auto _ : state) {
    CalibrationResult r = cal.calibrate(s);
    if (!r.ok()) state.SkipWithError(r.message.c_str());
    benchmark::DoNotOptimize(r.compass.mag.bias_lsb.data());
  }
}
BENCHMARK(BM_ErrorSeparation)->Unit(benchmark::kMillisecond);

void BM_Evaluate(benchmark::State& state) {
  const Compass& c = calibration().compass;
  const Session& s = session();
  for (auto _ : state) {
    Evaluation ev = evaluate(c, s, {&truth(), true});
    benchmark::DoNotOptimize(ev.heading.data());
  }
}
BENCHMARK(BM_Evaluate)->Unit(benchmark::kMillisecond);

void BM_Heading(benchmark::State& state) {
  const Compass& c = calibration().compass;
  const Reading& r = session().readings.back();
  Vec3 mag = r.mag, acc = r.acc;
  for (auto _ : state) {
    benchmark::DoNotOptimize(mag.data());
    benchmark::DoNotOptimize(acc.data());
    HeadingSolution h = solve_heading(c, mag, acc);
    benchmark::DoNotOptimize(h);
  }
}
BENCHMARK(BM_Heading);

void BM_DemoPipeline(benchmark::State& state) {
  std::uint64_t seed = 1;
  for (auto _ : state) {
    const Session s = simulate(truth(), plan(), {5, seed++});
    const CalibrationResult r = ErrorSeparationCalibrator().calibrate(s);
    if (!r.ok()) {
      state.SkipWithError(r.message.c_str());
      break;
    }
    Evaluation ev = evaluate(r.compass, s, {&truth(), true});
    benchmark::DoNotOptimize(ev.heading.data());
  }
}
BENCHMARK(BM_DemoPipeline)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace compasscal
