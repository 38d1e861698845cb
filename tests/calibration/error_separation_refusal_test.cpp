// Each refusal of the error-separation method, triggered by a session built for it, with its message checked.
#include "compasscal/calibration/error_separation.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace compasscal {
namespace {

using ::testing::HasSubstr;

Plan only_phases(const std::vector<std::string>& phases) {
  Plan p;
  for (const auto& pos : default_plan().positions)
    if (std::find(phases.begin(), phases.end(), pos.phase) != phases.end()) p.positions.push_back(pos);
  return p;
}

CalibrationResult calibrate(const Session& s) {
  return ErrorSeparationCalibrator().calibrate(s);
}

TEST(ErrorSeparationRefuses, ALevelAzimuthSweepAloneLeavesTheVerticalAxisAndDUndetermined) {
  const Session s = simulate(paper_compass(), only_phases({kPhaseSweepZ, kPhaseAccel, kPhaseEval}), {5, 1});
  const CalibrationResult r = calibrate(s);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status, CalibrationStatus::kNotIdentifiable) << to_string(r.status);
  EXPECT_THAT(r.message, HasSubstr("z_m is not excited"));
  EXPECT_THAT(r.message, HasSubstr("D cannot be separated from a common turn of the sensor triad"));
  EXPECT_THAT(r.message, HasSubstr("sweep_y or sweep_x"));
}

TEST(ErrorSeparationRefuses, TooFewPositions) {
  Plan p = only_phases({kPhaseAccel, kPhaseEval});
  const CalibrationResult r = calibrate(simulate(paper_compass(), p, {3, 1}));
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status, CalibrationStatus::kInsufficientData) << to_string(r.status);
  EXPECT_THAT(r.message, HasSubstr("only 6 calibration positions"));
  EXPECT_THAT(r.message, HasSubstr("compasscal plan"));
}

TEST(ErrorSeparationRefuses, NoSweepAmongManyPositions) {
  Plan p;
  int n = 0;
  for (double x : {0.0, 45.0, 90.0})
    for (double y : {0.0, 30.0, 60.0})
      for (double z : {0.0, 100.0})
        p.positions.push_back({++n, "scattered", Vec3(x + 7.0 * n, y, z + 3.0 * n)});
  const CalibrationResult r = calibrate(simulate(paper_compass(), p, {3, 1}));
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status, CalibrationStatus::kInsufficientData) << to_string(r.status);
  EXPECT_THAT(r.message, HasSubstr("no sweep"));
  EXPECT_THAT(r.message, HasSubstr("sweep_z, sweep_y"));
}

TEST(ErrorSeparationRefuses, RepeatsThatDisagreeFarBeyondTheNoise) {
  Session s = simulate(paper_compass(), default_plan(), {5, 2});
  // A magnetic disturbance during the first reading at position 17 (in sweep_y).
  for (Reading& r : s.readings)
    if (r.position == 17) {
      r.mag.y() += 250.0;
      break;
    }
  const CalibrationResult r = calibrate(s);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status, CalibrationStatus::kDisturbed) << to_string(r.status);
  EXPECT_EQ(r.hint.position, 17);
  EXPECT_EQ(r.hint.phase, "sweep_y");
  EXPECT_EQ(r.hint.parameter, "mag_y");
  EXPECT_THAT(r.message, HasSubstr("position 17 (phase sweep_y"));
  EXPECT_THAT(r.message, HasSubstr("mag_y disagree far beyond the noise"));
  EXPECT_THAT(r.message, HasSubstr("magnetic disturbance"));
}

TEST(ErrorSeparationRefuses, ASaturatedReading) {
  Compass c = paper_compass();
  c.mag.saturation_lsb = 3000.0;  // x_m reaches 3269 + 423 LSB along the field
  const Session s = simulate(c, default_plan(), {3, 1});
  const CalibrationResult r = calibrate(s);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status, CalibrationStatus::kSaturated) << to_string(r.status);
  EXPECT_THAT(r.message, HasSubstr("reaches the saturation level (3000 LSB)"));
  EXPECT_THAT(r.message, HasSubstr("saturated"));
}

TEST(ErrorSeparationRefuses, ASessionWithoutPlatformColumns) {
  Session s = simulate(paper_compass(), default_plan(), {1, 1});
  s.has_platform = false;
  const CalibrationResult r = calibrate(s);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status, CalibrationStatus::kInsufficientData) << to_string(r.status);
  EXPECT_THAT(r.message, HasSubstr("no platform columns"));
}

TEST(ErrorSeparationRefuses, ADeadSensorAxis) {
  Compass c = paper_compass();
  c.mag.sensitivity_lsb_per_unit.z() = 1e-3;  // z_m no longer responds to the field
  const CalibrationResult r = calibrate(simulate(c, default_plan(), {5, 1}));
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status, CalibrationStatus::kNotIdentifiable) << to_string(r.status);
  EXPECT_THAT(r.message, HasSubstr("z_m"));
  EXPECT_THAT(r.message, HasSubstr("does not respond to the field"));
}

TEST(ErrorSeparation, SweepsAboutZAndYAloneSuffice) {
  // The pitch sweep (a horizontal axis) separates D from a turn of the triad; no roll sweep is needed.
  const Session s =
      simulate(paper_compass(), only_phases({kPhaseSweepZ, kPhaseSweepY, kPhaseAccel, kPhaseEval}), {5, 3});
  const CalibrationResult r = calibrate(s);
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_NEAR(r.compass.field.declination_deg, 2.7, 0.1);
}

}  // namespace
}  // namespace compasscal
