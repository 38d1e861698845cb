#include "compasscal/core/rotation.hpp"

#include <gtest/gtest.h>

#include <random>

namespace compasscal {
namespace {

constexpr double kTol = 1e-12;

TEST(Rotation, ElementaryRotationsAreRightHanded) {
  // Rz(+90 deg) turns x into y: with z down, clockwise seen from above (north to east).
  EXPECT_TRUE((Rz(kPi / 2) * Vec3::UnitX()).isApprox(Vec3::UnitY(), kTol));
  EXPECT_TRUE((Ry(kPi / 2) * Vec3::UnitZ()).isApprox(Vec3::UnitX(), kTol));
  EXPECT_TRUE((Rx(kPi / 2) * Vec3::UnitY()).isApprox(Vec3::UnitZ(), kTol));
  // Pitch up: the nose (x_b) rises, i.e. gains a negative z_l (z down) component.
  EXPECT_LT((Ry(deg2rad(10.0)) * Vec3::UnitX()).z(), 0.0);
}

TEST(Rotation, EulerRoundTripAtRandomAttitudes) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> yaw(-179.99, 180.0), pitch(-89.9, 89.9), roll(-179.99, 180.0);
  for (int i = 0; i < 2000; ++i) {
    const double y = deg2rad(yaw(rng)), p = deg2rad(pitch(rng)), r = deg2rad(roll(rng));
    const Euler e = euler_from_R_l_b(R_l_b_from_euler(y, p, r));
    EXPECT_NEAR(e.yaw_rad, y, 1e-9);
    EXPECT_NEAR(e.pitch_rad, p, 1e-9);
    EXPECT_NEAR(e.roll_rad, r, 1e-9);
  }
}

TEST(Rotation, EulerAtGimbalLockKeepsTheMatrix) {
  for (double p : {90.0, -90.0}) {
    const Mat3 R = R_l_b_from_euler(0.3, deg2rad(p), -0.2);
    const Euler e = euler_from_R_l_b(R);
    EXPECT_TRUE(R_l_b_from_euler(e.yaw_rad, e.pitch_rad, e.roll_rad).isApprox(R, 1e-9));
  }
}

TEST(Rotation, WrapEdgeCases) {
  EXPECT_DOUBLE_EQ(wrap_deg_360(360.0), 0.0);
  EXPECT_DOUBLE_EQ(wrap_deg_360(-0.5), 359.5);
  EXPECT_DOUBLE_EQ(wrap_deg_360(725.0), 5.0);
  EXPECT_LT(wrap_deg_360(-1e-300), 360.0);
  EXPECT_DOUBLE_EQ(wrap_deg_180(180.0), -180.0);
  EXPECT_DOUBLE_EQ(wrap_deg_180(-181.0), 179.0);
  EXPECT_DOUBLE_EQ(wrap_deg_180(359.0), -1.0);
}

}  // namespace
}  // namespace compasscal
