#include "compasscal/calibration/accelerometer.hpp"

#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <set>

namespace compasscal {
namespace {

using AttitudeFn = std::function<Mat3(const Vec3& enc_deg)>;

/// The static positions of `session` in the given phases, with the attitude `attitude(encoders)`.
std::vector<StaticPosition> static_positions(const Session& session, const std::set<std::string>& phases,
                                             const AttitudeFn& attitude) {
  std::vector<StaticPosition> out;
  for (const PositionGroup& g : group_by_position(session)) {
    if (!phases.contains(g.phase)) continue;
    StaticPosition p;
    p.acc_raw_mean = g.mean_acc();
    p.R_l_b = attitude(g.enc_deg);
    p.phase = g.phase;
    p.readings = int(g.readings.size());
    p.position = g.position;
    out.push_back(std::move(p));
  }
  return out;
}

Compass noise_free_paper_compass() {
  Compass c = paper_compass();
  c.acc.noise_lsb = c.acc.resolution_lsb = c.acc.saturation_lsb = 0.0;
  return c;
}

const std::set<std::string> kAccelOnly = {kPhaseAccel};
const std::set<std::string> kAllCalibration = {kPhaseSweepZ, kPhaseSweepY, kPhaseSweepX, kPhaseAccel};

/// Largest error in Table 4's units (A and A0 in mg per LSB and mg).
double max_error_mg(const AccelCalibrationResult& r, const AccelerometerModel& truth) {
  return 1000.0 * std::max((r.model.matrix - truth.matrix).cwiseAbs().maxCoeff(),
                           (r.model.offset_g - truth.offset_g).cwiseAbs().maxCoeff());
}

TEST(AccelCalibration, SixPositionsNoiseFreeRecoverTable4) {
  Compass truth = noise_free_paper_compass();
  truth.platform = PlatformModel{};  // perfect platform: the nominal attitude is the true one
  const Session s = simulate(truth, default_plan(), {});
  const auto positions = static_positions(s, kAccelOnly, [](const Vec3& e) { return nominal_R_l_b(e); });
  ASSERT_EQ(positions.size(), 6u);
  const AccelCalibrationResult r = calibrate_accelerometer(positions);
  ASSERT_TRUE(r.ok) << r.message;
  EXPECT_LT(max_error_mg(r, truth.acc), 1e-9);
  EXPECT_LT(r.residual_rms_g, 1e-12);
  EXPECT_EQ(r.positions_used, 6);
  EXPECT_EQ(r.accel_phase_positions, 6);
  EXPECT_EQ(r.model.noise_lsb, 0.0);
  EXPECT_EQ(r.model.resolution_lsb, 0.0);
}

TEST(AccelCalibration, ImperfectPlatformNoiseFreeWithTheTrueAttitude) {
  const Compass truth = noise_free_paper_compass();  // the paper's platform: axes off by up to 0.05 deg
  const Session s = simulate(truth, default_plan(), {});
  const auto positions = static_positions(s, kAccelOnly, [&](const Vec3& e) { return true_R_l_b(truth, e); });
  const AccelCalibrationResult r = calibrate_accelerometer(positions);
  ASSERT_TRUE(r.ok) << r.message;
  EXPECT_LT(max_error_mg(r, truth.acc), 1e-9);
  // With the nominal attitude the platform's imperfection (angles up to 0.05 deg ~ 9e-4 rad) becomes an error
  // of the reference: visible, below 1 mg.
  const AccelCalibrationResult nominal = calibrate_accelerometer(
      static_positions(s, kAccelOnly, [](const Vec3& e) { return nominal_R_l_b(e); }));
  ASSERT_TRUE(nominal.ok) << nominal.message;
  EXPECT_GT(max_error_mg(nominal, truth.acc), 1e-6);
  EXPECT_LT(max_error_mg(nominal, truth.acc), 1.0);
}

TEST(AccelCalibration, ExtraStaticPositionsAreCounted) {
  const Compass truth = noise_free_paper_compass();
  const Session s = simulate(truth, default_plan(), {});
  const AttitudeFn att = [&](const Vec3& e) { return true_R_l_b(truth, e); };
  const AccelCalibrationResult r = calibrate_accelerometer(static_positions(s, kAllCalibration, att));
  ASSERT_TRUE(r.ok) << r.message;
  EXPECT_EQ(r.positions_used, 42);  // 3 sweeps of 12 + the six accel positions
  EXPECT_EQ(r.accel_phase_positions, 6);
  EXPECT_LT(max_error_mg(r, truth.acc), 1e-9);
  // The three sweeps alone turn every body axis through up and down: they determine A and A0 too.
  const AccelCalibrationResult sweeps =
      calibrate_accelerometer(static_positions(s, {kPhaseSweepZ, kPhaseSweepY, kPhaseSweepX}, att));
  ASSERT_TRUE(sweeps.ok) << sweeps.message;
  EXPECT_EQ(sweeps.positions_used, 36);
  EXPECT_EQ(sweeps.accel_phase_positions, 0);
  EXPECT_LT(max_error_mg(sweeps, truth.acc), 1e-9);
}

TEST(AccelCalibration, NoisyEstimatesLieWithinAFewStandardErrors) {
  const Compass truth = paper_compass();  // 1 LSB noise, 1 LSB resolution, 5 readings per position
  SimulationOptions so;
  so.seed = 7;
  const Session s = simulate(truth, default_plan(), so);
  const AccelCalibrationResult r = calibrate_accelerometer(
      static_positions(s, kAllCalibration, [&](const Vec3& e) { return true_R_l_b(truth, e); }));
  ASSERT_TRUE(r.ok) << r.message;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      EXPECT_GT(r.matrix_std(i, j), 0.0);
      EXPECT_LT(std::abs(r.model.matrix(i, j) - truth.acc.matrix(i, j)), 4.0 * r.matrix_std(i, j))
          << i << "," << j;
    }
    EXPECT_GT(r.offset_std_g[i], 0.0);
    EXPECT_LT(std::abs(r.model.offset_g[i] - truth.acc.offset_g[i]), 4.0 * r.offset_std_g[i]) << i;
  }
  // Noise of a 5-reading mean, ~0.47 LSB (noise and quantisation), times ~1e-3 g/LSB.
  EXPECT_GT(r.residual_rms_g, 2e-4);
  EXPECT_LT(r.residual_rms_g, 8e-4);
}

TEST(AccelCalibration, SixPositionStandardErrorsMatchTheSpreadOverManySeeds) {
  // Six positions leave two residual degrees of freedom per axis, so one run's standard errors are rough;
  // over many seeds the RMS reported standard error must match the spread of the estimates (to 20 %).
  const Compass truth = paper_compass();
  Plan six;
  for (const PlanPosition& p : default_plan().positions)
    if (p.phase == kPhaseAccel) six.positions.push_back(p);
  const int kSeeds = 400;
  Mat3 sum_a = Mat3::Zero(), sum_a2 = Mat3::Zero(), sum_sa2 = Mat3::Zero();
  Vec3 sum_o = Vec3::Zero(), sum_o2 = Vec3::Zero(), sum_so2 = Vec3::Zero();
  for (int seed = 1; seed <= kSeeds; ++seed) {
    SimulationOptions so;
    so.seed = std::uint64_t(seed);
    const AccelCalibrationResult r = calibrate_accelerometer(static_positions(
        simulate(truth, six, so), kAccelOnly, [&](const Vec3& e) { return true_R_l_b(truth, e); }));
    ASSERT_TRUE(r.ok) << r.message;
    const Mat3 da = r.model.matrix - truth.acc.matrix;
    const Vec3 dof = r.model.offset_g - truth.acc.offset_g;
    sum_a += da;
    sum_a2 += da.cwiseProduct(da);
    sum_sa2 += r.matrix_std.cwiseProduct(r.matrix_std);
    sum_o += dof;
    sum_o2 += dof.cwiseProduct(dof);
    sum_so2 += r.offset_std_g.cwiseProduct(r.offset_std_g);
  }
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      const double mean = sum_a(i, j) / kSeeds;
      const double spread = std::sqrt(sum_a2(i, j) / kSeeds - mean * mean);
      EXPECT_NEAR(spread / std::sqrt(sum_sa2(i, j) / kSeeds), 1.0, 0.2) << i << "," << j;
      EXPECT_LT(std::abs(mean), 4.0 * spread / std::sqrt(double(kSeeds))) << i << "," << j;
    }
    const double mean = sum_o[i] / kSeeds;
    const double spread = std::sqrt(sum_o2[i] / kSeeds - mean * mean);
    EXPECT_NEAR(spread / std::sqrt(sum_so2[i] / kSeeds), 1.0, 0.2) << i;
  }
}

TEST(AccelCalibrationRefuses, AllPositionsLevel) {
  const Compass truth = noise_free_paper_compass();
  const Session s = simulate(truth, default_plan(), {});
  for (const AttitudeFn& att : {AttitudeFn([](const Vec3& e) { return nominal_R_l_b(e); }),
                                AttitudeFn([&](const Vec3& e) { return true_R_l_b(truth, e); })}) {
    const auto level = static_positions(s, {kPhaseSweepZ}, att);
    ASSERT_EQ(level.size(), 12u);
    const AccelCalibrationResult r = calibrate_accelerometer(level);
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.message.find("rank 1 < 4"), std::string::npos) << r.message;
    EXPECT_NE(r.message.find("add the accel phase: six positions with each body axis up and down"),
              std::string::npos)
        << r.message;
    EXPECT_EQ(r.positions_used, 12);
    EXPECT_EQ(r.accel_phase_positions, 0);
  }
}

TEST(AccelCalibrationRefuses, ABodyAxisNeverTurnedUpAndDown) {
  const Compass truth = paper_compass();  // with noise: the decision rests on the noise-free attitudes
  const Session s = simulate(truth, default_plan(), {});
  // Level plus the pitch sweep at azimuth 0: gravity never has a component along y_b.
  const AccelCalibrationResult r = calibrate_accelerometer(
      static_positions(s, {kPhaseSweepZ, kPhaseSweepY}, [](const Vec3& e) { return nominal_R_l_b(e); }));
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.message.find("never varies along body y"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("rank 3 < 4"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("add the accel phase"), std::string::npos) << r.message;
}

TEST(AccelCalibrationRefuses, FewerThanSixPositions) {
  const Compass truth = noise_free_paper_compass();
  auto positions = static_positions(simulate(truth, default_plan(), {}), kAccelOnly,
                                    [](const Vec3& e) { return nominal_R_l_b(e); });
  positions.pop_back();
  const AccelCalibrationResult r = calibrate_accelerometer(positions);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.message.find("5 static positions"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("add the accel phase"), std::string::npos) << r.message;
  EXPECT_FALSE(calibrate_accelerometer({}).ok);
}

TEST(AccelCalibrationRefuses, NonFiniteInput) {
  const Compass truth = noise_free_paper_compass();
  auto positions = static_positions(simulate(truth, default_plan(), {}), kAccelOnly,
                                    [](const Vec3& e) { return nominal_R_l_b(e); });
  positions[2].acc_raw_mean.y() = std::numeric_limits<double>::quiet_NaN();
  const AccelCalibrationResult r = calibrate_accelerometer(positions);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.message.find("position " + std::to_string(positions[2].position)), std::string::npos)
      << r.message;
}

}  // namespace
}  // namespace compasscal
