#include "compasscal/core/heading.hpp"

#include <cmath>

namespace compasscal {

Tilt tilt_from_specific_force(const Vec3& f_b) {
  Tilt t;
  t.pitch_rad = std::atan2(f_b.x(), std::hypot(f_b.y(), f_b.z()));
  t.roll_rad = std::atan2(-f_b.y(), -f_b.z());
  return t;
}

Vec3 level_field(const Vec3& h_b, const Tilt& tilt) {
  return Ry(tilt.pitch_rad) * (Rx(tilt.roll_rad) * h_b);
}

double magnetic_heading_rad(const Vec3& h_b, const Tilt& tilt) {
  const Vec3 h = level_field(h_b, tilt);
  double psi = std::atan2(-h.y(), h.x());
  if (psi < 0.0) psi += 2.0 * kPi;
  if (psi >= 2.0 * kPi) psi -= 2.0 * kPi;
  return psi;
}

namespace {
HeadingSolution make_solution(const Compass& cal, const Vec3& mag_raw, const Tilt& t, MagStage stage) {
  HeadingSolution s;
  s.pitch_deg = rad2deg(t.pitch_rad);
  s.roll_deg = rad2deg(t.roll_rad);
  s.heading_deg = wrap_deg_360(rad2deg(magnetic_heading_rad(cal.mag.correct(mag_raw, stage), t)));
  return s;
}
}  // namespace

HeadingSolution solve_heading(const Compass& cal, const Vec3& mag_raw, const Vec3& acc_raw, MagStage stage) {
  return make_solution(cal, mag_raw, tilt_from_specific_force(cal.acc.correct(acc_raw)), stage);
}

HeadingSolution solve_heading_level(const Compass& cal, const Vec3& mag_raw, MagStage stage) {
  return make_solution(cal, mag_raw, Tilt{}, stage);
}

}  // namespace compasscal
