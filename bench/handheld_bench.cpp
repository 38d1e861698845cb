// Timings of the hand-held methods: the algebraic ellipsoid on 300 samples
// (target <= 50 us) and ellipsoid-ml with the alignment to the accelerometer on 50, 500 and 5000 free samples
// plus the six poses of 20 readings (target <= 5 ms), and without the alignment, on the paper's compass.

#include "calibration/handheld_checks.hpp"
#include "compasscal/calibration/handheld.hpp"
#include "compasscal/sim/handheld.hpp"

#include <benchmark/benchmark.h>

#include <stdexcept>
#include <string>
#include <vector>

namespace compasscal {
namespace {

Session handheld_session(int samples) {
  HandheldOptions o;
  o.samples = samples;
  return simulate_handheld(paper_compass(), o).session;
}

/// One triad's readings of a hand-held session of `samples` free orientations without poses.
std::vector<Vec3> free_readings(int samples, Vec3 Reading::*triad) {
  HandheldOptions o;
  o.samples = samples;
  o.pose_readings = 0;
  std::vector<Vec3> out;
  for (const Reading& r : simulate_handheld(paper_compass(), o).session.readings) out.push_back(r.*triad);
  return out;
}

void BM_EllipsoidAlgebraic(benchmark::State& state) {
  const std::vector<Vec3> m = free_readings(int(state.range(0)), &Reading::mag);
  for (auto _ : state) {
    Vec3 b;
    Mat3 Q;
    if (!fit_ellipsoid(m, &b, &Q)) throw std::runtime_error("bench: the ellipsoid fit failed");
    benchmark::DoNotOptimize(Q.data());
  }
}
BENCHMARK(BM_EllipsoidAlgebraic)->Arg(300)->Unit(benchmark::kMicrosecond);

/// K1's coverage of 5000 directions (the nearest of the 80 cells of each).
void BM_DirectionCoverage(benchmark::State& state) {
  const std::vector<Vec3> d = free_readings(int(state.range(0)), &Reading::acc);
  for (auto _ : state) {
    const DirectionCoverage c = direction_coverage(d, DirectionKind::kDown);
    benchmark::DoNotOptimize(c.cells_hit);
  }
}
BENCHMARK(BM_DirectionCoverage)->Arg(5000)->Unit(benchmark::kMicrosecond);

/// The whole calibration (checks, poses, sphere, algebraic start, alignment, ML, covariance), with the
/// alignment to the accelerometer (align "accel") or without it ("none").
void ellipsoid_ml(benchmark::State& state, const std::string& align) {
  const Session s = handheld_session(int(state.range(0)));
  HandheldCalibrationOptions o;
  o.model = HandheldModel::kEllipsoidMl;
  o.align = handheld_align_from_string(align).value();
  const HandheldCalibrator c(o);
  for (auto _ : state) {
    const CalibrationResult r = c.calibrate(s);
    if (!r.ok()) throw std::runtime_error("bench: " + r.message);
    benchmark::DoNotOptimize(r.compass.mag.bias_lsb.data());
  }
  state.counters["readings"] = double(s.readings.size());
}
void BM_EllipsoidMlAligned(benchmark::State& state) {
  ellipsoid_ml(state, "accel");
}
void BM_EllipsoidMlUnaligned(benchmark::State& state) {
  ellipsoid_ml(state, "none");
}
BENCHMARK(BM_EllipsoidMlAligned)->Arg(50)->Arg(500)->Arg(5000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_EllipsoidMlUnaligned)->Arg(50)->Arg(500)->Arg(5000)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace compasscal
