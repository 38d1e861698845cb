#pragma once
// In-memory forms of the plan and session files (docs/formats.md).

#include "compasscal/core/rotation.hpp"

#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <string>
#include <vector>

namespace compasscal {

/// One platform position an operator sets: encoder angles (x, y, z) in degrees.
struct PlanPosition {
  int position = 0;
  std::string phase;
  Vec3 enc_deg = Vec3::Zero();
  std::string mounting = "0";  ///< the case's mounting in the fixture (model.hpp, mounting_turn)
};

struct Plan {
  std::vector<PlanPosition> positions;
  std::map<std::string, std::string> metadata;
};

/// One reading: raw outputs in LSB; encoders when the session was recorded on a platform.
struct Reading {
  int position = 0;  ///< rows sharing a position are repeated readings at one platform position
  std::string phase;
  Vec3 enc_deg = Vec3::Zero();
  Vec3 mag = Vec3::Zero();
  Vec3 acc = Vec3::Zero();
  /// The gyroscope's rotation rate in the body frame, rad/s, when the session has gyr_* columns
  /// (docs/formats.md): optional, read in the unit the file states.
  Vec3 gyr = Vec3::Zero();
  std::string mounting = "0";  ///< the case's mounting in the fixture; "0" is the case as first fixed
  std::size_t line = 0;        ///< line in the source file, 0 when not read from a file
  /// Hand-held sessions: the face the case rests on during a static pose segment (one of kPoseNames), empty
  /// elsewhere; a pose may appear in several segments (e.g. placed twice, turned 180 degrees about the
  /// vertical).
  std::string pose;
  double t_s = std::numeric_limits<double>::quiet_NaN();  ///< time of the reading (s), NaN when not recorded
  /// A reference attitude of the case for this reading (docs/formats.md, "Reference attitudes"): from motion
  /// capture or a navigation-grade INS, when the session has reference columns and the row's fields are not
  /// empty.
  bool has_reference = false;
  /// R_r_b: body b to the reference's level frame r (x the reference's north, y 90 deg clockwise from it seen
  /// from above, z down), v_r = R_r_b v_b; R_r_b = Rz(heading) Ry(pitch) Rx(roll) (docs/conventions.md C3).
  Mat3 R_ref_b = Mat3::Identity();
  /// The reference as read, for writing it back unchanged: heading, pitch, roll (deg) and 0, or qw, qx, qy,
  /// qz (Session::reference).
  std::array<double, 4> reference_values{};
};

/// The form of a session's reference attitudes (docs/formats.md): none, the Euler angles of C3
/// (`ref_heading_deg, ref_pitch_deg, ref_roll_deg`) or a unit quaternion (`ref_qw, ref_qx, ref_qy, ref_qz`:
/// Hamilton, scalar first, rotating b into the reference's level frame r).
enum class ReferenceForm { kNone, kEuler, kQuaternion };

/// The six static poses of a hand-held session (body x forward, y right, z down): `level` rests on its
/// bottom, `back` on its top (upside down), `left` on its left side, `right` on its right side, `nose_up`
/// on its tail, `nose_down` on its nose.
inline constexpr const char* kPoseNames[6] = {"level", "back", "left", "right", "nose_up", "nose_down"};

struct Session {
  std::vector<Reading> readings;
  bool has_platform = false;  ///< position, phase and encoder columns present
  bool has_acc = false;
  bool has_gyr = false;                            ///< gyr_x, gyr_y, gyr_z present (rad/s in Reading::gyr)
  bool has_pose = false;                           ///< a pose column present
  bool has_time = false;                           ///< a time column (t_s) present
  ReferenceForm reference = ReferenceForm::kNone;  ///< reference attitude columns present, and their form
  bool has_reference() const { return reference != ReferenceForm::kNone; }
  std::map<std::string, std::string> metadata;  ///< "# key: value" lines
  std::string source;                           ///< file name, for messages
};

/// Readings grouped by position, in order of first appearance.
struct PositionGroup {
  int position = 0;
  std::string phase;
  Vec3 enc_deg = Vec3::Zero();
  std::string mounting = "0";
  std::vector<const Reading*> readings;
  Vec3 mean_mag() const;
  Vec3 mean_acc() const;
  /// True when some reading of the group has a reference attitude.
  bool has_reference() const;
  /// The chordal mean of the readings' reference attitudes R_r_b (the rotation nearest their sum); identity
  /// when none has one.
  Mat3 mean_reference() const;
};
std::vector<PositionGroup> group_by_position(const Session& session);

/// The noise of one reading from groups of repeated readings (positions, static poses): the pooled standard
/// deviation sqrt(sum_g sum_k |x_gk - mean_g|^2 / sum_g 3 (n_g - 1)), the three axes alike. A group of one
/// reading adds nothing. Summed reading by reading, so that any grouping of the readings can use it.
class PooledNoise {
 public:
  /// A group of n readings: its 3 (n - 1) degrees of freedom.
  void add_group(int n) {
    if (n > 1) dof_ += 3 * (n - 1);
  }
  /// One reading x of a group whose mean is `mean`.
  void add(const Vec3& x, const Vec3& mean) { ss_ += (x - mean).squaredNorm(); }
  int dof() const { return dof_; }
  /// The pooled standard deviation; 0 without degrees of freedom.
  double std_dev() const { return dof_ > 0 ? std::sqrt(ss_ / dof_) : 0.0; }

 private:
  double ss_ = 0.0;
  int dof_ = 0;
};
/// The pooled noise of the groups' magnetometer (mag) or accelerometer readings about each group's mean.
PooledNoise pooled_noise(const std::vector<PositionGroup>& groups, bool mag);

}  // namespace compasscal
