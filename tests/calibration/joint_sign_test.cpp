// The joint method's sign and refusals (issue 16, defects 10-12): the right-handed triad belongs to the
// model, not to the start; an undetermined parameter is refused by name; a declination the session does not
// determine is refused; the weights follow the residuals' real scatter.

#include "compasscal/calibration/joint.hpp"
#include "compasscal/evaluation/design.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <random>

namespace compasscal {
namespace {

/// The issue's 16 positions (defect 10): three distinct pitch/roll attitudes, headings repeated a few
/// thousandths of a degree apart.
Plan issue_16_positions() {
  const double enc[16][3] = {
      {-179.9986, 29.9961, 180.0020}, {-0.0001, -0.0015, 359.9979},  {-0.0002, -0.0008, 179.9998},
      {-0.0007, 0.0022, 0.0007},      {135.0004, 0.0012, 0.0022},    {-135.0005, 0.0005, 0.0002},
      {-0.0013, 0.0027, 269.9986},    {-0.0030, 0.0003, 269.9996},   {-179.9983, 29.9956, 180.0025},
      {-0.0003, -0.0022, 359.9985},   {-0.0013, -0.0002, 179.9987},  {-0.0004, 0.0003, 0.0013},
      {134.9994, 0.0006, 0.0025},     {-135.0009, 0.0008, 359.9997}, {-0.0007, 0.0019, 359.9979},
      {-0.0025, -0.0000, 269.9994}};
  Plan p;
  p.metadata["repeats"] = "20";
  for (int i = 0; i < 16; ++i) {
    PlanPosition pp;
    pp.position = i + 1;
    pp.phase = "calibration";
    pp.enc_deg = Vec3(enc[i][0], enc[i][1], enc[i][2]);
    p.positions.push_back(pp);
  }
  return p;
}

/// Every sensor axis of the estimate within `deg` of its true direction, D and I within `deg` of the truth.
void expect_not_mirrored(const CalibrationResult& r, const Compass& truth, double deg,
                         const std::string& what) {
  ASSERT_TRUE(r.ok()) << what << ": " << r.message;
  EXPECT_GT(r.compass.mag.matrix().determinant(), 0.0) << what;
  for (int i = 0; i < 3; ++i) {
    const Vec3 u = r.compass.mag.axes.row(i), v = truth.mag.axes.row(i);
    EXPECT_LT(rad2deg(std::acos(std::clamp(u.dot(v), -1.0, 1.0))), deg) << what << ": axis " << i;
    EXPECT_GT(r.compass.mag.sensitivity_lsb_per_unit[i], 0.0) << what;
  }
  EXPECT_NEAR(r.compass.field.declination_deg, truth.field.declination_deg, deg) << what;
  EXPECT_NEAR(r.compass.field.inclination_deg, truth.field.inclination_deg, deg) << what;
}

TEST(JointSign, TheIssuesSixteenPositionsWithSeedThreeAreNotMirrored) {
  const Compass truth = paper_compass();
  JointOptions o;
  o.platform_errors.mode = PlatformErrorChoice::Mode::kNone;
  // Six distinct attitudes barely determine the closed-form start: on seeds 4 and 6 its rank-one split sat
  // far from the solution and the fit ended in a wrong minimum (I 16 deg instead of 44.1, chi2 per dof 217)
  // with exit 0, until the start searched the field direction over the sphere (J4b). Issue 16's seed is 3.
  for (std::uint64_t seed = 1; seed <= 8; ++seed) {
    const Session s = simulate(truth, issue_16_positions(), {20, seed});
    expect_not_mirrored(JointCalibrator(o).calibrate(s), truth, 1.0, "seed " + std::to_string(seed));
  }
}

TEST(JointSign, AutoOnTheSixteenPositionsNamesWhatItCannotDetermine) {
  const Session s = simulate(paper_compass(), issue_16_positions(), {20, 3});
  const CalibrationResult r = JointCalibrator().calibrate(s);
  if (r.ok()) {
    expect_not_mirrored(r, paper_compass(), 1.0, "auto");
  } else {
    EXPECT_EQ(r.status, CalibrationStatus::kNotIdentifiable) << r.message;
    EXPECT_EQ(r.message.find("some parameter"), std::string::npos) << r.message;
    EXPECT_FALSE(r.hint.parameter.empty()) << r.message;
    EXPECT_NE(r.message.find(r.hint.parameter), std::string::npos) << r.message;
  }
}

TEST(JointSign, DesignedTwelvePositionPlansOverSeedsAndCompasses) {
  for (const char* name : {"paper", "high-dip", "rough"}) {
    const Compass truth = *builtin_compass(name);
    DesignOptions d;
    d.design_point = truth;
    std::vector<PlanPosition> eval;
    PlanOptions po;
    for (const PlanPosition& p : default_plan(po).positions)
      if (p.phase == "eval") eval.push_back(p);
    const Design design = design_positions(12, eval, d);
    Plan plan;
    plan.positions = design.positions;
    for (std::uint64_t seed = 1; seed <= 4; ++seed) {
      const Session s = simulate(truth, plan, {20, seed});
      expect_not_mirrored(JointCalibrator().calibrate(s), truth, 1.0,
                          std::string(name) + " seed " + std::to_string(seed));
    }
  }
}

TEST(JointSign, TheDefaultProtocolOverSeedsIsNotMirrored) {
  const Compass truth = *builtin_compass("rough");
  for (std::uint64_t seed = 1; seed <= 3; ++seed) {
    const Session s = simulate(truth, default_plan(one_mounting_protocol()), {5, seed});
    expect_not_mirrored(JointCalibrator().calibrate(s), truth, 1.0, "seed " + std::to_string(seed));
  }
}

/// The session of `truth` with the field changed per position by a random vector of `fraction` of its
/// magnitude, the same for the position's repeats (steel near the case that moves with the pose).
Session pose_dependent_field(const Compass& truth, const Plan& plan, double fraction, std::uint64_t seed) {
  Session s = simulate(truth, plan, {5, seed});
  std::mt19937_64 rng(seed + 100);
  std::normal_distribution<double> n(0.0, fraction / std::sqrt(3.0));
  std::map<int, Vec3> d;
  for (Reading& r : s.readings) {
    auto [it, fresh] = d.try_emplace(r.position, Vec3::Zero());
    if (fresh) it->second = Vec3(n(rng), n(rng), n(rng));
    r.mag += truth.mag.matrix() * it->second;
  }
  return s;
}

TEST(JointScatter, WeightsFollowTheEnvironmentsScatterNotTheRepeatsNoise) {
  const Compass truth = paper_compass();
  const Plan plan = default_plan(one_mounting_protocol());
  // 1 % of the field per pose: 30 x the repeats' noise, the same in every repeat.
  const Session s = pose_dependent_field(truth, plan, 0.01, 4);
  JointOptions o;
  o.platform_errors.mode = PlatformErrorChoice::Mode::kNone;
  const CalibrationResult r = JointCalibrator(o).calibrate(s);
  ASSERT_TRUE(r.ok()) << r.message;
  bool said = false;
  for (const auto& n : r.notes) said |= n.find("the weights follow that scatter") != std::string::npos;
  EXPECT_TRUE(said);
  // Few positions down-weighted (the knee at 5 x the real scatter), and D where a fit without loss puts it.
  int low = 0;
  for (const Outlier& out : report_of<JointReport>(r)->outliers) low += out.weight < 0.5;
  EXPECT_LE(low, 2);
  o.loss = Loss::kNone;
  const CalibrationResult plain = JointCalibrator(o).calibrate(s);
  ASSERT_TRUE(plain.ok());
  EXPECT_NEAR(r.compass.field.declination_deg, plain.compass.field.declination_deg,
              2.0 * plain.parameters.std_dev(kParamD));
  EXPECT_NEAR(r.compass.field.declination_deg, truth.field.declination_deg,
              4.0 * r.parameters.std_dev(kParamD));
}

TEST(JointScatter, NeverSilentlyWrongAsThePoseDependentFieldGrows) {
  // Up to 30 % of the field per pose: north is lost in the disturbance. Whatever the method returns, its
  // declination is within 4 of its standard errors of the truth; what it cannot determine it refuses.
  int refused = 0;
  for (const double fraction : {0.02, 0.1, 0.3}) {
    const Session s =
        pose_dependent_field(paper_compass(), default_plan(one_mounting_protocol()), fraction, 5);
    const CalibrationResult r = JointCalibrator().calibrate(s);
    if (!r.ok()) {
      ++refused;
      EXPECT_FALSE(r.message.empty());
      continue;
    }
    EXPECT_NEAR(r.compass.field.declination_deg, 2.7, 4.0 * r.parameters.std_dev(kParamD)) << fraction;
    EXPECT_LE(r.parameters.std_dev(kParamD), 5.0);
  }
  std::printf("refused %d of 3\n", refused);
}

}  // namespace
}  // namespace compasscal
