// The forward model against anchors worked out by hand (not against itself), and its Jet form against
// finite differences.
#include "compasscal/core/forward_model.hpp"
#include "compasscal/core/heading.hpp"
#include "compasscal/core/model.hpp"

#include <ceres/jet.h>
#include <gtest/gtest.h>

#include <random>

namespace compasscal {
namespace {

constexpr double kNoErrors[kPlatformErrorCount] = {};

TEST(ForwardModelAnchors, AzimuthNinetyPointsTheNoseEast) {
  // enc_z = 90 deg turns x_b from north to east (z down: clockwise seen from above). A field of D = 0,
  // I = 0 (north, horizontal) is then along -y_b: h_b = (0, -1, 0).
  const Mat3 R = platform_attitude<double>(Vec3(0, 0, 90), kNoErrors);
  EXPECT_NEAR((R * Vec3::UnitX() - Vec3::UnitY()).norm(), 0.0, 1e-15);
  const Vec3 h_b = R.transpose() * field_direction(0.0, 0.0);
  EXPECT_NEAR((h_b - Vec3(0, -1, 0)).norm(), 0.0, 1e-15);
  // Level, the specific force is -1 g on z_b; the heading is 90 deg.
  const Vec3 f_b = specific_force_at_rest<double>(R);
  EXPECT_NEAR((f_b - Vec3(0, 0, -1)).norm(), 0.0, 1e-15);
  EXPECT_NEAR(rad2deg(heading_rad(h_b, f_b)), 90.0, 1e-12);
}

TEST(ForwardModelAnchors, PitchThirtyNoseUp) {
  // enc_y = 30 deg: the nose up by 30 deg. Gravity's reaction in b is then (sin 30, 0, -cos 30) g, and a
  // field of I = 30 deg straight north (D = 0) points along the nose's projection rotated down by 30 deg:
  // in b it is (cos 60, 0, sin 60) since the nose is 60 deg above the field line.
  const Mat3 R = platform_attitude<double>(Vec3(0, 30, 0), kNoErrors);
  const Vec3 f_b = specific_force_at_rest<double>(R);
  EXPECT_NEAR((f_b - Vec3(0.5, 0.0, -std::sqrt(3.0) / 2)).norm(), 0.0, 1e-15);
  const Vec3 h_b = R.transpose() * field_direction(0.0, deg2rad(30.0));
  EXPECT_NEAR((h_b - Vec3(0.5, 0.0, std::sqrt(3.0) / 2)).norm(), 0.0, 1e-15);
  EXPECT_NEAR(rad2deg(heading_rad(h_b, f_b)), 0.0, 1e-12);
  const Tilt t = tilt_from_specific_force(f_b);
  EXPECT_NEAR(rad2deg(t.pitch_rad), 30.0, 1e-12);
  EXPECT_NEAR(rad2deg(t.roll_rad), 0.0, 1e-12);
}

TEST(ForwardModelAnchors, RollSixtyRightWingDown) {
  // enc_x = 60 deg: right wing down. Gravity's reaction: (0, -sin 60, -cos 60) g (H1: roll = atan2(-f_y,
  // -f_z) = 60 deg).
  const Mat3 R = platform_attitude<double>(Vec3(60, 0, 0), kNoErrors);
  const Vec3 f_b = specific_force_at_rest<double>(R);
  EXPECT_NEAR((f_b - Vec3(0.0, -std::sqrt(3.0) / 2, -0.5)).norm(), 0.0, 1e-15);
  EXPECT_NEAR(rad2deg(tilt_from_specific_force(f_b).roll_rad), 60.0, 1e-12);
}

TEST(ForwardModelAnchors, RawOutputsOfThePaperCompassLevelNorth) {
  // Level, heading north, D = I = 0: h_b = (1, 0, 0), so raw = the first column of T plus b.
  const Compass c = paper_compass();
  const Vec3 raw = c.mag.distort(Vec3::UnitX());
  const Mat3 T = c.mag.matrix();
  EXPECT_NEAR((raw - (T.col(0) + c.mag.bias_lsb)).norm(), 0.0, 1e-9);
  // x_m's row of Table 1 (1.6206, 89.4385, 89.7364 deg) normalised is 0.62 deg off x_b (the printed
  // diagonal is inconsistent with the off-diagonal angles; docs/model.md): its output is k_x cos(0.62 deg)
  // + b_x = 3269.025 * 0.999941 + 423.2436.
  EXPECT_NEAR(raw.x(), 3269.025 * std::cos(deg2rad(0.6205)) + 423.2436, 0.01);
}

TEST(ForwardModelAnchors, BaseTiltTiltsGravity) {
  // A base tilted by 0.1 deg about x at zero encoders: the case is rolled by 0.1 deg.
  double e[kPlatformErrorCount] = {};
  e[kBaseTiltX] = deg2rad(0.1);
  const Vec3 f_b = specific_force_at_rest<double>(platform_attitude<double>(Vec3::Zero(), e));
  EXPECT_NEAR(rad2deg(tilt_from_specific_force(f_b).roll_rad), 0.1, 1e-12);
}

TEST(ForwardModel, AgreesWithThePlatformModel) {
  const PlatformModel p = paper_compass().platform;
  const auto e = p.errors_rad();
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-180.0, 180.0);
  for (int k = 0; k < 200; ++k) {
    const Vec3 enc(u(rng), u(rng) / 2, u(rng));
    const Mat3 a = platform_attitude<double>(enc, e.data());
    // The chain split about each axis (P Rot(a) Q) is an independent composition of the same chain.
    for (int axis = 0; axis < 3; ++axis) {
      const PlatformModel::Split s = p.split(axis, enc);
      const Mat3 b = s.P * Eigen::AngleAxisd(deg2rad(enc[axis]), s.a).toRotationMatrix() * s.Q;
      EXPECT_LT((a - b).norm(), 1e-13);
    }
  }
}

TEST(ForwardModel, JetDerivativesMatchFiniteDifferences) {
  using J = ceres::Jet<double, kPlatformErrorCount>;
  const PlatformModel p = paper_compass().platform;
  const auto e = p.errors_rad();
  std::array<J, kPlatformErrorCount> ej;
  for (int i = 0; i < kPlatformErrorCount; ++i) ej[std::size_t(i)] = J(e[std::size_t(i)], i);
  const Vec3 enc(37.0, -52.0, 121.0);
  const Mat3 turn = *mounting_turn("z180");
  const Matrix3T<J> Rj = platform_attitude<J>(enc, ej.data(), turn);
  for (int i = 0; i < kPlatformErrorCount; ++i) {
    auto ep = e, em = e;
    const double h = 1e-7;
    ep[std::size_t(i)] += h;
    em[std::size_t(i)] -= h;
    const Mat3 d =
        (platform_attitude<double>(enc, ep.data(), turn) - platform_attitude<double>(enc, em.data(), turn)) /
        (2 * h);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) EXPECT_NEAR(Rj(r, c).v[i], d(r, c), 1e-7) << "parameter " << i;
  }
}

TEST(MountingTurn, NamesAndMatrices) {
  EXPECT_EQ(*mounting_turn("0"), Mat3::Identity());
  EXPECT_EQ(*mounting_turn(""), Mat3::Identity());
  EXPECT_EQ(*mounting_turn("z180"), Vec3(-1, -1, 1).asDiagonal().toDenseMatrix());
  EXPECT_EQ(*mounting_turn("x180"), Vec3(1, -1, -1).asDiagonal().toDenseMatrix());
  // z90: the case's x axis lies along the fixture's y axis.
  EXPECT_EQ(*mounting_turn("z90") * Vec3::UnitX(), Vec3::UnitY());
  // Applied left to right about the case's own axes: z180 then x180 is y180.
  EXPECT_EQ(*mounting_turn("z180x180"), *mounting_turn("y180"));
  for (const char* bad : {"z45", "q180", "z", "180", "z360", "z0", "z18000", "z180 ", "x-90"})
    EXPECT_FALSE(mounting_turn(bad).has_value()) << bad;
}

}  // namespace
}  // namespace compasscal
