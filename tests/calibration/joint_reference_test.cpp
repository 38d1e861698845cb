// The joint method on reference attitudes (docs/method-joint.md J8): simulated against known truth, and on
// the real BROAD development trials (../shared/data/broad-dev, its README) with a known distortion and a
// rotation of the magnetometer triad that no ellipsoid fit can see.

#include "compasscal/calibration/joint.hpp"
#include "compasscal/evaluation/reference.hpp"
#include "compasscal/io/csv.hpp"
#include "compasscal/io/files.hpp"
#include "support/handheld.hpp"
#include "support/paths.hpp"
#include "support/reference.hpp"
#include "support/tolerance.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

namespace compasscal {
namespace {

/// A compass whose triad is turned 2 deg about (1, 1, 1) against the case, with hard and soft iron.
Compass turned_triad_compass(double noise_lsb) {
  Compass c = test::noise_free(paper_compass());
  const Mat3 turn = Eigen::AngleAxisd(deg2rad(2.0), Vec3(1, 1, 1).normalized()).toRotationMatrix();
  c.mag.axes = (c.mag.axes * turn.transpose()).eval();  // rows: the sensor axes in b, turned
  for (int i = 0; i < 3; ++i) c.mag.axes.row(i).normalize();
  c.mag.bias_lsb = Vec3(400.0, -300.0, 200.0);
  c.mag.soft_iron << 1.04, 0.02, -0.01, 0.02, 0.97, 0.015, -0.01, 0.015, 1.01;
  c.mag.noise_lsb = noise_lsb;
  return c;
}

HandheldSession free_session(const Compass& truth, int n, std::uint64_t seed) {
  HandheldOptions o;
  o.samples = n;
  o.pose_readings = 0;
  o.seed = seed;
  return simulate_handheld(truth, o);
}

TEST(JointReference, RecoversTheTriadsRotationAndTheOffsetFromTheTruth) {
  // 14 estimates against the truth in units of their standard errors: one beyond 4.5 by chance with
  // probability about 1e-4 for an honest covariance.
  constexpr double kZBound = 4.5;
  // The heading against the reference at its noise floor (the true compass's figure), to 5 %; the true
  // compass without the turn (an ellipsoid fit at best) several times the floor (a 2 deg turn against a
  // reference noise of 0.2 deg).
  constexpr double kAtTheFloor = 1.05, kBlindToTheTurn = 3.0;
  const Compass truth = turned_triad_compass(3.0);
  const HandheldSession hs = free_session(truth, 1500, 21);
  const Session s = test::with_reference(hs, 25.0, 0.2, 7);  // the reference's north 25 deg off the level x
  JointOptions o;
  o.reference_std_deg = 0.2;
  const CalibrationResult r = JointCalibrator(o).calibrate(s);
  ASSERT_TRUE(r.ok()) << r.message;
  ASSERT_TRUE(report_of<JointReport>(r) && report_of<JointReport>(r)->reference_attitudes);
  // T and b against the truth, in units of their standard errors.
  const Mat3 T = r.compass.mag.matrix(), T_true = truth.mag.matrix();
  for (int k = 0; k < 9; ++k) {
    const double z = (T(k / 3, k % 3) - T_true(k / 3, k % 3)) / r.parameters.std_dev(kParamMagT + k);
    EXPECT_LT(std::abs(z), kZBound) << r.parameters.names[std::size_t(k)];
  }
  for (int i = 0; i < 3; ++i)
    EXPECT_LT(std::abs(r.compass.mag.bias_lsb[i] - truth.mag.bias_lsb[i]),
              kZBound * r.parameters.std_dev(kParamMagB + i));
  // D is the angle from the reference's north to the field: 2.7 - 25.
  EXPECT_NEAR(r.compass.field.declination_deg, 2.7 - 25.0, kZBound * r.parameters.std_dev(kParamD));
  EXPECT_NEAR(r.compass.field.inclination_deg, 44.1, kZBound * r.parameters.std_dev(kParamI));
  EXPECT_GT(r.compass.mag.matrix().determinant(), 0.0);
  // The rotation is found: the heading against the reference is at the reference's noise, where the true
  // compass without the turn (what an ellipsoid fit, blind to it, returns at best) is degrees off.
  ReferenceEvaluationOptions eo;
  eo.tilt = ReferenceTilt::kReference;
  const Session test_s = test::with_reference(free_session(truth, 800, 22), 25.0, 0.2, 8);
  const ReferenceEvaluation ev = evaluate_against_reference(r, test_s, eo);
  const ReferenceEvaluation floor = evaluate_against_reference(truth, test_s, eo);
  ASSERT_TRUE(ev.ok && floor.ok);
  EXPECT_LT(ev.rms_deg, kAtTheFloor * floor.rms_deg);
  Compass blind = truth;
  blind.mag.axes = paper_compass().mag.axes;
  EXPECT_GT(evaluate_against_reference(blind, test_s, eo).rms_deg, kBlindToTheTurn * floor.rms_deg);
}

TEST(JointReference, TheWeightsFollowTheScatterAndAWildPointIsDownWeighted) {
  const Compass truth = turned_triad_compass(3.0);
  const HandheldSession hs = free_session(truth, 600, 23);
  Session s = test::with_reference(hs, 0.0, 0.0, 9);
  // Assumed reference noise 0: the scatter is the readings' alone, which the fit must find by itself.
  for (int k = 0; k < 30; ++k) s.readings[std::size_t(10 * k)].mag += Vec3(900.0, -700.0, 500.0);
  JointOptions o;
  o.reference_std_deg = 0.0;
  const CalibrationResult r = JointCalibrator(o).calibrate(s);
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_NEAR(r.quality.mag_noise_lsb, 3.0, 0.45);  // the robust scatter, not the start's
  EXPECT_FALSE(report_of<JointReport>(r)->outliers.empty());
  EXPECT_LT(report_of<JointReport>(r)->outliers.front().weight, 0.1);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(r.compass.mag.bias_lsb[i], truth.mag.bias_lsb[i], 3.0);
}

TEST(JointReference, RefusesAttitudesThatDoNotDetermineTheFitNamingWhat) {
  const Compass truth = turned_triad_compass(1.0);
  HandheldSession hs = free_session(truth, 300, 24);
  Session few = test::with_reference(hs, 0.0, 0.0, 10);
  few.readings.resize(12);
  const CalibrationResult r_few = JointCalibrator().calibrate(few);
  EXPECT_EQ(r_few.status, CalibrationStatus::kInsufficientData);
  EXPECT_NE(r_few.message.find("only 12 readings with a reference attitude"), std::string::npos);
  // Every attitude a turn about the vertical: the vertical column of T and b_z are not separable.
  Session flat = test::with_reference(hs, 0.0, 0.0, 11);
  for (std::size_t i = 0; i < flat.readings.size(); ++i) {
    const Mat3 R = Rz(deg2rad(1.3 * double(i)));
    flat.readings[i].R_ref_b = R;
    flat.readings[i].mag = truth.mag.distort(R.transpose() * truth.field.H_l()) + truth.mag.bias_lsb;
  }
  const CalibrationResult r_flat = JointCalibrator().calibrate(flat);
  EXPECT_EQ(r_flat.status, CalibrationStatus::kNotIdentifiable) << r_flat.message;
  EXPECT_NE(r_flat.message.find("about every axis"), std::string::npos) << r_flat.message;
  // Without reference or encoders the method says what it needs.
  const CalibrationResult r_none = JointCalibrator().calibrate(hs.session);
  EXPECT_NE(r_none.message.find("or reference attitudes"), std::string::npos);
}

// ---- the BROAD development trials (../shared/data/broad-dev) ----

const std::filesystem::path kBroad =
    std::filesystem::path(COMPASSCAL_SOURCE_DIR) / ".." / "shared" / "data" / "broad-dev";

/// The distortion of the issue (16, acceptance): hard iron (25, -18, 12) uT, a symmetric soft iron within
/// +-6 %, and a 2 deg turn of the magnetometer triad about (1, 1, 1) (which no ellipsoid can see):
/// m' = R (S m + b).
Vec3 distort(const Vec3& m) {
  Mat3 S;
  S << 1.05, 0.03, -0.02, 0.03, 0.95, 0.04, -0.02, 0.04, 1.02;
  const Mat3 R = Eigen::AngleAxisd(deg2rad(2.0), Vec3(1, 1, 1).normalized()).toRotationMatrix();
  return R * (S * m + Vec3(25.0, -18.0, 12.0));
}

Session read_broad(const std::string& name, bool distorted) {
  io::CsvTable t = io::parse_csv(io::read_text((kBroad / name).string()), name);
  // NN.csv: its kind column is the phase; its t_s restarts after the static rows (not a time order).
  for (std::string& h : t.header) {
    if (name.size() == 6 && h == "kind") h = "phase";
    if (name.size() == 6 && h == "t_s") h = "t_window_s";
  }
  Session s = io::session_from_csv(t);
  if (distorted)
    for (Reading& r : s.readings) r.mag = distort(r.mag);
  return s;
}

/// The other development trials' points in motion, in one session (positions renumbered).
Session pooled_moving(const std::vector<std::string>& trials, bool distorted) {
  Session pool;
  for (const std::string& t : trials) {
    const Session s = read_broad(t + ".csv", distorted);
    pool.reference = s.reference;
    for (const Reading& r : s.readings)
      if (r.phase == "moving") {
        pool.readings.push_back(r);
        pool.readings.back().position = int(pool.readings.size());
      }
  }
  return pool;
}

TEST(JointReferenceBroad, RemovesADistortionAndATurnedTriadAsWellAsItFitsTheUndistortedTrials) {
  if (!std::filesystem::exists(kBroad / "ref_01.csv")) GTEST_SKIP() << kBroad << " not found";
  const std::vector<std::string> all = {"01", "02", "03", "04", "05", "10", "11", "12", "14"};
  ReferenceEvaluationOptions eo;
  eo.tilt = ReferenceTilt::kReference;
  Compass uncalibrated;  // T = I, b = 0: the readings as they are
  std::vector<double> joint_rms, raw_rms;
  for (const std::string cal : {"01", "02", "03", "04", "05"}) {
    std::vector<std::string> others;
    for (const std::string& t : all)
      if (t != cal) others.push_back(t);
    const CalibrationResult r = JointCalibrator().calibrate(read_broad("ref_" + cal + ".csv", true));
    const CalibrationResult clean = JointCalibrator().calibrate(read_broad("ref_" + cal + ".csv", false));
    ASSERT_TRUE(r.ok() && clean.ok()) << cal << ": " << r.message << " / " << clean.message;
    const Session test_d = pooled_moving(others, true), test_u = pooled_moving(others, false);
    const ReferenceEvaluation ev = evaluate_against_reference(r, test_d, eo);
    const ReferenceEvaluation ev_clean = evaluate_against_reference(clean, test_u, eo);
    const ReferenceEvaluation raw = evaluate_against_reference(uncalibrated, test_u, eo);
    const ReferenceEvaluation raw_d = evaluate_against_reference(uncalibrated, test_d, eo);
    ASSERT_TRUE(ev.ok && ev_clean.ok && raw.ok && raw_d.ok);
    EXPECT_EQ(ev.n, raw.n);
    // The distortion and the triad's 2 deg turn are removed as completely as the fit of the undistorted
    // trial leaves it: the same figure to 2 %, where the distortion alone costs 30 deg.
    constexpr double kAsCompletely = 1.02, kDistortionCost = 10.0;
    EXPECT_LE(ev.rms_deg, kAsCompletely * ev_clean.rms_deg) << cal;
    EXPECT_GT(raw_d.rms_deg, kDistortionCost * ev.rms_deg) << cal;
    joint_rms.push_back(ev.rms_deg);
    raw_rms.push_back(raw.rms_deg);
    std::printf(
        "calibrated on %s: joint %.3f deg rms on the distorted (max %.2f, offset %+.2f deg), %.3f on "
        "the undistorted; uncalibrated: undistorted %.3f, distorted %.2f; n = %d\n",
        cal.c_str(), ev.rms_deg, ev.max_deg, ev.offset_deg, ev_clean.rms_deg, raw.rms_deg, raw_d.rms_deg,
        ev.n);
  }
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  // Issue 16's acceptance: the median within 1.05 x the undistorted uncalibrated figure (met: 1.964 against
  // 1.903, 1.03 x, with the log balanced over the field's directions, J8; 2.273 unbalanced). The worst is
  // not (2.590 against 1.997): trial 03's recording has its own offset (b_z about 1.6 uT against -0.3 to
  // +0.8 in the other four, the same in each half of the trial), which its fit takes to the others; on its
  // own moving points that fit leaves 1.02 deg where the uncalibrated readings leave 3.07. Held to what it
  // measures (docs/reference-attitudes.md gives the figures): one recording, no seed, so the tolerance is for
  // a change of the fit that should be explained, 10 % (the per-trial figures span 1.8-2.6 deg).
  const double joint_median = median(joint_rms),
               joint_worst = *std::max_element(joint_rms.begin(), joint_rms.end());
  std::printf("median joint %.3f, worst %.3f; median undistorted uncalibrated %.3f deg (ratio %.2f)\n",
              joint_median, joint_worst, median(raw_rms), joint_median / median(raw_rms));
  constexpr double kAcceptance = 1.05;
  EXPECT_LE(joint_median, kAcceptance * median(raw_rms));
  constexpr double kMeasuredJointMedian = 1.964, kMeasuredJointWorst = 2.590;  // deg, distorted
  constexpr double kMeasuredRawMedian = 1.903;  // deg, uncalibrated, undistorted
  constexpr double kRecordingTolerance = 1.1;
  EXPECT_TRUE(test::within_factor(joint_median, kMeasuredJointMedian, kRecordingTolerance)) << "joint median";
  EXPECT_TRUE(test::within_factor(joint_worst, kMeasuredJointWorst, kRecordingTolerance)) << "joint worst";
  EXPECT_TRUE(test::within_factor(median(raw_rms), kMeasuredRawMedian, kRecordingTolerance))
      << "uncalibrated median";
}

}  // namespace
}  // namespace compasscal
