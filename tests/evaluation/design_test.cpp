// The D-optimal protocol design for the joint method (evaluation/design.hpp, docs/method-joint.md J6):
// it gains information over the protocols written by hand, its prediction falls as positions are added, the
// target search stops at the first design that reaches the target, and a designed plan calibrates (from the
// closed-form start) to about the heading error the design predicts.
#include "compasscal/evaluation/design.hpp"
#include "compasscal/calibration/joint.hpp"
#include "compasscal/evaluation/evaluation.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"

#include "support/tolerance.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <set>
#include <tuple>

namespace compasscal {
namespace {

std::vector<PlanPosition> eval_positions() {
  std::vector<PlanPosition> eval;
  for (const PlanPosition& p : default_plan().positions)
    if (p.phase == kPhaseEval) eval.push_back(p);
  return eval;
}

std::vector<PlanPosition> calibration_positions(const Plan& plan) {
  std::vector<PlanPosition> cal;
  for (const PlanPosition& p : plan.positions)
    if (p.phase != kPhaseEval) cal.push_back(p);
  return cal;
}

DesignOptions options() {
  DesignOptions o;
  o.design_point = *builtin_compass("paper");
  o.repeats = 20;
  return o;
}

TEST(Design, ChoosesDistinctCandidatesAndBeatsTheHandWrittenProtocolOfAsManyPositions) {
  const DesignOptions o = options();
  PlanOptions po;
  po.mounting_sweeps = true;
  const std::vector<PlanPosition> by_hand = calibration_positions(default_plan(po));  // 74 positions
  const Design hand = assess_design(by_hand, eval_positions(), o);
  const Design d = design_positions(int(by_hand.size()), eval_positions(), o);
  ASSERT_EQ(d.positions.size(), by_hand.size());
  std::set<std::tuple<double, double, double, std::string>> seen;
  for (const PlanPosition& p : d.positions) {
    EXPECT_EQ(p.phase, kPhaseDesign);
    EXPECT_TRUE(seen.insert({p.enc_deg.x(), p.enc_deg.y(), p.enc_deg.z(), p.mounting}).second)
        << "a candidate chosen twice";
  }
  std::printf(
      "74 positions, 20 repeats: log det %.2f designed against %.2f by hand; predicted max %.4f / %.4f deg\n",
      d.log_det, hand.log_det, d.predicted_max_deg, hand.predicted_max_deg);
  EXPECT_GT(d.log_det, hand.log_det);
  EXPECT_GT(d.predicted_max_deg, 0.0);
}

TEST(Design, ThePredictionFallsAsPositionsAreAddedAndTheTargetSearchStopsAtTheFirst) {
  const DesignOptions o = options();
  const DesignSearch wide =
      design_for_target(0.0, 12, 30, eval_positions(), o);  // unreachable: all of 12..30
  ASSERT_EQ(wide.found, -1);
  ASSERT_EQ(wide.designs.size(), 19u);
  for (std::size_t k = 1; k < wide.designs.size(); ++k)
    EXPECT_LE(wide.designs[k].predicted_max_deg, wide.designs[k - 1].predicted_max_deg * (1.0 + 1e-9)) << k;
  // A target between the figures of 20 and 21 positions is first reached at 21 (or, after the exchange,
  // still there).
  const double target = 0.5 * (wide.designs[8].predicted_max_deg + wide.designs[9].predicted_max_deg);
  const DesignSearch s = design_for_target(target, 12, 30, eval_positions(), o);
  ASSERT_EQ(s.found, 9);
  EXPECT_EQ(s.designs[std::size_t(s.found)].positions.size(), 21u);
  EXPECT_LE(s.designs[std::size_t(s.found)].predicted_max_deg, target);
  EXPECT_GT(s.designs[std::size_t(s.found) - 1].predicted_max_deg, target);
}

TEST(Design, ADesignedPlanCalibratesToAboutTheHeadingErrorItPredicts) {
  DesignOptions o = options();
  const Compass truth = *builtin_compass("paper");
  const Design d = design_positions(24, eval_positions(), o);
  Plan plan;
  plan.positions = d.positions;
  for (PlanPosition p : eval_positions()) {
    p.position = int(plan.positions.size()) + 1;
    plan.positions.push_back(p);
  }
  double meas2 = 0.0;
  constexpr int kSeeds = 8;
  for (int seed = 1; seed <= kSeeds; ++seed) {
    const Session s = simulate(truth, plan, {o.repeats, std::uint64_t(seed)});
    const CalibrationResult r = JointCalibrator().calibrate(s);
    ASSERT_TRUE(r.ok()) << "seed " << seed << ": " << r.message;
    EXPECT_TRUE(report_of<JointReport>(r)->platform_held.empty()) << "seed " << seed;
    const Evaluation ev = evaluate(r.compass, s, {&truth, true});
    meas2 += ev.calibration_error->rms * ev.calibration_error->rms / kSeeds;
  }
  const double ratio = d.predicted_rms_deg / std::sqrt(meas2);
  std::printf(
      "24 designed positions, 20 repeats, %d seeds: predicted / measured RMS of the calibration's own "
      "heading error %.4f / %.4f deg = %.3f\n",
      kSeeds, d.predicted_rms_deg, std::sqrt(meas2), ratio);
  constexpr double kTargetFactor = 1.5;  // the design's prediction within 1.5 x of what it gets
  // Measured 2026-12-21: 0.978 (docs/validation.md: 0.98). Over 8 seeds a measured RMS is known to about
  // 10 %: 1.25 x.
  constexpr double kMeasuredRatio = 0.978, kEightSeedScatter = 1.25;
  EXPECT_TRUE(test::within_factor(ratio, 1.0, kTargetFactor));
  EXPECT_TRUE(test::within_factor(ratio, kMeasuredRatio, kEightSeedScatter));
}

TEST(Design, BadOptionsAreNamed) {
  DesignOptions o = options();
  std::string error;
  o.mountings = {"0", "q90"};
  EXPECT_FALSE(o.validate(&error));
  EXPECT_NE(error.find("q90"), std::string::npos);
  o = options();
  o.repeats = 0;
  EXPECT_FALSE(o.validate(&error));
}

// The default protocol's positions in mountings z180 and x180 (sim/plan.hpp) are a table, since the planner
// sits below this layer: here they are recomputed as the D-optimal augmentation of mounting 0's 42
// error-separation positions (20 readings, design point paper, candidates in z180 and x180), and must be
// the same set. After a change to the design code or the model, print the new set from here and replace the
// table in src/sim/plan.cpp (sorted by mounting, z180 first, then enc_z, enc_y, enc_x).
TEST(DesignedMountingPositions, AreTheDOptimalAugmentation) {
  const Plan mounting0 = default_plan(one_mounting_protocol());
  DesignOptions o = options();
  o.mountings = {"z180", "x180"};
  const std::vector<PlanPosition> table = designed_mounting_positions();
  ASSERT_EQ(table.size(), 48u);
  const Design d = augment_design(calibration_positions(mounting0), 48, eval_positions(), o);
  using Key = std::tuple<std::string, double, double, double>;
  std::set<Key> designed, tabled;
  for (const PlanPosition& p : d.positions)
    if (p.phase == kPhaseDesign) designed.insert({p.mounting, p.enc_deg.z(), p.enc_deg.y(), p.enc_deg.x()});
  for (const PlanPosition& p : table)
    tabled.insert({p.mounting, p.enc_deg.z(), p.enc_deg.y(), p.enc_deg.x()});
  EXPECT_EQ(designed.size(), 48u);
  EXPECT_EQ(tabled, designed) << "src/sim/plan.cpp's kDesigned is not the design's output";
  for (const Key& k : designed)
    if (!tabled.contains(k))
      std::printf("{\"%s\", %g, %g, %g},\n", std::get<0>(k).c_str(), std::get<3>(k), std::get<2>(k),
                  std::get<1>(k));
  // The default plan holds them after mounting 0's positions, numbered on.
  const Plan def = default_plan();
  EXPECT_EQ(calibration_position_count(def), 90);
  int n = 0;
  for (const PlanPosition& p : def.positions) {
    EXPECT_EQ(p.position, ++n);
    if (p.phase == kPhaseDesign) {
      EXPECT_TRUE(tabled.contains({p.mounting, p.enc_deg.z(), p.enc_deg.y(), p.enc_deg.x()}));
      EXPECT_GT(p.position, 42);
    }
  }
  // It adds information over the hand-written sweeps of the same mountings (74 positions) and predicts a
  // smaller heading error of the calibration itself.
  PlanOptions sweeps;
  sweeps.mounting_sweeps = true;
  const Design by_hand =
      assess_design(calibration_positions(default_plan(sweeps)), eval_positions(), options());
  const Design by_design = assess_design(calibration_positions(def), eval_positions(), options());
  std::printf(
      "default protocol: predicted own heading error max %.4f / rms %.4f deg (with sweeps: %.4f / %.4f)\n",
      by_design.predicted_max_deg, by_design.predicted_rms_deg, by_hand.predicted_max_deg,
      by_hand.predicted_rms_deg);
  EXPECT_GT(by_design.log_det, by_hand.log_det);
  EXPECT_LT(by_design.predicted_rms_deg, by_hand.predicted_rms_deg);
}

}  // namespace
}  // namespace compasscal
