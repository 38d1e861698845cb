#pragma once
// The forward model of compasscal, written once and templated on the scalar type so that the simulator
// (double), the joint calibration's residuals (ceres::Jet) and the error budget's derivatives share it
// (docs/model.md M1-M5). Angles in radians here; the structs of model.hpp hold degrees and call these.
//
//   M1  H_l = (cos I cos D, cos I sin D, sin I)                         (|H| = 1 field unit)
//   M2  R_l_case = R_base Rz(z) Rot(y, a_y) Rot(x, a_x) R_mount R_turn  (R_turn: the case's turn in the
//                                                                       fixture, identity in mounting 0)
//   M3  raw_mag = T h_b + b,     T = Mk Mo S                             (LSB)
//   M4  raw_acc = A^-1 (f_b - A0),  f_b = R_l_b^T (0, 0, -1)             (LSB; A in g per LSB, A0 in g)

#include "compasscal/core/rotation.hpp"

#include <Eigen/Core>
#include <Eigen/LU>

#include <array>

namespace compasscal {

template <typename T>
using Vector3T = Eigen::Matrix<T, 3, 1>;
template <typename T>
using Matrix3T = Eigen::Matrix<T, 3, 3>;

/// M1: the unit field direction in the level frame l for D and I in radians.
template <typename T>
Vector3T<T> field_direction(const T& D, const T& I) {
  using std::cos;
  using std::sin;
  return Vector3T<T>(cos(I) * cos(D), cos(I) * sin(D), sin(I));
}

/// The rotation by `angle` about the unit vector `u` (Rodrigues): I + sin a [u]x + (1 - cos a) [u]x^2.
template <typename T>
Matrix3T<T> rotation_about(const Vector3T<T>& u, const T& angle) {
  using std::cos;
  using std::sin;
  Matrix3T<T> K;
  K << T(0), -u.z(), u.y(), u.z(), T(0), -u.x(), -u.y(), u.x(), T(0);
  return Matrix3T<T>::Identity() + sin(angle) * K + (T(1) - cos(angle)) * (K * K);
}

/// The platform's own small errors as one parameter block, in radians (the order of PlatformError).
enum PlatformError : int {
  kBaseTiltX = 0,
  kBaseTiltY,
  kNonperpYZ,
  kNonperpXZ,
  kNonperpXY,
  kMountX,
  kMountY,
  kMountZ,
  kPlatformErrorCount
};
inline constexpr const char* kPlatformErrorNames[kPlatformErrorCount] = {
    "base_tilt_x", "base_tilt_y", "nonperp_yz", "nonperp_xz", "nonperp_xy", "mount_x", "mount_y", "mount_z"};

/// The unit direction of the pitch axis in the azimuth stage and of the roll axis in the pitch stage (M2).
template <typename T>
Vector3T<T> pitch_axis(const T* e) {
  using std::tan;
  return Vector3T<T>(T(0), T(1), tan(e[kNonperpYZ])).normalized();
}
template <typename T>
Vector3T<T> roll_axis(const T* e) {
  using std::tan;
  return Vector3T<T>(T(1), tan(e[kNonperpXY]), tan(e[kNonperpXZ])).normalized();
}

/// M2: the attitude of the case, v_l = R v_case, for encoder angles in degrees (taken as exact), the
/// platform errors `e` (kPlatformErrorCount radians) and the case's nominal turn in the fixture.
template <typename T>
Matrix3T<T> platform_attitude(const Vec3& enc_deg, const T* e, const Mat3& turn = Mat3::Identity()) {
  const Matrix3T<T> R_base = Ry(e[kBaseTiltY]) * Rx(e[kBaseTiltX]);
  const Matrix3T<T> R_mount = Rz(e[kMountZ]) * Ry(e[kMountY]) * Rx(e[kMountX]);
  const Matrix3T<T> R_z = Rz(T(deg2rad(enc_deg.z())));
  const Matrix3T<T> R_y = rotation_about(pitch_axis(e), T(deg2rad(enc_deg.y())));
  const Matrix3T<T> R_x = rotation_about(roll_axis(e), T(deg2rad(enc_deg.x())));
  return R_base * R_z * R_y * R_x * R_mount * turn.cast<T>();
}

/// M3: the noise-free magnetometer output for the field h_b (field units, in b).
template <typename T>
Vector3T<T> magnetometer_output(const Matrix3T<T>& T_mag, const Vector3T<T>& b, const Vector3T<T>& h_b) {
  return T_mag * h_b + b;
}

/// M4: the noise-free accelerometer output for the specific force f_b (g, in b).
template <typename T>
Vector3T<T> accelerometer_output(const Matrix3T<T>& A, const Vector3T<T>& A0, const Vector3T<T>& f_b) {
  return A.inverse() * (f_b - A0);
}

/// The specific force at rest in b (g): R_l_b^T (0, 0, -1).
template <typename T>
Vector3T<T> specific_force_at_rest(const Matrix3T<T>& R_l_b) {
  return -R_l_b.row(2).transpose();
}

}  // namespace compasscal
