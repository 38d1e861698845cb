#include "compasscal/core/heading.hpp"
#include "compasscal/sim/simulator.hpp"

#include "support/tolerance.hpp"
#include "support/validation.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <random>

namespace compasscal {
namespace {

constexpr double kAngleTolDeg = 1e-9;

Compass noise_free(Compass c) {
  c.mag.noise_lsb = c.mag.resolution_lsb = c.mag.saturation_lsb = 0.0;
  c.acc.noise_lsb = c.acc.resolution_lsb = c.acc.saturation_lsb = 0.0;
  c.platform = PlatformModel{};
  return c;
}

Plan random_attitudes(int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> yaw(0.0, 360.0), pitch(-89.9, 89.9), roll(-180.0, 180.0);
  Plan p;
  for (int i = 0; i < n; ++i) p.positions.push_back({i + 1, "random", Vec3(roll(rng), pitch(rng), yaw(rng))});
  // Edge cases: heading wrap at 0/360, pitch at the limits, roll at +-180.
  const Vec3 edges[] = {{0, 0, 0},          {0, 0, 359.999999}, {0, 0, 2.7},   {0, 0, 2.699999},
                        {180, 0, 10},       {-180, 0, 10},      {0, 89.9, 45}, {0, -89.9, 45},
                        {179.9, 89.9, 300}, {-179.9, -89.9, 1}};
  for (const Vec3& e : edges) p.positions.push_back({int(p.positions.size()) + 1, "edge", e});
  return p;
}

void expect_matches_reference(const Compass& truth, const Session& s) {
  for (const Reading& r : s.readings) {
    const HeadingSolution h = solve_heading(truth, r.mag, r.acc);
    const double ref_heading = wrap_deg_360(r.enc_deg.z() - truth.field.declination_deg);
    ASSERT_NEAR(wrap_deg_180(h.heading_deg - ref_heading), 0.0, kAngleTolDeg)
        << "at " << r.enc_deg.transpose();
    ASSERT_NEAR(h.pitch_deg, r.enc_deg.y(), kAngleTolDeg) << "at " << r.enc_deg.transpose();
    ASSERT_NEAR(wrap_deg_180(h.roll_deg - r.enc_deg.x()), 0.0, kAngleTolDeg)
        << "at " << r.enc_deg.transpose();
    ASSERT_GE(h.heading_deg, 0.0);
    ASSERT_LT(h.heading_deg, 360.0);
  }
}

TEST(Heading, SimulateThenApplyWithTruthGivesTheReferenceAtRandomAttitudes) {
  const Compass truth = noise_free(paper_compass());
  expect_matches_reference(truth, simulate(truth, random_attitudes(5000, 11), {1, 1}));
}

TEST(Heading, HoldsAtHighInclinationAndLargeDeclination) {
  Compass truth = noise_free(paper_compass());
  truth.field.declination_deg = -123.4;
  truth.field.inclination_deg = 78.0;
  truth.field.magnitude = 0.37;
  expect_matches_reference(truth, simulate(truth, random_attitudes(2000, 12), {1, 2}));
}

TEST(Heading, TiltFromSpecificForceSigns) {
  // Level: -1 g on z. Nose up 30 deg: +sin30 g on x. Right wing down 20 deg: specific force on -y... check by
  // the model: f_b = R_l_b^T (0,0,-1).
  const Tilt level = tilt_from_specific_force(Vec3(0, 0, -1));
  EXPECT_DOUBLE_EQ(level.pitch_rad, 0.0);
  EXPECT_DOUBLE_EQ(level.roll_rad, 0.0);
  const Vec3 f = R_l_b_from_euler(0.0, deg2rad(30.0), deg2rad(20.0)).transpose() * Vec3(0, 0, -1);
  EXPECT_NEAR(f.x(), 0.5, 1e-15);
  const Tilt t = tilt_from_specific_force(f);
  EXPECT_NEAR(rad2deg(t.pitch_rad), 30.0, 1e-12);
  EXPECT_NEAR(rad2deg(t.roll_rad), 20.0, 1e-12);
}

/// Maximum heading error of the paper's compass, noise-free and level, turned through 360 deg in 1 deg steps,
/// with the magnetometer corrected up to `stage` and the accelerometer with its true parameters.
double paper_level_max_error(MagStage stage) {
  const Compass truth = noise_free(paper_compass());
  Plan p;
  for (int k = 0; k < 360; ++k) p.positions.push_back({k + 1, "level", Vec3(0, 0, double(k))});
  const Session s = simulate(truth, p, {1, 3});
  double worst = 0.0;
  for (const Reading& r : s.readings) {
    const double e = wrap_deg_180(solve_heading(truth, r.mag, r.acc, stage).heading_deg -
                                  (r.enc_deg.z() - truth.field.declination_deg));
    worst = std::max(worst, std::abs(e));
  }
  return worst;
}

TEST(Heading, PaperCompassRawLevelErrorIsAbout17Point7Degrees) {
  // docs/paper-figures.md: about 17.7 deg uncorrected, 2.4 deg with only the bias removed, 2.0 deg with bias
  // and scale, 0 with all three (the shape of Fig. 5).
  std::printf(
      "paper compass, noise-free, level, 360 x 1 deg: max heading error raw %.2f, bias %.2f, bias_scale "
      "%.2f, "
      "all %.2g deg\n",
      paper_level_max_error(MagStage::kRaw), paper_level_max_error(MagStage::kBias),
      paper_level_max_error(MagStage::kBiasScale), paper_level_max_error(MagStage::kAll));
  test::validation_figure("paper.level_noise_free.raw", paper_level_max_error(MagStage::kRaw), 2);
  test::validation_figure("paper.level_noise_free.bias", paper_level_max_error(MagStage::kBias), 2);
  test::validation_figure("paper.level_noise_free.bias_scale", paper_level_max_error(MagStage::kBiasScale),
                          2);
  std::printf("VALIDATION paper.level_noise_free.all %.0e\n", paper_level_max_error(MagStage::kAll));
  // The paper's figures, as read off its Fig. 5 (docs/paper-figures.md), to the precision of that reading.
  constexpr double kPaperRaw = 17.7, kPaperBias = 2.4, kPaperBiasScale = 2.0;
  constexpr double kReadingRaw = 0.15, kReadingStage = 0.1;
  EXPECT_NEAR(paper_level_max_error(MagStage::kRaw), kPaperRaw, kReadingRaw);
  EXPECT_NEAR(paper_level_max_error(MagStage::kBias), kPaperBias, kReadingStage);
  EXPECT_NEAR(paper_level_max_error(MagStage::kBiasScale), kPaperBiasScale, kReadingStage);
  // What it measures (noise-free: no seed scatter), to half a unit of the printed second decimal.
  constexpr double kMeasuredRaw = 17.76, kMeasuredBias = 2.39, kMeasuredBiasScale = 2.03;
  constexpr double kHalfPrintedDigit = 0.005;
  EXPECT_TRUE(test::within_of(paper_level_max_error(MagStage::kRaw), kMeasuredRaw, kHalfPrintedDigit));
  EXPECT_TRUE(test::within_of(paper_level_max_error(MagStage::kBias), kMeasuredBias, kHalfPrintedDigit));
  EXPECT_TRUE(
      test::within_of(paper_level_max_error(MagStage::kBiasScale), kMeasuredBiasScale, kHalfPrintedDigit));
  constexpr double kRoundingOnly = 1e-9;  // deg: measured 6e-14, the truth's own correction
  EXPECT_LT(paper_level_max_error(MagStage::kAll), kRoundingOnly);
}

}  // namespace
}  // namespace compasscal
