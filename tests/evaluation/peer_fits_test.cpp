// The peers computed in-project (docs/peers.md): on a simulated hand-held session each finds the ellipsoid
// that compasscal's `ellipsoid` finds (the same surface, the same symmetric root), so each leaves the triad's
// rotation in, and each refuses what its original refuses.

#include "compasscal/evaluation/peer_fits.hpp"
#include "compasscal/calibration/handheld.hpp"
#include "compasscal/sim/handheld.hpp"
#include "support/tolerance.hpp"

#include <gtest/gtest.h>
#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

namespace compasscal {
namespace {

std::vector<Vec3> free_readings(int samples, std::uint64_t seed) {
  HandheldOptions o;
  o.samples = samples;
  o.pose_readings = 0;
  o.seed = seed;
  std::vector<Vec3> m;
  for (const Reading& r : simulate_handheld(paper_compass(), o).session.readings) m.push_back(r.mag);
  return m;
}

double angle_deg(const Vec3& a, const Vec3& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) * 180.0 / M_PI;
}

TEST(PeerFits, EachFindsTheEllipsoidThatTheAlgebraicFitFinds) {
  const std::vector<Vec3> m = free_readings(3000, 4);
  Vec3 b;
  Mat3 Q;
  ASSERT_TRUE(fit_ellipsoid(m, &b, &Q));
  const Eigen::SelfAdjointEigenSolver<Mat3> es(Q);
  const Mat3 root = es.operatorSqrt();
  // The fits differ by the samples they keep and their weighting of the noise. Measured 2026-12-21, seed 4:
  // at most 0.011 deg (ArduPilot, 300 samples), 0.014 (PX4, 240), 0.013 (MotionCal, 650), 0 (Magneto, the
  // same fit on every reading). A peer with a wrong model or a non-symmetric root is off by degrees.
  constexpr double kMeasuredMaxDeg = 0.014;
  for (const Peer p : peers()) {
    SCOPED_TRACE(std::string(peer_name(p)));
    const PeerFit f = fit_peer(p, m);
    ASSERT_TRUE(f.ok) << f.message;
    EXPECT_LT(f.rms_residual / f.radius, 0.01);
    double worst = 0.0;
    for (const Vec3& x : m) worst = std::max(worst, angle_deg(f.correct(x), root * (x - b)));
    std::printf("peer %s: %d samples, %s, max %.4f deg from the algebraic fit's\n", peer_name(p).data(),
                f.samples, f.model.c_str(), worst);
    EXPECT_LE(worst, 2.0 * kMeasuredMaxDeg);
  }
}

TEST(PeerFits, EachLeavesTheTriadsRotationThatNoEllipsoidSees) {
  const std::vector<Vec3> m = free_readings(3000, 5);
  const Compass truth = paper_compass();
  // The true field direction of each reading, against which the peers' corrected field is off by the
  // triad's rotation the ellipsoid cannot see (HH3): about 1 deg on the paper compass.
  const MagnetometerModel& t = truth.mag;
  for (const Peer p : peers()) {
    SCOPED_TRACE(std::string(peer_name(p)));
    const PeerFit f = fit_peer(p, m);
    ASSERT_TRUE(f.ok) << f.message;
    double ss = 0.0;
    for (const Vec3& x : m) ss += std::pow(angle_deg(f.correct(x), t.correct(x)), 2);
    const double rms = std::sqrt(ss / double(m.size()));
    std::printf("peer %s: corrected field %.3f deg RMS from the truth\n", peer_name(p).data(), rms);
    // Measured 2026-12-21, seed 5: 0.922 deg for each peer (the paper compass's rotation of its triad).
    EXPECT_TRUE(test::within_factor(rms, 0.922, 1.1));
  }
}

TEST(PeerFits, RefuseAsTheirOriginalsRefuse) {
  const std::vector<Vec3> few = free_readings(120, 6);
  const PeerFit a = fit_peer(Peer::kArduPilot, few);
  EXPECT_FALSE(a.ok);
  EXPECT_NE(a.message.find("300 spaced samples"), std::string::npos) << a.message;
  const PeerFit x = fit_peer(Peer::kPx4, few);
  EXPECT_FALSE(x.ok);
  EXPECT_NE(x.message.find("240 spaced samples"), std::string::npos) << x.message;
  const PeerFit mc = fit_peer(Peer::kMotionCal, few);
  ASSERT_TRUE(mc.ok) << mc.message;
  EXPECT_EQ(mc.model, "7-element");
  EXPECT_EQ(fit_peer(Peer::kMotionCal, free_readings(60, 7)).model, "4-element");
  std::vector<Vec3> bad = few;
  bad[3].x() = NAN;
  EXPECT_FALSE(fit_peer(Peer::kMagneto, bad).ok);
}

}  // namespace
}  // namespace compasscal
