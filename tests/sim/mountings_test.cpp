// The protocol with more than one mounting of the case in its fixture: the plan, the simulated
// attitude of the turned case, and the methods that know mounting 0 only (error separation, the evaluation).

#include "compasscal/calibration/error_separation.hpp"
#include "compasscal/core/forward_model.hpp"
#include "compasscal/evaluation/evaluation.hpp"
#include "compasscal/io/evaluation_json.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"

#include <ceres/jet.h>
#include <gtest/gtest.h>

#include <Eigen/Dense>

#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <set>

namespace compasscal {
namespace {

/// The one-mounting protocol in more mountings, each with its own sweeps (`plan --mountings LIST
/// --mounting-sweeps --repeats 5`).
PlanOptions with_mountings(std::vector<std::string> mountings) {
  PlanOptions o = one_mounting_protocol();
  o.mountings = std::move(mountings);
  o.mounting_sweeps = true;
  return o;
}

Session mounting_zero_subset(const Session& s) {
  Session out = s;
  out.readings.clear();
  for (const Reading& r : s.readings)
    if (r.mounting == "0") out.readings.push_back(r);
  return out;
}

/// A compass whose outputs can be worked out on paper: T = 1000 I, b = 0, A = I / 1000, A0 = 0, no noise, a
/// perfect platform.
Compass paper_sums_compass() {
  Compass c;
  c.mag.sensitivity_lsb_per_unit = Vec3::Constant(1000.0);
  c.acc.matrix = Mat3::Identity() / 1000.0;
  c.field.declination_deg = 2.7;
  c.field.inclination_deg = 44.1;
  return c;
}

// ---- the plan
// -----------------------------------------------------------------------------------------------------

TEST(MountingPlan, TheOneMountingProtocolStaysAsItWasWithItsRepeats) {
  const Plan p = default_plan(one_mounting_protocol());
  EXPECT_EQ(calibration_position_count(p), 42);
  for (const PlanPosition& pp : p.positions) EXPECT_EQ(pp.mounting, "0");
  EXPECT_EQ(p.metadata.at("protocol"), "error-separation");
  EXPECT_EQ(p.metadata.at("repeats"), "5");
  PlanOptions o = one_mounting_protocol();
  o.repeats = 20;
  EXPECT_EQ(default_plan(o).metadata.at("repeats"), "20");
}

TEST(MountingPlan, TheDefaultHasThreeMountingsNinetyPositionsAndTwentyRepeats) {
  const Plan p = default_plan();
  EXPECT_EQ(calibration_position_count(p), kMaxCalibrationPositions);
  EXPECT_EQ(p.metadata.at("protocol"), "mountings");
  EXPECT_EQ(p.metadata.at("repeats"), "20");
  std::map<std::string, std::map<std::string, int>> per;
  for (const PlanPosition& pp : p.positions) ++per[pp.mounting][pp.phase];
  const std::map<std::string, int> zero = {
      {kPhaseSweepZ, 12}, {kPhaseSweepY, 12}, {kPhaseSweepX, 12}, {kPhaseAccel, 6}, {kPhaseEval, 108}};
  EXPECT_EQ(per["0"], zero);
  EXPECT_EQ(per["z180"], (std::map<std::string, int>{{kPhaseDesign, 25}}));
  EXPECT_EQ(per["x180"], (std::map<std::string, int>{{kPhaseDesign, 23}}));
  EXPECT_EQ(per.size(), 3u);
  // Mounting 0 is the one-mounting protocol's, position for position.
  const Plan today = default_plan(one_mounting_protocol());
  std::size_t k = 0;
  for (const PlanPosition& pp : p.positions)
    if (pp.mounting == "0" && pp.phase != kPhaseEval) {
      ASSERT_LT(k, today.positions.size());
      EXPECT_EQ(pp.position, today.positions[k].position);
      EXPECT_EQ(pp.phase, today.positions[k].phase);
      EXPECT_EQ(pp.enc_deg, today.positions[k].enc_deg);
      ++k;
    }
  EXPECT_EQ(k, 42u);
  // --mounting-sweeps: the sweeps instead (74 positions), as for any other set of mountings.
  PlanOptions sweeps;
  sweeps.mounting_sweeps = true;
  EXPECT_EQ(calibration_position_count(default_plan(sweeps)), 74);
  PlanOptions two;
  two.mountings = {"0", "z180"};
  EXPECT_EQ(calibration_position_count(default_plan(two)), 58);
}

TEST(MountingPlan, ExtraMountingsAddTheirOwnSweepsAndKeepMountingZeroAsToday) {
  const Plan today = default_plan(one_mounting_protocol());
  const Plan p = default_plan(with_mountings({"0", "z180", "x180"}));
  const int calibration = calibration_position_count(p);
  EXPECT_EQ(calibration, 42 + 2 * 16);
  EXPECT_LE(calibration, kMaxCalibrationPositions);
  EXPECT_EQ(p.metadata.at("protocol"), "mountings");
  // Mounting 0 holds exactly today's positions, phases and encoder angles (its numbers too, up to the eval
  // phase, which comes after the other mountings).
  std::vector<const PlanPosition*> zero;
  std::map<std::string, std::map<std::string, int>> per_mounting_phase;
  std::set<int> numbers;
  for (const PlanPosition& pp : p.positions) {
    EXPECT_TRUE(numbers.insert(pp.position).second) << pp.position;
    ++per_mounting_phase[pp.mounting][pp.phase];
    if (pp.mounting == "0") zero.push_back(&pp);
    if (pp.phase == kPhaseEval) {
      EXPECT_EQ(pp.mounting, "0") << pp.position;
    }
  }
  ASSERT_EQ(zero.size(), today.positions.size());
  for (std::size_t i = 0; i < zero.size(); ++i) {
    EXPECT_EQ(zero[i]->phase, today.positions[i].phase) << i;
    EXPECT_EQ(zero[i]->enc_deg, today.positions[i].enc_deg) << i;
    if (zero[i]->phase != kPhaseEval) {
      EXPECT_EQ(zero[i]->position, today.positions[i].position) << i;
    }
  }
  for (const char* m : {"z180", "x180"}) {
    const std::map<std::string, int> expected = {{kPhaseMountingSweepY, 8}, {kPhaseMountingSweepX, 8}};
    EXPECT_EQ(per_mounting_phase[m], expected) << m;
  }
  EXPECT_EQ(per_mounting_phase.size(), 3u);
  // The turned case's sweeps: about y_p at enc_z = 0 and about x_p at enc_z = 90, in 45 deg steps.
  std::set<double> y_angles, x_angles;
  for (const PlanPosition& pp : p.positions) {
    if (pp.mounting != "z180") continue;
    if (pp.phase == kPhaseMountingSweepY) {
      EXPECT_EQ(pp.enc_deg.x(), 0.0);
      EXPECT_EQ(pp.enc_deg.z(), 0.0);
      y_angles.insert(pp.enc_deg.y());
    } else {
      EXPECT_EQ(pp.enc_deg.y(), 0.0);
      EXPECT_EQ(pp.enc_deg.z(), 90.0);
      x_angles.insert(pp.enc_deg.x());
    }
  }
  const std::set<double> expected = {0, 45, 90, 135, 180, -135, -90, -45};
  EXPECT_EQ(y_angles, expected);
  EXPECT_EQ(x_angles, expected);
}

TEST(MountingPlan, OptionsAreValidated) {
  std::string error;
  EXPECT_TRUE(with_mountings({"0", "z180", "x180", "y180"}).validate(&error)) << error;  // 90 positions
  auto refused = [](const PlanOptions& o, const std::string& words) {
    std::string e;
    EXPECT_FALSE(o.validate(&e)) << words;
    EXPECT_NE(e.find(words), std::string::npos) << e;
  };
  refused(with_mountings({}), "start with 0");
  refused(with_mountings({"z180", "0"}), "start with 0");
  refused(with_mountings({"0", "z45"}), "'z45' is not a mounting");
  refused(with_mountings({"0", "z180", "y180x180"}), "same turn as 'z180'");
  refused(with_mountings({"0", "z180", "x180", "y180", "z90"}), "106 calibration positions");
  PlanOptions o = with_mountings({"0", "z180"});
  o.mounting_sweep_step_deg = 100.0;
  refused(o, "mounting sweep step");
  o = PlanOptions{};
  o.repeats = 0;
  refused(o, "repeats");
  o = PlanOptions{};
  o.repeats = 21;
  EXPECT_TRUE(o.validate(&error)) << error;  // at most 20 is the default's, not a limit
}

// ---- what the mountings make observable
// ------------------------------------------------------------------------------------------

/// The parameters a joint fit of one session can have, as the forward model takes them: the magnetometer's T
/// (9, row-major) and b (3), the accelerometer's A (9) and A0 (3), D and I (rad), the platform's errors (8,
/// rad, PlatformError order).
constexpr int kJointParams = 34, kPlatformAt = 26;

Eigen::VectorXd joint_parameters(const Compass& c) {
  Eigen::VectorXd x(kJointParams);
  const Mat3 T = c.mag.matrix();
  for (int i = 0; i < 9; ++i) x[i] = T(i / 3, i % 3), x[12 + i] = c.acc.matrix(i / 3, i % 3);
  x.segment<3>(9) = c.mag.bias_lsb;
  x.segment<3>(21) = c.acc.offset_g;
  x[24] = deg2rad(c.field.declination_deg);
  x[25] = deg2rad(c.field.inclination_deg);
  const auto e = c.platform.errors_rad();
  for (int i = 0; i < kPlatformErrorCount; ++i) x[kPlatformAt + i] = e[i];
  return x;
}

/// The noise-free outputs (mag, acc; LSB) at one position for the parameters x (joint_parameters()), with
/// their exact derivatives (Jets): a confounding shows as an exactly zero singular value.
using Jet = ceres::Jet<double, kJointParams>;
Eigen::Matrix<Jet, 6, 1> outputs(const Eigen::Matrix<Jet, kJointParams, 1>& x, const PlanPosition& p) {
  Matrix3T<Jet> T, A;
  for (int i = 0; i < 9; ++i) T(i / 3, i % 3) = x[i], A(i / 3, i % 3) = x[12 + i];
  const Vector3T<Jet> b = x.segment<3>(9), A0 = x.segment<3>(21);
  const Matrix3T<Jet> R = platform_attitude(p.enc_deg, x.data() + kPlatformAt, *mounting_turn(p.mounting));
  Eigen::Matrix<Jet, 6, 1> y;
  y.head<3>() = magnetometer_output<Jet>(T, b, R.transpose() * field_direction(x[24], x[25]));
  y.tail<3>() = accelerometer_output<Jet>(A, A0, specific_force_at_rest(R));
  return y;
}

struct Information {
  int null_directions = 0;  ///< singular values of the column-normalised weighted Jacobian below 1e-10 x max
  Vec3 mount_std_deg = Vec3::Constant(std::numeric_limits<double>::infinity());  ///< when none
};

/// The Fisher information of a plan's calibration positions for the compass's noise and `repeats`: how many
/// directions of the joint parameters the positions leave undetermined, and the mount's standard errors.
Information information(const Compass& c, const Plan& plan, int repeats) {
  std::vector<const PlanPosition*> pos;
  for (const PlanPosition& p : plan.positions)
    if (p.phase != kPhaseEval) pos.push_back(&p);
  const double mag_sigma =
      std::hypot(c.mag.noise_lsb, c.mag.resolution_lsb / std::sqrt(12.0)) / std::sqrt(repeats);
  const double acc_sigma =
      std::hypot(c.acc.noise_lsb, c.acc.resolution_lsb / std::sqrt(12.0)) / std::sqrt(repeats);
  Eigen::Matrix<Jet, kJointParams, 1> x;
  const Eigen::VectorXd x0 = joint_parameters(c);
  for (int j = 0; j < kJointParams; ++j) x[j] = Jet(x0[j], j);
  Eigen::MatrixXd J(6 * Eigen::Index(pos.size()), kJointParams);
  for (std::size_t k = 0; k < pos.size(); ++k) {
    const Eigen::Matrix<Jet, 6, 1> y = outputs(x, *pos[k]);
    for (int i = 0; i < 6; ++i)
      J.row(6 * Eigen::Index(k) + i) = y[i].v.transpose() / (i < 3 ? mag_sigma : acc_sigma);
  }
  Information info;
  const Eigen::VectorXd scale = J.colwise().norm().transpose();
  const Eigen::MatrixXd Jn = J * scale.cwiseInverse().asDiagonal();
  const Eigen::VectorXd sv = Eigen::JacobiSVD<Eigen::MatrixXd>(Jn).singularValues();
  for (Eigen::Index i = 0; i < sv.size(); ++i) info.null_directions += sv[i] < 1e-10 * sv[0];
  if (info.null_directions == 0) {
    const Eigen::MatrixXd cov_n = (Jn.transpose() * Jn).inverse();
    for (int i = 0; i < 3; ++i) {
      const int j = kPlatformAt + kMountX + i;
      info.mount_std_deg[i] = rad2deg(std::sqrt(cov_n(j, j)) / scale[j]);
    }
  }
  return info;
}

TEST(MountingPlan, TheTurnedMountingsMakeTheFixturesMountObservable) {
  // One mounting: the mount is exactly confounded with the sensors' axes (three directions). Turned 180 deg
  // about z_b the mount's tilt shows, not its yaw (one); a further turn about x_b completes it (none).
  const Compass c = paper_compass();
  const Information one = information(c, default_plan(one_mounting_protocol()), 5);
  const Information z = information(c, default_plan(with_mountings({"0", "z180"})), 5);
  const Information zx = information(c, default_plan(with_mountings({"0", "z180", "x180"})), 5);
  EXPECT_EQ(one.null_directions, 3);
  EXPECT_EQ(z.null_directions, 1);
  EXPECT_EQ(zx.null_directions, 0);
  EXPECT_EQ(information(c, default_plan(), 20).null_directions, 0);  // the default's designed positions
  std::printf("mount std with 0,z180,x180 and 5 repeats: %.4f %.4f %.4f deg\n", zx.mount_std_deg.x(),
              zx.mount_std_deg.y(), zx.mount_std_deg.z());
  // Determined well below the demo's mount of 0.01-0.02 deg.
  EXPECT_LT(zx.mount_std_deg.maxCoeff(), 0.005);
}

// ---- the simulated attitude of the turned case
// ------------------------------------------------------------------------------------

TEST(MountingSimulation, ZTurnAtZeroEncodersOnAPerfectPlatformByHand) {
  const Compass c = paper_sums_compass();
  Plan p;
  p.positions = {{1, "a", Vec3::Zero(), "0"}, {2, "a", Vec3::Zero(), "z180"}, {3, "a", Vec3::Zero(), "x180"}};
  const Session s = simulate(c, p, {1, 1});
  ASSERT_EQ(s.readings.size(), 3u);
  const double D = deg2rad(2.7), I = deg2rad(44.1);
  const Vec3 H(std::cos(I) * std::cos(D), std::cos(I) * std::sin(D), std::sin(I));  // M1, by hand
  const double tol = 1e-9;
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(s.readings[0].mag[i], 1000.0 * H[i], tol);
  // Turned 180 deg about z_b: h_b = (-Hx, -Hy, Hz); z_b still down, so f_b = (0, 0, -1) g.
  EXPECT_EQ(s.readings[1].mounting, "z180");
  EXPECT_NEAR(s.readings[1].mag.x(), -s.readings[0].mag.x(), tol);
  EXPECT_NEAR(s.readings[1].mag.y(), -s.readings[0].mag.y(), tol);
  EXPECT_NEAR(s.readings[1].mag.z(), s.readings[0].mag.z(), tol);
  EXPECT_NEAR((s.readings[1].acc - Vec3(0, 0, -1000)).norm(), 0.0, tol);
  // Turned 180 deg about x_b: h_b = (Hx, -Hy, -Hz), z_b up: f_b = (0, 0, 1) g.
  EXPECT_NEAR((s.readings[2].mag - 1000.0 * Vec3(H.x(), -H.y(), -H.z())).norm(), 0.0, tol);
  EXPECT_NEAR((s.readings[2].acc - Vec3(0, 0, 1000)).norm(), 0.0, tol);
}

TEST(MountingSimulation, ReadingsOfTurnedMountingsAreTheForwardModelWithTheTurn) {
  Compass truth = paper_compass();
  truth.mag.noise_lsb = truth.mag.resolution_lsb = 0.0;
  truth.acc.noise_lsb = truth.acc.resolution_lsb = 0.0;
  truth.platform.encoder_resolution_deg = truth.platform.setting_error_deg = 0.0;
  truth.platform.base_tilt_x_deg = 0.03;
  truth.platform.base_tilt_y_deg = -0.02;
  truth.platform.nonperp_yz_deg = 0.04;
  truth.platform.nonperp_xz_deg = -0.05;
  truth.platform.nonperp_xy_deg = 0.03;
  truth.platform.mount_deg = Vec3(0.02, -0.015, 0.01);
  const Plan p = default_plan(with_mountings({"0", "z180", "x180", "z90x180"}));
  const Session s = simulate(truth, p, {1, 3});
  const auto e = truth.platform.errors_rad();
  const Vec3 H = truth.field.H_l();
  int checked = 0;
  for (const Reading& r : s.readings) {
    const Mat3 R = platform_attitude(r.enc_deg, e.data(), *mounting_turn(r.mounting));
    EXPECT_LT((R - true_R_l_b(truth, r.enc_deg, r.mounting)).cwiseAbs().maxCoeff(), 1e-15);
    const Vec3 mag = magnetometer_output<double>(truth.mag.matrix(), truth.mag.bias_lsb, R.transpose() * H);
    const Vec3 acc =
        accelerometer_output<double>(truth.acc.matrix, truth.acc.offset_g, specific_force_at_rest(R));
    EXPECT_LT((r.mag - mag).cwiseAbs().maxCoeff(), 1e-9) << r.position << " " << r.mounting;
    EXPECT_LT((r.acc - acc).cwiseAbs().maxCoeff(), 1e-9) << r.position << " " << r.mounting;
    checked += r.mounting != "0";
  }
  EXPECT_EQ(checked, 3 * 16);
}

TEST(MountingSimulation, ReseatingErrorIsDrawnApartAndLeavesMountingZeroUnchanged) {
  const Plan p = default_plan(with_mountings({"0", "z180", "x180"}));
  Compass truth = paper_compass();
  const Session plain = simulate(truth, p, {3, 11});
  truth.platform.remount_std_deg = 0.05;
  const Session reseated = simulate(truth, p, {3, 11});
  EXPECT_EQ(remount_error_deg(truth, "0", 11), Vec3::Zero());
  const Vec3 ez = remount_error_deg(truth, "z180", 11), ex = remount_error_deg(truth, "x180", 11);
  EXPECT_GT(ez.norm(), 0.0);
  EXPECT_NE(ez, ex);
  EXPECT_EQ(ez, remount_error_deg(truth, "z180", 11));  // deterministic
  EXPECT_NE(ez, remount_error_deg(truth, "z180", 12));
  EXPECT_LT(ez.cwiseAbs().maxCoeff(), 0.05 * 5);
  ASSERT_EQ(plain.readings.size(), reseated.readings.size());
  int differ = 0;
  for (std::size_t i = 0; i < plain.readings.size(); ++i) {
    if (plain.readings[i].mounting == "0") {
      EXPECT_EQ(plain.readings[i].mag, reseated.readings[i].mag) << i;
      EXPECT_EQ(plain.readings[i].acc, reseated.readings[i].acc) << i;
    } else {
      differ += plain.readings[i].mag != reseated.readings[i].mag;
    }
  }
  EXPECT_GT(differ, 3 * 32 / 2);
  // The true attitude knows the draw.
  const Vec3 enc(10, 20, 30);
  const Mat3 expected = truth.platform.R_l_b(
      enc, Mat3(Rz(deg2rad(ez.z())) * Ry(deg2rad(ez.y())) * Rx(deg2rad(ez.x()))) * *mounting_turn("z180"));
  EXPECT_LT((true_R_l_b(truth, enc, "z180", 11) - expected).cwiseAbs().maxCoeff(), 1e-15);
}

TEST(MountingSimulation, AMountingNameThatIsNotOneIsRefused) {
  Plan p;
  p.positions = {{1, "a", Vec3::Zero(), "z45"}};
  EXPECT_THROW(simulate(paper_compass(), p, {1, 1}), std::invalid_argument);
}

// ---- the methods of mounting 0
// ----------------------------------------------------------------------------------------------------

TEST(MountingMethods, ErrorSeparationOnAMultiMountingSessionIsItsMountingZeroResult) {
  const Session s = simulate(paper_compass(), default_plan(with_mountings({"0", "z180", "x180"})), {5, 4});
  const Session s0 = mounting_zero_subset(s);
  ASSERT_LT(s0.readings.size(), s.readings.size());
  const CalibrationResult all = ErrorSeparationCalibrator().calibrate(s);
  const CalibrationResult zero = ErrorSeparationCalibrator().calibrate(s0);
  ASSERT_TRUE(all.ok()) << all.message;
  ASSERT_TRUE(zero.ok()) << zero.message;
  EXPECT_EQ(all.compass.mag.bias_lsb, zero.compass.mag.bias_lsb);
  EXPECT_EQ(all.compass.mag.sensitivity_lsb_per_unit, zero.compass.mag.sensitivity_lsb_per_unit);
  EXPECT_EQ(all.compass.mag.axes, zero.compass.mag.axes);
  EXPECT_EQ(all.compass.acc.matrix, zero.compass.acc.matrix);
  EXPECT_EQ(all.compass.acc.offset_g, zero.compass.acc.offset_g);
  EXPECT_EQ(all.compass.field.declination_deg, zero.compass.field.declination_deg);
  EXPECT_EQ(all.compass.field.inclination_deg, zero.compass.field.inclination_deg);
  EXPECT_EQ(all.parameters.value, zero.parameters.value);
  EXPECT_EQ(all.parameters.covariance, zero.parameters.covariance);
  EXPECT_EQ(all.quality.positions_used, 42);
  EXPECT_EQ(all.quality.readings_used, zero.quality.readings_used);
  bool noted = false;
  for (const std::string& n : all.notes)
    noted |= n.find("32 positions in other mountings") != std::string::npos;
  EXPECT_TRUE(noted);
  // The default protocol: the same, its 48 designed positions left out.
  const Session d = simulate(paper_compass(), default_plan(), {20, 4});
  const CalibrationResult dall = ErrorSeparationCalibrator().calibrate(d);
  const CalibrationResult dzero = ErrorSeparationCalibrator().calibrate(mounting_zero_subset(d));
  ASSERT_TRUE(dall.ok() && dzero.ok()) << dall.message;
  EXPECT_EQ(dall.parameters.value, dzero.parameters.value);
  EXPECT_EQ(dall.parameters.covariance, dzero.parameters.covariance);
  EXPECT_EQ(dall.quality.positions_used, 42);
  noted = false;
  for (const std::string& n : dall.notes)
    noted |= n.find("48 positions in other mountings") != std::string::npos;
  EXPECT_TRUE(noted);
}

TEST(MountingMethods, EvaluationJudgesTheCaseInMountingZeroOnly) {
  const Compass truth = paper_compass();
  // With the eval phase: the other mountings' positions are never evaluation positions.
  const Session s = simulate(truth, default_plan(with_mountings({"0", "z180", "x180"})), {5, 8});
  const CalibrationResult r = ErrorSeparationCalibrator().calibrate(s);
  ASSERT_TRUE(r.ok()) << r.message;
  const Evaluation ev = evaluate(r.compass, s, {&truth, true});
  const Evaluation ev0 = evaluate(r.compass, mounting_zero_subset(s), {&truth, true});
  EXPECT_TRUE(ev.used_eval_phase);
  EXPECT_EQ(ev.positions.size(), ev0.positions.size());
  EXPECT_EQ(ev.skipped_other_mountings, 0);
  EXPECT_EQ(ev.calibration_error->max, ev0.calibration_error->max);
  // Without an eval phase (or not using it): only mounting 0's positions, and the others counted.
  PlanOptions po = with_mountings({"0", "z180", "x180"});
  po.evaluation = false;
  const Session c = simulate(truth, default_plan(po), {5, 8});
  for (const Compass* ref : {static_cast<const Compass*>(nullptr), &truth}) {
    const Evaluation all = evaluate(r.compass, c, {ref, true});
    const Evaluation zero = evaluate(r.compass, mounting_zero_subset(c), {ref, true});
    EXPECT_FALSE(all.used_eval_phase);
    EXPECT_EQ(all.skipped_other_mountings, 32);
    EXPECT_EQ(zero.skipped_other_mountings, 0);
    EXPECT_EQ(all.positions.size(), 42u - 4u);
    ASSERT_EQ(all.positions.size(), zero.positions.size());
    for (std::size_t i = 0; i < all.positions.size(); ++i)
      EXPECT_EQ(all.positions[i].position, zero.positions[i].position);
    EXPECT_EQ(all.heading[int(MagStage::kAll)].max, zero.heading[int(MagStage::kAll)].max);
    EXPECT_NE(io::evaluation_table(all, nullptr).find("32 positions in mountings other than 0 left out"),
              std::string::npos);
    EXPECT_NE(io::evaluation_to_json(all, nullptr).find("\"skipped_other_mountings\": 32"),
              std::string::npos);
    EXPECT_EQ(io::evaluation_table(zero, nullptr).find("mountings other than 0"), std::string::npos);
  }
  // An eval position in another mounting (a hand-made session) is left out too.
  Session odd = s;
  int moved = 0;
  for (Reading& rd : odd.readings)
    if (rd.phase == kPhaseEval && rd.position == odd.readings.back().position) rd.mounting = "z180", ++moved;
  ASSERT_GT(moved, 0);
  const Evaluation ev_odd = evaluate(r.compass, odd, {&truth, true});
  EXPECT_EQ(ev_odd.skipped_other_mountings, 1);
  EXPECT_EQ(ev_odd.positions.size(), ev0.positions.size() - 1);
}

}  // namespace
}  // namespace compasscal
