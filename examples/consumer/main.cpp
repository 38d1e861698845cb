// The smallest use of the installed package: the built-in paper compass, one simulated level reading at
// 90 deg on the platform, corrected with its own parameters. Exits non-zero when the heading is wrong.
#include <compasscal/core/heading.hpp>
#include <compasscal/core/model.hpp>
#include <compasscal/sim/plan.hpp>
#include <compasscal/sim/simulator.hpp>

#include <cmath>
#include <cstdio>

int main() {
  using namespace compasscal;
  Compass truth = paper_compass();
  truth.mag.noise_lsb = truth.acc.noise_lsb = 0.0;
  truth.mag.resolution_lsb = truth.acc.resolution_lsb = 0.0;
  truth.platform = PlatformModel{};
  Plan plan;
  plan.positions.push_back({1, "level", Vec3(0.0, 0.0, 90.0)});
  const Session s = simulate(truth, plan, SimulationOptions{1, 7});
  const HeadingSolution h = solve_heading(truth, s.readings[0].mag, s.readings[0].acc);
  std::printf("heading_deg=%.9f pitch_deg=%.9f roll_deg=%.9f\n", h.heading_deg, h.pitch_deg, h.roll_deg);
  return std::abs(h.heading_deg - (90.0 - truth.field.declination_deg)) < 1e-9 ? 0 : 1;
}
