// A long hand-held log held in bounded memory (calibration/log_thinning.hpp, docs/method-handheld.md HH15):
// a short log is held whole; a long one is held within its limit, keeps its poses, its static segments and
// its clipped readings, and calibrates as the whole log does within the standard errors.

#include "compasscal/calibration/log_thinning.hpp"
#include "calibration/handheld_checks.hpp"
#include "compasscal/sim/handheld.hpp"

#include "support/methods.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace compasscal {
namespace {

/// A log of free orientations with rests between turns, the six poses at its end.
Session long_log(int samples, std::uint64_t seed, const Compass& truth = paper_compass()) {
  HandheldOptions o;
  o.samples = samples;
  o.rest_readings = 15;
  o.turn_readings = 15;
  o.motion_g = 0.02;
  o.seed = seed;
  return simulate_handheld(truth, o).session;
}

Session thinned(const Session& log, std::size_t max_readings, LogThinningSummary* summary = nullptr) {
  LogThinningOptions o;
  o.max_readings = max_readings;
  LogThinner thinner(log, o);
  for (const Reading& r : log.readings) thinner.add(r);
  Session head = log;
  head.readings.clear();
  Session s = thinner.finish(head);
  if (summary) *summary = thinner.summary();
  return s;
}

std::size_t poses_in(const Session& s) {
  return std::size_t(
      std::count_if(s.readings.begin(), s.readings.end(), [](const Reading& r) { return !r.pose.empty(); }));
}

TEST(LogThinning, AShortLogIsHeldWhole) {
  const Session log = long_log(200, 1);
  LogThinningSummary summary;
  const Session s = thinned(log, log.readings.size(), &summary);
  EXPECT_FALSE(summary.thinned());
  ASSERT_EQ(s.readings.size(), log.readings.size());
  for (std::size_t k = 0; k < s.readings.size(); ++k) {
    EXPECT_EQ(s.readings[k].mag, log.readings[k].mag) << k;
    EXPECT_EQ(s.readings[k].t_s, log.readings[k].t_s) << k;
  }
  EXPECT_TRUE(summary.describe({}).empty());
}

TEST(LogThinning, ALongLogIsHeldWithinItsLimitAndCalibratesAsTheWholeLog) {
  const Session log = long_log(1500, 2);  // 45,120 readings
  constexpr std::size_t kLimit = 8192;
  LogThinningSummary summary;
  const Session s = thinned(log, kLimit, &summary);
  ASSERT_TRUE(summary.thinned());
  EXPECT_EQ(summary.log_readings, log.readings.size());
  EXPECT_LE(s.readings.size(), kLimit);
  EXPECT_GT(s.readings.size(), kLimit / 2);
  EXPECT_GT(summary.motion_stride, 1u);
  // In log order, every pose reading held, and static segments the method still finds.
  for (std::size_t k = 1; k < s.readings.size(); ++k) ASSERT_LT(s.readings[k - 1].t_s, s.readings[k].t_s);
  EXPECT_EQ(poses_in(s), poses_in(log));
  EXPECT_GT(static_segments(s).size(), 50u);
  EXPECT_GT(summary.rest_readings, 0u);

  const CalibrationResult whole = test::run_method("auto", log), held = test::run_method("auto", s);
  ASSERT_TRUE(whole.ok()) << whole.message;
  ASSERT_TRUE(held.ok()) << held.message;
  ASSERT_EQ(held.method, whole.method);
  // The held readings' estimate is within its own standard errors of the whole log's (which is nearly
  // exact beside it): 4 sigma on each of T's and b's entries; their standard errors are not smaller than the
  // whole log's (fewer readings: the diagonal's grow; the off-diagonal's are the poses' accelerometer
  // uncertainty, the same in both).
  for (int i = 0; i < kParamMagB + 3; ++i) {
    const double se = std::sqrt(held.parameters.covariance(i, i));
    const double se_whole = std::sqrt(whole.parameters.covariance(i, i));
    EXPECT_LT(std::abs(held.parameters.value[i] - whole.parameters.value[i]), 4.0 * se) << "parameter " << i;
    EXPECT_GT(se, 0.95 * se_whole) << "parameter " << i;
    std::printf("parameter %d: %.2f sigma, standard error %.2f x\n", i,
                std::abs(held.parameters.value[i] - whole.parameters.value[i]) / se, se / se_whole);
  }
}

TEST(LogThinning, ClippedReadingsAreNeverThinnedAway) {
  // A magnetometer that clips: the whole log is refused as saturated, and so is the log thinned to a
  // tenth of its size, because a reading at the largest |raw| so far is always held.
  Compass truth = paper_compass();
  truth.mag.saturation_lsb = 0.93 * truth.mag.distort(truth.field.H_l()).cwiseAbs().maxCoeff();
  const Session log = long_log(1500, 3, truth);
  const CalibrationResult whole = test::run_method("auto", log);
  ASSERT_EQ(whole.status, CalibrationStatus::kSaturated) << whole.message;
  const Session s = thinned(log, 4096);
  ASSERT_LE(s.readings.size(), 4096u);
  const CalibrationResult held = test::run_method("auto", s);
  EXPECT_EQ(held.status, CalibrationStatus::kSaturated) << held.message;
}

TEST(LogThinning, ALogThatIsMostlyRestIsBoundedToo) {
  // Long rests (K6 segments of 200 readings): the segments are thinned within and, past the limit, 1 in
  // a doubling stride of them.
  HandheldOptions o;
  o.samples = 300;
  o.rest_readings = 200;
  o.seed = 4;
  const Session log = simulate_handheld(paper_compass(), o).session;  // 60,120 readings
  LogThinningSummary summary;
  const Session s = thinned(log, 4096, &summary);
  EXPECT_LE(s.readings.size(), 4096u);
  EXPECT_GT(summary.rest_stride, 1u);
  EXPECT_GT(static_segments(s).size(), 20u);
  EXPECT_EQ(poses_in(s), poses_in(log));
}

}  // namespace
}  // namespace compasscal
