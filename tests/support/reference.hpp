#pragma once
// Helpers of the reference-attitude tests: a hand-held session of a known compass whose rows carry the true
// attitude, in a reference frame whose north is turned from the compass's azimuth zero, with reference noise.

#include "compasscal/core/session.hpp"
#include "compasscal/sim/handheld.hpp"

#include <random>

namespace compasscal::test {

/// Sets every reading's reference attitude to R_r_b = Rz(-north_offset) R_l_b Exp(n), n a small rotation
/// normal of noise_deg per axis (body frame), the reference's north turned north_offset_deg clockwise from
/// the level frame's x: v_r = Rz(-a) v_l, so psi_r = psi_l - a and the angle from the reference's north to
/// magnetic north (R1) is delta = D - a. Euler form.
inline Session with_reference(const HandheldSession& hs, double north_offset_deg, double noise_deg,
                              std::uint64_t seed) {
  Session s = hs.session;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0.0, deg2rad(noise_deg));
  const Mat3 R_r_l = Rz(deg2rad(-north_offset_deg));
  for (std::size_t i = 0; i < s.readings.size(); ++i) {
    Reading& r = s.readings[i];
    const Vec3 w(n(rng), n(rng), n(rng));
    const Mat3 E = w.norm() > 0 ? Mat3(Eigen::AngleAxisd(w.norm(), w.normalized())) : Mat3::Identity();
    r.R_ref_b = R_r_l * hs.attitudes[i] * E;
    const Euler e = euler_from_R_l_b(r.R_ref_b);
    r.reference_values = {rad2deg(e.yaw_rad), rad2deg(e.pitch_rad), rad2deg(e.roll_rad), 0.0};
    r.has_reference = true;
  }
  s.reference = ReferenceForm::kEuler;
  return s;
}

}  // namespace compasscal::test
