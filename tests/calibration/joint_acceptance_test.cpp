// The joint method against known truth over 50 seeds per built-in compass, beside error separation on the
// same sessions: heading error against the noise floor, the calibration's own heading error, and whether the
// covariance is honest (predicted spread of the estimates against their measured spread over the seeds).
// Prints the figures docs/validation.md quotes. The honesty check runs on 200 seeds: a spread from 50 seeds
// is known only to +-10 % (1 sigma), and with 34 parameters a few ratios came out of 0.8-1.25 by chance
// (field_D on high-dip 1.43 on seeds 1-50, 0.84-1.43 over six batches of 50 seeds, 1.03 on 400).
#include "compasscal/calibration/error_separation.hpp"
#include "compasscal/calibration/joint.hpp"
#include "compasscal/evaluation/error_budget.hpp"
#include "compasscal/evaluation/evaluation.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"

#include "support/tolerance.hpp"
#include "support/validation.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <vector>

namespace compasscal {
namespace {

constexpr int kSeeds = 50;          ///< the heading and platform figures (50 seeds)
constexpr int kHonestySeeds = 200;  ///< the standard errors against the spread over the seeds

// The targets (docs/method-joint.md).
constexpr double kNoWorseThanErrorSeparation = 1.02;  ///< joint / error separation, same sessions
constexpr double kDefaultRatioTarget = 1.1;           ///< RMS / floor, 95th percentile, default protocol
constexpr double kPaperOwnWorstTarget = 0.06;         ///< paper, own error (deg), every seed
constexpr double kPaperOwnP95Target = 0.03;           ///< paper, own error (deg), 95 % of seeds
// Under an honest covariance 95.4 % of the z-scores lie within 2; over 50 seeds x 8 errors that fraction is
// known to about +-1 % (1 sigma), so 0.95 would fail by chance about a third of the time: 0.93.
constexpr double kWithin2SigmaTarget = 0.93;
// An honest covariance: predicted / measured 1. Over 200 seeds a spread is known to about +-5 % (1 sigma);
// 0.8-1.25 for every parameter's standard error / spread, and for the pooled prediction of the own error.
constexpr double kHonestLow = 0.8, kHonestHigh = 1.25;

/// The figures this test prints (VALIDATION lines, docs/validation.md), as measured on 2026-12-21.
struct Measured {
  double ratio_es, ratio_joint;                    ///< RMS / floor, 95th percentile over the seeds
  double own_es_median, own_es_p95, own_es_worst;  ///< error separation's own error (deg)
  double own_joint_median, own_joint_p95, own_joint_worst;
  double predicted_over_measured, within_2sigma;
};
const std::map<std::string, Measured> kMeasured = {
    {"paper.default", {2.059, 1.081, 0.093, 0.108, 0.124, 0.012, 0.020, 0.032, 1.008, 0.953}},
    {"high-dip.default", {1.657, 1.055, 0.096, 0.121, 0.123, 0.019, 0.029, 0.042, 0.988, 0.953}},
    {"rough.default", {2.304, 1.051, 0.093, 0.107, 0.125, 0.010, 0.017, 0.021, 1.012, 0.948}},
    {"soft-iron.default", {2.094, 1.079, 0.093, 0.107, 0.125, 0.011, 0.019, 0.032, 1.012, 0.958}},
    {"paper.one_mounting", {1.608, 1.453, 0.101, 0.143, 0.154, 0.073, 0.104, 0.114, 0.541, 0.956}},
    {"high-dip.one_mounting", {1.272, 1.179, 0.111, 0.146, 0.202, 0.074, 0.113, 0.157, 0.824, 0.968}},
    {"rough.one_mounting", {1.680, 1.567, 0.092, 0.130, 0.140, 0.067, 0.105, 0.125, 0.522, 0.952}},
    {"soft-iron.one_mounting", {1.623, 1.473, 0.101, 0.139, 0.155, 0.073, 0.104, 0.115, 0.542, 0.948}}};
// How far each may move with the code unchanged, from the scatter over seeds: the medians of 50 and of 200
// seeds of the same sessions' error-separation figures differ by at most 13 %, the worst of 200 is up to
// 1.9 x the worst of 50 (error_separation_acceptance_test.cpp, measured 2026-12-21); a spread of 50 seeds
// moved 0.84-1.43 x between batches (the header above). 1.3 x for the 95th percentiles and medians and the
// pooled ratio, 2 x for the worst of the 50 seeds.
constexpr double kQuantileScatter = 1.3;
constexpr double kWorstScatter = 2.0;
/// The share within 2 sigma, a fraction of n z-scores: within this many binomial standard deviations.
constexpr double kFractionSigmas = 3.0;

double quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, std::size_t(q * double(v.size())))];
}

/// Max over the evaluated positions up to +-60 deg of tilt of |calibration_heading_error|, and the RMS
/// heading error against the truth / the noise floor's.
struct Figures {
  double ratio = 0.0, cal_max = 0.0, cal_rms = 0.0, predicted_cal_rms = 0.0;
};

Figures figures(const CalibrationResult& r, const Session& s, const Compass& truth) {
  const Evaluation ev = evaluate(r.compass, s, {&truth, true});
  Figures f;
  f.ratio = ev.heading[int(MagStage::kAll)].rms / ev.noise_floor->rms;
  for (const EvaluatedPosition& p : ev.positions)
    if (std::abs(p.nominal_pitch_deg) <= 60.0 && std::abs(p.nominal_roll_deg) <= 60.0)
      f.cal_max = std::max(f.cal_max, std::abs(p.calibration_heading_error_deg));
  f.cal_rms = ev.calibration_error->rms;
  // The covariance's prediction of the calibration's own heading error: the budget without noise or platform.
  CalibrationUncertainty u = uncertainty_of(r);
  u.mag_noise_lsb = u.acc_noise_lsb = u.platform_std_deg = 0.0;
  f.predicted_cal_rms = predict_error_budget(r.compass, u, ev, false).predicted_rms_deg;
  return f;
}

struct Case {
  std::string compass;
  bool mountings;  ///< the default protocol (0, z180, x180; 20 repeats) or the one-mounting one (5 repeats)
};

class JointAcceptance : public ::testing::TestWithParam<Case> {};

TEST_P(JointAcceptance, FiftySeeds) {
  const Case cs = GetParam();
  SCOPED_TRACE(cs.compass + (cs.mountings ? ", default protocol" : ", one mounting"));
  const Compass truth = *builtin_compass(cs.compass);
  const bool soft = !truth.mag.soft_iron.isIdentity(0.0);
  const PlanOptions po = cs.mountings ? PlanOptions{} : one_mounting_protocol();
  const Plan plan = default_plan(po);
  if (cs.mountings) {
    ASSERT_EQ(calibration_position_count(plan), 90);
    ASSERT_EQ(po.repeats, 20);
  }
  JointOptions jo;
  jo.soft_iron = soft;
  std::vector<double> es_ratio, j_ratio, es_cal, j_cal, pred2, meas2, platform_z;
  // Every parameter's estimate per seed, with its predicted standard error, for the honesty check.
  std::vector<std::vector<double>> est;
  std::vector<double> pred_std;
  std::vector<std::string> names;
  const auto e_true = truth.platform.errors_rad();
  for (int seed = 1; seed <= kHonestySeeds; ++seed) {
    const Session s = simulate(truth, plan, {po.repeats, std::uint64_t(seed)});
    const CalibrationResult j = JointCalibrator(jo).calibrate(s);
    ASSERT_TRUE(j.ok()) << "seed " << seed << ": " << j.message;
    if (est.empty()) {
      names = j.parameters.names;
      est.resize(names.size());
      pred_std.assign(names.size(), 0.0);
    }
    for (std::size_t k = 0; k < names.size(); ++k) {
      if (!(j.parameters.std_dev(int(k)) > 0)) continue;  // held (a platform error on one mounting)
      est[k].push_back(j.parameters.value[int(k)]);
      pred_std[k] += j.parameters.std_dev(int(k));
    }
    if (seed > kSeeds) continue;
    const CalibrationResult es = ErrorSeparationCalibrator().calibrate(s);
    ASSERT_TRUE(es.ok()) << "seed " << seed << ": " << es.message;
    if (cs.mountings) {
      EXPECT_TRUE(report_of<JointReport>(j)->platform_held.empty()) << "seed " << seed;
    }
    const Figures fe = figures(es, s, truth), fj = figures(j, s, truth);
    es_ratio.push_back(fe.ratio);
    j_ratio.push_back(fj.ratio);
    es_cal.push_back(fe.cal_max);
    j_cal.push_back(fj.cal_max);
    pred2.push_back(fj.predicted_cal_rms * fj.predicted_cal_rms);
    meas2.push_back(fj.cal_rms * fj.cal_rms);
    for (int i = 0; i < kPlatformErrorCount; ++i) {
      const int k = kCoreParameterCount + i;
      if (j.parameters.std_dev(k) > 0)
        platform_z.push_back((j.parameters.value[k] - rad2deg(e_true[std::size_t(i)])) /
                             j.parameters.std_dev(k));
    }
  }
  auto mean = [](const std::vector<double>& v) {
    double m = 0;
    for (double x : v) m += x / double(v.size());
    return m;
  };
  const double pooled_ratio = std::sqrt(mean(pred2) / mean(meas2));
  const double within_2sigma = platform_z.empty()
                                   ? 1.0
                                   : double(std::count_if(platform_z.begin(), platform_z.end(),
                                                          [](double z) { return std::abs(z) <= 2.0; })) /
                                         double(platform_z.size());
  std::printf(
      "[%s, %s] %d seeds: RMS heading / floor, 95th percentile: error separation %.3f, joint %.3f; the "
      "calibration's own heading error, max over positions up to 60 deg, median / 95th percentile / worst: "
      "error separation %.3f / %.3f / %.3f deg, joint %.3f / %.3f / %.3f deg; predicted / measured RMS of it "
      "%.3f; freed platform errors within 2 sigma of the truth: %.3f of %zu\n",
      cs.compass.c_str(),
      cs.mountings ? "default: mountings 0,z180,x180, 90 positions, 20 repeats" : "one mounting, 5 repeats",
      kSeeds, quantile(es_ratio, 0.95), quantile(j_ratio, 0.95), quantile(es_cal, 0.5),
      quantile(es_cal, 0.95), quantile(es_cal, 1.0), quantile(j_cal, 0.5), quantile(j_cal, 0.95),
      quantile(j_cal, 1.0), pooled_ratio, within_2sigma, platform_z.size());
  const std::string key = "joint." + cs.compass + (cs.mountings ? ".default." : ".one_mounting.");
  test::validation_figure(key + "ratio_es", quantile(es_ratio, 0.95), 3);
  test::validation_figure(key + "ratio_joint", quantile(j_ratio, 0.95), 3);
  test::validation_figure(key + "own_es.median", quantile(es_cal, 0.5), 3);
  test::validation_figure(key + "own_es.p95", quantile(es_cal, 0.95), 3);
  test::validation_figure(key + "own_es.worst", quantile(es_cal, 1.0), 3);
  test::validation_figure(key + "own_joint.median", quantile(j_cal, 0.5), 3);
  test::validation_figure(key + "own_joint.p95", quantile(j_cal, 0.95), 3);
  test::validation_figure(key + "own_joint.worst", quantile(j_cal, 1.0), 3);
  test::validation_figure(key + "predicted_over_measured", pooled_ratio, 3);
  test::validation_figure(key + "within_2sigma", within_2sigma, 3);
  // Standard error (mean over the seeds) / spread over the seeds, per parameter; printed per group.
  std::vector<double> std_ratio(names.size(), 0.0);
  for (std::size_t k = 0; k < names.size(); ++k) {
    if (est[k].size() < 2) continue;
    const double m = mean(est[k]);
    double ss = 0;
    for (double x : est[k]) ss += (x - m) * (x - m);
    const double spread = std::sqrt(ss / double(est[k].size() - 1));
    std_ratio[k] = pred_std[k] / double(est[k].size()) / spread;
  }
  const std::pair<const char*, std::pair<int, int>> groups[] = {
      {"mag T", {kParamMagT, kParamMagB}},
      {"mag b", {kParamMagB, kParamAccA}},
      {"acc A", {kParamAccA, kParamAccA0}},
      {"acc A0", {kParamAccA0, kParamD}},
      {"field D, I", {kParamD, kCoreParameterCount}},
      {"platform", {kCoreParameterCount, int(names.size())}}};
  std::printf("  predicted std / spread over %d seeds, per group (min - max):", kHonestySeeds);
  for (const auto& [g, range] : groups) {
    double lo = 1e9, hi = 0;
    for (int k = range.first; k < range.second; ++k)
      if (std_ratio[std::size_t(k)] > 0)
        lo = std::min(lo, std_ratio[std::size_t(k)]), hi = std::max(hi, std_ratio[std::size_t(k)]);
    if (hi > 0) std::printf(" %s %.2f-%.2f;", g, lo, hi);
  }
  std::printf("\n");
  // The joint fit is no worse than error separation on the same sessions.
  EXPECT_LE(quantile(j_cal, 0.5), quantile(es_cal, 0.5) * kNoWorseThanErrorSeparation);
  if (cs.mountings) {
    // The default protocol: the targets.
    EXPECT_LE(quantile(j_ratio, 0.95), kDefaultRatioTarget);
    if (cs.compass == "paper") {
      EXPECT_LE(quantile(j_cal, 1.0), kPaperOwnWorstTarget);  // every seed
      EXPECT_LE(quantile(j_cal, 0.95), kPaperOwnP95Target);   // the aim, in 95 % of seeds
    }
    EXPECT_GE(within_2sigma, kWithin2SigmaTarget);
    EXPECT_GT(pooled_ratio, kHonestLow);
    EXPECT_LT(pooled_ratio, kHonestHigh);
  } else {
    EXPECT_LE(quantile(j_ratio, 0.95), quantile(es_ratio, 0.95) * kNoWorseThanErrorSeparation);
    // One mounting: the mount is held at 0 (it cannot be told from the sensors' axes) while the truth's is
    // 0.01-0.02 deg; that bias is in no covariance, so the prediction falls short (0.52-0.82 measured), and
    // with the assumed --platform-std on it the budget over-predicts (ErrorBudgetJoint). Held to what it
    // measures below, no target.
  }
  // Every printed figure near what it measured, either way.
  const Measured& m = kMeasured.at(cs.compass + (cs.mountings ? ".default" : ".one_mounting"));
  using test::within_factor;
  EXPECT_TRUE(within_factor(quantile(es_ratio, 0.95), m.ratio_es, kQuantileScatter)) << "ratio_es";
  EXPECT_TRUE(within_factor(quantile(j_ratio, 0.95), m.ratio_joint, kQuantileScatter)) << "ratio_joint";
  EXPECT_TRUE(within_factor(quantile(es_cal, 0.5), m.own_es_median, kQuantileScatter)) << "own_es.median";
  EXPECT_TRUE(within_factor(quantile(es_cal, 0.95), m.own_es_p95, kQuantileScatter)) << "own_es.p95";
  EXPECT_TRUE(within_factor(quantile(es_cal, 1.0), m.own_es_worst, kWorstScatter)) << "own_es.worst";
  EXPECT_TRUE(within_factor(quantile(j_cal, 0.5), m.own_joint_median, kQuantileScatter))
      << "own_joint.median";
  EXPECT_TRUE(within_factor(quantile(j_cal, 0.95), m.own_joint_p95, kQuantileScatter)) << "own_joint.p95";
  EXPECT_TRUE(within_factor(quantile(j_cal, 1.0), m.own_joint_worst, kWorstScatter)) << "own_joint.worst";
  EXPECT_TRUE(within_factor(pooled_ratio, m.predicted_over_measured, kQuantileScatter))
      << "predicted_over_measured";
  ASSERT_FALSE(platform_z.empty());
  const double fraction_sigma =
      std::sqrt(m.within_2sigma * (1.0 - m.within_2sigma) / double(platform_z.size()));
  EXPECT_TRUE(test::within_of(within_2sigma, m.within_2sigma, kFractionSigmas * fraction_sigma))
      << "within_2sigma";
  for (std::size_t k = 0; k < names.size(); ++k) {
    if (std_ratio[k] == 0.0) continue;
    EXPECT_GT(std_ratio[k], kHonestLow) << names[k];
    EXPECT_LT(std_ratio[k], kHonestHigh) << names[k];
  }
}

INSTANTIATE_TEST_SUITE_P(BuiltinCompasses, JointAcceptance,
                         ::testing::Values(Case{"paper", false}, Case{"high-dip", false},
                                           Case{"rough", false}, Case{"soft-iron", false},
                                           Case{"paper", true}, Case{"high-dip", true}, Case{"rough", true},
                                           Case{"soft-iron", true}),
                         [](const auto& info) {
                           std::string n =
                               info.param.compass + (info.param.mountings ? "_mountings" : "_today");
                           std::replace(n.begin(), n.end(), '-', '_');
                           return n;
                         });

}  // namespace
}  // namespace compasscal
