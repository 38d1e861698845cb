// The Monte Carlo study (evaluation/method_study.hpp, run_study): the same figures whatever the thread count,
// the platform methods near the noise floor on the paper's compass, the floor the same for every method, and
// options that cannot run refused with the reason.

#include "compasscal/evaluation/method_study.hpp"
#include "compasscal/sim/handheld.hpp"

#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

namespace compasscal {
namespace {

StudyOptions platform_study(int trials, int threads) {
  StudyOptions o;
  o.methods = {"error-separation", "joint"};
  o.trials = trials;
  o.threads = threads;
  o.seed = 11;
  return o;
}

void expect_same(const PooledError& a, const PooledError& b) {
  EXPECT_EQ(a.max, b.max);
  EXPECT_EQ(a.mean_max, b.mean_max);
  EXPECT_EQ(a.rms, b.rms);
  EXPECT_EQ(a.n, b.n);
}

TEST(CompareStudy, FiguresDoNotDependOnTheThreadCount) {
  const Study one = run_study(paper_compass(), platform_study(4, 1));
  const Study three = run_study(paper_compass(), platform_study(4, 3));
  EXPECT_EQ(one.threads, 1);
  EXPECT_EQ(three.threads, 3);
  ASSERT_EQ(one.methods.size(), 2u);
  ASSERT_EQ(three.methods.size(), 2u);
  for (std::size_t m = 0; m < 2; ++m) {
    for (const auto region :
         {&MethodStudy::level, &MethodStudy::tilted60, &MethodStudy::all, &MethodStudy::floor_level,
          &MethodStudy::floor_tilted60, &MethodStudy::floor_all})
      expect_same(one.methods[m].*region, three.methods[m].*region);
    EXPECT_EQ(one.methods[m].mag_bias_error, three.methods[m].mag_bias_error);
  }
  // Another seed gives other sessions.
  StudyOptions other = platform_study(4, 2);
  other.seed = 12;
  EXPECT_NE(run_study(paper_compass(), other).methods[0].all.rms, one.methods[0].all.rms);
}

TEST(CompareStudy, PlatformMethodsOnThePaperCompassAreNearTheFloor) {
  const Study s = run_study(paper_compass(), platform_study(6, 0));
  EXPECT_EQ(s.eval_positions, 108);
  for (const MethodStudy& m : s.methods) {
    SCOPED_TRACE(m.method);
    EXPECT_EQ(m.session, "platform");
    EXPECT_EQ(m.trials_ok, 6) << m.first_failure;
    EXPECT_EQ(m.level.n, 6 * 12);     // 12 level headings per trial
    EXPECT_EQ(m.tilted60.n, 6 * 48);  // 4 attitudes at +-60, 12 headings each
    EXPECT_EQ(m.all.n, 6 * 108);
    // The floor is the true calibration on the same eval readings: the same for every method.
    expect_same(m.floor_all, s.methods.front().floor_all);
    EXPECT_GT(m.floor_level.rms, 0.0);
    // Measured (seed 11): about 1.1-1.3 x the floor; the bound leaves room for another seed's noise but not
    // for a calibration off by the paper's raw errors (tens of degrees) or a wrong sign of a group.
    EXPECT_LT(m.level.rms, 2.0 * m.floor_level.rms);
    EXPECT_LT(m.tilted60.rms, 2.0 * m.floor_tilted60.rms);
    EXPECT_LT(m.mag_bias_error, 2e-3);  // field units (He)
    EXPECT_LT(m.mag_matrix_error, 2e-3);
    EXPECT_LT(std::abs(m.inclination_error_deg), 0.05);
    EXPECT_GT(m.seconds_median, 0.0);
  }
}

TEST(CompareStudy, ARefusingMethodIsCountedWithItsReason) {
  // A magnetometer that clips at 100 LSB (its readings are about 3200): every trial is refused as
  // saturated, and the study says so instead of failing.
  Compass c = paper_compass();
  c.mag.saturation_lsb = 100.0;
  StudyOptions o = platform_study(2, 1);
  o.methods = {"error-separation"};
  const Study s = run_study(c, o);
  ASSERT_EQ(s.methods.size(), 1u);
  EXPECT_EQ(s.methods[0].trials_ok, 0);
  EXPECT_EQ(s.methods[0].trials_failed, 2);
  EXPECT_NE(s.methods[0].first_failure.find("trial 1: saturated: "), std::string::npos)
      << s.methods[0].first_failure;
}

TEST(CompareStudy, HandHeldMethodsAreEvaluatedOnTheSameEvalReadings) {
  StudyOptions o = platform_study(4, 0);
  o.methods = {"error-separation", "ellipsoid-ml:none", "ellipsoid-ml:accel"};
  o.handheld_session = [](const Compass& truth, std::uint64_t seed) {
    HandheldOptions h;  // 300 free orientations and the six poses, 20 readings each
    h.seed = seed;
    return simulate_handheld(truth, h).session;
  };
  const Study s = run_study(paper_compass(), o);
  ASSERT_EQ(s.methods.size(), 3u);
  EXPECT_EQ(s.methods[1].session, "handheld");
  for (const MethodStudy& m : s.methods) {
    EXPECT_EQ(m.trials_ok, 4) << m.method << ": " << m.first_failure;
    expect_same(m.floor_all, s.methods.front().floor_all);  // the platform session's eval readings
  }
  // Measured (seed 11, 4 trials): without the alignment about 30 x the floor at level (the rotation of the
  // magnetometer triad the ellipsoid cannot see), with it about 1.2 x.
  const MethodStudy& none = s.methods[1];
  const MethodStudy& accel = s.methods[2];
  EXPECT_GT(none.level.rms, 10.0 * none.floor_level.rms);
  EXPECT_GT(none.level.max, 1.0);
  EXPECT_LT(accel.level.rms, 1.5 * accel.floor_level.rms);
  EXPECT_LT(accel.tilted60.rms, 1.5 * accel.floor_tilted60.rms);
  // An alignment on a platform method is refused.
  o.methods = {"joint:accel"};
  std::string e;
  EXPECT_FALSE(o.validate(&e));
  EXPECT_NE(e.find("only a hand-held method takes an alignment"), std::string::npos) << e;
  o.methods = {"ellipsoid:sideways"};
  EXPECT_FALSE(o.validate(&e));
  o.methods = {"ellipsoid"};
  o.handheld_session = nullptr;
  EXPECT_FALSE(o.validate(&e));
  EXPECT_NE(e.find("no hand-held simulator"), std::string::npos) << e;
}

TEST(CompareStudy, PerturbedCompassesAreNewAndStillCalibrated) {
  const Compass base = paper_compass();
  const Compass a = perturbed_compass(base, 1), b = perturbed_compass(base, 2);
  EXPECT_GT((a.mag.bias_lsb - base.mag.bias_lsb).norm(), 1.0);
  EXPECT_GT((a.mag.bias_lsb - b.mag.bias_lsb).norm(), 1.0);
  EXPECT_NE(a.field.inclination_deg, b.field.inclination_deg);
  EXPECT_LE(std::abs(a.field.inclination_deg), 70.0);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(a.mag.axes.row(i).norm(), 1.0, 1e-12);
  EXPECT_EQ(perturbed_compass(base, 1).mag.bias_lsb, a.mag.bias_lsb);  // the seed alone decides
  StudyOptions o = platform_study(4, 0);
  o.perturb = true;
  o.methods = {"error-separation", "ellipsoid-ml:accel"};
  o.handheld_session = [](const Compass& truth, std::uint64_t seed) {
    HandheldOptions h;
    h.seed = seed;
    return simulate_handheld(truth, h).session;
  };
  const Study s = run_study(base, o);
  for (const MethodStudy& m : s.methods) {
    SCOPED_TRACE(m.method);
    EXPECT_EQ(m.trials_ok, 4) << m.first_failure;
    // Measured (seed 11, the default protocol: 20 readings per position, so a floor of averaged readings):
    // ellipsoid-ml:accel about 1.1-1.3 x the floor on compasses drawn around the paper's; error separation
    // 1.85 x at +-60 deg, its own error (it trusts the platform) dominating the lower floor
    // (docs/validation.md, the joint method's table: 1.66-2.30 x in 95 % of seeds).
    const double bound = m.method == "error-separation" ? 2.5 : 1.6;
    EXPECT_LT(m.level.rms, bound * m.floor_level.rms);
    EXPECT_LT(m.tilted60.rms, bound * m.floor_tilted60.rms);
  }
  // Not the study without perturbation.
  o.perturb = false;
  EXPECT_NE(run_study(base, o).methods[0].floor_all.rms, s.methods[0].floor_all.rms);
}

TEST(CompareStudy, OptionsThatCannotRunAreRefused) {
  std::string e;
  StudyOptions o = platform_study(2, 1);
  o.methods = {"no-such-method"};
  EXPECT_FALSE(o.validate(&e));
  EXPECT_NE(e.find("'no-such-method' is not a calibration method"), std::string::npos) << e;
  o.methods = {};
  EXPECT_FALSE(o.validate(&e));
  o = platform_study(0, 1);
  EXPECT_FALSE(o.validate(&e));
  o = platform_study(2, 1);
  PlanOptions po;
  po.evaluation = false;
  o.plan = default_plan(po);
  EXPECT_FALSE(o.validate(&e));
  EXPECT_NE(e.find("no eval phase"), std::string::npos) << e;
  EXPECT_THROW(run_study(paper_compass(), o), std::invalid_argument);
  EXPECT_TRUE(platform_study(2, 1).validate(&e));
}

}  // namespace
}  // namespace compasscal
