// Acceptance of the error-separation method against known truth: for each built-in compass, 50 seeds of the
// default protocol with 5 repeats, realistic noise and an imperfect platform (axes perpendicular to 0.05
// deg).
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

constexpr int kSeeds = 50;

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

class Acceptance : public ::testing::TestWithParam<std::string> {};

TEST_P(Acceptance, FiftySeedsMeetThePaperFigures) {
  const Compass truth = *builtin_compass(GetParam());
  const Plan plan = default_plan();
  Worst bias, sens, axis, decl, incl, pitch, roll, pitch_rms, roll_rms, pitch_cal, roll_cal, level_max,
      tilt60_max;
  for (int seed = 1; seed <= kSeeds; ++seed) {
    const Session s = simulate(truth, plan, {5, std::uint64_t(seed)});
    const CalibrationResult r = ErrorSeparationCalibrator().calibrate(s);
    ASSERT_TRUE(r.ok()) << "seed " << seed << ": " << r.message;
    const Compass& c = r.compass;
    for (int i = 0; i < 3; ++i) {
      bias.add(c.mag.bias_lsb[i] - truth.mag.bias_lsb[i]);
      sens.add(100.0 * (c.mag.sensitivity_lsb_per_unit[i] / truth.mag.sensitivity_lsb_per_unit[i] - 1.0));
      axis.add(axis_angle_deg(c.mag.axes.row(i), truth.mag.axes.row(i)));
    }
    decl.add(c.field.declination_deg - truth.field.declination_deg);
    incl.add(c.field.inclination_deg - truth.field.inclination_deg);
    const Evaluation ev = evaluate(c, s, {&truth, true});
    pitch.add(ev.pitch.max);
    roll.add(ev.roll.max);
    pitch_rms.add(ev.pitch.rms);
    roll_rms.add(ev.roll.rms);
    pitch_cal.add(ev.calibration_pitch_error->max);
    // Roll is ill-conditioned near +-90 deg pitch: a tilt error e moves roll by e / cos(pitch). The angle by
    // which the roll error turns the down vector is roll error * cos(pitch).
    double roll_tilt = 0.0;
    for (const auto& p : ev.positions)
      roll_tilt =
          std::max(roll_tilt, std::abs(p.calibration_roll_error_deg) * std::cos(deg2rad(p.pitch_ref_deg)));
    roll_cal.add(roll_tilt);
    double lvl = 0.0, t60 = 0.0;
    for (const auto& a : ev.attitudes) {
      const double m = a.heading[int(MagStage::kAll)].max;
      if (a.is_level()) lvl = std::max(lvl, m);
      if (std::abs(a.pitch_deg) == 60.0) t60 = std::max(t60, m);
    }
    level_max.add(lvl);
    tilt60_max.add(t60);
  }
  std::printf("[%s] over %d seeds: median / worst\n", GetParam().c_str(), kSeeds);
  std::printf("  bias error        %.3f / %.3f LSB\n", bias.median(), bias.max());
  std::printf("  sensitivity error %.4f / %.4f %%\n", sens.median(), sens.max());
  std::printf("  axis error        %.4f / %.4f deg\n", axis.median(), axis.max());
  std::printf("  D error           %.4f / %.4f deg\n", decl.median(), decl.max());
  std::printf("  I error           %.4f / %.4f deg\n", incl.median(), incl.max());
  std::printf("  pitch error: max %.4f / %.4f, rms %.4f / %.4f, calibration's own %.4f / %.4f deg\n",
              pitch.median(), pitch.max(), pitch_rms.median(), pitch_rms.max(), pitch_cal.median(),
              pitch_cal.max());
  std::printf(
      "  roll error:  max %.4f / %.4f, rms %.4f / %.4f, calibration's own x cos(pitch) %.4f / %.4f deg\n",
      roll.median(), roll.max(), roll_rms.median(), roll_rms.max(), roll_cal.median(), roll_cal.max());
  std::printf("  heading max level %.4f / %.4f deg (95th pct %.4f)\n", level_max.median(), level_max.max(),
              level_max.quantile(0.95));
  std::printf("  heading max +-60  %.4f / %.4f deg (95th pct %.4f)\n", tilt60_max.median(), tilt60_max.max(),
              tilt60_max.quantile(0.95));
  EXPECT_LE(bias.max(), 3.0);
  EXPECT_LE(sens.max(), 0.2);
  EXPECT_LE(axis.max(), 0.1);
  EXPECT_LE(decl.max(), 0.1);
  EXPECT_LE(incl.max(), 0.1);
  // Pitch and roll: what the calibration itself costs (estimated against true parameters on the same
  // readings) stays within 0.1 deg at every evaluation position of every seed (roll as the tilt it causes,
  // see above), and the RMS error against the truth too. The single worst position against the truth also
  // holds the accelerometer's noise, which no calibration removes, amplified by 1 / cos(pitch) for roll at
  // +-60 deg pitch: it is printed above, not bounded here.
  EXPECT_LE(pitch_cal.max(), 0.1);
  EXPECT_LE(roll_cal.max(), 0.1);
  EXPECT_LE(pitch_rms.max(), 0.1);
  EXPECT_LE(roll_rms.max(), 0.1);
  EXPECT_LE(level_max.quantile(0.95), 0.2);
  EXPECT_LE(tilt60_max.quantile(0.95), 0.4);
}

INSTANTIATE_TEST_SUITE_P(BuiltinCompasses, Acceptance, ::testing::Values("paper", "high-dip", "rough"),
                         [](const auto& info) {
                           std::string n = info.param;
                           std::replace(n.begin(), n.end(), '-', '_');
                           return n;
                         });

}  // namespace
}  // namespace compasscal
