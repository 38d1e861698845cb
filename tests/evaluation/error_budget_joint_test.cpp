// The error budget of a joint calibration: the platform errors the joint method estimated enter through its
// covariance, only the held ones get the assumed --platform-std (docs/model.md B2). Measured against the
// truth over seeds: the budget's prediction over the measured heading error, for the calibration's own error
// (estimated vs true calibration on the same readings), the error against the truth and the error against
// the platform reference.
#include "compasscal/calibration/joint.hpp"
#include "compasscal/evaluation/error_budget.hpp"
#include "compasscal/evaluation/evaluation.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"

#include "support/tolerance.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

namespace compasscal {
namespace {

constexpr double kPaperPlatformStd = 0.03;  // the CLI's default --platform-std

/// The default protocol (three mountings, 20 repeats) or the one-mounting one (5 repeats).
Plan protocol(bool mountings, int* repeats) {
  const PlanOptions po = mountings ? PlanOptions{} : one_mounting_protocol();
  *repeats = po.repeats;
  return default_plan(po);
}

/// The uncertainty of `r` as the CLI reads it (default --platform-std), optionally without the platform
/// entries of its parameter vector (the budget as it was before it read them: the assumed std on all).
CalibrationUncertainty uncertainty(const CalibrationResult& r, bool drop_platform_entries) {
  CalibrationUncertainty u = uncertainty_of(r);
  u.platform_std_deg = kPaperPlatformStd;
  if (drop_platform_entries) {
    ParameterVector& p = u.parameters;
    p.names.resize(kCoreParameterCount);
    p.units.resize(kCoreParameterCount);
    p.value.conservativeResize(kCoreParameterCount);
    p.covariance.conservativeResize(kCoreParameterCount, kCoreParameterCount);
  }
  return u;
}

TEST(ErrorBudgetJoint, EstimatedPlatformErrorsComeFromTheCovarianceHeldOnesGetTheAssumedStd) {
  const Compass truth = *builtin_compass("paper");
  for (bool mountings : {true, false}) {
    int repeats = 0;
    const Plan plan = protocol(mountings, &repeats);
    const Session s = simulate(truth, plan, {repeats, 3});
    const CalibrationResult r = JointCalibrator().calibrate(s);
    ASSERT_TRUE(r.ok()) << r.message;
    const Evaluation ev = evaluate(r.compass, s, {nullptr, true});
    CalibrationUncertainty u = uncertainty(r, false);
    const ErrorBudget b = predict_error_budget(r.compass, u, ev, true);
    u.platform_std_deg = 1.0;
    const ErrorBudget b_large = predict_error_budget(r.compass, u, ev, true);
    ASSERT_TRUE(b.platform_in_covariance);
    EXPECT_EQ(b.platform_held, report_of<JointReport>(r)->platform_held);
    EXPECT_EQ(b.platform_estimated, report_of<JointReport>(r)->platform_freed);
    // The estimated errors' share is from the covariance: > 0 against the platform reference.
    EXPECT_GT(b.rows.front().group_rms_deg[int(BudgetGroup::kPlatform)], 0.0);
    if (mountings) {
      // Every platform error estimated: the assumed std changes nothing.
      EXPECT_TRUE(b.platform_held.empty());
      EXPECT_DOUBLE_EQ(b_large.predicted_rms_deg, b.predicted_rms_deg);
    } else {
      // One mounting: the mount is held, and its assumed std adds.
      EXPECT_EQ(b.platform_held, (std::vector<std::string>{"mount_x", "mount_y", "mount_z"}));
      EXPECT_GT(b_large.predicted_rms_deg, 5.0 * b.predicted_rms_deg);
    }
    // Against the truth the reference has no error: the estimated platform errors add nothing beyond what
    // they do to the sensors' parameters.
    u.platform_std_deg = kPaperPlatformStd;
    const ErrorBudget bt = predict_error_budget(r.compass, u, evaluate(r.compass, s, {&truth, true}), false);
    if (mountings) {
      EXPECT_EQ(bt.rows.front().group_rms_deg[int(BudgetGroup::kPlatform)], 0.0);
    }
  }
}

TEST(ErrorBudgetJoint, PredictedOverMeasuredNearOneOverSeeds) {
  constexpr int kSeeds = 20;
  // The targets: an honest budget predicts 1 within 0.8-1.25; with the mount held (one mounting) within
  // the factor 1.5 of the error-separation budget.
  constexpr double kHonestFactor = 1.25, kHeldMountFactor = 1.5;
  // Measured 2026-12-21 (docs/validation.md, "Error budget"), predicted / measured over the 20 seeds: the
  // calibration's own error, against the truth, against the platform, and with the assumed std on every
  // platform error. Single seeds' ratios scatter by about +-20 % (the error-separation budget's per seed:
  // 0.89-1.55, ErrorBudget.*); pooled over 20 seeds such a figure is known to about 5 %: 1.15 x.
  struct Measured {
    double own, truth, platform, assumed_on_all;
  };
  constexpr Measured kDefault{1.000, 0.969, 0.968, 2.186}, kOneMounting{1.420, 1.204, 1.380, 1.204};
  constexpr double kPooledScatter = 1.15;
  const Compass truth = *builtin_compass("paper");
  for (bool mountings : {true, false}) {
    SCOPED_TRACE(mountings ? "default protocol" : "one mounting");
    int repeats = 0;
    const Plan plan = protocol(mountings, &repeats);
    // Pooled sums of squares: predicted and measured, for the own error, against the truth, against the
    // platform; and the budget with the assumed std on every platform error (as before it read the file's).
    double own_p = 0, own_m = 0, tru_p = 0, tru_m = 0, plat_p = 0, plat_m = 0, old_p = 0;
    for (int seed = 1; seed <= kSeeds; ++seed) {
      const Session s = simulate(truth, plan, {repeats, std::uint64_t(seed)});
      const CalibrationResult r = JointCalibrator().calibrate(s);
      ASSERT_TRUE(r.ok()) << "seed " << seed << ": " << r.message;
      const Evaluation ev_t = evaluate(r.compass, s, {&truth, true});
      const Evaluation ev_p = evaluate(r.compass, s, {nullptr, true});
      CalibrationUncertainty u = uncertainty(r, false);
      const ErrorBudget bt = predict_error_budget(r.compass, u, ev_t, false);
      const ErrorBudget bp = predict_error_budget(r.compass, u, ev_p, true);
      const ErrorBudget b_old = predict_error_budget(r.compass, uncertainty(r, true), ev_t, false);
      u.mag_noise_lsb = u.acc_noise_lsb = 0.0;  // the calibration's own error: no reading noise
      const ErrorBudget bo = predict_error_budget(r.compass, u, ev_t, false);
      own_p += bo.predicted_rms_deg * bo.predicted_rms_deg;
      own_m += ev_t.calibration_error->rms * ev_t.calibration_error->rms;
      tru_p += bt.predicted_rms_deg * bt.predicted_rms_deg;
      tru_m += bt.measured_rms_deg * bt.measured_rms_deg;
      plat_p += bp.predicted_rms_deg * bp.predicted_rms_deg;
      plat_m += bp.measured_rms_deg * bp.measured_rms_deg;
      old_p += b_old.predicted_rms_deg * b_old.predicted_rms_deg;
    }
    const double own = std::sqrt(own_p / own_m), tru = std::sqrt(tru_p / tru_m),
                 plat = std::sqrt(plat_p / plat_m), old = std::sqrt(old_p / tru_m);
    std::printf(
        "[paper, joint, %s] %d seeds, --platform-std %.2f: predicted / measured RMS heading error: the "
        "calibration's own %.3f, against the truth %.3f (with the assumed std on every platform error: "
        "%.3f), against the platform %.3f\n",
        mountings ? "mountings 0,z180,x180, 20 repeats" : "one mounting, 5 repeats", kSeeds,
        kPaperPlatformStd, own, tru, old, plat);
    if (!mountings) {
      // One mounting: the mount is held at the assumed 0.03 deg, while the paper's case is mounted off by
      // 0.01-0.02 deg, so the budget over-predicts; within the factor 1.5 of the error-separation budget.
      EXPECT_TRUE(test::within_factor(tru, 1.0, kHeldMountFactor));
      EXPECT_TRUE(test::within_factor(plat, 1.0, kHeldMountFactor));
      EXPECT_TRUE(test::within_factor(own, kOneMounting.own, kPooledScatter)) << "own";
      EXPECT_TRUE(test::within_factor(tru, kOneMounting.truth, kPooledScatter)) << "against the truth";
      EXPECT_TRUE(test::within_factor(plat, kOneMounting.platform, kPooledScatter)) << "against the platform";
    } else {
      EXPECT_TRUE(test::within_factor(tru, 1.0, kHonestFactor));
      EXPECT_TRUE(test::within_factor(plat, 1.0, kHonestFactor));
      // Every platform error estimated: the own error is the covariance's alone.
      EXPECT_TRUE(test::within_factor(own, 1.0, kHonestFactor));
      EXPECT_LT(tru, old);  // the assumed std on errors already estimated over-predicted
      EXPECT_TRUE(test::within_factor(own, kDefault.own, kPooledScatter)) << "own";
      EXPECT_TRUE(test::within_factor(tru, kDefault.truth, kPooledScatter)) << "against the truth";
      EXPECT_TRUE(test::within_factor(plat, kDefault.platform, kPooledScatter)) << "against the platform";
      EXPECT_TRUE(test::within_factor(old, kDefault.assumed_on_all, kPooledScatter)) << "assumed std on all";
    }
  }
}

}  // namespace
}  // namespace compasscal
