// The hand-held methods (calibration/handheld.hpp) against known truth: the algebraic fits on exact data, the
// methods' refusals, the recovery of the whole compass at every attitude on noise-free sessions, and the real
// log of ../shared/data/ck-explorer-acc-mag read as it comes.

#include "compasscal/calibration/handheld.hpp"
#include "compasscal/calibration/methods.hpp"
#include "compasscal/core/heading.hpp"
#include "compasscal/sim/handheld.hpp"

#include "support/handheld.hpp"
#include "support/methods.hpp"
#include "support/paths.hpp"

#include <gtest/gtest.h>

#include <Eigen/Dense>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <random>
#include <sstream>

namespace compasscal {
namespace {

using test::noise_free;

CalibrationResult run(const std::string& method, const Session& s, const std::string& align = "default") {
  return test::run_method(method, s, align);
}

/// Largest heading error of `cal` against the true magnetic heading over `n` attitudes uniform on SO(3) with
/// |pitch| <= 80 deg (heading is undefined at +-90), noise-free readings of `truth`.
double max_heading_error_all_attitudes(const Compass& cal, const Compass& truth, int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g;
  double worst = 0.0;
  for (int k = 0; k < n;) {
    Eigen::Quaterniond q(g(rng), g(rng), g(rng), g(rng));
    q.normalize();
    const Mat3 R = q.toRotationMatrix();
    const Euler e = euler_from_R_l_b(R);
    if (std::abs(rad2deg(e.pitch_rad)) > 80.0) continue;
    ++k;
    const Vec3 mag = truth.mag.distort(R.transpose() * truth.field.H_l());
    const Vec3 acc = truth.acc.raw_from_specific_force(R.transpose() * Vec3(0, 0, -1));
    const double ref = wrap_deg_360(rad2deg(e.yaw_rad) - truth.field.declination_deg);
    const HeadingSolution h = solve_heading(cal, mag, acc);
    worst = std::max(worst, std::abs(wrap_deg_180(h.heading_deg - ref)));
  }
  return worst;
}

TEST(HandheldFits, SphereAndEllipsoidOnExactData) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> g;
  Mat3 T;
  T << 410, 12, -7, -5, 380, 9, 14, -3, 455;
  const Vec3 b(120, -340, 55);
  std::vector<Vec3> sphere, ellipsoid;
  for (int k = 0; k < 200; ++k) {
    const Vec3 u = Vec3(g(rng), g(rng), g(rng)).normalized();
    sphere.push_back(b + 400.0 * u);
    ellipsoid.push_back(b + T * u);
  }
  Vec3 bs;
  double r = 0.0;
  ASSERT_TRUE(fit_sphere(sphere, &bs, &r));
  EXPECT_NEAR((bs - b).norm(), 0.0, 1e-8);
  EXPECT_NEAR(r, 400.0, 1e-8);
  Vec3 be;
  Mat3 Q;
  ASSERT_TRUE(fit_ellipsoid(ellipsoid, &be, &Q));
  EXPECT_NEAR((be - b).norm(), 0.0, 1e-6);
  // Q = T^-T T^-1: the ellipsoid's matrix, whatever rotation T carries.
  const Mat3 Ti = T.inverse();
  EXPECT_NEAR((Q - Ti.transpose() * Ti).norm() / Q.norm(), 0.0, 1e-9);
  const Mat3 Ts = ellipsoid_matrix(Q);
  EXPECT_NEAR((Ts - Ts.transpose()).norm(), 0.0, 1e-9);
  for (const Vec3& m : ellipsoid) EXPECT_NEAR((Ts.inverse() * (m - be)).norm(), 1.0, 1e-9);
  // Too few, or all in one plane.
  EXPECT_FALSE(fit_sphere({b, b, b}, &bs, &r));
  std::vector<Vec3> flat;
  for (int k = 0; k < 50; ++k) flat.push_back(Vec3(std::cos(k * 0.3), std::sin(k * 0.3), 0.0));
  EXPECT_FALSE(fit_sphere(flat, &bs, &r));
  EXPECT_FALSE(fit_ellipsoid(flat, &be, &Q));
}

TEST(HandheldMethods, RefuseWithAReason) {
  const Compass truth = *builtin_compass("paper");
  HandheldOptions ho;
  ho.samples = 8;
  ho.pose_readings = 0;
  Session s = simulate_handheld(truth, ho).session;
  CalibrationResult r = run("ellipsoid-ml", s);
  EXPECT_EQ(r.status, CalibrationStatus::kInsufficientData);
  EXPECT_NE(r.message.find("8 readings"), std::string::npos) << r.message;
  ho.samples = 100;
  s = simulate_handheld(truth, ho).session;
  s.has_acc = false;
  r = run("ellipsoid-ml", s, "accel");
  EXPECT_EQ(r.status, CalibrationStatus::kNotIdentifiable);
  EXPECT_NE(r.message.find("no accelerometer"), std::string::npos) << r.message;
  EXPECT_EQ(r.hint.parameter, "align");
  // Without the accelerometer the default is not to align, and says why.
  r = run("ellipsoid-ml", s);
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_FALSE(report_of<HandheldReport>(r)->aligned);
  EXPECT_NE(report_of<HandheldReport>(r)->align_reason.find("no accelerometer"), std::string::npos);
  // All readings in one plane: no sphere.
  Session flat = s;
  for (std::size_t i = 0; i < flat.readings.size(); ++i)
    flat.readings[i].mag = Vec3(100 * std::cos(0.1 * double(i)), 100 * std::sin(0.1 * double(i)), 5.0);
  r = run("sphere", flat);
  EXPECT_EQ(r.status, CalibrationStatus::kNotIdentifiable);
  // A pose name that is not one of the six.
  Session bad = s;
  bad.readings[3].pose = "sideways";
  bad.readings[3].line = 17;
  r = run("sphere", bad);
  EXPECT_EQ(r.status, CalibrationStatus::kInsufficientData);
  EXPECT_EQ(r.hint.line, 17u);
  // Options.
  std::string error;
  EXPECT_FALSE(handheld_align_from_string("gyro", &error));
  EXPECT_EQ(error, "align 'gyro' is not one of default, accel, none");
  EXPECT_FALSE(at_rest_from_string("moving", &error));
  EXPECT_EQ(error, "at rest 'moving' is not one of auto, segments, readings");
  for (const HandheldAlign a : {HandheldAlign::kDefault, HandheldAlign::kAccel, HandheldAlign::kNone})
    EXPECT_EQ(handheld_align_from_string(to_string(a)), a);
  for (const AtRest a : {AtRest::kAuto, AtRest::kSegments, AtRest::kReadings})
    EXPECT_EQ(at_rest_from_string(to_string(a)), a);
  for (const HeadingFrame f :
       {HeadingFrame::kCase, HeadingFrame::kAccelerometerAxes, HeadingFrame::kMagnetometer})
    EXPECT_EQ(heading_frame_from_string(to_string(f)), f);
  // Saturation named by line.
  Session sat = simulate_handheld(truth, ho).session;
  sat.metadata["mag_saturation_lsb"] = "30000";
  sat.readings[5].mag.x() = -30000;
  sat.readings[5].line = 9;
  r = run("ellipsoid", sat);
  EXPECT_EQ(r.status, CalibrationStatus::kSaturated);
  EXPECT_EQ(r.hint.line, 9u);
}

// The whole compass from a noise-free session with the six poses: aligned ellipsoid-ml gives the true
// heading at every attitude, on every built-in compass (soft iron included: T is a general matrix).
TEST(HandheldMethods, AlignedEllipsoidMlRecoversTheTruthAtAllAttitudes) {
  for (const std::string& name : builtin_compass_names()) {
    const Compass truth = noise_free(*builtin_compass(name));
    HandheldOptions ho;
    ho.samples = 300;
    ho.pose_readings = 5;
    const Session s = simulate_handheld(truth, ho).session;
    const CalibrationResult r = run("ellipsoid-ml", s);
    ASSERT_TRUE(r.ok()) << name << ": " << r.message;
    EXPECT_TRUE(report_of<HandheldReport>(r)->aligned);
    EXPECT_EQ(report_of<HandheldReport>(r)->accel_protocol, "six-poses");
    EXPECT_EQ(report_of<HandheldReport>(r)->heading_frame, HeadingFrame::kCase);
    EXPECT_NEAR(r.compass.field.inclination_deg, truth.field.inclination_deg, 1e-6) << name;
    // T is the truth's in units of the field's magnitude; b exactly.
    const Mat3 T_true = truth.mag.matrix() * truth.field.magnitude;
    EXPECT_NEAR((r.compass.mag.matrix() - T_true).norm() / T_true.norm(), 0.0, 1e-7) << name;
    EXPECT_NEAR((r.compass.mag.bias_lsb - truth.mag.bias_lsb).norm(), 0.0, 1e-5) << name;
    EXPECT_NEAR((r.compass.acc.matrix - truth.acc.matrix).norm() / truth.acc.matrix.norm(), 0.0, 1e-9);
    EXPECT_LT(max_heading_error_all_attitudes(r.compass, truth, 2000, 3), 1e-5) << name;
    EXPECT_EQ(r.parameters.names.size(), std::size_t(kCoreParameterCount + 3));
    EXPECT_LT(report_of<HandheldReport>(r)->magnitude_spread, 1e-6);
  }
}

// Without alignment the ellipsoid leaves the triad's rotation in: heading is off by it (the peers' error).
TEST(HandheldMethods, UnalignedEllipsoidCannotSeeTheRotation) {
  const Compass truth = noise_free(*builtin_compass("paper"));
  HandheldOptions ho;
  ho.pose_readings = 5;
  const Session s = simulate_handheld(truth, ho).session;
  for (const std::string method : {"ellipsoid", "ellipsoid-ml"}) {
    const CalibrationResult r = run(method, s, "none");
    ASSERT_TRUE(r.ok()) << r.message;
    EXPECT_FALSE(report_of<HandheldReport>(r)->aligned);
    // The ellipsoid is exact: every reading on the unit sphere ...
    EXPECT_LT(report_of<HandheldReport>(r)->magnitude_spread, 1e-7) << method;
    // ... yet heading is off by about the triad's rotation (1-2 deg on the paper's compass).
    const double e = max_heading_error_all_attitudes(r.compass, truth, 2000, 3);
    EXPECT_GT(e, 0.3) << method;
    EXPECT_LT(e, 5.0) << method;
    const CalibrationResult a = run(method, s, "accel");
    ASSERT_TRUE(a.ok()) << a.message;
    EXPECT_LT(max_heading_error_all_attitudes(a.compass, truth, 2000, 3), 1e-5) << method << " aligned";
  }
}

TEST(HandheldMethods, WithoutPosesHeadingIsRelativeToTheAccelerometer) {
  // A compass whose accelerometer is aligned with the case, diagonal, so that offset and scale are all of it:
  // then heading from static readings alone is exact.
  Compass truth = noise_free(*builtin_compass("paper"));
  truth.acc.matrix = Vec3(0.98e-3, 1.02e-3, 1.01e-3).asDiagonal();
  truth.acc.offset_g = Vec3(0.01, -0.02, 0.015);
  HandheldOptions ho;
  ho.pose_readings = 0;
  const Session s = simulate_handheld(truth, ho).session;
  const CalibrationResult r = run("ellipsoid-ml", s);
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_EQ(report_of<HandheldReport>(r)->accel_protocol, "static-readings");
  EXPECT_EQ(report_of<HandheldReport>(r)->heading_frame, HeadingFrame::kAccelerometerAxes);
  EXPECT_EQ(report_of<HandheldReport>(r)->static_readings, 300);
  bool said = false;
  for (const std::string& n : r.notes) said |= n.find("relative to the accelerometer's own axes") != n.npos;
  EXPECT_TRUE(said);
  EXPECT_NEAR((r.compass.acc.offset_g - truth.acc.offset_g).norm(), 0.0, 1e-7);
  EXPECT_LT(max_heading_error_all_attitudes(r.compass, truth, 2000, 3), 1e-4);
  // With the paper's accelerometer (rotated 1.4 deg about z in the case) heading is off by that rotation.
  const Compass paper = noise_free(*builtin_compass("paper"));
  const CalibrationResult rp = run("ellipsoid-ml", simulate_handheld(paper, ho).session);
  ASSERT_TRUE(rp.ok()) << rp.message;
  EXPECT_GT(max_heading_error_all_attitudes(rp.compass, paper, 2000, 3), 0.3);
}

/// A log that rests at each orientation and turns between them (with dynamic acceleration on the turns): the
/// static segments (K6) are the readings at rest; by |f| alone, some turning readings pass for resting ones.
TEST(HandheldMethods, RestsBetweenTurnsAreTheReadingsAtRest) {
  const Compass truth = *builtin_compass("paper");
  HandheldOptions ho;
  ho.samples = 40;
  ho.rest_readings = 15;
  ho.turn_readings = 20;
  ho.motion_g = 0.05;
  const int rest = 40 * 15;
  for (const int poses : {20, 0}) {
    ho.pose_readings = poses;
    const HandheldSession hs = simulate_handheld(truth, ho);
    // How many turning readings a per-reading rule takes for resting: |f| within 0.02 g of 1 g.
    int turning_pass = 0;
    for (const Reading& r : hs.session.readings)
      if (r.phase == kPhaseTurn && std::abs(truth.acc.correct(r.acc).norm() - 1.0) <= 0.02) ++turning_pass;
    ASSERT_GT(turning_pass, 100);
    std::map<std::string, CalibrationResult> out;
    for (const std::string rule : {"auto", "segments", "readings"}) {
      MethodOptions mo;
      mo.handheld.at_rest = at_rest_from_string(rule).value();
      std::string error;
      out[rule] = make_calibrator("ellipsoid-ml", mo, &error)->calibrate(hs.session);
    }
    for (const std::string rule : {"auto", "segments"}) {
      ASSERT_TRUE(out[rule].ok()) << rule << ": " << out[rule].message;
      ASSERT_TRUE(report_of<HandheldReport>(out[rule])->aligned) << rule;
    }
    const HandheldReport& seg = *report_of<HandheldReport>(out["auto"]);
    EXPECT_EQ(seg.static_readings, report_of<HandheldReport>(out["segments"])->static_readings);
    // 40 rests found (a rest may take in the first step of a turn, or be cut in two by the 6 sigma band).
    EXPECT_GE(seg.static_segments, 40);
    EXPECT_LE(seg.static_segments, 44);
    // At rest: the rests and the poses, at most a couple of turning readings at the rests' ends. (Without
    // poses the accelerometer's offset and scale alone leave |f| off 1 g by more than 0.02 g at a few rests:
    // the paper's accelerometer is not orthogonal.)
    EXPECT_GE(seg.static_readings, int((poses ? 0.97 : 0.9) * rest) + 6 * poses);
    EXPECT_LE(seg.static_readings, rest + 6 * poses + 2 * 40);
    EXPECT_EQ(seg.accel_protocol, poses ? "six-poses" : "static-segments");
    EXPECT_EQ(seg.dip_outliers, 0) << "no turning reading among those at rest";
    // By |f| alone the turning readings that pass are taken for resting: the dip check (K4) then finds the
    // accelerometer moving on more readings than a robust fit can set aside, and refuses, naming a span.
    // Without poses the dip's spread is wider (the accelerometer is not calibrated against the case), the
    // turning readings are not outliers to it, and they are fitted, widening the spread further.
    const CalibrationResult& all = out["readings"];
    if (poses) {
      EXPECT_EQ(all.status, CalibrationStatus::kDisturbed) << all.message;
      EXPECT_NE(all.message.find("the accelerometer is moving there"), std::string::npos) << all.message;
    } else {
      ASSERT_TRUE(all.ok()) << all.message;
      EXPECT_GE(report_of<HandheldReport>(all)->static_readings, seg.static_readings + turning_pass / 2);
      EXPECT_GT(report_of<HandheldReport>(all)->dip_spread_deg, 1.5 * seg.dip_spread_deg);
      EXPECT_EQ(report_of<HandheldReport>(all)->accel_protocol, "static-readings");
    }
    const double e_seg = max_heading_error_all_attitudes(out["auto"].compass, truth, 2000, 5);
    std::printf(
        "[rests between turns, %s] readings at rest: %d in %d segments (%d turning readings pass |f| alone); "
        "field-gravity angle spread %.3f deg; max heading error at all attitudes %.3f deg\n",
        poses ? "six poses" : "no poses", seg.static_readings, seg.static_segments, turning_pass,
        seg.dip_spread_deg, e_seg);
    if (poses) {
      EXPECT_LT(e_seg, 0.3);
    }
  }
  // Asked for segments where there are none (single readings at unrelated attitudes): refused by the rule's
  // own terms only when there is nothing to look in; here the readings are there, and none rests.
  HandheldOptions single;
  single.pose_readings = 0;
  MethodOptions mo;
  mo.handheld.at_rest = AtRest::kSegments;
  std::string error;
  const CalibrationResult r =
      make_calibrator("ellipsoid-ml", mo, &error)->calibrate(simulate_handheld(truth, single).session);
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_EQ(report_of<HandheldReport>(r)->static_segments, 0);
  EXPECT_FALSE(report_of<HandheldReport>(r)->aligned) << "no reading at rest, so no alignment";
}

/// HH5b: the standard errors carry the accelerometer's uncertainty. With a noisy accelerometer and few
/// readings per pose, the accelerometer's rotation errors move the fitted rotation U with them (without the
/// cross terms the predicted standard error of align_rot is half its spread: 0.50-0.56). The predicted
/// standard error must match the spread over the seeds (100 seeds estimate a spread to about +-7 %):
/// the alignment, the accelerometer's own parameters and the offset.
TEST(HandheldCovariance, AccelerometerUncertaintyIsCarried) {
  Compass truth = *builtin_compass("paper");
  truth.acc.noise_lsb *= 6.0;
  HandheldOptions ho;
  ho.pose_readings = 5;
  constexpr int kSeeds = 100;
  const std::vector<int> watched = {kCoreParameterCount,
                                    kCoreParameterCount + 1,
                                    kCoreParameterCount + 2,
                                    kParamAccA + 1,
                                    kParamAccA + 3,
                                    kParamAccA + 5,
                                    kParamAccA0,
                                    kParamMagB};
  std::vector<std::vector<double>> est(watched.size());
  std::vector<double> pred(watched.size(), 0.0);
  CalibrationResult r0;
  for (int seed = 1; seed <= kSeeds; ++seed) {
    ho.seed = std::uint64_t(seed);
    const CalibrationResult r = run("ellipsoid-ml", simulate_handheld(truth, ho).session, "accel");
    ASSERT_TRUE(r.ok()) << r.message;
    if (seed == 1) r0 = r;
    for (std::size_t k = 0; k < watched.size(); ++k) {
      est[k].push_back(r.parameters.value[watched[k]]);
      pred[k] += r.parameters.std_dev(watched[k]) / kSeeds;
    }
  }
  for (int k = 0; k < int(watched.size()); ++k) {
    const auto& v = est[std::size_t(k)];
    double m = 0, ss = 0;
    for (double x : v) m += x / kSeeds;
    for (double x : v) ss += (x - m) * (x - m);
    const double spread = std::sqrt(ss / (kSeeds - 1));
    const std::string& name = r0.parameters.names[std::size_t(watched[std::size_t(k)])];
    std::printf("[%s] predicted std %.4g, spread over %d seeds %.4g: ratio %.3f\n", name.c_str(),
                pred[std::size_t(k)], kSeeds, spread, pred[std::size_t(k)] / spread);
    EXPECT_GT(pred[std::size_t(k)] / spread, 0.8) << name;
    // At most 1.35: the readings balanced over directions (HH11) and the inflation for correlated residuals
    // (HH13) make the prediction a little conservative on these simulated sessions (measured up to 1.30).
    EXPECT_LT(pred[std::size_t(k)] / spread, 1.35) << name;
  }
}

TEST(HandheldMethods, PosesPlacedTwiceCancelTheSurfaceTilt) {
  const Compass truth = noise_free(*builtin_compass("paper"));
  HandheldOptions ho;
  ho.pose_readings = 5;
  ho.surface_tilt_deg = 0.5;
  const CalibrationResult once = run("ellipsoid-ml", simulate_handheld(truth, ho).session);
  ho.pose_twice = true;
  const CalibrationResult twice = run("ellipsoid-ml", simulate_handheld(truth, ho).session);
  ASSERT_TRUE(once.ok() && twice.ok()) << once.message << twice.message;
  EXPECT_EQ(report_of<HandheldReport>(once)->accel_protocol, "six-poses");
  EXPECT_EQ(report_of<HandheldReport>(twice)->accel_protocol, "six-poses-twice");
  EXPECT_NEAR(report_of<HandheldReport>(twice)->surface_tilt_deg, 0.5, 1e-3);
  const double e_once = max_heading_error_all_attitudes(once.compass, truth, 2000, 3);
  const double e_twice = max_heading_error_all_attitudes(twice.compass, truth, 2000, 3);
  EXPECT_GT(e_once, 0.05);
  EXPECT_LT(e_twice, 0.01) << "second order in the tilt only";
}

TEST(HandheldMethods, SphereAndAutoOnPartialCoverage) {
  const Compass truth = noise_free(*builtin_compass("paper"));
  HandheldOptions ho;
  ho.pose_readings = 0;
  ho.coverage_deg = 40.0;
  const Session s = simulate_handheld(truth, ho).session;
  const CalibrationResult sphere = run("sphere", s, "none");
  ASSERT_TRUE(sphere.ok()) << sphere.message;
  EXPECT_EQ(report_of<HandheldReport>(sphere)->model, "sphere");
  EXPECT_LT(report_of<HandheldReport>(sphere)->coverage, 0.85);
  EXPECT_FALSE(report_of<HandheldReport>(sphere)->missing_directions.empty());
  const CalibrationResult a = run("auto", s);
  ASSERT_TRUE(a.ok()) << a.message;
  EXPECT_FALSE(report_of<HandheldReport>(a)->auto_reason.empty());
  const double e_sphere = (sphere.compass.mag.bias_lsb - truth.mag.bias_lsb).norm();
  const double e_auto = (a.compass.mag.bias_lsb - truth.mag.bias_lsb).norm();
  EXPECT_LE(e_auto, e_sphere * 1.05) << report_of<HandheldReport>(a)->auto_reason;
}

/// The CK-Explorer log (../shared/data/ck-explorer-acc-mag, acc in g with +1 g on the axis pointing down ...
/// -1 g on the axis pointing up, i.e. gravity, not specific force; mag in an unstated unit), read here
/// without the CSV reader's column mapping.
Session ck_explorer() {
  const std::string path =
      std::string(COMPASSCAL_SOURCE_DIR) + "/../shared/data/ck-explorer-acc-mag/acc_mag_log.csv";
  std::ifstream in(path);
  Session s;
  s.has_acc = true;
  s.source = path;
  std::string line;
  std::getline(in, line);
  std::size_t n = 1;
  while (std::getline(in, line)) {
    ++n;
    std::stringstream ss(line);
    double v[6];
    char comma;
    ss >> v[0] >> comma >> v[1] >> comma >> v[2] >> comma >> v[3] >> comma >> v[4] >> comma >> v[5];
    Reading r;
    r.line = n;
    r.position = int(n);
    r.acc = -Vec3(v[0], v[1], v[2]);  // gravity to specific force (C7)
    r.mag = Vec3(v[3], v[4], v[5]);
    s.readings.push_back(r);
  }
  return s;
}

TEST(HandheldMethods, RealLogCkExplorer) {
  const Session s = ck_explorer();
  if (s.readings.empty()) GTEST_SKIP() << "../shared/data/ck-explorer-acc-mag not found";
  ASSERT_EQ(s.readings.size(), 12000u);
  // Raw: |m| spreads by about 30 % of its mean.
  double sum = 0, sq = 0;
  for (const Reading& r : s.readings) sum += r.mag.norm(), sq += r.mag.squaredNorm();
  const double n = double(s.readings.size());
  const double raw_spread = std::sqrt(sq / n - sum * sum / n / n) / (sum / n);
  EXPECT_GT(raw_spread, 0.25);
  for (const std::string method : {"ellipsoid", "ellipsoid-ml"}) {
    const CalibrationResult none = run(method, s, "none");
    const CalibrationResult accel = run(method, s, "accel");
    ASSERT_TRUE(none.ok()) << none.message;
    EXPECT_LE(report_of<HandheldReport>(none)->magnitude_spread, 0.015) << method;
    // Without times, its readings at rest are taken by |f| alone, and the field-gravity angle scatters over
    // them by 2.3 deg: they were in motion, so the alignment is refused with that reason (HH7, HH9).
    EXPECT_EQ(accel.status, CalibrationStatus::kNotIdentifiable) << accel.message;
    EXPECT_NE(accel.message.find("in motion"), std::string::npos) << accel.message;
    std::printf("[ck-explorer %s] field magnitude spread %.3f %% (raw %.1f %%); --align accel: %s\n",
                method.c_str(), 100 * report_of<HandheldReport>(none)->magnitude_spread, 100 * raw_spread,
                accel.message.c_str());
  }
}

/// HH8: auto's offset against the sphere's and the diagonal ellipsoid's (HH3b), from partial to full coverage
/// (the body z axis within 40-180 deg of down, no poses, 10 seeds, RMS of |b - b_true|). The diagonal is not
/// a step of auto's ladder because it is never the best: on compasses whose axes are not orthogonal (all the
/// built-in ones) its misfit biases the offset (2.4-34 LSB), where the regularised ellipsoid-ml stays at
/// 0.2-6 LSB; this guards that auto is no worse than either at any coverage.
TEST(HandheldAuto, NoWorseThanTheSphereOrTheDiagonalAtAnyCoverage) {
  for (const char* name : {"paper", "high-dip", "rough"}) {
    const Compass truth = *builtin_compass(name);
    for (const double cov : {40.0, 60.0, 75.0, 90.0, 120.0, 180.0}) {
      double es = 0, ed = 0, ea = 0, cells = 0;
      const int kSeeds = 10;
      for (int seed = 1; seed <= kSeeds; ++seed) {
        HandheldOptions ho;
        ho.pose_readings = 0;
        ho.coverage_deg = cov;
        ho.seed = std::uint64_t(seed);
        const Session s = simulate_handheld(truth, ho).session;
        std::vector<Vec3> m;
        for (const Reading& r : s.readings) m.push_back(r.mag);
        Vec3 b, q;
        double radius = 0;
        ASSERT_TRUE(fit_sphere(m, &b, &radius));
        es += (b - truth.mag.bias_lsb).squaredNorm() / kSeeds;
        ASSERT_TRUE(fit_diagonal(m, &b, &q)) << name << " " << cov;
        ed += (b - truth.mag.bias_lsb).squaredNorm() / kSeeds;
        const CalibrationResult a = run("auto", s, "none");
        ASSERT_TRUE(a.ok()) << a.message;
        ea += (a.compass.mag.bias_lsb - truth.mag.bias_lsb).squaredNorm() / kSeeds;
        cells += report_of<HandheldReport>(a)->coverage / kSeeds;
      }
      std::printf(
          "[auto, %s, body z within %.0f deg of down: field coverage %.2f] offset error RMS: sphere %.2f, "
          "diagonal %.2f, auto %.2f LSB\n",
          name, cov, cells, std::sqrt(es), std::sqrt(ed), std::sqrt(ea));
      EXPECT_LT(ea, es) << name << " " << cov;
      EXPECT_LT(ea, ed) << name << " " << cov;
    }
  }
}

}  // namespace
}  // namespace compasscal
