#include "compasscal/core/model.hpp"
#include "compasscal/core/session.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace compasscal {
namespace {

Compass distorted_compass() {
  Compass c = paper_compass();
  c.mag.soft_iron << 1.02, 0.01, -0.005, 0.01, 0.97, 0.003, -0.005, 0.003, 1.01;
  return c;
}

TEST(MagnetometerModel, CorrectInvertsDistort) {
  const Compass c = distorted_compass();
  std::mt19937_64 rng(5);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int i = 0; i < 500; ++i) {
    const Vec3 h(n(rng), n(rng), n(rng));
    EXPECT_LT((c.mag.correct(c.mag.distort(h)) - h).norm(), 1e-12 * (1.0 + h.norm()));
  }
}

TEST(MagnetometerModel, StagesRemoveOneErrorGroupEach) {
  const Compass c = paper_compass();
  const Vec3 h(0.3, -0.5, 0.7);
  const Vec3 raw = c.mag.distort(h);
  EXPECT_EQ(c.mag.correct(raw, MagStage::kRaw), raw);
  EXPECT_TRUE(c.mag.correct(raw, MagStage::kBias).isApprox(raw - c.mag.bias_lsb, 1e-15));
  EXPECT_TRUE(c.mag.correct(raw, MagStage::kBiasScale).isApprox(c.mag.axes * h, 1e-12));
  EXPECT_TRUE(c.mag.correct(raw, MagStage::kAll).isApprox(h, 1e-12));
  for (MagStage s : kAllMagStages) EXPECT_EQ(mag_stage_from_string(to_string(s)), s);
  EXPECT_FALSE(mag_stage_from_string("none"));
}

TEST(AccelerometerModel, CorrectInvertsRaw) {
  const Compass c = paper_compass();
  const Vec3 f(0.1, -0.4, -0.9);
  EXPECT_TRUE(c.acc.correct(c.acc.raw_from_specific_force(f)).isApprox(f, 1e-12));
  // Table 4 in mg: about 1050 LSB per g.
  const Vec3 raw = c.acc.raw_from_specific_force(Vec3(0, 0, -1));
  EXPECT_NEAR(raw.z(), -1.0 / 0.9644e-3 - 16.8812 / 0.9644, 5.0);
}

TEST(PaperCompass, Table1RowsAreNormalisedUnitVectors) {
  const Compass c = paper_compass();
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(c.mag.axes.row(i).norm(), 1.0, 1e-15);
  // Normalising keeps the six off-diagonal angles (the small cosines) to 0.01 deg; the diagonal angles are
  // what the table cannot give consistently (1.6206 deg and 0 deg beside them): they follow from the others.
  Mat3 printed;
  printed << 1.6206, 89.4385, 89.7364, 91.4727, 0.0, 89.4442, 90.5271, 90.0458, 0.0;
  const Mat3 a = angles_deg_from_axes(c.mag.axes);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      if (i != j) {
        EXPECT_NEAR(a(i, j), printed(i, j), 0.01) << i << "," << j;
      }
  EXPECT_NEAR(a(0, 0), 0.62, 0.01);
  EXPECT_NEAR(a(1, 1), 1.57, 0.01);
}

TEST(Field, ComponentsFollowTheConvention) {
  Field f;
  f.declination_deg = 90.0;
  f.inclination_deg = 30.0;
  f.magnitude = 2.0;
  // D = 90 deg: the horizontal field points along y_l (90 deg clockwise); I > 0 points down (+z).
  EXPECT_TRUE(f.H_l().isApprox(Vec3(0.0, 2.0 * std::cos(deg2rad(30.0)), 1.0), 1e-12));
}

TEST(PlatformModel, PerfectPlatformIsTheEulerChain) {
  const PlatformModel perfect;
  const Vec3 enc(20.0, -35.0, 123.0);
  EXPECT_TRUE(
      perfect.R_l_b(enc).isApprox(R_l_b_from_euler(deg2rad(123.0), deg2rad(-35.0), deg2rad(20.0)), 1e-15));
}

TEST(PlatformModel, ImperfectionsAreSmallRotations) {
  const PlatformModel p = paper_compass().platform;
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> u(-180.0, 180.0);
  for (int i = 0; i < 200; ++i) {
    const Vec3 enc(u(rng), u(rng) / 2.0, u(rng));
    const Mat3 dR = nominal_R_l_b(enc).transpose() * p.R_l_b(enc);
    const double angle_deg = rad2deg(Eigen::AngleAxisd(dR).angle());
    EXPECT_GT(angle_deg, 0.0);
    EXPECT_LT(angle_deg, 0.2);
    EXPECT_NEAR((p.R_l_b(enc) * p.R_l_b(enc).transpose() - Mat3::Identity()).norm(), 0.0, 1e-12);
  }
}

// The pooled noise by hand: positions of 3, 2 and 1 readings; the last adds no degree of freedom.
TEST(PooledNoise, IsTheWithinPositionSpreadOverItsDegreesOfFreedom) {
  Session s;
  auto add = [&](int position, const Vec3& mag) {
    Reading r;
    r.position = position;
    r.mag = mag;
    r.acc = -mag;
    s.readings.push_back(r);
  };
  add(1, Vec3(1.0, 0.0, 0.0)), add(1, Vec3(2.0, 0.0, 0.0)), add(1, Vec3(3.0, 0.0, 0.0));
  add(2, Vec3(0.0, 4.0, 0.0)), add(2, Vec3(0.0, 6.0, 2.0));
  add(3, Vec3(9.0, 9.0, 9.0));
  const std::vector<PositionGroup> groups = group_by_position(s);
  ASSERT_EQ(groups.size(), 3u);
  // Sum of squares about the means: 2 (position 1) + 4 (position 2); 3 (2 + 1) degrees of freedom per axis.
  const PooledNoise mag = pooled_noise(groups, true), acc = pooled_noise(groups, false);
  EXPECT_EQ(mag.dof(), 9);
  EXPECT_DOUBLE_EQ(mag.std_dev(), std::sqrt(6.0 / 9.0));
  EXPECT_DOUBLE_EQ(acc.std_dev(), mag.std_dev());
  EXPECT_EQ(PooledNoise().std_dev(), 0.0);
}

}  // namespace
}  // namespace compasscal
