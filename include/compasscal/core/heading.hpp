#pragma once
// Attitude from the accelerometer and tilt-compensated magnetic heading, derived from R_l_b
// (docs/conventions.md C3, docs/model.md H1-H3). Replaces the paper's eq. 1-3 and 14-15, whose angle names
// are swapped and whose quadrant rule is not usable (paper-notes).

#include "compasscal/core/model.hpp"

namespace compasscal {

/// H1-H3 on any scalar type (ceres::Jet for derivatives): the magnetic heading in radians, in (-pi, pi], of
/// the calibrated field h_b seen with the calibrated specific force f_b (both in b, any units).
template <typename T>
T heading_rad(const Vector3T<T>& h_b, const Vector3T<T>& f_b) {
  using std::atan2;
  using std::sqrt;
  const T pitch = atan2(f_b.x(), sqrt(f_b.y() * f_b.y() + f_b.z() * f_b.z()));
  const T roll = atan2(-f_b.y(), -f_b.z());
  const Vector3T<T> h = Ry(pitch) * (Rx(roll) * h_b);
  return atan2(-h.y(), h.x());
}

/// Pitch and roll (rad) from a specific force in b (any unit):
/// at rest f_b = R_l_b^T (0,0,-g) = g (sin p, -sin r cos p, -cos r cos p), so
/// pitch = atan2(f_x, hypot(f_y, f_z)) in [-pi/2, pi/2], roll = atan2(-f_y, -f_z) in (-pi, pi]  (H1).
struct Tilt {
  double pitch_rad = 0.0;
  double roll_rad = 0.0;
};
Tilt tilt_from_specific_force(const Vec3& f_b);

/// The field in b de-rotated by pitch and roll: h_h = Ry(pitch) Rx(roll) h_b = Rz(yaw)^T H_l  (H2).
Vec3 level_field(const Vec3& h_b, const Tilt& tilt);

/// Magnetic heading (rad, [0, 2 pi)) clockwise from magnetic north seen from above:
/// psi_m = atan2(-h_h,y, h_h,x)  (H3). For a perfect platform and |enc_y| <= 90 deg, psi_m = enc_z - D.
double magnetic_heading_rad(const Vec3& h_b, const Tilt& tilt);

/// Heading, pitch and roll of one reading, in degrees: heading in [0, 360), pitch in [-90, 90],
/// roll in (-180, 180].
struct HeadingSolution {
  double heading_deg = 0.0;
  double pitch_deg = 0.0;
  double roll_deg = 0.0;
};
/// Heading from raw outputs with the calibration `cal`: the accelerometer always fully corrected, the
/// magnetometer corrected up to `stage`.
HeadingSolution solve_heading(const Compass& cal, const Vec3& mag_raw, const Vec3& acc_raw,
                              MagStage stage = MagStage::kAll);
/// Same, for a compass held level (no accelerometer): pitch = roll = 0.
HeadingSolution solve_heading_level(const Compass& cal, const Vec3& mag_raw, MagStage stage = MagStage::kAll);

}  // namespace compasscal
