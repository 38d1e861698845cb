// calibration/checks: the silent-garbage checks on their own.

#include "calibration/checks.hpp"
#include "compasscal/evaluation/method_study.hpp"
#include "compasscal/sim/handheld.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"

#include <gtest/gtest.h>

namespace compasscal {
namespace {

// The given level wins; else the metadata when it is a positive finite number; else unknown (0).
TEST(Checks, SaturationLevelsFallBackToTheMetadata) {
  Session s;
  EXPECT_EQ(saturation_levels(s, 0.0, 0.0).mag, 0.0);
  s.metadata["mag_saturation_lsb"] = "4095";
  s.metadata["acc_saturation_lsb"] = "2047.5";
  EXPECT_EQ(saturation_levels(s, 0.0, 0.0).mag, 4095.0);
  EXPECT_EQ(saturation_levels(s, 0.0, 0.0).acc, 2047.5);
  EXPECT_EQ(saturation_levels(s, 30000.0, 0.0).mag, 30000.0);
  EXPECT_EQ(saturation_levels(s, 0.0, 100.0).acc, 100.0);
  for (const char* bad : {"-5", "0", "inf", "nan", "4095 LSB", ""}) {
    s.metadata["mag_saturation_lsb"] = bad;
    EXPECT_EQ(saturation_levels(s, 0.0, 0.0).mag, 0.0) << bad;
  }
}

TEST(Checks, AnOrdinarySessionIsNotClipped) {
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    const Session s = simulate(paper_compass(), default_plan(), {5, seed});
    EXPECT_FALSE(find_clipped_readings(s, 0.0, 0.0)) << seed;
  }
  Compass c = paper_compass();
  c.mag.noise_lsb = c.acc.noise_lsb = c.mag.resolution_lsb = c.acc.resolution_lsb = 0.0;
  c.platform = PlatformModel{};
  const auto m = find_clipped_readings(simulate(c, default_plan(), {5, 1}), 0.0, 0.0);
  EXPECT_FALSE(m) << "noise-free: " << m.value_or("");
}

// Clipping is judged by attitudes, not values: a pose held still repeats a quantised axis's value with only
// noise on the others (one attitude). 200 hand-held sessions of compasses drawn as compare --perturb draws
// them (around every built-in compass in turn) are none of them clipped; the same sessions really clipped
// (the magnetometer's y axis cut 30 % of its range below its largest output, the level left out of the
// metadata) all are.
TEST(Checks, TwoHundredPerturbedHandheldSessionsClippedOnlyWhenClipped) {
  const std::vector<std::string> names = builtin_compass_names();
  int clean_refused = 0, clipped_found = 0;
  for (std::uint64_t seed = 1; seed <= 200; ++seed) {
    const Compass c = perturbed_compass(*builtin_compass(names[seed % names.size()]), seed);
    HandheldOptions o;
    o.seed = seed;
    o.samples = 150;
    o.pose_readings = 10;
    Session s = simulate_handheld(c, o).session;
    s.metadata.erase("mag_saturation_lsb");
    s.metadata.erase("acc_saturation_lsb");
    if (const auto m = find_clipped_readings(s, 0.0, 0.0)) {
      ++clean_refused;
      ADD_FAILURE() << "seed " << seed << ": " << *m;
    }
    double top = -1e300, bottom = 1e300;
    for (const Reading& r : s.readings) top = std::max(top, r.mag.y()), bottom = std::min(bottom, r.mag.y());
    for (Reading& r : s.readings) r.mag.y() = std::min(r.mag.y(), top - 0.3 * (top - bottom));
    clipped_found += find_clipped_readings(s, 0.0, 0.0).has_value();
  }
  EXPECT_EQ(clean_refused, 0);
  EXPECT_EQ(clipped_found, 200);
}

TEST(Checks, ReadingsAtOneCeilingAreClipped) {
  Session s = simulate(paper_compass(), default_plan(), {5, 1});
  double top = -1e300;
  for (const auto& r : s.readings) top = std::max(top, r.mag.y());
  for (auto& r : s.readings) r.mag.y() = std::min(r.mag.y(), top - 0.3 * std::abs(top));
  const auto m = find_clipped_readings(s, 0.0, 0.0);
  ASSERT_TRUE(m);
  EXPECT_NE(m->find("mag_y"), std::string::npos) << *m;
  EXPECT_FALSE(find_clipped_readings(s, 3300.0, 0.0)) << "a known level is the caller's check";
}

TEST(Checks, DeclinationNearAVerticalField) {
  EXPECT_TRUE(undetermined_declination(18.6, 51.9, 89.9));
  EXPECT_TRUE(undetermined_declination(3.0, 0.1, 89.5));
  EXPECT_FALSE(undetermined_declination(3.0, 0.1, 60.0));
}

TEST(Checks, FewRepeatsAreNoted) {
  EXPECT_TRUE(few_repeats_note(1.0));
  EXPECT_FALSE(few_repeats_note(0.0));
  EXPECT_FALSE(few_repeats_note(40.0));
}

}  // namespace
}  // namespace compasscal
