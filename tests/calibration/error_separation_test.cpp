#include "compasscal/calibration/error_separation.hpp"
#include "compasscal/core/heading.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace compasscal {
namespace {

double axis_angle_deg(const Vec3& a, const Vec3& b) {
  return rad2deg(std::atan2(a.cross(b).norm(), a.dot(b)));
}

/// The estimated magnetometer and field against the truth: bias and sensitivity to `tol_lsb` (LSB, LSB/unit),
/// sensor axes, D and I to `tol_deg`.
void expect_recovers(const Compass& est, const Compass& truth, double tol_lsb, double tol_deg) {
  EXPECT_NEAR(est.field.declination_deg, truth.field.declination_deg, tol_deg);
  EXPECT_NEAR(est.field.inclination_deg, truth.field.inclination_deg, tol_deg);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(est.mag.bias_lsb[i], truth.mag.bias_lsb[i], tol_lsb) << "axis " << i;
    EXPECT_NEAR(est.mag.sensitivity_lsb_per_unit[i], truth.mag.sensitivity_lsb_per_unit[i], tol_lsb)
        << "axis " << i;
    EXPECT_LT(axis_angle_deg(est.mag.axes.row(i), truth.mag.axes.row(i)), tol_deg) << "axis " << i;
  }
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
  // In mounting 0, as the method looks (the other mountings' positions are the joint method's).
  const Plan plan = default_plan();
  std::vector<Vec3> enc;
  for (const auto& p : plan.positions)
    if (p.phase != kPhaseEval && is_first_mounting(p.mounting)) enc.push_back(p.enc_deg);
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
  ASSERT_TRUE(r.ok()) << r.message;
  expect_recovers(r.compass, truth, 1e-6, 1e-7);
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
    // With soft iron the harmonics see the rows of T = Mk Mo S, not the sensor's own axes.
    if (!c.mag.soft_iron.isIdentity(0.0)) continue;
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
  // Reversing all axes and the field gives the same harmonics; the solution keeps the axes near x_b, y_b,
  // z_b.
  Compass c = paper_compass();
  c.field.declination_deg = 170.0;
  c.field.inclination_deg = -50.0;
  const AxesAndField af = separate_axes_and_field(exact_sweeps(c), {});
  ASSERT_TRUE(af.ok) << af.message;
  EXPECT_GT(af.axes.diagonal().minCoeff(), 0.99);
  EXPECT_NEAR(af.declination_deg, 170.0, 1e-7);
  EXPECT_NEAR(af.inclination_deg, -50.0, 1e-7);
}

TEST(ErrorSeparationStepC, LevelTrueComponentsAreThePapersEq7) {
  // Paper eq. 7, for a level case turned about z_p to alpha (clockwise here, hence the sign of the sine
  // term): H_i = u_ix cos I cos(alpha - D) - u_iy cos I sin(alpha - D) + u_iz sin I.
  const Compass c = paper_compass();
  std::vector<Mat3> R;
  std::vector<double> alpha;
  for (int k = 0; k < 24; ++k) {
    alpha.push_back(15.0 * k);
    R.push_back(nominal_R_l_b(Vec3(0.0, 0.0, alpha.back())));
  }
  const Eigen::MatrixX3d H = field_on_sensor_axes(c.mag.axes, c.field.H_l(), R);
  const double I = deg2rad(c.field.inclination_deg), D = deg2rad(c.field.declination_deg);
  for (std::size_t p = 0; p < R.size(); ++p)
    for (int i = 0; i < 3; ++i) {
      const Vec3 u = c.mag.axes.row(i).transpose();
      const double a = deg2rad(alpha[p]);
      EXPECT_NEAR(
          H(Eigen::Index(p), i),
          u.x() * std::cos(I) * std::cos(a - D) - u.y() * std::cos(I) * std::sin(a - D) + u.z() * std::sin(I),
          1e-12);
    }
}

TEST(ErrorSeparation, AKnownImperfectPlatformIsUsedByEveryStep) {
  // A badly made platform (0.5 deg axes, 1-2 deg mounting, a tilted base), known to the method: noise-free
  // data give back the truth exactly.
  Compass truth = paper_compass();
  truth.mag.noise_lsb = truth.mag.resolution_lsb = 0.0;
  truth.acc.noise_lsb = truth.acc.resolution_lsb = 0.0;
  truth.platform.nonperp_yz_deg = 0.5;
  truth.platform.nonperp_xz_deg = -0.4;
  truth.platform.nonperp_xy_deg = 0.3;
  truth.platform.base_tilt_x_deg = 0.2;
  truth.platform.base_tilt_y_deg = -0.3;
  truth.platform.mount_deg = Vec3(1.0, -1.5, 2.0);
  truth.platform.encoder_resolution_deg = 0.0;
  const Session s = simulate(truth, default_plan(), {1, 1});
  ErrorSeparationOptions o;
  o.platform = truth.platform;
  const CalibrationResult r = ErrorSeparationCalibrator(o).calibrate(s);
  ASSERT_TRUE(r.ok()) << r.message;
  expect_recovers(r.compass, truth, 1e-5, 1e-6);
  for (int i = 0; i < 3; ++i) EXPECT_LT(report_of<ErrorSeparationReport>(r)->response[i].residual_std, 1e-6);
  // Without the platform model the same data leave visible misfit.
  const CalibrationResult naive = ErrorSeparationCalibrator().calibrate(s);
  ASSERT_TRUE(naive.ok()) << naive.message;
  EXPECT_GT(report_of<ErrorSeparationReport>(naive)->response[0].residual_std, 1.0);
  bool misfit_noted = false;
  for (const auto& n : naive.notes)
    misfit_noted |= n.find("misfit the model beyond their noise") != std::string::npos;
  EXPECT_TRUE(misfit_noted);
  for (const auto& n : r.notes) EXPECT_EQ(n.find("misfit the model"), std::string::npos) << n;
}

TEST(ErrorSeparation, AHandSetPlatformsSettingErrorsKeepTheSweeps) {
  Compass truth = paper_compass();
  truth.platform.setting_error_deg = 0.01;  // the operator sets each encoder to 0.01 deg (1 sigma)
  const Session s = simulate(truth, default_plan(), {5, 8});
  const CalibrationResult r = ErrorSeparationCalibrator().calibrate(s);
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_EQ(report_of<ErrorSeparationReport>(r)->sweeps.size(), 3u);
  EXPECT_NEAR(r.compass.field.declination_deg, 2.7, 0.1);
  EXPECT_NEAR(r.compass.field.inclination_deg, 44.1, 0.1);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(r.compass.mag.bias_lsb[i], truth.mag.bias_lsb[i], 3.0);
    EXPECT_LT(axis_angle_deg(r.compass.mag.axes.row(i), truth.mag.axes.row(i)), 0.1);
  }
}

TEST(ErrorSeparation, WithoutRepeatsTheNoiseComesFromTheResiduals) {
  const Session s = simulate(paper_compass(), default_plan(), {1, 9});
  const CalibrationResult r = ErrorSeparationCalibrator().calibrate(s);
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_GT(r.quality.mag_noise_lsb, 1.0);  // the truth is 2 LSB per reading
  EXPECT_LT(r.quality.mag_noise_lsb, 4.0);
  EXPECT_GT(r.quality.acc_noise_lsb, 0.4);  // the truth is 1 LSB
  EXPECT_LT(r.quality.acc_noise_lsb, 2.5);
  bool noted = false;
  for (const auto& n : r.notes) noted |= n.find("no repeated readings") != std::string::npos;
  EXPECT_TRUE(noted);
}

TEST(ErrorSeparation, OutputsInAnyUnitAreJudgedAlike) {
  // The same session with the outputs scaled to another unit (as a driver reporting uT or gauss would).
  Session s = simulate(paper_compass(), default_plan(), {5, 10});
  for (Reading& r : s.readings) r.mag *= 1e-3;
  s.metadata.erase("mag_saturation_lsb");
  const CalibrationResult r = ErrorSeparationCalibrator().calibrate(s);
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_NEAR(r.compass.mag.sensitivity_lsb_per_unit.x(), 3.269025, 0.01);
  // and a disturbance is still found
  for (Reading& rd : s.readings)
    if (rd.position == 5) {
      rd.mag.x() += 0.25;
      break;
    }
  const CalibrationResult d = ErrorSeparationCalibrator().calibrate(s);
  ASSERT_FALSE(d.ok());
  EXPECT_NE(d.message.find("disagree far beyond the noise"), std::string::npos) << d.message;
}

}  // namespace
}  // namespace compasscal
