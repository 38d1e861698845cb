// `diff` with calibrations whose T was fitted as a general matrix (the joint method with soft iron): T's
// split into sensitivities and axes is not the sensor's own, so T is compared whole, as heading sees it.
#include "compasscal/evaluation/calibration_diff.hpp"
#include "compasscal/calibration/joint.hpp"
#include "compasscal/core/rotation.hpp"
#include "compasscal/io/calibration_json.hpp"
#include "compasscal/io/calibration_record.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"

#include <gtest/gtest.h>

#include <string>

namespace compasscal {
namespace {

TEST(MatrixChange, ARotationACommonScaleAndAStretchAreToldApart) {
  const Compass c = *builtin_compass("paper");
  const Mat3 T = c.mag.matrix();
  MatrixChange m = matrix_change(T, T * Rz(deg2rad(0.5)));
  EXPECT_NEAR(m.rotation_deg, 0.5, 1e-9);
  EXPECT_NEAR(std::abs(m.rotation_axis_b.z()), 1.0, 1e-9);
  EXPECT_NEAR(m.stretch_pct, 0.0, 1e-9);
  EXPECT_NEAR(m.common_scale_pct, 0.0, 1e-9);
  m = matrix_change(T, 1.02 * T);
  EXPECT_NEAR(m.common_scale_pct, 2.0, 1e-9);
  EXPECT_NEAR(m.rotation_deg, 0.0, 1e-9);
  EXPECT_NEAR(m.stretch_pct, 0.0, 1e-9);
  EXPECT_NEAR(m.relative_change_pct, 2.0, 1e-9);
  m = matrix_change(T, T * Vec3(1.01, 1.0, 1.0).asDiagonal());
  EXPECT_NEAR(m.stretch_pct, 1.0, 1e-9);
  EXPECT_NEAR(m.rotation_deg, 0.0, 1e-9);
}

TEST(Diff, WithAGeneralTScaleAndAxesGiveWayToTAsAWhole) {
  Compass a = *builtin_compass("paper");
  Compass b = a;
  b.mag.sensitivity_lsb_per_unit *= 1.02;  // a common scale: heading does not see it
  CalibrationDiff d = compare_calibrations(a, b);
  ASSERT_TRUE(d.separable);
  EXPECT_EQ(d.groups[1].group, "scale");
  EXPECT_EQ(d.groups[2].group, "axes");
  d = compare_calibrations(a, b, {false, true});
  EXPECT_FALSE(d.separable);
  EXPECT_NE(d.not_separable.find("the new calibration"), std::string::npos) << d.not_separable;
  ASSERT_EQ(d.groups.size(), 4u);
  EXPECT_EQ(d.groups[1].group, "T");
  EXPECT_NEAR(d.T.common_scale_pct, 2.0, 1e-9);
  EXPECT_LT(d.groups[1].heading_max_deg, 1e-9);
  // A turn of T is what heading sees.
  b = a;
  b.mag.axes = b.mag.axes * Rz(deg2rad(1.0));
  d = compare_calibrations(a, b, {true, true});
  EXPECT_NE(d.not_separable.find("both"), std::string::npos);
  EXPECT_NEAR(d.T.rotation_deg, 1.0, 1e-6);
  EXPECT_GT(d.groups[1].heading_max_deg, 0.9);
}

TEST(Diff, TwoSoftIronJointCalibrationsOfOneCompassDifferByNoiseAlone) {
  // The case: a soft-iron compass, k off by 2 % and axes by 0.6-0.8 deg in the Mk Mo split, headings
  // fine. With --soft-iron the file says T is general; diff compares T whole.
  const Compass truth = *builtin_compass("soft-iron");
  PlanOptions po;
  po.mountings = {"0", "z180", "x180"};
  po.repeats = 20;
  JointOptions jo;
  jo.soft_iron = true;
  const CalibrationResult a = JointCalibrator(jo).calibrate(simulate(truth, default_plan(po), {20, 1}));
  const CalibrationResult b = JointCalibrator(jo).calibrate(simulate(truth, default_plan(po), {20, 2}));
  ASSERT_TRUE(a.ok() && b.ok()) << a.message << " / " << b.message;
  const std::string ja = io::calibration_to_json(a, {}), jb = io::calibration_to_json(b, {});
  const CompareOptions co{io::fitted_general_T(io::calibration_record_from_json(ja, "a.json")),
                          io::fitted_general_T(io::calibration_record_from_json(jb, "b.json"))};
  EXPECT_TRUE(co.a_general_T && co.b_general_T);
  const CalibrationDiff d = compare_calibrations(a.compass, b.compass, co);
  EXPECT_FALSE(d.separable);
  EXPECT_LT(d.heading_max_deg, 0.1);
  EXPECT_LT(d.T.rotation_deg, 0.05);
  // Against the truth (its S explicit) the general T's split is not the truth's, and the diff says so.
  const CalibrationDiff t = compare_calibrations(truth, a.compass, {false, true});
  EXPECT_FALSE(t.separable);
  EXPECT_LT(t.heading_max_deg, 0.1);
  // A file of another method says nothing of a general T.
  io::CalibrationRecord other{a, {}, true};
  *other.result.report = std::monostate{};
  EXPECT_FALSE(io::fitted_general_T(other));
}

}  // namespace
}  // namespace compasscal
