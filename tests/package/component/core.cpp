// A consumer of compasscal::core alone (tests/package/component/): the built-in paper compass at a magnetic
// heading of 30 deg, pitched 10 and rolled -5 deg, its raw outputs from the forward models, and the heading,
// pitch and roll solved back from them. Exits non-zero when they are wrong.
#include <compasscal/core/heading.hpp>
#include <compasscal/core/model.hpp>
#include <compasscal/core/rotation.hpp>

#include <cmath>
#include <cstdio>

int main() {
  using namespace compasscal;
  const Compass compass = paper_compass();
  const double heading_deg = 30.0, pitch_deg = 10.0, roll_deg = -5.0;
  const Mat3 R_l_b = R_l_b_from_euler(deg2rad(heading_deg + compass.field.declination_deg),
                                      deg2rad(pitch_deg), deg2rad(roll_deg));
  const Vec3 mag = compass.mag.distort(R_l_b.transpose() * compass.field.H_l());
  const Vec3 acc = compass.acc.raw_from_specific_force(specific_force_at_rest(R_l_b));
  const HeadingSolution h = solve_heading(compass, mag, acc);
  std::printf("heading_deg=%.9f pitch_deg=%.9f roll_deg=%.9f\n", h.heading_deg, h.pitch_deg, h.roll_deg);
  const bool right = std::abs(wrap_deg_180(h.heading_deg - heading_deg)) < 1e-9 &&
                     std::abs(h.pitch_deg - pitch_deg) < 1e-9 && std::abs(h.roll_deg - roll_deg) < 1e-9;
  return right ? 0 : 1;
}
