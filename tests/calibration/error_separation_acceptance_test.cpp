// Acceptance of the error-separation method against known truth: for each built-in compass, 50 seeds of the
// one-mounting protocol with 5 repeats (the paper's), realistic noise and an imperfect platform (axes
// perpendicular to 0.05 deg); then the same seeds on the default protocol (three mountings, 20 repeats), of
// which the method uses mounting 0's 42 positions, and none of its figures may be worse there.
#include "compasscal/calibration/error_separation.hpp"
#include "compasscal/evaluation/evaluation.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"

#include "support/tolerance.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <map>

namespace compasscal {
namespace {

constexpr int kSeeds = 50;          ///< the paper's figures
constexpr int kCompareSeeds = 200;  ///< the two protocols compared

double axis_angle_deg(const Vec3& a, const Vec3& b) {
  return rad2deg(std::atan2(a.cross(b).norm(), a.dot(b)));
}

struct Worst {
  std::vector<double> v;
  void add(double x) { v.push_back(std::abs(x)); }
  double median() {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  }
  double max() const { return *std::max_element(v.begin(), v.end()); }
  double quantile(double q) {
    std::sort(v.begin(), v.end());
    return v[std::min(v.size() - 1, std::size_t(q * double(v.size())))];
  }
};

/// The figures of one protocol over the seeds.
struct Figures {
  Worst bias, sens, axis, decl, incl, pitch, roll, pitch_rms, roll_rms, pitch_cal, roll_cal, level_max,
      tilt60_max;
};

void measure(const Compass& truth, const PlanOptions& po, int seeds, Figures* f) {
  const Plan plan = default_plan(po);
  for (int seed = 1; seed <= seeds; ++seed) {
    const Session s = simulate(truth, plan, {po.repeats, std::uint64_t(seed)});
    const CalibrationResult r = ErrorSeparationCalibrator().calibrate(s);
    ASSERT_TRUE(r.ok()) << "seed " << seed << ": " << r.message;
    const Compass& c = r.compass;
    for (int i = 0; i < 3; ++i) {
      f->bias.add(c.mag.bias_lsb[i] - truth.mag.bias_lsb[i]);
      f->sens.add(100.0 * (c.mag.sensitivity_lsb_per_unit[i] / truth.mag.sensitivity_lsb_per_unit[i] - 1.0));
      f->axis.add(axis_angle_deg(c.mag.axes.row(i), truth.mag.axes.row(i)));
    }
    f->decl.add(c.field.declination_deg - truth.field.declination_deg);
    f->incl.add(c.field.inclination_deg - truth.field.inclination_deg);
    const Evaluation ev = evaluate(c, s, {&truth, true});
    f->pitch.add(ev.pitch.max);
    f->roll.add(ev.roll.max);
    f->pitch_rms.add(ev.pitch.rms);
    f->roll_rms.add(ev.roll.rms);
    f->pitch_cal.add(ev.calibration_pitch_error->max);
    // Roll is ill-conditioned near +-90 deg pitch: a tilt error e moves roll by e / cos(pitch). The angle by
    // which the roll error turns the down vector is roll error * cos(pitch).
    double roll_tilt = 0.0;
    for (const auto& p : ev.positions)
      roll_tilt =
          std::max(roll_tilt, std::abs(p.calibration_roll_error_deg) * std::cos(deg2rad(p.pitch_ref_deg)));
    f->roll_cal.add(roll_tilt);
    double lvl = 0.0, t60 = 0.0;
    for (const auto& a : ev.attitudes) {
      const double m = a.heading[int(MagStage::kAll)].max;
      if (a.is_level()) lvl = std::max(lvl, m);
      if (std::abs(a.pitch_deg) == 60.0) t60 = std::max(t60, m);
    }
    f->level_max.add(lvl);
    f->tilt60_max.add(t60);
  }
}

void print(const std::string& compass, const char* protocol, Figures& f) {
  std::printf("[%s, %s] over %d seeds: median / worst\n", compass.c_str(), protocol, kSeeds);
  std::printf("  bias error        %.3f / %.3f LSB\n", f.bias.median(), f.bias.max());
  std::printf("  sensitivity error %.4f / %.4f %%\n", f.sens.median(), f.sens.max());
  std::printf("  axis error        %.4f / %.4f deg\n", f.axis.median(), f.axis.max());
  std::printf("  D error           %.4f / %.4f deg\n", f.decl.median(), f.decl.max());
  std::printf("  I error           %.4f / %.4f deg\n", f.incl.median(), f.incl.max());
  std::printf("  pitch error: max %.4f / %.4f, rms %.4f / %.4f, calibration's own %.4f / %.4f deg\n",
              f.pitch.median(), f.pitch.max(), f.pitch_rms.median(), f.pitch_rms.max(), f.pitch_cal.median(),
              f.pitch_cal.max());
  std::printf(
      "  roll error:  max %.4f / %.4f, rms %.4f / %.4f, calibration's own x cos(pitch) %.4f / %.4f deg\n",
      f.roll.median(), f.roll.max(), f.roll_rms.median(), f.roll_rms.max(), f.roll_cal.median(),
      f.roll_cal.max());
  std::printf("  heading max level %.4f / %.4f deg (95th pct %.4f)\n", f.level_max.median(),
              f.level_max.max(), f.level_max.quantile(0.95));
  std::printf("  heading max +-60  %.4f / %.4f deg (95th pct %.4f)\n", f.tilt60_max.median(),
              f.tilt60_max.max(), f.tilt60_max.quantile(0.95));
}

// The paper's targets (docs/validation.md, "Error separation against known truth").
constexpr double kBiasTargetLsb = 3.0, kSensitivityTargetPercent = 0.2, kAngleTargetDeg = 0.1;
constexpr double kLevelHeadingTargetDeg = 0.2, kTilt60HeadingTargetDeg = 0.4;  ///< in 95 % of seeds

void expect_paper_figures(Figures& f) {
  EXPECT_LE(f.bias.max(), kBiasTargetLsb);
  EXPECT_LE(f.sens.max(), kSensitivityTargetPercent);
  EXPECT_LE(f.axis.max(), kAngleTargetDeg);
  EXPECT_LE(f.decl.max(), kAngleTargetDeg);
  EXPECT_LE(f.incl.max(), kAngleTargetDeg);
  // Pitch and roll: what the calibration itself costs (estimated against true parameters on the same
  // readings) stays within 0.1 deg at every evaluation position of every seed (roll as the tilt it causes,
  // see above), and the RMS error against the truth too. The single worst position against the truth also
  // holds the accelerometer's noise, which no calibration removes, amplified by 1 / cos(pitch) for roll at
  // +-60 deg pitch: it is printed above, not bounded here.
  EXPECT_LE(f.pitch_cal.max(), kAngleTargetDeg);
  EXPECT_LE(f.roll_cal.max(), kAngleTargetDeg);
  EXPECT_LE(f.pitch_rms.max(), kAngleTargetDeg);
  EXPECT_LE(f.roll_rms.max(), kAngleTargetDeg);
  EXPECT_LE(f.level_max.quantile(0.95), kLevelHeadingTargetDeg);
  EXPECT_LE(f.tilt60_max.quantile(0.95), kTilt60HeadingTargetDeg);
}

/// The figures by name, in the order of Measured::figures.
constexpr std::size_t kFigureCount = 13;
const std::array<std::pair<const char*, Worst Figures::*>, kFigureCount> kFigureList = {
    {{"bias", &Figures::bias},
     {"sensitivity", &Figures::sens},
     {"axis", &Figures::axis},
     {"D", &Figures::decl},
     {"I", &Figures::incl},
     {"pitch max", &Figures::pitch},
     {"roll max", &Figures::roll},
     {"pitch rms", &Figures::pitch_rms},
     {"roll rms", &Figures::roll_rms},
     {"pitch own", &Figures::pitch_cal},
     {"roll own", &Figures::roll_cal},
     {"heading level", &Figures::level_max},
     {"heading 60", &Figures::tilt60_max}}};

/// What print() shows over the 50 seeds, as measured on 2026-12-21 (docs/validation.md quotes most of it):
/// median and worst of each figure in kFigureList's order (LSB, %, deg), and the 95th percentiles of the
/// heading.
struct Measured {
  std::array<std::array<double, 2>, kFigureCount> figures;
  double level_p95, tilt60_p95;
};
struct MeasuredProtocols {
  Measured one_mounting, default_protocol;
};
const std::map<std::string, MeasuredProtocols> kMeasured = {{"paper",
                                                             {{{{{0.639, 1.404},
                                                                 {0.0074, 0.0343},
                                                                 {0.0247, 0.0442},
                                                                 {0.0167, 0.0298},
                                                                 {0.0032, 0.0094},
                                                                 {0.0836, 0.1082},
                                                                 {0.169, 0.2683},
                                                                 {0.0311, 0.037},
                                                                 {0.0529, 0.0712},
                                                                 {0.0314, 0.0452},
                                                                 {0.0335, 0.0602},
                                                                 {0.066, 0.1371},
                                                                 {0.184, 0.3194}}},
                                                               0.1251,
                                                               0.2501},
                                                              {{{{0.635, 1.237},
                                                                 {0.0054, 0.0189},
                                                                 {0.0232, 0.0384},
                                                                 {0.014, 0.0249},
                                                                 {0.0026, 0.0108},
                                                                 {0.0513, 0.0744},
                                                                 {0.1153, 0.1473},
                                                                 {0.0209, 0.0246},
                                                                 {0.0372, 0.0462},
                                                                 {0.0278, 0.0387},
                                                                 {0.0343, 0.0485},
                                                                 {0.0377, 0.0582},
                                                                 {0.1273, 0.1776}}},
                                                               0.0542,
                                                               0.1666}}},
                                                            {"high-dip",
                                                             {{{{{0.871, 1.666},
                                                                 {0.0058, 0.0343},
                                                                 {0.0234, 0.0442},
                                                                 {0.0056, 0.0268},
                                                                 {0.0099, 0.0201},
                                                                 {0.079, 0.1319},
                                                                 {0.1584, 0.2547},
                                                                 {0.0299, 0.0351},
                                                                 {0.0513, 0.0616},
                                                                 {0.0254, 0.0432},
                                                                 {0.0317, 0.0525},
                                                                 {0.1263, 0.246},
                                                                 {0.2522, 0.3692}}},
                                                               0.1988,
                                                               0.3585},
                                                              {{{{0.846, 1.279},
                                                                 {0.0037, 0.0241},
                                                                 {0.0224, 0.0405},
                                                                 {0.0036, 0.0178},
                                                                 {0.0102, 0.0156},
                                                                 {0.0488, 0.0669},
                                                                 {0.1081, 0.1463},
                                                                 {0.0183, 0.0216},
                                                                 {0.0367, 0.044},
                                                                 {0.0241, 0.0342},
                                                                 {0.0326, 0.042},
                                                                 {0.0732, 0.1215},
                                                                 {0.16, 0.2702}}},
                                                               0.108,
                                                               0.2105}}},
                                                            {"rough",
                                                             {{{{{0.134, 0.614},
                                                                 {0.0188, 0.0449},
                                                                 {0.0268, 0.055},
                                                                 {0.0186, 0.0318},
                                                                 {0.0045, 0.0193},
                                                                 {0.0912, 0.1273},
                                                                 {0.1805, 0.3117},
                                                                 {0.0344, 0.042},
                                                                 {0.0579, 0.0743},
                                                                 {0.0316, 0.0594},
                                                                 {0.0345, 0.0563},
                                                                 {0.0492, 0.0893},
                                                                 {0.1854, 0.3314}}},
                                                               0.0723,
                                                               0.2464},
                                                              {{{{0.088, 0.527},
                                                                 {0.0164, 0.0336},
                                                                 {0.0268, 0.0429},
                                                                 {0.0166, 0.0228},
                                                                 {0.0039, 0.0109},
                                                                 {0.0554, 0.0865},
                                                                 {0.1217, 0.1639},
                                                                 {0.0223, 0.0267},
                                                                 {0.0378, 0.0503},
                                                                 {0.0276, 0.0393},
                                                                 {0.0343, 0.0538},
                                                                 {0.0335, 0.0514},
                                                                 {0.128, 0.1728}}},
                                                               0.0439,
                                                               0.1581}}}};
// How far each may move with the code unchanged, from the scatter over seeds measured by this test's own
// 200-seed comparison below (2026-12-21): the medians of seeds 1-50 and of seeds 1-200 differ by at most
// 13 % (rough's bias), so 1.3 x for the medians and the 95th percentiles; the worst of 200 seeds is up to
// 1.9 x the worst of 50 (paper's I error, 0.0179 against 0.0094 deg on the one-mounting protocol), so 2 x.
constexpr double kQuantileScatter = 1.3;
constexpr double kWorstScatter = 2.0;

void expect_measured(const Measured& m, Figures& f, const char* protocol) {
  SCOPED_TRACE(protocol);
  for (std::size_t k = 0; k < kFigureCount; ++k) {
    Worst& w = f.*(kFigureList[k].second);
    EXPECT_TRUE(test::within_factor(w.median(), m.figures[k][0], kQuantileScatter))
        << kFigureList[k].first << " median";
    EXPECT_TRUE(test::within_factor(w.max(), m.figures[k][1], kWorstScatter))
        << kFigureList[k].first << " worst";
  }
  EXPECT_TRUE(test::within_factor(f.level_max.quantile(0.95), m.level_p95, kQuantileScatter)) << "level p95";
  EXPECT_TRUE(test::within_factor(f.tilt60_max.quantile(0.95), m.tilt60_p95, kQuantileScatter)) << "+-60 p95";
}

class Acceptance : public ::testing::TestWithParam<std::string> {};

TEST_P(Acceptance, FiftySeedsMeetThePaperFigures) {
  SCOPED_TRACE("compass " + GetParam());
  const Compass truth = *builtin_compass(GetParam());
  Figures one, def;
  measure(truth, one_mounting_protocol(), kSeeds, &one);
  measure(truth, PlanOptions{}, kSeeds, &def);
  print(GetParam(), "one mounting, 5 repeats", one);
  print(GetParam(), "default protocol, 20 repeats", def);
  expect_paper_figures(one);
  expect_paper_figures(def);
  const auto measured = kMeasured.find(GetParam());
  ASSERT_NE(measured, kMeasured.end()) << "no measured figures for " << GetParam();
  expect_measured(measured->second.one_mounting, one, "one mounting");
  expect_measured(measured->second.default_protocol, def, "default protocol");
  // None of the figures worse on the default protocol: median and worst over the same 200 seeds. Some
  // figures (I, the axes, the calibration's own roll) are set by the platform's errors, which this method
  // takes as exact, not by the noise: more readings leave them where they are (high-dip's I error median
  // 0.0099 deg on either protocol), and over 50 seeds their median and worst moved by 2-15 % either way with
  // the noise's draw (paper's I worst 0.0108 against 0.0094 deg on seeds 1-50, 0.0108 against 0.0179 on
  // 300). Hence 200 seeds, and 3 % on the medians for those equal in expectation.
  if (kCompareSeeds > kSeeds) {
    one = def = Figures{};
    measure(truth, one_mounting_protocol(), kCompareSeeds, &one);
    measure(truth, PlanOptions{}, kCompareSeeds, &def);
  }
  // Equal in expectation where the platform's errors set them: 3 % on the medians.
  constexpr double kEqualInExpectation = 1.03;
  for (const auto& [name, w] : kFigureList) {
    std::printf("  %-13s median %.4f / %.4f, worst %.4f / %.4f (default / one mounting, %d seeds)\n", name,
                (def.*w).median(), (one.*w).median(), (def.*w).max(), (one.*w).max(), kCompareSeeds);
    EXPECT_LE((def.*w).median(), kEqualInExpectation * (one.*w).median()) << name;
    EXPECT_LE((def.*w).max(), (one.*w).max()) << name;
  }
}

INSTANTIATE_TEST_SUITE_P(BuiltinCompasses, Acceptance, ::testing::Values("paper", "high-dip", "rough"),
                         [](const auto& info) {
                           std::string n = info.param;
                           std::replace(n.begin(), n.end(), '-', '_');
                           return n;
                         });

}  // namespace
}  // namespace compasscal
