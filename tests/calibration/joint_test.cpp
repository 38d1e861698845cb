// The joint maximum-likelihood method against known truth: exact recovery on noise-free data with the
// platform's own errors, what one mounting cannot tell, a disturbed position, refusals with their status.
#include "compasscal/calibration/joint.hpp"
#include "compasscal/calibration/methods.hpp"
#include "compasscal/evaluation/evaluation.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdio>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>

namespace compasscal {
namespace {

using ::testing::HasSubstr;

Compass noise_free(Compass c) {
  c.mag.noise_lsb = c.acc.noise_lsb = 0.0;
  c.mag.resolution_lsb = c.acc.resolution_lsb = 0.0;
  c.platform.encoder_resolution_deg = 0.0;
  return c;
}

double angle_deg(const Vec3& a, const Vec3& b) {
  return rad2deg(std::atan2(a.cross(b).norm(), a.dot(b)));
}

TEST(Joint, RecoversEveryParameterAndThePlatformErrorsOnNoiseFreeData) {
  // The paper's platform errors (axes off perpendicular, base out of level), the case mounted exactly.
  Compass truth = noise_free(paper_compass());
  truth.platform.mount_deg = Vec3::Zero();
  const Session s = simulate(truth, default_plan(one_mounting_protocol()), {1, 3});
  const CalibrationResult r = JointCalibrator().calibrate(s);
  ASSERT_TRUE(r.ok()) << r.message;
  const Compass& c = r.compass;
  EXPECT_LT((c.mag.matrix() - truth.mag.matrix()).norm(), 1e-5);
  EXPECT_LT((c.mag.bias_lsb - truth.mag.bias_lsb).norm(), 1e-5);
  EXPECT_LT((c.acc.matrix - truth.acc.matrix).norm(), 1e-10);
  EXPECT_LT((c.acc.offset_g - truth.acc.offset_g).norm(), 1e-8);
  EXPECT_NEAR(c.field.declination_deg, truth.field.declination_deg, 1e-6);
  EXPECT_NEAR(c.field.inclination_deg, truth.field.inclination_deg, 1e-6);
  EXPECT_NEAR(c.platform.nonperp_yz_deg, truth.platform.nonperp_yz_deg, 1e-6);
  EXPECT_NEAR(c.platform.nonperp_xz_deg, truth.platform.nonperp_xz_deg, 1e-6);
  EXPECT_NEAR(c.platform.nonperp_xy_deg, truth.platform.nonperp_xy_deg, 1e-6);
  EXPECT_NEAR(c.platform.base_tilt_x_deg, truth.platform.base_tilt_x_deg, 1e-6);
  EXPECT_NEAR(c.platform.base_tilt_y_deg, truth.platform.base_tilt_y_deg, 1e-6);
  ASSERT_TRUE(report_of<JointReport>(r));
  EXPECT_THAT(
      report_of<JointReport>(r)->platform_freed,
      ::testing::IsSupersetOf({"nonperp_yz", "nonperp_xz", "nonperp_xy", "base_tilt_x", "base_tilt_y"}));
  // One mounting: the mount is confounded with the triads' rotation, so it is held and said so.
  EXPECT_THAT(report_of<JointReport>(r)->platform_held,
              ::testing::ElementsAre("mount_x", "mount_y", "mount_z"));
  bool said = false;
  for (const auto& n : r.notes) said |= n.find("confounded") != std::string::npos;
  EXPECT_TRUE(said);
  // The error-separation method, which takes the platform as perfect, is off by the platform's errors.
  const CalibrationResult es = ErrorSeparationCalibrator().calibrate(s);
  ASSERT_TRUE(es.ok());
  EXPECT_GT((es.compass.mag.bias_lsb - truth.mag.bias_lsb).norm(),
            100 * (c.mag.bias_lsb - truth.mag.bias_lsb).norm());
}

TEST(Joint, ParameterVectorAndCovarianceAreComplete) {
  const Compass truth = paper_compass();
  // One mounting: the mount is held.
  const Session s = simulate(truth, default_plan(one_mounting_protocol()), {5, 11});
  const CalibrationResult r = JointCalibrator().calibrate(s);
  ASSERT_TRUE(r.ok()) << r.message;
  const ParameterVector& p = r.parameters;
  ASSERT_EQ(p.size(), kCoreParameterCount + kPlatformErrorCount);
  EXPECT_EQ(p.names[kParamMagB], "mag_b_x");
  EXPECT_EQ(p.names[kCoreParameterCount], "platform_base_tilt_x");
  ASSERT_EQ(p.covariance.rows(), p.size());
  EXPECT_LT((p.covariance - p.covariance.transpose()).norm(), 1e-9 * p.covariance.norm());
  // Positive semi-definite, and every free parameter has a positive variance.
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(p.covariance);
  EXPECT_GT(eig.eigenvalues().minCoeff(), -1e-12 * eig.eigenvalues().maxCoeff());
  for (int i = 0; i < kCoreParameterCount; ++i) EXPECT_GT(p.std_dev(i), 0.0) << p.names[std::size_t(i)];
  // A held parameter has none.
  EXPECT_EQ(p.std_dev(p.index("platform_mount_z")), 0.0);
  EXPECT_GT(p.std_dev(p.index("platform_nonperp_xy")), 0.0);
  // The chi2 of a model that holds is about 1 per degree of freedom.
  EXPECT_GT(report_of<JointReport>(r)->chi2_dof, 0.6);
  EXPECT_LT(report_of<JointReport>(r)->chi2_dof, 1.6);
  EXPECT_TRUE(report_of<JointReport>(r)->outliers.empty());
}

TEST(Joint, ADisturbedPositionIsNamedAndDoesNotPullTheFit) {
  const Compass truth = paper_compass();
  const Session clean = simulate(truth, default_plan(), {5, 21});
  Session s = clean;
  // A field of 5 % of the earth's at position 17 (sweep_y), steady over its readings: the repeats agree, so
  // only the fit can see it.
  for (Reading& rd : s.readings)
    if (rd.position == 17) rd.mag += Vec3(0.03, -0.03, 0.025) * 3200.0;
  const CalibrationResult r0 = JointCalibrator().calibrate(clean);
  const CalibrationResult r = JointCalibrator().calibrate(s);
  ASSERT_TRUE(r0.ok() && r.ok()) << r.message;
  ASSERT_FALSE(report_of<JointReport>(r)->outliers.empty());
  EXPECT_EQ(report_of<JointReport>(r)->outliers.front().position, 17);
  EXPECT_EQ(report_of<JointReport>(r)->outliers.front().phase, "sweep_y");
  EXPECT_LT(report_of<JointReport>(r)->outliers.front().weight, 0.1);
  const Evaluation e0 = evaluate(r0.compass, clean, {&truth, true});
  const Evaluation e = evaluate(r.compass, clean, {&truth, true});
  std::printf(
      "[joint, one position disturbed by 5 %% of the field] own heading error RMS %.4f deg against %.4f "
      "undisturbed (%.2f x); the position's weight %.3f\n",
      e.calibration_error->rms, e0.calibration_error->rms,
      e.calibration_error->rms / e0.calibration_error->rms,
      report_of<JointReport>(r)->outliers.front().weight);
  EXPECT_LT(e.calibration_error->rms, 1.5 * e0.calibration_error->rms)
      << e.calibration_error->rms << " against " << e0.calibration_error->rms;
  // Without the robust loss the same position pulls the fit.
  JointOptions plain;
  plain.loss = Loss::kNone;
  const CalibrationResult rn = JointCalibrator(plain).calibrate(s);
  ASSERT_TRUE(rn.ok());
  const Evaluation en = evaluate(rn.compass, clean, {&truth, true});
  EXPECT_GT(en.calibration_error->rms, 2.0 * e.calibration_error->rms);
}

TEST(Joint, RefusesAMountItCannotSeparate) {
  JointOptions o;
  o.platform_errors = platform_errors_from_string("nonperp_xy,mount_x").value();
  const CalibrationResult r = JointCalibrator(o).calibrate(
      simulate(paper_compass(), default_plan(one_mounting_protocol()), {3, 1}));  // one mounting
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status, CalibrationStatus::kNotIdentifiable);
  EXPECT_EQ(r.hint.parameter, "platform_mount_x");
  EXPECT_THAT(r.message, HasSubstr("mount_x is not determined"));
}

TEST(Joint, ASolveThatDoesNotConvergeIsRefused) {
  JointOptions o;
  o.max_iterations = 1;
  Compass truth = paper_compass();
  truth.platform.nonperp_xy_deg = 0.5;  // far from the start, so one iteration cannot converge
  const CalibrationResult r = JointCalibrator(o).calibrate(simulate(truth, default_plan(), {3, 1}));
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status, CalibrationStatus::kNotConverged);
  EXPECT_THAT(r.message, HasSubstr("NO_CONVERGENCE"));
}

TEST(Joint, BadOptionsAreRefusedByTheFactory) {
  MethodOptions m;
  std::string error;
  EXPECT_FALSE(platform_errors_from_string("nonperp_xy,mount_q", &error));
  EXPECT_THAT(error, HasSubstr("platform error 'mount_q' is not one of auto, none or a list of base_tilt_x"));
  const std::optional<PlatformErrorChoice> listed = platform_errors_from_string("mount_z,base_tilt_x");
  ASSERT_TRUE(listed);
  EXPECT_EQ(listed->mode, PlatformErrorChoice::Mode::kListed);
  EXPECT_EQ(listed->listed, (std::vector<PlatformError>{kMountZ, kBaseTiltX}));
  EXPECT_EQ(to_string(*listed), "mount_z,base_tilt_x");
  EXPECT_EQ(to_string(platform_errors_from_string("none").value()), "none");
  EXPECT_EQ(to_string(platform_errors_from_string("auto").value()), "auto");
  m.joint.platform_errors.listed = {PlatformError(kPlatformErrorCount)};
  EXPECT_EQ(make_calibrator("joint", m, &error), nullptr);
}

TEST(Joint, SoftIronIsAbsorbedAndSaidToBeInseparable) {
  Compass truth = paper_compass();
  truth.mag.soft_iron << 1.0, 0.015, -0.01, 0.015, 0.99, 0.012, -0.01, 0.012, 1.01;
  truth.platform.mount_deg = Vec3::Zero();  // one mounting: a mount would rotate T (Joint.Recovers...)
  const Session s = simulate(truth, default_plan(), {5, 4});
  JointOptions o;
  o.soft_iron = true;
  const CalibrationResult r = JointCalibrator(o).calibrate(s);
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_TRUE(report_of<JointReport>(r)->soft_iron);
  // The whole matrix T = Mk Mo S is found (to the noise: about 0.26 LSB of 3200 per element, 2.4e-4 of |T| in
  // all for 5 repeats), not its factors.
  EXPECT_LT((r.compass.mag.matrix() - truth.mag.matrix()).norm() / truth.mag.matrix().norm(), 4e-4);
  EXPECT_THAT(r.assumptions.front(), HasSubstr("not separable"));
  const Evaluation ev = evaluate(r.compass, s, {&truth, true});
  EXPECT_LT(ev.calibration_error->max, 0.15);
  // Each row's direction still has a standard error.
  EXPECT_GT(axis_uncertainty(r.parameters, r.compass.mag.matrix(), 0).direction_std_deg, 0.0);
  (void)angle_deg;
}

TEST(Joint, ChainRuleJacobiansGiveTheAutodiffSolution) {
  // The fit's residual Jacobians by the chain rule (PositionCost) against automatic differentiation of the
  // whole model: the same estimate, and the same covariance (which is the Jacobian's at the solution), with T
  // as Mk Mo and general.
  const Compass truth = *builtin_compass("soft-iron");
  PlanOptions po;
  po.mountings = {"0", "z180", "x180"};
  const Session s = simulate(truth, default_plan(po), {5, 11});
  for (bool soft : {false, true}) {
    JointOptions fast, reference;
    fast.soft_iron = reference.soft_iron = soft;
    reference.autodiff = true;
    const CalibrationResult a = JointCalibrator(fast).calibrate(s);
    const CalibrationResult b = JointCalibrator(reference).calibrate(s);
    ASSERT_TRUE(a.ok() && b.ok()) << a.message << " / " << b.message;
    for (int k = 0; k < a.parameters.size(); ++k) {
      const double scale = std::max(1e-12, std::abs(b.parameters.value[k]) + b.parameters.std_dev(k));
      EXPECT_NEAR(a.parameters.value[k], b.parameters.value[k], 1e-8 * scale)
          << a.parameters.names[std::size_t(k)] << (soft ? " (general T)" : "");
      EXPECT_NEAR(a.parameters.std_dev(k), b.parameters.std_dev(k), 1e-6 * b.parameters.std_dev(k) + 1e-15)
          << a.parameters.names[std::size_t(k)] << (soft ? " (general T)" : "");
    }
  }
}

TEST(Joint, ADesignedProtocolWithoutSweepsStartsFromTheClosedFormSolution) {
  // Positions error separation cannot use (no sweeps): the closed-form linear start, then the same fit.
  const Compass truth = noise_free(paper_compass());
  PlanOptions po;
  po.mounting_sweeps = true;
  Plan plan;
  for (const PlanPosition& p : default_plan(po).positions)
    if (p.phase == kPhaseAccel || p.phase == kPhaseMountingSweepY || p.phase == kPhaseMountingSweepX ||
        (p.phase == kPhaseSweepZ && p.position % 3 == 0))
      plan.positions.push_back(p);
  const Session s = simulate(truth, plan, {1, 2});
  const CalibrationResult r = JointCalibrator().calibrate(s);
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_THAT(r.notes.front(), HasSubstr("closed-form linear solution"));
  EXPECT_NEAR(r.compass.field.declination_deg, truth.field.declination_deg, 1e-6);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(r.compass.mag.bias_lsb[i], truth.mag.bias_lsb[i], 1e-4);
  // Too few positions for either start: refused, both reasons given.
  plan.positions.resize(8);
  const CalibrationResult few = JointCalibrator().calibrate(simulate(truth, plan, {1, 2}));
  EXPECT_FALSE(few.ok());
  EXPECT_THAT(few.message, HasSubstr("nor the closed-form start"));
}

}  // namespace
}  // namespace compasscal
