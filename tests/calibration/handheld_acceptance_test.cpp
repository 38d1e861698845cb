// The acceptance figures of the hand-held methods: 300 hand-held samples (one reading each, the
// compass's own noise) plus the six poses (20 readings each) on the built-in compasses, each calibration
// evaluated against the truth on the platform protocol's evaluation positions (level and +-60 deg), its RMS
// heading error against the noise floor (the true calibration on the same readings), as the joint acceptance
// test does. Also: without poses, a surface 0.2 deg out of level with and without placing each pose twice, 3
// % of samples disturbed by 20 % of the field, and partial coverage with auto. Prints the figures
// docs/validation.md quotes.

#include "compasscal/calibration/methods.hpp"
#include "compasscal/evaluation/evaluation.hpp"
#include "compasscal/sim/handheld.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"

#include "support/handheld.hpp"
#include "support/methods.hpp"
#include "support/tolerance.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <map>
#include <random>
#include <string>
#include <vector>

namespace compasscal {
namespace {

constexpr int kSeeds = 20;

// The targets of the method (docs/method-handheld.md).
constexpr double kAlignedTargetRatio = 1.5;              ///< aligned fit's RMS / floor, at level and at +-60
constexpr double kDisturbedOffsetTarget = 2.0;           ///< offset error with 3 % disturbed / undisturbed
constexpr double kHonestZLow = 0.5, kHonestZHigh = 2.0;  ///< RMS of (estimate - truth) / standard error

/// What each figure measured (RMS / floor pooled over the 20 seeds, offset errors in LSB RMS), per compass,
/// as printed by this test on 2026-12-21 (docs/validation.md, "Hand-held methods", quotes them as measured
/// at an earlier commit).
struct Measured {
  double ell_level, ell_tilt;                ///< ellipsoid, not aligned (the rotation it cannot see)
  double aligned_level, aligned_tilt;        ///< ellipsoid-ml --align accel with the six poses
  double no_poses_level, no_poses_tilt;      ///< aligned, no poses (heading relative to the accelerometer)
  double tilt_once_level, tilt_twice_level;  ///< poses on a surface 0.2 deg out of level, once / twice
  double clean_offset, disturbed_offset;     ///< offset error undisturbed / 3 % disturbed by 20 %
  double sphere90_offset, auto90_offset;     ///< offset error, coverage 90 deg, no poses
  double z_rms;                              ///< aligned fit: RMS of (estimate - truth) / std over b and I
};
const std::map<std::string, Measured> kMeasured = {
    {"paper", {32.28, 14.50, 1.05, 1.08, 43.21, 16.78, 3.31, 1.03, 0.304, 0.399, 10.594, 0.670, 0.91}},
    {"high-dip", {24.76, 18.50, 1.06, 1.07, 7.57, 11.74, 3.07, 1.03, 0.214, 0.404, 9.049, 1.365, 0.74}},
    {"rough", {121.42, 17.75, 1.12, 1.10, 48.49, 29.08, 3.50, 1.08, 0.177, 0.213, 10.875, 0.225, 1.01}}};
/// How far a pooled figure may move from its measured value with the code unchanged: its scatter between
/// batches of 20 seeds (seeds 1-20 against 21-40, measured 2026-12-21): the ratios near 1 moved by at most
/// 3 %, the unaligned, no-pose and tilted-surface ratios by 8 %, the offset errors by 33 % (rough's sphere at
/// 90 deg, high-dip's undisturbed), the z RMS by 28 % (high-dip 0.74 against 0.95). About three times the
/// largest move for the ratios, 1.5 x for the offsets and z.
constexpr double kRatioNearOneScatter = 1.1;
constexpr double kRatioScatter = 1.2;
constexpr double kOffsetScatter = 1.5;
constexpr double kZScatter = 1.5;

CalibrationResult run(const std::string& method, const Session& s, const std::string& align = "default") {
  return test::run_method(method, s, align);
}

/// Sums of squares over seeds: heading error against the truth and the noise floor's, at level and at +-60;
/// the largest level error; the offset error.
struct Tally {
  std::string what;  ///< the scenario, named in each message
  double level_sq = 0, level_floor_sq = 0, tilt_sq = 0, tilt_floor_sq = 0, level_max = 0, offset_sq = 0;
  int level_n = 0, tilt_n = 0, n = 0;
  void add(const CalibrationResult& r, const Session& eval, const Compass& truth) {
    ASSERT_TRUE(r.ok()) << what << ": " << r.message;
    const Evaluation ev = evaluate(r.compass, eval, {&truth, true});
    for (const EvaluatedPosition& p : ev.positions) {
      const double e = p.heading_error_deg[int(MagStage::kAll)], f = p.true_cal_heading_error_deg;
      if (p.nominal_pitch_deg == 0.0 && p.nominal_roll_deg == 0.0) {
        level_sq += e * e, level_floor_sq += f * f, ++level_n;
        level_max = std::max(level_max, std::abs(e));
      } else if (std::abs(p.nominal_pitch_deg) == 60.0) {
        tilt_sq += e * e, tilt_floor_sq += f * f, ++tilt_n;
      }
    }
    offset_sq += (r.compass.mag.bias_lsb - truth.mag.bias_lsb).squaredNorm();
    ++n;
  }
  double level_ratio() const { return std::sqrt(level_sq / level_floor_sq); }
  double tilt_ratio() const { return std::sqrt(tilt_sq / tilt_floor_sq); }
  double level_rms() const { return std::sqrt(level_sq / level_n); }
  double offset_rms() const { return std::sqrt(offset_sq / n); }
  double max_level() const { return level_max; }
};

void print(const char* compass, const Tally& t) {
  std::printf(
      "[handheld %s] %-44s RMS/floor level %6.2f, +-60 %6.2f; max level %.3f deg; offset err %.3f LSB\n",
      compass, t.what.c_str(), t.level_ratio(), t.tilt_ratio(), t.max_level(), t.offset_rms());
}

class HandheldAcceptance : public ::testing::TestWithParam<std::string> {};

TEST_P(HandheldAcceptance, ThreeHundredSamplesAndSixPoses) {
  const std::string name = GetParam();
  SCOPED_TRACE("compass " + name);
  const Compass truth = *builtin_compass(name);
  Tally ell{"ellipsoid (no alignment)"}, ell_ml{"ellipsoid-ml (no alignment)"},
      aligned{"ellipsoid-ml --align accel, six poses"}, no_poses{"ellipsoid-ml --align accel, no poses"},
      tilt_once{"  surface 0.2 deg, poses once"}, tilt_twice{"  surface 0.2 deg, poses twice"},
      clean{"  undisturbed"}, disturbed{"  3 % disturbed by 20 % of the field"},
      sphere90{"coverage 90 deg: sphere"}, auto90{"coverage 90 deg: auto"};
  // The covariance's honesty: (estimate - truth) / standard error of b and I for the aligned fit.
  double z_sq = 0.0;
  int z_n = 0;
  for (int seed = 1; seed <= kSeeds; ++seed) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    const Session eval = simulate(truth, default_plan(), {5, std::uint64_t(100 + seed)});
    HandheldOptions ho;
    ho.seed = std::uint64_t(seed);
    const Session s = simulate_handheld(truth, ho).session;
    ell.add(run("ellipsoid", s, "none"), eval, truth);
    ell_ml.add(run("ellipsoid-ml", s, "none"), eval, truth);
    const CalibrationResult a = run("ellipsoid-ml", s, "accel");
    aligned.add(a, eval, truth);
    clean.add(a, eval, truth);
    for (int i = 0; i < 3; ++i) {
      const double z =
          (a.compass.mag.bias_lsb[i] - truth.mag.bias_lsb[i]) / a.parameters.std_dev(kParamMagB + i);
      z_sq += z * z, ++z_n;
    }
    const double zi =
        (a.compass.field.inclination_deg - truth.field.inclination_deg) / a.parameters.std_dev(kParamI);
    z_sq += zi * zi, ++z_n;
    HandheldOptions np = ho;
    np.pose_readings = 0;
    no_poses.add(run("ellipsoid-ml", simulate_handheld(truth, np).session, "accel"), eval, truth);
    HandheldOptions t = ho;
    t.surface_tilt_deg = 0.2;
    tilt_once.add(run("ellipsoid-ml", simulate_handheld(truth, t).session, "accel"), eval, truth);
    t.pose_twice = true;
    tilt_twice.add(run("ellipsoid-ml", simulate_handheld(truth, t).session, "accel"), eval, truth);
    HandheldOptions d = ho;
    d.disturbed_fraction = 0.03;
    d.disturbance = 0.2;
    disturbed.add(run("ellipsoid-ml", simulate_handheld(truth, d).session, "accel"), eval, truth);
    HandheldOptions c = ho;
    c.coverage_deg = 90.0;
    c.pose_readings = 0;
    const Session partial = simulate_handheld(truth, c).session;
    sphere90.add(run("sphere", partial, "none"), eval, truth);
    auto90.add(run("auto", partial, "default"), eval, truth);
  }
  const char* n = name.c_str();
  for (const Tally* t :
       {&ell, &ell_ml, &aligned, &no_poses, &tilt_once, &tilt_twice, &disturbed, &sphere90, &auto90})
    print(n, *t);
  const double z_rms = std::sqrt(z_sq / z_n);
  std::printf("[handheld %s] aligned fit: RMS of (estimate - truth) / standard error over b and I: %.2f\n", n,
              z_rms);
  EXPECT_GT(z_rms, kHonestZLow);
  EXPECT_LT(z_rms, kHonestZHigh);
  // The targets.
  EXPECT_LE(aligned.level_ratio(), kAlignedTargetRatio);
  EXPECT_LE(aligned.tilt_ratio(), kAlignedTargetRatio);
  constexpr double kOffsetFloorLsb = 1e-3;  // below the quantisation: an undisturbed offset error of 0
  EXPECT_LE(disturbed.offset_rms(), kDisturbedOffsetTarget * std::max(clean.offset_rms(), kOffsetFloorLsb));
  EXPECT_LE(auto90.offset_rms(), sphere90.offset_rms());
  EXPECT_LE(tilt_twice.level_ratio(), tilt_once.level_ratio());
  // What is measured, held so that a drift either way shows.
  const Measured& m = kMeasured.at(name);
  using test::within_factor;
  EXPECT_TRUE(within_factor(z_rms, m.z_rms, kZScatter)) << "z RMS";
  EXPECT_TRUE(within_factor(ell.level_ratio(), m.ell_level, kRatioScatter)) << "ellipsoid, level";
  EXPECT_TRUE(within_factor(ell.tilt_ratio(), m.ell_tilt, kRatioScatter)) << "ellipsoid, +-60";
  EXPECT_TRUE(within_factor(aligned.level_ratio(), m.aligned_level, kRatioNearOneScatter))
      << "aligned, level";
  EXPECT_TRUE(within_factor(aligned.tilt_ratio(), m.aligned_tilt, kRatioNearOneScatter)) << "aligned, +-60";
  EXPECT_TRUE(within_factor(no_poses.level_ratio(), m.no_poses_level, kRatioScatter)) << "no poses, level";
  EXPECT_TRUE(within_factor(no_poses.tilt_ratio(), m.no_poses_tilt, kRatioScatter)) << "no poses, +-60";
  EXPECT_TRUE(within_factor(tilt_once.level_ratio(), m.tilt_once_level, kRatioScatter)) << "tilted, once";
  EXPECT_TRUE(within_factor(tilt_twice.level_ratio(), m.tilt_twice_level, kRatioNearOneScatter))
      << "tilted, twice";
  EXPECT_TRUE(within_factor(clean.offset_rms(), m.clean_offset, kOffsetScatter)) << "offset, undisturbed";
  EXPECT_TRUE(within_factor(disturbed.offset_rms(), m.disturbed_offset, kOffsetScatter))
      << "offset, disturbed";
  EXPECT_TRUE(within_factor(sphere90.offset_rms(), m.sphere90_offset, kOffsetScatter)) << "offset, sphere 90";
  EXPECT_TRUE(within_factor(auto90.offset_rms(), m.auto90_offset, kOffsetScatter)) << "offset, auto 90";
}

/// A compass it has never seen: the paper's noise and field strength, every error drawn afresh per seed (axes
/// off by 1.5 deg per angle, sensitivities by 5 %, hard iron up to 600 LSB, the accelerometer rotated by 1
/// deg and scaled by 2 %, D uniform, I in [10, 75] deg).
Compass random_compass(std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Compass c = *builtin_compass("paper");
  c.name = "random";
  auto small_rotation = [&](double deg) {
    return Mat3(Rz(deg2rad(deg * g(rng))) * Ry(deg2rad(deg * g(rng))) * Rx(deg2rad(deg * g(rng))));
  };
  for (int i = 0; i < 3; ++i) {
    c.mag.axes.row(i) = (small_rotation(1.5) * Vec3::Unit(i)).transpose();
    c.mag.sensitivity_lsb_per_unit[i] = 3200.0 * (1.0 + 0.05 * g(rng));
    c.mag.bias_lsb[i] = 600.0 * u(rng);
  }
  c.acc.matrix = (Vec3::Ones() + 0.02 * Vec3(g(rng), g(rng), g(rng))).asDiagonal() *
                 small_rotation(1.0).transpose() * 1e-3;
  c.acc.offset_g = 0.02 * Vec3(u(rng), u(rng), u(rng));
  c.field.declination_deg = 180.0 * u(rng);
  c.field.inclination_deg = 42.5 + 32.5 * u(rng);
  return c;
}

TEST(HandheldAcceptanceUnseen, RandomCompasses) {
  Tally aligned{"ellipsoid-ml --align accel, six poses"};
  for (int seed = 1; seed <= kSeeds; ++seed) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    const Compass truth = random_compass(std::uint64_t(1000 + seed));
    const Session eval = simulate(truth, default_plan(), {5, std::uint64_t(100 + seed)});
    HandheldOptions ho;
    ho.seed = std::uint64_t(seed);
    aligned.add(run("ellipsoid-ml", simulate_handheld(truth, ho).session, "accel"), eval, truth);
  }
  print("unseen", aligned);
  EXPECT_LE(aligned.level_ratio(), kAlignedTargetRatio);
  EXPECT_LE(aligned.tilt_ratio(), kAlignedTargetRatio);
  constexpr double kMeasuredLevel = 1.09,
                   kMeasuredTilt = 1.07;  // measured 2026-12-21 (seeds 21-40: 1.06, 1.09)
  EXPECT_TRUE(test::within_factor(aligned.level_ratio(), kMeasuredLevel, kRatioNearOneScatter));
  EXPECT_TRUE(test::within_factor(aligned.tilt_ratio(), kMeasuredTilt, kRatioNearOneScatter));
}

INSTANTIATE_TEST_SUITE_P(Builtin, HandheldAcceptance, ::testing::Values("paper", "high-dip", "rough"),
                         [](const auto& info) {
                           std::string s = info.param;
                           for (char& ch : s)
                             if (ch == '-') ch = '_';
                           return s;
                         });

}  // namespace
}  // namespace compasscal
