#pragma once
// The six static poses of a hand-held session (kPoseNames in session.hpp): the case resting on one face of
// its cuboid on a level surface (docs/method-handheld.md, HH6). Conventions C1-C3: body x forward, y right,
// z down; R_l_b = Rz(yaw) Ry(pitch) Rx(roll).

#include "compasscal/core/rotation.hpp"
#include "compasscal/core/session.hpp"

#include <string>

namespace compasscal {

/// The nominal attitude R_l_b of the case resting on the face `pose` with yaw 0: level I, back Rx(180), left
/// Rx(-90) (the left side -y_b down: roll -90 deg, C3), right Rx(90), nose_up Ry(90) (x_b up: pitch +90 deg),
/// nose_down Ry(-90). The face down is the body axis R^T e_z: z_b, -z_b, -y_b, y_b, -x_b, x_b. Identity for a
/// name not in kPoseNames.
inline Mat3 pose_attitude(const std::string& pose) {
  const double q = kPi / 2;
  if (pose == "back") return Rx(2 * q);
  if (pose == "left") return Rx(-q);
  if (pose == "right") return Rx(q);
  if (pose == "nose_up") return Ry(q);
  if (pose == "nose_down") return Ry(-q);
  return Mat3::Identity();
}

/// True for one of kPoseNames.
inline bool is_pose_name(const std::string& pose) {
  for (const char* p : kPoseNames)
    if (pose == p) return true;
  return false;
}

}  // namespace compasscal
