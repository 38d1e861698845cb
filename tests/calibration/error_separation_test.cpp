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
