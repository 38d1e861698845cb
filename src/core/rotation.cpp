#include "compasscal/core/rotation.hpp"

#include <cmath>

namespace compasscal {

double wrap_deg_360(double deg) {
  double w = std::fmod(deg, 360.0);
  if (w < 0.0) w += 360.0;
  if (w >= 360.0) w -= 360.0;  // fmod of tiny negatives can round up to 360
  return w;
}

double wrap_deg_180(double deg) {
  double w = wrap_deg_360(deg + 180.0) - 180.0;
  return w;
}

Euler euler_from_R_l_b(const Mat3& R) {
  // R = Rz(y) Ry(p) Rx(r): R(2,0) = -sin p, R(2,1) = cos p sin r, R(2,2) = cos p cos r,
  // R(1,0) = sin y cos p, R(0,0) = cos y cos p.
  Euler e;
  e.pitch_rad = std::atan2(-R(2, 0), std::hypot(R(2, 1), R(2, 2)));
  const double cp = std::hypot(R(0, 0), R(1, 0));
  if (cp > 1e-12) {
    e.yaw_rad = std::atan2(R(1, 0), R(0, 0));
    e.roll_rad = std::atan2(R(2, 1), R(2, 2));
  } else {
    e.roll_rad = 0.0;
    e.yaw_rad = std::atan2(-R(0, 1), R(1, 1));
  }
  return e;
}

}  // namespace compasscal
