#include "compasscal/calibration/error_separation.hpp"
#include "compasscal/heading.hpp"
#include "compasscal/plan.hpp"
#include "compasscal/simulator.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace compasscal {
namespace {

double axis_angle_deg(const Vec3& a, const Vec3& b) {
  return rad2deg(std::atan2(a.cross(b).norm(), a.dot(b)));
}

TEST(Harmonic, RecoversCoefficientsAndMaximum) {
  std::vector<double> ang, out;
  for (int k = 0; k < 12; ++k) {
    const double a = deg2rad(30.0 * k);
    ang.push_back(a);
    out.push_back(100.0 + 2000.0 * std::cos(a - deg2rad(37.5)));
  }
  const HarmonicFit f = fit_harmonic(ang, out);
  EXPECT_NEAR(f.c0, 100.0, 1e-9);
  EXPECT_NEAR(f.amplitude(), 2000.0, 1e-9);
  EXPECT_NEAR(f.max_angle_deg(), 37.5, 1e-9);
  EXPECT_NEAR(f.residual_std, 0.0, 1e-9);
}

TEST(Harmonic, FindsTheThreeSweepsOfTheDefaultPlan) {
  const Plan plan = default_plan();
  std::vector<Vec3> enc;
  for (const auto& p : plan.positions)
    if (p.phase != kPhaseEval) enc.push_back(p.enc_deg);
  const std::vector<Sweep> sweeps = find_sweeps(enc);
  ASSERT_EQ(sweeps.size(), 3u);
  EXPECT_EQ(sweeps[0].turning_axis, 2);
  EXPECT_EQ(sweeps[1].turning_axis, 1);
  EXPECT_EQ(sweeps[2].turning_axis, 0);
}

TEST(ErrorSeparation, NoiseFreeRecoversTheTruth) {
  Compass truth = paper_compass();
  truth.mag.noise_lsb = truth.mag.resolution_lsb = 0.0;
  truth.acc.noise_lsb = truth.acc.resolution_lsb = 0.0;
  truth.platform = PlatformModel{};
  const Session s = simulate(truth, default_plan(), {1, 1});
  const CalibrationResult r = ErrorSeparationCalibrator().calibrate(s);
  ASSERT_TRUE(r.ok) << r.message;
  EXPECT_NEAR(r.compass.field.declination_deg, 2.7, 1e-7);
  EXPECT_NEAR(r.compass.field.inclination_deg, 44.1, 1e-7);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(r.compass.mag.bias_lsb[i], truth.mag.bias_lsb[i], 1e-6);
    EXPECT_NEAR(r.compass.mag.sensitivity_lsb_per_unit[i], truth.mag.sensitivity_lsb_per_unit[i], 1e-6);
    EXPECT_LT(axis_angle_deg(r.compass.mag.axes.row(i), truth.mag.axes.row(i)), 1e-7);
  }
  EXPECT_TRUE(r.compass.acc.matrix.isApprox(truth.acc.matrix, 1e-9));
}

}  // namespace
}  // namespace compasscal

namespace compasscal {
namespace {

/// Exact harmonics of a compass over the sweeps of the default plan (noise-free, perfect platform).
std::vector<SweepReport> exact_sweeps(const Compass& c) {
  std::vector<Vec3> enc;
  for (const auto& p : default_plan().positions)
    if (p.phase != kPhaseEval) enc.push_back(p.enc_deg);
  std::vector<SweepReport> out;
  for (const Sweep& s : find_sweeps(enc)) {
    SweepReport r;
    r.sweep = s;
    std::vector<double> ang;
    std::array<std::vector<double>, 3> y;
    for (std::size_t m : s.members) {
      ang.push_back(deg2rad(enc[m][s.turning_axis]));
      const Vec3 raw = c.mag.distort(nominal_R_l_b(enc[m]).transpose() * c.field.H_l());
      for (int i = 0; i < 3; ++i) y[i].push_back(raw[i]);
    }
    for (int i = 0; i < 3; ++i) r.axes[i] = fit_harmonic(ang, y[i]);
    out.push_back(r);
  }
  return out;
}

TEST(ErrorSeparationStepB, AxesAndFieldFromExactHarmonics) {
  for (const std::string& name : builtin_compass_names()) {
    const Compass c = *builtin_compass(name);
    const AxesAndField af = separate_axes_and_field(exact_sweeps(c), {});
    ASSERT_TRUE(af.ok) << name << ": " << af.message;
    EXPECT_NEAR(af.declination_deg, c.field.declination_deg, 1e-7) << name;
    EXPECT_NEAR(af.inclination_deg, c.field.inclination_deg, 1e-7) << name;
    for (int i = 0; i < 3; ++i) {
      EXPECT_LT((af.axes.row(i) - c.mag.axes.row(i)).norm(), 1e-9) << name;
      EXPECT_NEAR(af.gains.row(i).norm(), c.mag.sensitivity_lsb_per_unit[i], 1e-5) << name;
    }
  }
}

TEST(ErrorSeparationStepB, TheSignIsFixedByTheAxesNearTheirBodyAxes) {
  // Reversing all axes and the field gives the same harmonics; the solution keeps the axes near x_b, y_b, z_b.
  Compass c = paper_compass();
  c.field.declination_deg = 170.0;
  c.field.inclination_deg = -50.0;
  const AxesAndField af = separate_axes_and_field(exact_sweeps(c), {});
  ASSERT_TRUE(af.ok) << af.message;
  EXPECT_GT(af.axes.diagonal().minCoeff(), 0.99);
  EXPECT_NEAR(af.declination_deg, 170.0, 1e-7);
  EXPECT_NEAR(af.inclination_deg, -50.0, 1e-7);
}

TEST(ErrorSeparationStepC, TrueComponentsMatchTheNoiseFreeOutputs) {
  const Compass c = paper_compass();
  std::vector<Mat3> R;
  for (const Vec3& e : {Vec3(0, 0, 0), Vec3(30, -45, 120), Vec3(-170, 80, 359)}) R.push_back(c.platform.R_l_b(e));
  const Eigen::MatrixX3d H = true_field_components(c.mag.axes, c.field.H_l(), R);
  for (std::size_t p = 0; p < R.size(); ++p) {
    const Vec3 raw = c.mag.distort(R[p].transpose() * c.field.H_l());
    for (int i = 0; i < 3; ++i)
      EXPECT_NEAR(raw[i], c.mag.sensitivity_lsb_per_unit[i] * H(Eigen::Index(p), i) + c.mag.bias_lsb[i], 1e-9);
  }
}

}  // namespace
}  // namespace compasscal
