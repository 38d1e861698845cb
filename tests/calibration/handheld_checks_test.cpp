// The hand-held checks (calibration/handheld_checks.hpp) by simulation against known truth: sessions of
// known attitudes, field and disturbances, the checks asked to find what was put in.

#include "calibration/handheld_checks.hpp"
#include "compasscal/calibration/handheld.hpp"
#include "compasscal/core/forward_model.hpp"
#include "compasscal/core/rotation.hpp"
#include "compasscal/io/csv.hpp"

#include "support/paths.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

namespace compasscal {
namespace {

constexpr double kInclinationDeg = 60.0;

/// A uniformly random rotation (a normalised Gaussian quaternion).
Mat3 random_attitude(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  return Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)).normalized().toRotationMatrix();
}

/// A calibrated hand-held session: h_b = R^T H_l and f_b = R^T (0, 0, -1) at each attitude, with white noise
/// of `noise` (field units, g) per axis, one reading every 0.01 s. The session's raw columns are these
/// calibrated vectors (an identity calibration).
struct Sim {
  Session session;
  std::vector<Vec3> h_b, f_b;
  void add(const Mat3& R_l_b, std::mt19937_64& rng, double noise, const std::string& pose = "") {
    std::normal_distribution<double> n(0.0, noise);
    const Vec3 H_l = field_direction(0.0, deg2rad(kInclinationDeg));
    const Vec3 h = R_l_b.transpose() * H_l + Vec3(n(rng), n(rng), n(rng));
    const Vec3 f = R_l_b.transpose() * Vec3(0, 0, -1) + Vec3(n(rng), n(rng), n(rng));
    Reading r;
    r.position = int(session.readings.size()) + 1;
    r.line = session.readings.size() + 2;  // line 1 is the header
    r.t_s = 0.01 * double(session.readings.size());
    r.mag = h;
    r.acc = f;
    r.pose = pose;
    session.readings.push_back(r);
    h_b.push_back(h);
    f_b.push_back(f);
  }
  Sim() {
    session.has_acc = true;
    session.has_time = true;
    session.source = "sim.csv";
  }
};

Sim random_session(std::size_t n, unsigned seed, double noise = 0.002) {
  std::mt19937_64 rng(seed);
  Sim s;
  for (std::size_t i = 0; i < n; ++i) s.add(random_attitude(rng), rng, noise);
  return s;
}

std::vector<Vec3> down_of(const std::vector<Vec3>& f_b) {
  std::vector<Vec3> d;
  for (const Vec3& f : f_b) d.push_back(-f);
  return d;
}

// ---- coverage

TEST(HandheldChecks, AllAttitudesCoverTheSphere) {
  const Sim s = random_session(3000, 1);
  for (const auto kind : {DirectionKind::kDown, DirectionKind::kField}) {
    const DirectionCoverage c =
        direction_coverage(kind == DirectionKind::kDown ? down_of(s.f_b) : s.h_b, kind);
    EXPECT_EQ(c.cells, 80);
    EXPECT_EQ(c.cells_hit, 80);  // 3000 uniform directions miss one of 80 cells with probability < 1e-14
    EXPECT_DOUBLE_EQ(c.score, 1.0);
    EXPECT_TRUE(c.missing.empty());
    EXPECT_FALSE(coverage_finding(c, kind));
  }
}

TEST(HandheldChecks, TheCellsAreNearlyEqual) {
  // Uniform directions fall into each cell about equally often: the partition's cells are of nearly one
  // area (a geodesic subdivision of the icosahedron: within +-25 %).
  const Sim s = random_session(80000, 2);
  // 1000 per cell on average; the binomial spread is about 32.
  const DirectionCoverage c_lo = direction_coverage(s.h_b, DirectionKind::kField, {800, 0.5, 4});
  EXPECT_EQ(c_lo.cells_hit, 80);  // every cell gets more than 0.8 x the mean
  const DirectionCoverage c_hi = direction_coverage(s.h_b, DirectionKind::kField, {1200, 0.5, 4});
  EXPECT_EQ(c_hi.cells_hit, 0);  // and none 1.2 x
}

TEST(HandheldChecks, NeverNoseDownIsMissingNoseDown) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-M_PI, M_PI);
  Sim s;
  for (int i = 0; i < 3000; ++i) {
    // Pitch >= 0 only (nose up or level), any roll and yaw: gravity never points out of the nose.
    const double pitch = std::asin(std::abs(std::sin(u(rng))));
    s.add(R_l_b_from_euler(u(rng), pitch, u(rng)), rng, 0.002);
  }
  const DirectionCoverage c = direction_coverage(down_of(s.f_b), DirectionKind::kDown);
  EXPECT_NEAR(c.score, 0.5, 0.1);
  ASSERT_FALSE(c.missing.empty());
  EXPECT_GT(c.missing.front().direction_b.x(), 0.9);  // the missing down direction is +x_b
  EXPECT_NE(c.missing.front().advice.find("turn it nose down"), std::string::npos)
      << c.missing.front().advice;
  const auto f = coverage_finding(c, DirectionKind::kDown, {1, 0.9, 4});
  ASSERT_TRUE(f);
  EXPECT_EQ(f->status, CalibrationStatus::kInsufficientData);
  EXPECT_NE(f->message.find("turn it nose down"), std::string::npos) << f->message;
}

TEST(HandheldChecks, KeptNearLevelIsMissingTheRest) {
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> yaw(-M_PI, M_PI), tilt(-0.4, 0.4);
  Sim s;
  for (int i = 0; i < 2000; ++i) s.add(R_l_b_from_euler(yaw(rng), tilt(rng), tilt(rng)), rng, 0.002);
  const DirectionCoverage c = direction_coverage(down_of(s.f_b), DirectionKind::kDown);
  EXPECT_LT(c.score, 0.2);
  ASSERT_EQ(c.missing.size(), 1u);  // one region, around the whole sphere but the bottom
  EXPECT_LT(c.missing.front().direction_b.z(), -0.9);
  EXPECT_NE(c.missing.front().advice.find("upside down"), std::string::npos) << c.missing.front().advice;
  // The field's directions, turned about the vertical only, trace a cone: most are missing.
  const DirectionCoverage h = direction_coverage(s.h_b, DirectionKind::kField);
  EXPECT_LT(h.score, 0.5);
  const auto fh = coverage_finding(h, DirectionKind::kField);
  ASSERT_TRUE(fh);
  EXPECT_NE(fh->message.find("along the field"), std::string::npos) << fh->message;
}

TEST(HandheldChecks, DownAdviceGivesTheAttitudeThatPointsThatWayDown) {
  // At any attitude, the advice for its own down direction names its pitch and roll (C3, C8).
  std::mt19937_64 rng(5);
  for (int i = 0; i < 200; ++i) {
    const Mat3 R = random_attitude(rng);
    const Euler e = euler_from_R_l_b(R);
    const Vec3 down_b = R.transpose() * Vec3(0, 0, 1);
    const std::string a = direction_advice(down_b, DirectionKind::kDown);
    const std::string want =
        fmt::format("(pitch {:+.0f} deg, roll {:+.0f} deg)", rad2deg(e.pitch_rad), rad2deg(e.roll_rad));
    // Rounding at a half degree may differ between the two computations: compare the numbers within 1.
    double p = 0, r = 0;
    ASSERT_EQ(std::sscanf(a.substr(a.find("(pitch")).c_str(), "(pitch %lf deg, roll %lf deg)", &p, &r), 2)
        << a;
    EXPECT_NEAR(p, rad2deg(e.pitch_rad), 1.0) << a << " vs " << want;
    if (std::abs(rad2deg(e.pitch_rad)) < 85) {
      EXPECT_NEAR(std::abs(wrap_deg_180(r - rad2deg(e.roll_rad))), 0.0, 1.0) << a << " vs " << want;
    }
  }
  EXPECT_NE(direction_advice(Vec3(1, 0, 0), DirectionKind::kDown).find("nose down (pitch -90"),
            std::string::npos);
  EXPECT_NE(direction_advice(Vec3(-1, 0, 0), DirectionKind::kDown).find("nose up (pitch +90"),
            std::string::npos);
  EXPECT_NE(direction_advice(Vec3(0, -1, 0), DirectionKind::kDown).find("left side (pitch +0 deg, roll -90"),
            std::string::npos);
  EXPECT_NE(direction_advice(Vec3(0, 1, 0), DirectionKind::kDown).find("right side (pitch +0 deg, roll +90"),
            std::string::npos);
  EXPECT_NE(direction_advice(Vec3(0, 0, 1), DirectionKind::kDown).find("level"), std::string::npos);
  EXPECT_NE(direction_advice(Vec3(0.1, 0, -1), DirectionKind::kDown).find("upside down"), std::string::npos);
  EXPECT_NE(direction_advice(Vec3(0.6, 0, 0.8), DirectionKind::kField)
                .find("point its bottom (and partly its nose)"),
            std::string::npos);
  EXPECT_NE(direction_advice(Vec3(0, 0, -1), DirectionKind::kField).find("point its top along the field"),
            std::string::npos);
}

// ---- too few samples

TEST(HandheldChecks, TooFewSamplesForTheModel) {
  EXPECT_FALSE(too_few_samples(27, 9, "ellipsoid"));
  const auto f = too_few_samples(26, 9, "ellipsoid");
  ASSERT_TRUE(f);
  EXPECT_EQ(f->status, CalibrationStatus::kInsufficientData);
  EXPECT_NE(f->message.find("26 readings for the ellipsoid model's 9 parameters: at least 27"),
            std::string::npos)
      << f->message;
  EXPECT_TRUE(too_few_samples(1, 1, "x"));  // P + 1 at least
  EXPECT_FALSE(too_few_samples(3, 1, "x"));
  EXPECT_FALSE(too_few_samples(3, 2, "x", {1.0}));  // max(P + 1, 1 x P) = 3
  EXPECT_TRUE(too_few_samples(2, 2, "x", {1.0}));
}

// ---- field magnitude

TEST(HandheldChecks, AConstantFieldPassesAndAMovingDisturbanceIsNamedWithItsSpan) {
  Sim s = random_session(1000, 6, 0.003);
  EXPECT_FALSE(field_magnitude_check(s.session, s.h_b).finding);
  const SpreadCheck clean = field_magnitude_check(s.session, s.h_b);
  EXPECT_NEAR(clean.median, 1.0, 0.002);
  EXPECT_NEAR(clean.robust_std, 0.003, 0.0006);  // |h| noise = the per-axis noise along h
  // Readings 400..430 (t = 4.00..4.30 s, lines 402..432) gain a field of 20 % of the earth's.
  for (std::size_t i = 400; i <= 430; ++i) {
    s.h_b[i] += 0.2 * Vec3(0.6, 0.0, 0.8) * std::sin(M_PI * double(i - 399) / 32.0) + Vec3(0.05, 0.05, 0.0);
    s.session.readings[i].mag = s.h_b[i];
  }
  const SpreadCheck c = field_magnitude_check(s.session, s.h_b);
  ASSERT_TRUE(c.finding);
  EXPECT_EQ(c.finding->status, CalibrationStatus::kDisturbed);
  ASSERT_FALSE(c.segments.empty());
  const ReadingSegment& w = c.segments.front();
  EXPECT_LE(w.first, 402u);
  EXPECT_GE(w.first, 400u);
  EXPECT_GE(w.last, 428u);
  EXPECT_LE(w.last, 430u);
  EXPECT_NE(c.finding->message.find("a moving disturbance between t = 4.0 s and 4.3 s (lines 40"),
            std::string::npos)
      << c.finding->message;
  EXPECT_EQ(c.finding->hint.line, w.line_first);
  // Without a time column, the lines alone.
  s.session.has_time = false;
  const SpreadCheck nt = field_magnitude_check(s.session, s.h_b);
  ASSERT_TRUE(nt.finding);
  EXPECT_NE(nt.finding->message.find("a moving disturbance on lines 40"), std::string::npos)
      << nt.finding->message;
}

TEST(HandheldChecks, AnUncalibratedFieldFailsTheConstantFieldModel) {
  Sim s = random_session(500, 7);
  for (Vec3& h : s.h_b)
    h = Vec3(1.3 * h.x(), 0.8 * h.y(), h.z()) + Vec3(0.4, 0, 0);  // bias and scale left in
  const SpreadCheck c = field_magnitude_check(s.session, s.h_b);
  ASSERT_TRUE(c.finding);
  EXPECT_NE(c.finding->message.find("varies by"), std::string::npos) << c.finding->message;
}

// ---- dip angle

TEST(HandheldChecks, TheDipAngleIsTheInclination) {
  const Sim s = random_session(1000, 8, 0.001);
  const SpreadCheck c = dip_check(s.session, s.h_b, s.f_b);
  EXPECT_NEAR(c.median, kInclinationDeg, 0.05);
  EXPECT_LT(c.robust_std, 0.2);
  EXPECT_FALSE(c.finding);
}

TEST(HandheldChecks, AMovingAccelerometerIsToldFromADisturbanceThatTurnsTheField) {
  Sim s = random_session(1000, 9, 0.001);
  // Readings 600..619: an acceleration of 0.3 g along x_l while the case is carried.
  for (std::size_t i = 600; i < 620; ++i) s.f_b[i] += s.h_b[i].cross(s.f_b[i]).normalized() * 0.3;
  SpreadCheck c = dip_check(s.session, s.h_b, s.f_b);
  ASSERT_TRUE(c.finding);
  EXPECT_EQ(c.finding->status, CalibrationStatus::kDisturbed);
  EXPECT_NE(c.finding->message.find("between t = 6.0 s and 6.2 s"), std::string::npos) << c.finding->message;
  EXPECT_NE(c.finding->message.find("the accelerometer is moving"), std::string::npos) << c.finding->message;
  // The same span with the field turned by 5 deg (its magnitude kept) instead.
  Sim t = random_session(1000, 9, 0.001);
  for (std::size_t i = 600; i < 620; ++i)
    t.h_b[i] = rotation_about(t.f_b[i].cross(t.h_b[i]).normalized(), deg2rad(5.0)) * t.h_b[i];
  c = dip_check(t.session, t.h_b, t.f_b);
  ASSERT_TRUE(c.finding);
  EXPECT_NE(c.finding->message.find("by up to 5."), std::string::npos) << c.finding->message;
  EXPECT_NE(c.finding->message.find("neither the acceleration nor the field magnitude"), std::string::npos)
      << c.finding->message;
}

TEST(HandheldChecks, TriadsTurnedAgainstEachOtherSpreadTheDipThroughout) {
  Sim s = random_session(1000, 10, 0.001);
  const Mat3 R = Rz(deg2rad(8.0)) * Rx(deg2rad(4.0));  // the magnetometer turned against the accelerometer
  for (Vec3& h : s.h_b) h = R * h;
  const SpreadCheck c = dip_check(s.session, s.h_b, s.f_b);
  ASSERT_TRUE(c.finding);
  EXPECT_GT(c.robust_std, 2.0);
  EXPECT_NE(c.finding->message.find("not aligned"), std::string::npos) << c.finding->message;
}

// ---- saturation

TEST(HandheldChecks, SaturatedReadingsAtAKnownLevel) {
  Sim s = random_session(200, 11);
  EXPECT_FALSE(saturation_finding(s.session, 2.0, 2.0));
  s.session.readings[57].mag.y() = -1.5;
  const auto f = saturation_finding(s.session, 1.5, 0.0);
  ASSERT_TRUE(f);
  EXPECT_EQ(f->status, CalibrationStatus::kSaturated);
  EXPECT_EQ(f->hint.line, 59u);
  EXPECT_EQ(f->hint.parameter, "mag_y");
  EXPECT_NE(f->message.find("mag_y = -1.5 reaches the saturation level (1.5) on line 59"), std::string::npos)
      << f->message;
  // The level from the session's metadata.
  s.session.metadata["mag_saturation_lsb"] = "1.5";
  EXPECT_TRUE(saturation_finding(s.session));
  // At an unknown level, many readings pinned at one extreme (the platform methods' check).
  Sim c = random_session(400, 12);
  for (Reading& r : c.session.readings) r.acc.x() = std::min(r.acc.x(), 0.7);
  const auto g = saturation_finding(c.session);
  ASSERT_TRUE(g);
  EXPECT_NE(g->message.find("acc_x = 0.7"), std::string::npos) << g->message;
}

// ---- static segments

/// Static stretches (at known attitudes, with poses) between tumbling motion.
struct StaticTruth {
  std::size_t first, last;
  Mat3 R;
  std::string pose;
};

TEST(HandheldChecks, StaticSegmentsAreFoundWithTheirSpansAndMeans) {
  std::mt19937_64 rng(13);
  Sim s;
  std::vector<StaticTruth> truth;
  auto still = [&](std::size_t n, const Mat3& R, const std::string& pose) {
    truth.push_back({s.session.readings.size(), s.session.readings.size() + n - 1, R, pose});
    for (std::size_t i = 0; i < n; ++i) s.add(R, rng, 0.002, pose);
  };
  auto tumble = [&](std::size_t n) {
    // A smooth turn at about 45 deg/s (0.9 deg per reading at 50 Hz) about a horizontal axis of the level
    // frame, so that the down direction in the case turns by 0.9 deg per reading: far beyond the noise from
    // one reading to the next. (A turn about an axis near the vertical would be invisible to the
    // accelerometer, and whether a random axis is near it would depend on the random stream.)
    const Mat3 R0 = random_attitude(rng);
    const Vec3 axis = Vec3(1, 2, 0).normalized();
    for (std::size_t i = 0; i < n; ++i)
      s.add(rotation_about(axis, deg2rad(0.9 * double(i + 1))) * R0, rng, 0.002);
  };
  tumble(40);
  still(60, Mat3::Identity(), "level");
  tumble(30);
  still(50, Rx(deg2rad(-90.0)), "left");
  tumble(30);
  still(5, Ry(deg2rad(30.0)), "");  // too short
  tumble(30);
  still(80, Ry(deg2rad(40.0)) * Rx(deg2rad(20.0)), "");
  tumble(20);
  StaticOptions o;
  o.acc_noise = 0.002;
  const std::vector<StaticSegment> seg = static_segments(s.session, o);
  ASSERT_EQ(seg.size(), 3u);
  const std::size_t expect[3] = {0, 1, 3};
  for (std::size_t k = 0; k < 3; ++k) {
    const StaticTruth& t = truth[expect[k]];
    // The run may take in a reading of the motion at either end (the first step of a turn is small).
    EXPECT_LE(seg[k].span.first, t.first) << k;
    EXPECT_GE(seg[k].span.first + 2, t.first) << k;
    EXPECT_GE(seg[k].span.last, t.last) << k;
    EXPECT_LE(seg[k].span.last, t.last + 2) << k;
    EXPECT_LT((seg[k].mean_acc - t.R.transpose() * Vec3(0, 0, -1)).norm(), 0.003) << k;
    EXPECT_EQ(seg[k].pose, seg[k].span.first == t.first && seg[k].span.last == t.last ? t.pose : "") << k;
    EXPECT_LE(seg[k].acc_range.maxCoeff(), 6 * 0.002);
  }
  // The noise estimated from the session itself (37 % of it in motion) finds the same segments. The motion's
  // large differences push the lower quartile of all differences up to about the 40th percentile of the
  // static ones (0.524 instead of 0.3186 x sqrt(2) sigma): an over-estimate of up to about 1.65 x, never an
  // under-estimate.
  const double noise = estimate_noise(s.session, true);
  EXPECT_GE(noise, 0.002 * 0.85);
  EXPECT_LE(noise, 0.002 * 1.65);
  const std::vector<StaticSegment> est = static_segments(s.session);
  ASSERT_EQ(est.size(), 3u);
  for (std::size_t k = 0; k < 3; ++k)
    EXPECT_NEAR(double(est[k].span.count()), double(seg[k].span.count()), 4.0);
  // A gap in time ends a run.
  for (std::size_t i = truth[1].first + 25; i < s.session.readings.size(); ++i)
    s.session.readings[i].t_s += 5.0;
  EXPECT_EQ(static_segments(s.session, o).size(), 4u);
}

TEST(HandheldChecks, NoAccelerometerNoStaticSegments) {
  Sim s = random_session(50, 14);
  s.session.has_acc = false;
  EXPECT_TRUE(static_segments(s.session).empty());
}

}  // namespace
}  // namespace compasscal

namespace compasscal {
namespace {

// ---- the real CK-Explorer log (../shared/data/ck-explorer-acc-mag, its README)

TEST(HandheldChecksRealData, CkExplorerLogAfterAnEllipsoidFit) {
  const std::string path = (std::filesystem::path(COMPASSCAL_SOURCE_DIR) / ".." / "shared" / "data" /
                            "ck-explorer-acc-mag" / "acc_mag_log.csv")
                               .string();
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "no " << path << " (the shared data are not here)";
  io::SessionReadOptions o;
  o.columns = io::ColumnMapping::parse("mag_x=mx,mag_y=my,mag_z=mz,acc_x=ax,acc_y=ay,acc_z=az");
  o.acc_convention = io::AccConvention::kGravity;
  const Session s = io::read_session(path, o);
  std::vector<Vec3> raw, f_b;
  for (const Reading& r : s.readings) raw.push_back(r.mag), f_b.push_back(r.acc);
  // Raw: the field magnitude is anything but constant (the README: |m| = 0.55 +- 0.17).
  const SpreadCheck raw_spread = field_magnitude_check(s, raw);
  ASSERT_TRUE(raw_spread.finding);
  EXPECT_GT(raw_spread.std / raw_spread.median, 0.2);
  // After the algebraic ellipsoid (calibration/handheld.hpp), within 1.5 % and no finding.
  Vec3 b;
  Mat3 Q;
  ASSERT_TRUE(fit_ellipsoid(raw, &b, &Q));
  const Mat3 T_inv = ellipsoid_matrix(Q).inverse();
  std::vector<Vec3> h_b;
  for (const Vec3& m : raw) h_b.push_back(T_inv * (m - b));
  const SpreadCheck cal = field_magnitude_check(s, h_b);
  EXPECT_LT(cal.std / cal.median, 0.015) << cal.std / cal.median;
  // The README's tumble covers every direction of gravity.
  const DirectionCoverage down = direction_coverage(down_of(f_b), DirectionKind::kDown);
  EXPECT_GE(down.score, 0.95) << down.score;
  // With the file's accelerometer read as the gravity vector (--acc-convention gravity), the field dips
  // 17.9 deg below the horizon (the README's 17.8 deg is this angle; it calls it the angle from down): a
  // downward field. Read as specific force, the same numbers give -17.9 deg: the data alone cannot tell the
  // conventions apart (docs/formats.md gives the reason for gravity).
  const SpreadCheck dip = dip_check(s, h_b, f_b);
  EXPECT_NEAR(dip.median, 17.9, 1.0) << dip.median;
  std::vector<Vec3> f_as_is;
  for (const Vec3& f : f_b) f_as_is.push_back(-f);
  EXPECT_NEAR(dip_check(s, h_b, f_as_is).median, -dip.median, 1e-9);
  // The log is hand-held with pauses: static segments are found, and each rests near 1 g.
  const std::vector<StaticSegment> still = static_segments(s);
  EXPECT_GE(still.size(), 3u);
  for (const StaticSegment& g : still) EXPECT_NEAR(g.mean_acc.norm(), 1.0, 0.1) << g.span.where();
  std::printf(
      "CK log: |h| std %.2f %% of its mean (raw %.1f %%), dip %.2f deg robust std %.2f deg, %zu static "
      "segments, coverage of down %.2f\n",
      100.0 * cal.std / cal.median, 100.0 * raw_spread.std / raw_spread.median, dip.median, dip.robust_std,
      still.size(), down.score);
}

}  // namespace
}  // namespace compasscal
