// The batch heading API (core/batch.hpp): kExact is solve_heading to the bit, kFast agrees to a named
// tolerance, fast_atan2 agrees with std::atan2 across the quadrants, the axes and the octant boundaries. The
// magnetometer's lag compensated (core/lag.hpp): readings taken at t + lag, interpolated, in a stream.

#include "compasscal/core/batch.hpp"
#include "compasscal/core/heading.hpp"
#include "compasscal/core/lag.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

namespace compasscal {
namespace {

constexpr double kFastAtan2Tol = 9e-16;     // rad, absolute: two units in the last place of pi
constexpr double kFastAngleTolDeg = 1e-12;  // deg, the fast path against the exact one

/// Readings of the paper's compass over the default plan, plus raw readings at random attitudes.
struct Readings {
  std::vector<Vec3> mag, acc;
};
Readings readings() {
  Readings r;
  const Session s = simulate(paper_compass(), default_plan(), {2, 11});
  for (const Reading& rd : s.readings) {
    r.mag.push_back(rd.mag);
    r.acc.push_back(rd.acc);
  }
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-4000.0, 4000.0);
  for (int i = 0; i < 2000; ++i) {
    r.mag.emplace_back(u(rng), u(rng), u(rng));
    r.acc.emplace_back(u(rng) / 4, u(rng) / 4, u(rng) / 4);
  }
  return r;
}

double angle_diff_deg(double a, double b) {
  return std::fabs(wrap_deg_180(a - b));
}

TEST(Batch, ExactIsSolveHeadingToTheBitAtEveryStage) {
  const Compass cal = paper_compass();
  const Readings r = readings();
  std::vector<HeadingSolution> out(r.mag.size());
  for (MagStage stage : kAllMagStages) {
    SCOPED_TRACE(to_string(stage));
    apply(cal, r.mag, r.acc, out, stage);
    const HeadingBatch level(cal, stage);
    for (std::size_t i = 0; i < out.size(); ++i) {
      const HeadingSolution e = solve_heading(cal, r.mag[i], r.acc[i], stage);
      ASSERT_EQ(out[i].heading_deg, e.heading_deg) << i;
      ASSERT_EQ(out[i].pitch_deg, e.pitch_deg) << i;
      ASSERT_EQ(out[i].roll_deg, e.roll_deg) << i;
      const HeadingSolution l = level.solve_level(r.mag[i]);
      ASSERT_EQ(l.heading_deg, solve_heading_level(cal, r.mag[i], stage).heading_deg) << i;
    }
  }
}

TEST(Batch, FastAgreesWithExactAndKeepsTheRanges) {
  const Compass cal = paper_compass();
  const Readings r = readings();
  std::vector<HeadingSolution> exact(r.mag.size()), fast(r.mag.size());
  for (MagStage stage : kAllMagStages) {
    SCOPED_TRACE(to_string(stage));
    HeadingBatch(cal, stage, BatchArithmetic::kExact).solve(r.mag, r.acc, exact);
    HeadingBatch(cal, stage, BatchArithmetic::kFast).solve(r.mag, r.acc, fast);
    for (std::size_t i = 0; i < exact.size(); ++i) {
      ASSERT_LE(angle_diff_deg(fast[i].heading_deg, exact[i].heading_deg), kFastAngleTolDeg) << i;
      ASSERT_LE(std::fabs(fast[i].pitch_deg - exact[i].pitch_deg), kFastAngleTolDeg) << i;
      ASSERT_LE(angle_diff_deg(fast[i].roll_deg, exact[i].roll_deg), kFastAngleTolDeg) << i;
      ASSERT_GE(fast[i].heading_deg, 0.0);
      ASSERT_LT(fast[i].heading_deg, 360.0);
    }
  }
}

TEST(Batch, FastAtan2MatchesStdAtan2) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n;
  std::uniform_real_distribution<double> e(-30.0, 30.0);
  double worst = 0.0;
  for (int i = 0; i < 200000; ++i) {
    const double y = n(rng) * std::pow(10.0, e(rng) / 10), x = n(rng) * std::pow(10.0, e(rng) / 10);
    worst = std::max(worst, std::fabs(fast_atan2(y, x) - std::atan2(y, x)));
  }
  EXPECT_LE(worst, kFastAtan2Tol);
  // The axes, the diagonals and each eighth of the reduction, in the four quadrants.
  for (double sy : {1.0, -1.0})
    for (double sx : {1.0, -1.0})
      for (int k = 0; k <= 16; ++k) {
        const double t = k / 16.0;
        for (double d : {-1e-9, 0.0, 1e-9}) {
          const double y = sy * (t + d), x = sx * 1.0;
          EXPECT_NEAR(fast_atan2(y, x), std::atan2(y, x), kFastAtan2Tol) << y << " " << x;
          EXPECT_NEAR(fast_atan2(x, y), std::atan2(x, y), kFastAtan2Tol) << x << " " << y;
        }
      }
  for (double y : {0.0, -0.0})
    for (double x : {0.0, -0.0, 1.0, -1.0}) EXPECT_EQ(fast_atan2(y, x), std::atan2(y, x)) << y << " " << x;
  EXPECT_EQ(fast_atan2(1.0, 0.0), std::atan2(1.0, 0.0));
  EXPECT_TRUE(std::isnan(fast_atan2(std::numeric_limits<double>::quiet_NaN(), 1.0)));
}

// A broken precondition stops the program in every build type, saying where and what (COMPASSCAL_ENSURE).
TEST(BatchDeathTest, SpansOfDifferentSizesAbortSayingWhy) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  const HeadingBatch batch(paper_compass());
  const std::vector<Vec3> mag(3, Vec3(1.0, 0.0, 0.0)), acc(2, Vec3(0.0, 0.0, -1.0));
  std::vector<HeadingSolution> out(3);
  EXPECT_DEATH(batch.solve(mag, acc, out),
               "batch.cpp:[0-9]+: precondition failed: mag_raw.size\\(\\) == acc_raw.size\\(\\).*: 3 "
               "magnetometer readings, 2 accelerometer readings, 3 outputs");
  std::vector<HeadingSolution> two(2);
  EXPECT_DEATH(batch.solve_level(mag, two), "precondition failed: .*: 3 readings, 2 outputs");
}

TEST(MagLagShift, TakesEachReadingAtTPlusTheLagInterpolatedAndTheEndsFromTheNearest) {
  // A magnetometer output linear in time, m(t) = (t, 2 t, -t), sampled unevenly: interpolation is exact.
  const std::vector<double> t = {0.0, 0.01, 0.025, 0.03, 0.05, 0.06, 0.08};
  auto m = [](double x) { return Vec3(x, 2 * x, -x); };
  for (double lag : {0.012, -0.012, 0.0}) {
    MagLagShift shift(lag);
    std::vector<Vec3> out;
    Vec3 v;
    for (double x : t) {
      ASSERT_TRUE(shift.push(x, m(x)));
      while (shift.pop(&v)) out.push_back(v);
    }
    shift.finish();
    while (shift.pop(&v)) out.push_back(v);
    ASSERT_EQ(out.size(), t.size());
    std::size_t outside = 0;
    for (std::size_t i = 0; i < t.size(); ++i) {
      const double target = std::clamp(t[i] + lag, t.front(), t.back());
      outside += target != t[i] + lag;
      EXPECT_LT((out[i] - m(target)).norm(), 1e-15) << lag << " " << i;
    }
    EXPECT_EQ(shift.outside(), outside) << lag;
  }
  MagLagShift shift(0.01);
  ASSERT_TRUE(shift.push(1.0, Vec3::Zero()));
  EXPECT_FALSE(shift.push(0.5, Vec3::Zero()));  // time going back
  EXPECT_FALSE(shift.push(std::numeric_limits<double>::quiet_NaN(), Vec3::Zero()));
}

TEST(MagLagShift, ASessionWithTimesIsShiftedOneWithoutIsNot) {
  Session s;
  for (int i = 0; i < 5; ++i) {
    Reading r;
    r.t_s = 0.1 * i;
    r.mag = Vec3(i, 0, 0);
    s.readings.push_back(r);
  }
  s.has_time = true;
  std::size_t outside = 0;
  const Session shifted = shift_magnetometer_by_lag(s, 0.05, &outside);
  EXPECT_NEAR(shifted.readings[1].mag.x(), 1.5, 1e-12);
  EXPECT_EQ(shifted.readings[4].mag.x(), 4.0);  // no reading after: the last one's
  EXPECT_EQ(outside, 1u);
  s.has_time = false;
  EXPECT_EQ(shift_magnetometer_by_lag(s, 0.05).readings[1].mag.x(), 1.0);
}

}  // namespace
}  // namespace compasscal
