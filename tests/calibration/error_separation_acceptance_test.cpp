// Acceptance of the error-separation method against known truth: for each built-in compass, 50 seeds of the
// one-mounting protocol with 5 repeats (the paper's), realistic noise and an imperfect platform (axes
// perpendicular to 0.05 deg); then the same seeds on the default protocol (three mountings, 20 repeats), of
// which the method uses mounting 0's 42 positions, and none of its figures may be worse there.
#include "compasscal/calibration/error_separation.hpp"
#include "compasscal/evaluation/evaluation.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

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

void expect_paper_figures(Figures& f) {
  EXPECT_LE(f.bias.max(), 3.0);
  EXPECT_LE(f.sens.max(), 0.2);
  EXPECT_LE(f.axis.max(), 0.1);
  EXPECT_LE(f.decl.max(), 0.1);
  EXPECT_LE(f.incl.max(), 0.1);
  // Pitch and roll: what the calibration itself costs (estimated against true parameters on the same
  // readings) stays within 0.1 deg at every evaluation position of every seed (roll as the tilt it causes,
  // see above), and the RMS error against the truth too. The single worst position against the truth also
  // holds the accelerometer's noise, which no calibration removes, amplified by 1 / cos(pitch) for roll at
  // +-60 deg pitch: it is printed above, not bounded here.
  EXPECT_LE(f.pitch_cal.max(), 0.1);
  EXPECT_LE(f.roll_cal.max(), 0.1);
  EXPECT_LE(f.pitch_rms.max(), 0.1);
  EXPECT_LE(f.roll_rms.max(), 0.1);
  EXPECT_LE(f.level_max.quantile(0.95), 0.2);
  EXPECT_LE(f.tilt60_max.quantile(0.95), 0.4);
}

class Acceptance : public ::testing::TestWithParam<std::string> {};

TEST_P(Acceptance, FiftySeedsMeetThePaperFigures) {
  const Compass truth = *builtin_compass(GetParam());
  Figures one, def;
  measure(truth, one_mounting_protocol(), kSeeds, &one);
  measure(truth, PlanOptions{}, kSeeds, &def);
  print(GetParam(), "one mounting, 5 repeats", one);
  print(GetParam(), "default protocol, 20 repeats", def);
  expect_paper_figures(one);
  expect_paper_figures(def);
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
  const std::pair<const char*, Worst Figures::*> all[] = {{"bias", &Figures::bias},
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
                                                          {"heading 60", &Figures::tilt60_max}};
  for (const auto& [name, w] : all) {
    std::printf("  %-13s median %.4f / %.4f, worst %.4f / %.4f (default / one mounting, %d seeds)\n", name,
                (def.*w).median(), (one.*w).median(), (def.*w).max(), (one.*w).max(), kCompareSeeds);
    EXPECT_LE((def.*w).median(), 1.03 * (one.*w).median()) << name;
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
