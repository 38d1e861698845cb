// calibration/checks: the silent-garbage checks on their own.

#include "compasscal/calibration/checks.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"

#include <gtest/gtest.h>

namespace compasscal {
namespace {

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
