// The hand-held simulator (sim/handheld.hpp) against its own definition: attitudes on SO(3), the poses'
// faces, the surface tilt and its cancellation by placing each pose twice, disturbances, motion and
// determinism.

#include "compasscal/sim/handheld.hpp"

#include "support/handheld.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <cmath>
#include <limits>
#include <set>
#include <string>

namespace compasscal {
namespace {

using test::noise_free;

double angle_deg(const Vec3& a, const Vec3& b) {
  return rad2deg(std::atan2(a.cross(b).norm(), a.dot(b)));
}

TEST(HandheldSimulator, ValidateRefusesOptionsOutOfRange) {
  std::string error;
  HandheldOptions o;
  EXPECT_TRUE(o.validate(&error));
  o.samples = -1;
  EXPECT_FALSE(o.validate(&error));
  EXPECT_NE(error.find("samples"), std::string::npos);
  o = {};
  o.samples = 0;
  o.pose_readings = 0;
  EXPECT_FALSE(o.validate(&error));
  o = {};
  o.coverage_deg = 5.0;
  EXPECT_FALSE(o.validate(&error));
  EXPECT_NE(error.find("coverage"), std::string::npos);
  o = {};
  o.disturbed_fraction = 1.5;
  EXPECT_FALSE(o.validate(&error));
  o = {};
  o.rate_hz = 0.0;
  EXPECT_FALSE(o.validate(&error));
  EXPECT_THROW(simulate_handheld(*builtin_compass("paper"), o), std::invalid_argument);
}

TEST(HandheldSimulator, ReadingsAreTheForwardModelAtTheRecordedAttitudes) {
  const Compass truth = noise_free(*builtin_compass("rough"));
  HandheldOptions o;
  o.samples = 200;
  o.pose_readings = 3;
  o.pose_twice = true;
  const HandheldSession hs = simulate_handheld(truth, o);
  const Session& s = hs.session;
  ASSERT_EQ(s.readings.size(), std::size_t(200 + 2 * 6 * 3));
  ASSERT_EQ(hs.attitudes.size(), s.readings.size());
  EXPECT_FALSE(s.has_platform);
  EXPECT_TRUE(s.has_acc && s.has_time && s.has_pose);
  const Vec3 H_l = truth.field.H_l();
  for (std::size_t i = 0; i < s.readings.size(); ++i) {
    const Reading& r = s.readings[i];
    const Mat3& R = hs.attitudes[i];
    EXPECT_NEAR((R.transpose() * R - Mat3::Identity()).norm(), 0.0, 1e-12);
    EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
    EXPECT_NEAR((truth.mag.correct(r.mag) - R.transpose() * H_l).norm(), 0.0, 1e-9) << "reading " << i;
    EXPECT_NEAR((truth.acc.correct(r.acc) - R.transpose() * Vec3(0, 0, -1)).norm(), 0.0, 1e-9);
    EXPECT_DOUBLE_EQ(r.t_s, double(i) / o.rate_hz);
    EXPECT_EQ(r.phase, i < 200 ? kPhaseHandheld : kPhasePose);
    EXPECT_EQ(r.pose.empty(), i < 200);
  }
}

TEST(HandheldSimulator, FreeOrientationsAreUniformOnSO3) {
  HandheldOptions o;
  o.samples = 20000;
  o.pose_readings = 0;
  const HandheldSession hs = simulate_handheld(noise_free(*builtin_compass("paper")), o);
  EXPECT_FALSE(hs.session.has_pose);
  // Haar measure: E[R] = 0 and E[R_ij^2] = 1/3 for every element.
  Mat3 mean = Mat3::Zero(), mean_sq = Mat3::Zero();
  for (const Mat3& R : hs.attitudes) {
    mean += R / double(o.samples);
    mean_sq += R.cwiseProduct(R) / double(o.samples);
  }
  const double tol = 5.0 / std::sqrt(double(o.samples));  // five standard errors (each element's std <= 0.58)
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      EXPECT_NEAR(mean(i, j), 0.0, tol) << i << j;
      EXPECT_NEAR(mean_sq(i, j), 1.0 / 3.0, tol) << i << j;
    }
}

TEST(HandheldSimulator, CoverageKeepsTheBodyZAxisWithinTheConeAboutDown) {
  HandheldOptions o;
  o.samples = 2000;
  o.pose_readings = 0;
  o.coverage_deg = 90.0;
  const HandheldSession hs = simulate_handheld(noise_free(*builtin_compass("paper")), o);
  double largest = 0.0;
  for (const Mat3& R : hs.attitudes) largest = std::max(largest, angle_deg(R.col(2), Vec3::UnitZ()));
  EXPECT_LE(largest, 90.0);
  EXPECT_GT(largest, 85.0) << "the cone is filled to its edge";
}

TEST(HandheldSimulator, EachPoseRestsOnItsFace) {
  // The face down on a level surface, as a body axis: level z_b, back -z_b, left -y_b, right y_b, nose_up
  // -x_b (the tail down), nose_down x_b.
  const Vec3 down_b[6] = {Vec3::UnitZ(), -Vec3::UnitZ(), -Vec3::UnitY(),
                          Vec3::UnitY(), -Vec3::UnitX(), Vec3::UnitX()};
  const Compass truth = noise_free(*builtin_compass("paper"));
  HandheldOptions o;
  o.samples = 0;
  o.pose_readings = 2;
  const HandheldSession hs = simulate_handheld(truth, o);
  ASSERT_EQ(hs.session.readings.size(), 12u);
  std::set<int> positions;
  for (std::size_t i = 0; i < 12; ++i) {
    const int p = int(i / 2);
    const Reading& r = hs.session.readings[i];
    EXPECT_EQ(r.pose, kPoseNames[p]);
    positions.insert(r.position);
    const Vec3 f_b = truth.acc.correct(r.acc);
    EXPECT_NEAR((f_b + down_b[p]).norm(), 0.0, 1e-9) << r.pose << ": the specific force points up";
    EXPECT_NEAR((pose_attitude(r.pose).transpose() * Vec3::UnitZ() - down_b[p]).norm(), 0.0, 1e-12);
  }
  EXPECT_EQ(positions.size(), 6u) << "one position per placement";
}

TEST(HandheldSimulator, PlacingEachPoseTwiceCancelsTheSurfaceTiltToFirstOrder) {
  const Compass truth = noise_free(*builtin_compass("paper"));
  HandheldOptions o;
  o.samples = 0;
  o.pose_readings = 1;
  o.pose_twice = true;
  o.surface_tilt_deg = 2.0;
  for (std::uint64_t seed = 1; seed <= 5; ++seed) {
    o.seed = seed;
    const HandheldSession hs = simulate_handheld(truth, o);
    ASSERT_EQ(hs.session.readings.size(), 12u);
    for (int p = 0; p < 6; ++p) {
      const Vec3 down_nominal = pose_attitude(kPoseNames[p]).transpose() * Vec3::UnitZ();
      const Vec3 d1 = hs.attitudes[std::size_t(p)].transpose() * Vec3::UnitZ();
      const Vec3 d2 = hs.attitudes[std::size_t(p + 6)].transpose() * Vec3::UnitZ();
      EXPECT_NEAR(angle_deg(d1, down_nominal), 2.0, 1e-9) << "the surface's tilt, seen by the case";
      EXPECT_NEAR(angle_deg(d2, down_nominal), 2.0, 1e-9);
      // The mean of the two placements is off by the tilt's second order only: 1 - cos 2 deg ~ 6e-4 (angle
      // 0 between the mean and the nominal direction, the length short by that).
      EXPECT_LT(angle_deg(d1 + d2, down_nominal), 1e-9);
      EXPECT_NEAR((d1 + d2).norm() / 2.0, std::cos(deg2rad(2.0)), 1e-12);
    }
  }
}

TEST(HandheldSimulator, DisturbancesAndMotionOnTheStatedFraction) {
  const Compass truth = noise_free(*builtin_compass("paper"));
  HandheldOptions o;
  o.samples = 4000;
  o.pose_readings = 5;
  o.disturbed_fraction = 0.03;
  o.disturbance = 0.2;
  o.motion_g = 0.05;
  const HandheldSession hs = simulate_handheld(truth, o);
  int disturbed = 0, moving = 0;
  for (std::size_t i = 0; i < hs.session.readings.size(); ++i) {
    const Reading& r = hs.session.readings[i];
    const Vec3 h_b = truth.mag.correct(r.mag);
    const Vec3 f_b = truth.acc.correct(r.acc);
    const bool free = r.phase == kPhaseHandheld;
    const double dh = (h_b - hs.attitudes[i].transpose() * truth.field.H_l()).norm();
    if (dh > 1e-9) {
      ++disturbed;
      EXPECT_NEAR(dh, 0.2, 1e-9) << "a disturbance of 0.2 |H|";
      EXPECT_TRUE(free);
    }
    if (std::abs(f_b.norm() - 1.0) > 1e-9) {
      ++moving;
      EXPECT_TRUE(free) << "poses are static";
    }
  }
  // 3 % of 4000 = 120, binomial std 10.8.
  EXPECT_NEAR(disturbed, 120, 45);
  EXPECT_GT(moving, 3900);
}

TEST(HandheldSimulator, RestsAtEachOrientationAndTurnsBetweenThem) {
  const Compass truth = noise_free(*builtin_compass("paper"));
  HandheldOptions o;
  o.samples = 5;
  o.rest_readings = 4;
  o.turn_readings = 3;
  o.motion_g = 0.05;
  o.pose_readings = 0;
  const HandheldSession hs = simulate_handheld(truth, o);
  const auto& r = hs.session.readings;
  ASSERT_EQ(r.size(), std::size_t(5 * 4 + 4 * 3));
  std::size_t i = 0;
  for (int k = 0; k < 5; ++k) {
    if (k > 0) {
      // The turn from the previous rest's attitude to this one's, in equal steps of the angle between them.
      const Mat3 R0 = hs.attitudes[i - 1], R1 = hs.attitudes[i + 3];
      const double total = rad2deg(Eigen::AngleAxisd(R0.transpose() * R1).angle());
      for (int j = 1; j <= 3; ++j, ++i) {
        EXPECT_EQ(r[i].phase, kPhaseTurn);
        EXPECT_NEAR(rad2deg(Eigen::AngleAxisd(R0.transpose() * hs.attitudes[i]).angle()), total * j / 4.0,
                    1e-6);
        EXPECT_NEAR(rad2deg(Eigen::AngleAxisd(hs.attitudes[i].transpose() * R1).angle()),
                    total * (4 - j) / 4.0, 1e-6);
        EXPECT_GT(std::abs(truth.acc.correct(r[i].acc).norm() - 1.0), 1e-9) << "in motion";
      }
    }
    for (int j = 0; j < 4; ++j, ++i) {
      EXPECT_EQ(r[i].phase, kPhaseHandheld);
      EXPECT_TRUE(hs.attitudes[i].isApprox(hs.attitudes[i - std::size_t(j)], 0.0)) << "one attitude per rest";
      // At rest: the accelerometer sees gravity alone, the magnetometer the field, at the recorded attitude.
      EXPECT_NEAR((truth.acc.correct(r[i].acc) - hs.attitudes[i].transpose() * Vec3(0, 0, -1)).norm(), 0.0,
                  1e-9);
      EXPECT_NEAR((truth.mag.correct(r[i].mag) - hs.attitudes[i].transpose() * truth.field.H_l()).norm(), 0.0,
                  1e-9);
    }
  }
  // The turns' magnetometer readings are the field at their attitudes too (motion moves only the
  // accelerometer).
  for (std::size_t k = 0; k < r.size(); ++k)
    EXPECT_NEAR((truth.mag.correct(r[k].mag) - hs.attitudes[k].transpose() * truth.field.H_l()).norm(), 0.0,
                1e-9);
  o.rest_readings = 0;
  std::string error;
  EXPECT_FALSE(o.validate(&error));
  EXPECT_NE(error.find("free orientation"), std::string::npos) << error;
  // Counts whose sum overflows an int are refused by their product with the samples, without overflowing.
  o.rest_readings = o.turn_readings = std::numeric_limits<int>::max();
  EXPECT_FALSE(o.validate(&error));
  EXPECT_NE(error.find("10^8"), std::string::npos) << error;
}

TEST(HandheldSimulator, TheSameSeedGivesTheSameSession) {
  const Compass truth = *builtin_compass("paper");
  HandheldOptions o;
  o.samples = 50;
  const Session a = simulate_handheld(truth, o).session, b = simulate_handheld(truth, o).session;
  o.seed = 2;
  const Session c = simulate_handheld(truth, o).session;
  ASSERT_EQ(a.readings.size(), b.readings.size());
  for (std::size_t i = 0; i < a.readings.size(); ++i) {
    EXPECT_EQ(a.readings[i].mag, b.readings[i].mag);
    EXPECT_EQ(a.readings[i].acc, b.readings[i].acc);
  }
  EXPECT_NE(a.readings[0].mag, c.readings[0].mag);
}

}  // namespace
}  // namespace compasscal
