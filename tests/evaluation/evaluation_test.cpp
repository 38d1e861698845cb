#include "compasscal/evaluation/evaluation.hpp"
#include "compasscal/calibration/error_separation.hpp"
#include "compasscal/evaluation/calibration_diff.hpp"
#include "compasscal/evaluation/error_budget.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"

#include "support/tolerance.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <map>
#include <string>

namespace compasscal {
namespace {

Compass ideal_compass() {
  Compass c;
  c.mag.sensitivity_lsb_per_unit = Vec3::Constant(3000.0);
  c.acc.matrix = Mat3::Identity() / 1000.0;
  c.field.declination_deg = 2.7;
  c.field.inclination_deg = 44.1;
  return c;
}

/// The deviation card of one stage, by value (the evaluation it comes from is a temporary).
DeviationCard card(const Evaluation& ev, MagStage stage) {
  EXPECT_TRUE(ev.deviation.has_value());
  return ev.deviation ? (*ev.deviation)[int(stage)] : DeviationCard{};
}

TEST(DeviationCard, HardIronOnlyGivesTheOneCycleTerms) {
  Compass c = ideal_compass();
  c.mag.bias_lsb = Vec3(60.0, -40.0, 30.0);  // small against the 2150 LSB horizontal field: a linear regime
  const Session s = simulate(c, default_plan(), {1, 1});
  const DeviationCard raw = card(evaluate(c, s), MagStage::kRaw);
  const double one = std::hypot(raw.B, raw.C);
  EXPECT_GT(one, 1.0);
  EXPECT_LT(std::abs(raw.A), 0.05 * one);
  EXPECT_LT(std::hypot(raw.D, raw.E), 0.05 * one);
  // Removing the bias removes them.
  const DeviationCard bias = card(evaluate(c, s), MagStage::kBias);
  EXPECT_LT(std::hypot(bias.B, bias.C), 1e-9);
}

TEST(DeviationCard, ScaleMismatchOnlyGivesTheTwoCycleSineTerm) {
  Compass c = ideal_compass();
  c.mag.sensitivity_lsb_per_unit = Vec3(3000.0 * 1.04, 3000.0, 3000.0);
  const Session s = simulate(c, default_plan(), {1, 1});
  const DeviationCard raw = card(evaluate(c, s), MagStage::kRaw);
  // delta psi = atan2(sin psi, (1 + e) cos psi) - psi ~ -(e / 2) sin 2 psi: D = -1.15 deg for e = 0.04.
  EXPECT_NEAR(raw.D, -rad2deg(0.02), 0.05);
  EXPECT_LT(std::abs(raw.A) + std::abs(raw.B) + std::abs(raw.C) + std::abs(raw.E), 0.05 * std::abs(raw.D));
}

TEST(Evaluation, PaperCompassStagesFallAsInFig5AndFig6) {
  const Compass truth = paper_compass();
  const Session s = simulate(truth, default_plan(), {5, 1});
  const CalibrationResult r = ErrorSeparationCalibrator().calibrate(s);
  ASSERT_TRUE(r.ok()) << r.message;
  for (const Evaluation& ev : {evaluate(r.compass, s), evaluate(r.compass, s, {&truth, true})}) {
    ASSERT_EQ(ev.attitudes.size(), 9u);
    const AttitudeGroup& level = ev.attitudes.front();
    ASSERT_EQ(level.pitch_deg, 0.0);
    ASSERT_EQ(level.n, 12);
    EXPECT_NEAR(level.heading[int(MagStage::kRaw)].max, 17.7, 0.3);
    EXPECT_NEAR(level.heading[int(MagStage::kBias)].max, 2.4, 0.2);
    EXPECT_NEAR(level.heading[int(MagStage::kBiasScale)].max, 2.0, 0.2);
    EXPECT_LE(level.heading[int(MagStage::kAll)].max, 0.2);
    for (const AttitudeGroup& a : ev.attitudes) EXPECT_LE(a.heading[int(MagStage::kAll)].max, 0.4);
  }
}

TEST(Evaluation, TruthReferenceSeparatesNoiseFromCalibration) {
  const Compass truth = paper_compass();
  const Session s = simulate(truth, default_plan(), {5, 4});
  const Evaluation floor_only = evaluate(truth, s, {&truth, true});
  // A calibration whose only error is 20 LSB of bias on x_m: at level its heading error against the true
  // calibration is one-cycle, of amplitude about 20 / (k_x H cos I) rad, whatever the noise.
  Compass cal = truth;
  cal.mag.bias_lsb.x() += 20.0;
  const Evaluation ev = evaluate(cal, s, {&truth, true});
  const double expected_deg =
      rad2deg(20.0 / (truth.mag.sensitivity_lsb_per_unit.x() * std::cos(deg2rad(44.1))));
  double level_max = 0.0;
  for (const EvaluatedPosition& p : ev.positions)
    if (ev.attitudes[p.attitude].is_level())
      level_max = std::max(level_max, std::abs(p.calibration_heading_error_deg));
  EXPECT_NEAR(level_max, expected_deg, 0.05 * expected_deg);
  // The noise floor depends on the readings and the truth only, not on the calibration evaluated.
  EXPECT_DOUBLE_EQ(ev.noise_floor->rms, floor_only.noise_floor->rms);
  EXPECT_GT(ev.noise_floor->rms, 0.0);
  EXPECT_GT(ev.calibration_error->rms, 0.3 * expected_deg);
}

TEST(Evaluation, AllPositionsOfASessionWithoutAnEvalPhase) {
  // Sweep positions beyond 90 deg of pitch are the same attitudes as pitch < 90 with roll and yaw turned by
  // 180: the platform reference comes from the chain's Euler angles. Pitch +-90 (heading undefined) is left
  // out.
  const Compass truth = paper_compass();
  PlanOptions po;
  po.evaluation = false;
  const Session s = simulate(truth, default_plan(po), {5, 6});
  const CalibrationResult r = ErrorSeparationCalibrator().calibrate(s);
  ASSERT_TRUE(r.ok()) << r.message;
  for (const Compass* ref : {static_cast<const Compass*>(nullptr), &truth}) {
    const Evaluation ev = evaluate(r.compass, s, {ref, true});
    EXPECT_FALSE(ev.used_eval_phase);
    EXPECT_EQ(ev.skipped_near_vertical, 4);  // sweep_y and accel at pitch +90 and -90
    EXPECT_EQ(ev.positions.size(), 42u - 4u);
    EXPECT_LT(ev.heading[int(MagStage::kAll)].max, 0.5);
    EXPECT_LT(ev.pitch.max, 0.2);
    EXPECT_LT(ev.roll.max, 0.5);
  }
}

TEST(ErrorBudget, PredictsTheMeasuredRmsWithinAFactorOf1Point5Over50Seeds) {
  // One seed's measured RMS is itself uncertain (108 positions, errors correlated along a heading sweep):
  // each seed within a factor 2, the pooled figure within the factor 1.5 of the target.
  constexpr double kSeedFactor = 2.0, kTargetFactor = 1.5;
  constexpr double kPlatformStdDeg =
      0.03;  // the paper's platform: axes perpendicular to better than 0.05 deg
  // Measured 2026-12-21: pooled 1.146 (paper) and 1.120 (high-dip), single seeds 0.89-1.55. Pooled over
  // 50 such seeds the figure is known to about 3 %: 1.1 x.
  const std::map<std::string, double> measured_pooled = {{"paper", 1.146}, {"high-dip", 1.120}};
  constexpr double kPooledScatter = 1.1;
  for (const char* name : {"paper", "high-dip"}) {
    SCOPED_TRACE(name);
    const Compass truth = *builtin_compass(name);
    double sum_pred = 0.0, sum_meas = 0.0, lo = 1e9, hi = 0.0;
    for (int seed = 1; seed <= 50; ++seed) {
      const Session s = simulate(truth, default_plan(), {5, std::uint64_t(seed)});
      const CalibrationResult r = ErrorSeparationCalibrator().calibrate(s);
      ASSERT_TRUE(r.ok()) << r.message;
      const Evaluation ev = evaluate(r.compass, s, {&truth, true});
      CalibrationUncertainty u = uncertainty_of(r);
      u.platform_std_deg = kPlatformStdDeg;
      const ErrorBudget b = predict_error_budget(r.compass, u, ev, false);
      const double ratio = b.predicted_rms_deg / b.measured_rms_deg;
      lo = std::min(lo, ratio);
      hi = std::max(hi, ratio);
      sum_pred += b.predicted_rms_deg * b.predicted_rms_deg;
      sum_meas += b.measured_rms_deg * b.measured_rms_deg;
      EXPECT_TRUE(test::within_factor(ratio, 1.0, kSeedFactor)) << "seed " << seed;
    }
    const double pooled = std::sqrt(sum_pred / sum_meas);
    std::printf("[%s] predicted/measured RMS heading error: pooled %.3f, per seed %.3f .. %.3f\n", name,
                pooled, lo, hi);
    EXPECT_TRUE(test::within_factor(pooled, 1.0, kTargetFactor));
    EXPECT_TRUE(test::within_factor(pooled, measured_pooled.at(name), kPooledScatter));
  }
}

TEST(Diff, AnAddedHardIronIsNamedAsTheBiasGroupWithItsHeadingEffect) {
  const Compass before = paper_compass();
  Compass after = before;
  after.mag.bias_lsb +=
      after.mag.sensitivity_lsb_per_unit.asDiagonal() * (after.mag.axes * Vec3(0.035, -0.03, 0.02));
  const CalibrationResult a = ErrorSeparationCalibrator().calibrate(simulate(before, default_plan(), {5, 1}));
  const CalibrationResult b = ErrorSeparationCalibrator().calibrate(simulate(after, default_plan(), {5, 2}));
  ASSERT_TRUE(a.ok() && b.ok());
  const CalibrationDiff d = compare_calibrations(a.compass, b.compass);
  EXPECT_EQ(d.largest, "bias");
  ASSERT_EQ(d.groups.front().group, "bias");
  EXPECT_GT(d.groups.front().heading_max_deg, 3.0);
  EXPECT_GT(d.heading_max_deg, 3.0);
  for (std::size_t g = 1; g < d.groups.size(); ++g)
    EXPECT_LT(d.groups[g].heading_max_deg, 0.3) << d.groups[g].group;
}

}  // namespace
}  // namespace compasscal
