#pragma once
// The hand-held session (docs/method-handheld.md, S4): a compass turned by hand through free orientations,
// one reading each, and rested on each face of its case on a surface (the six static poses of kPoseNames), a
// segment of readings per pose. Readings are drawn through the one forward model (M3, M4), with the noise,
// quantisation and clipping of the platform simulator (sim/simulator.hpp).
//
// Attitudes (C1-C3, z down):
//   free sample   R_l_b uniform on SO(3) (a normalised 4-D normal quaternion), kept when the body z axis is
//                 within coverage_deg of down: acos((R_l_b)_zz) <= coverage_deg;
//   pose          R_l_b = R_surface * Rz(yaw) * Ry(e_y) * Rx(e_x) * R_face, with R_face the face's nominal
//                 attitude (level I, back Rx(180), left Rx(-90), right Rx(90), nose_up Ry(90), nose_down
//                 Ry(-90)), yaw uniform per placement (the second placement of pose_twice: the first's + 180
//                 deg), (e_x, e_y) the placement error (normal, pose_placement_deg each, per placement) and
//                 R_surface = Rot(surface_tilt_deg, (cos a, sin a, 0)) with a uniform, drawn once per seed.
// Field and specific force: h_b = R_l_b^T (H_l + d), d = disturbance |H_l| u (u a uniform unit vector) on a
// `disturbed_fraction` of free samples, else 0; f_b = R_l_b^T (a_l + (0, 0, -1)) with a_l normal of motion_g
// per axis on readings in motion (free snapshots when rest_readings = 1, and the turns), 0 at rest and on
// poses. With rest_readings > 1 the case rests at each free orientation (the disturbance, if drawn, lasts the
// rest); with turn_readings > 0 it turns between consecutive ones, R(t) = R_i exp(t log(R_i^T R_i+1)) at
// t = k / (turn_readings + 1), k = 1 .. turn_readings (the slerp of their quaternions).

#include "compasscal/core/model.hpp"
#include "compasscal/core/poses.hpp"
#include "compasscal/core/session.hpp"

#include <cstdint>
#include <string>
#include <vector>

namespace compasscal {

struct HandheldOptions {
  int samples = 300;                ///< free orientations, one reading each (uniform on SO(3) by default)
  int pose_readings = 20;           ///< readings per static pose (the six kPoseNames); 0 = no poses
  bool pose_twice = false;          ///< each pose placed a second time, turned 180 deg about the vertical
  double surface_tilt_deg = 0.0;    ///< the resting surface's tilt from level (direction drawn per seed)
  double pose_placement_deg = 0.0;  ///< std of the case's placement error on the surface per pose
  double coverage_deg = 180.0;  ///< free orientations: the body z axis within this angle of down (180 = all)
  double disturbed_fraction = 0.0;  ///< fraction of free samples with a field disturbance ...
  double disturbance = 0.2;         ///< ... of this times |field| in a random direction
  double motion_g = 0.0;            ///< std of dynamic acceleration on readings in motion (g)
  /// Readings per free orientation. 1: each free sample is a snapshot taken in the hand (in motion when
  /// motion_g > 0); more: the case rests at each orientation for that many readings (a static segment).
  int rest_readings = 1;
  /// Readings taken while the case turns from one free orientation to the next (0 = none): the attitude
  /// turns at a constant rate along the shortest rotation between them, with dynamic acceleration motion_g.
  int turn_readings = 0;
  double rate_hz = 50.0;   ///< t_s of reading i is i / rate_hz
  std::uint64_t seed = 1;  ///< the random stream; the same seed gives the same session

  /// False, with the reason in *error, for options out of range (a negative count, coverage outside
  /// [10, 180] deg, a fraction outside [0, 1], a non-positive rate, no reading at all).
  bool validate(std::string* error) const;
};

/// Phase labels of a hand-held session's rows.
inline constexpr const char* kPhaseHandheld = "handheld";  ///< a free orientation
inline constexpr const char* kPhasePose = "pose";          ///< a static pose segment
inline constexpr const char* kPhaseTurn = "turn";          ///< the case turning between free orientations

struct HandheldSession {
  Session session;
  std::vector<Mat3> attitudes;  ///< the true R_l_b of each reading, in the order of session.readings
};

/// Simulates a hand-held session of `truth` (its magnetometer, accelerometer and field; its platform is not
/// used): the free samples first (phase "handheld", one position each, rest_readings readings; the turns
/// between them phase "turn", one position per reading), then the six poses in kPoseNames
/// order (phase "pose", one position per placement, `pose_readings` readings each), then, with pose_twice,
/// the six again turned 180 deg. has_platform = false, has_acc, has_time, has_pose (when there are poses) are
/// set. Precondition: options.validate() (throws std::invalid_argument otherwise).
HandheldSession simulate_handheld(const Compass& truth, const HandheldOptions& options);

}  // namespace compasscal
