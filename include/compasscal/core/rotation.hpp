#pragma once
// Elementary rotations, angle units and Euler angles of compasscal.
//
// Conventions (docs/conventions.md, C1-C4): right-handed frames; a rotation matrix R_a_b maps a vector's
// components in frame b to frame a (v_a = R_a_b * v_b). Rx, Ry, Rz are active right-handed rotations
// about the coordinate axes. The attitude of the body b in the level frame l is
// R_l_b = Rz(yaw) * Ry(pitch) * Rx(roll)  (C3).

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cmath>
#include <numbers>

namespace compasscal {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

inline constexpr double kPi = std::numbers::pi;

template <typename T>
constexpr T deg2rad(T deg) {
  return deg * T(kPi / 180.0);
}
template <typename T>
constexpr T rad2deg(T rad) {
  return rad * T(180.0 / kPi);
}

/// Wraps an angle in degrees to [0, 360).
double wrap_deg_360(double deg);
/// Wraps an angle in degrees to [-180, 180).
double wrap_deg_180(double deg);

/// Active right-handed rotation by `a` radians about x.
template <typename T>
Eigen::Matrix3<T> Rx(const T& a) {
  using std::cos;
  using std::sin;
  Eigen::Matrix3<T> R;
  R << T(1), T(0), T(0), T(0), cos(a), -sin(a), T(0), sin(a), cos(a);
  return R;
}
/// Active right-handed rotation by `a` radians about y.
template <typename T>
Eigen::Matrix3<T> Ry(const T& a) {
  using std::cos;
  using std::sin;
  Eigen::Matrix3<T> R;
  R << cos(a), T(0), sin(a), T(0), T(1), T(0), -sin(a), T(0), cos(a);
  return R;
}
/// Active right-handed rotation by `a` radians about z (with z down: clockwise seen from above).
template <typename T>
Eigen::Matrix3<T> Rz(const T& a) {
  using std::cos;
  using std::sin;
  Eigen::Matrix3<T> R;
  R << cos(a), -sin(a), T(0), sin(a), cos(a), T(0), T(0), T(0), T(1);
  return R;
}

/// Euler angles of C3, in radians: R_l_b = Rz(yaw) Ry(pitch) Rx(roll).
struct Euler {
  double yaw_rad = 0.0;
  double pitch_rad = 0.0;
  double roll_rad = 0.0;
};

/// R_l_b = Rz(yaw) * Ry(pitch) * Rx(roll).
template <typename T>
Eigen::Matrix3<T> R_l_b_from_euler(const T& yaw, const T& pitch, const T& roll) {
  return Rz(yaw) * Ry(pitch) * Rx(roll);
}

/// Inverse of R_l_b_from_euler, pitch in [-pi/2, pi/2], yaw and roll in (-pi, pi].
/// At pitch = +-90 deg yaw and roll are not separable; roll is then returned as 0.
Euler euler_from_R_l_b(const Mat3& R_l_b);

}  // namespace compasscal
