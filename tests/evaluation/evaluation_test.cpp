#include "compasscal/calibration/error_separation.hpp"
#include "compasscal/compare.hpp"
#include "compasscal/error_budget.hpp"
#include "compasscal/evaluation.hpp"
#include "compasscal/plan.hpp"
#include "compasscal/simulator.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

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

const std::array<DeviationCard, kStageCount>& cards(const Evaluation& ev) {
  EXPECT_TRUE(ev.deviation.has_value());
  return *ev.deviation;
}

TEST(DeviationCard, HardIronOnlyGivesTheOneCycleTerms) {
  Compass c = ideal_compass();
  c.mag.bias_lsb = Vec3(60.0, -40.0, 30.0);  // small against the 2150 LSB horizontal field: a linear regime
  const Session s = simulate(c, default_plan(), {1, 1});
  const DeviationCard& raw = cards(evaluate(c, s))[int(MagStage::kRaw)];
  const double one = std::hypot(raw.B, raw.C);
  EXPECT_GT(one, 1.0);
  EXPECT_LT(std::abs(raw.A), 0.05 * one);
  EXPECT_LT(std::hypot(raw.D, raw.E), 0.05 * one);
  // Removing the bias removes them.
  const DeviationCard& bias = cards(evaluate(c, s))[int(MagStage::kBias)];
  EXPECT_LT(std::hypot(bias.B, bias.C), 1e-9);
}

TEST(DeviationCard, ScaleMismatchOnlyGivesTheTwoCycleSineTerm) {
  Compass c = ideal_compass();
  c.mag.sensitivity_lsb_per_unit = Vec3(3000.0 * 1.04, 3000.0, 3000.0);
  const Session s = simulate(c, default_plan(), {1, 1});
  const DeviationCard& raw = cards(evaluate(c, s))[int(MagStage::kRaw)];
  // delta psi = atan2(sin psi, (1 + e) cos psi) - psi ~ -(e / 2) sin 2 psi: D = -1.15 deg for e = 0.04.
  EXPECT_NEAR(raw.D, -rad2deg(0.02), 0.05);
  EXPECT_LT(std::abs(raw.A) + std::abs(raw.B) + std::abs(raw.C) + std::abs(raw.E), 0.05 * std::abs(raw.D));
}

TEST(Evaluation, PaperCompassStagesFallAsInFig5AndFig6) {
  const Compass truth = paper_compass();
  const Session s = simulate(truth, default_plan(), {5, 1});
  const CalibrationResult r = ErrorSeparationCalibrator().calibrate(s);
  ASSERT_TRUE(r.ok) << r.message;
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
  Compass truth = paper_compass();
  const Session s = simulate(truth, default_plan(), {5, 4});
  const Evaluation ev = evaluate(truth, s, {&truth, true});
  // Evaluating the truth itself: the calibration costs nothing, the noise floor is all there is.
  EXPECT_LT(ev.calibration_error->max, 1e-9);
  EXPECT_NEAR(ev.noise_floor->rms, ev.heading[int(MagStage::kAll)].rms, 1e-12);
  EXPECT_GT(ev.noise_floor->rms, 0.0);
}

TEST(ErrorBudget, PredictsTheMeasuredRmsWithinAFactorOf1Point5Over50Seeds) {
  for (const char* name : {"paper", "high-dip"}) {
    const Compass truth = *builtin_compass(name);
    double sum_pred = 0.0, sum_meas = 0.0, lo = 1e9, hi = 0.0;
    for (int seed = 1; seed <= 50; ++seed) {
      const Session s = simulate(truth, default_plan(), {5, std::uint64_t(seed)});
      const CalibrationResult r = ErrorSeparationCalibrator().calibrate(s);
      ASSERT_TRUE(r.ok) << r.message;
      const Evaluation ev = evaluate(r.compass, s, {&truth, true});
      CalibrationUncertainty u = uncertainty_of(r);
      u.platform_std_deg = 0.03;  // the paper's platform: axes perpendicular to better than 0.05 deg
      const ErrorBudget b = predict_error_budget(r.compass, u, ev, false);
      const double ratio = b.predicted_rms_deg / b.measured_rms_deg;
      lo = std::min(lo, ratio);
      hi = std::max(hi, ratio);
      sum_pred += b.predicted_rms_deg * b.predicted_rms_deg;
      sum_meas += b.measured_rms_deg * b.measured_rms_deg;
      EXPECT_GT(ratio, 1.0 / 1.5) << name << " seed " << seed;
      EXPECT_LT(ratio, 1.5) << name << " seed " << seed;
    }
    std::printf("[%s] predicted/measured RMS heading error: pooled %.3f, per seed %.3f .. %.3f\n", name,
                std::sqrt(sum_pred / sum_meas), lo, hi);
  }
}

TEST(Diff, AnAddedHardIronIsNamedAsTheBiasGroupWithItsHeadingEffect) {
  const Compass before = paper_compass();
  Compass after = before;
  after.mag.bias_lsb += after.mag.sensitivity_lsb_per_unit.asDiagonal() * (after.mag.axes * Vec3(0.035, -0.03, 0.02));
  const CalibrationResult a = ErrorSeparationCalibrator().calibrate(simulate(before, default_plan(), {5, 1}));
  const CalibrationResult b = ErrorSeparationCalibrator().calibrate(simulate(after, default_plan(), {5, 2}));
  ASSERT_TRUE(a.ok && b.ok);
  const CalibrationDiff d = compare_calibrations(a.compass, b.compass);
  EXPECT_EQ(d.largest, "bias");
  ASSERT_EQ(d.groups.front().group, "bias");
  EXPECT_GT(d.groups.front().heading_max_deg, 3.0);
  EXPECT_GT(d.heading_max_deg, 3.0);
  for (std::size_t g = 1; g < d.groups.size(); ++g) EXPECT_LT(d.groups[g].heading_max_deg, 0.3) << d.groups[g].group;
}

}  // namespace
}  // namespace compasscal
