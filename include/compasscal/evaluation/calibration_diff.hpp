#pragma once
// Re-calibration after integration (paper Fig. 7): what changed between two calibrations, error group by
// error group, and what each change does to heading (`compasscal diff`).

#include "compasscal/core/model.hpp"

#include <string>
#include <vector>

namespace compasscal {

struct GroupChange {
  std::string group;        ///< "bias", "scale", "axes" (or "T"), "field", "accelerometer"
  std::string description;  ///< the change in words and figures
  double size = 0.0;        ///< a scalar size of the change in the group's unit (see description)
  double heading_max_deg = 0.0,
         heading_rms_deg = 0.0;  ///< heading error of A on a compass that is now B, this group only
};

/// What the two calibrations' files say of how their T was fitted.
struct CompareOptions {
  /// T fitted as a general 3x3 matrix (the joint method with soft iron): its split into sensitivities, axis
  /// directions and soft iron is not the sensor's own, so scale and axes are not compared apart.
  bool a_general_T = false, b_general_T = false;
};

/// The change of T as far as heading sees it: correcting readings of a compass whose T is T_b with T_a
/// gives E h, E = T_a^-1 T_b. A common scale of E does not change heading; what is left is a rotation
/// (the polar decomposition E = R S) and a stretch S / det(S)^(1/3).
struct MatrixChange {
  double relative_change_pct = 0.0;  ///< |T_b - T_a| / |T_a| (Frobenius), %
  double common_scale_pct = 0.0;     ///< det(E)^(1/3) - 1, %: no effect on heading
  double rotation_deg = 0.0;         ///< the angle of R: the corrected field turned
  Vec3 rotation_axis_b = Vec3::UnitZ();
  double stretch_pct = 0.0;  ///< (largest / smallest eigenvalue of S) - 1, %: the corrected field distorted
};
MatrixChange matrix_change(const Mat3& T_a, const Mat3& T_b);

struct CalibrationDiff {
  /// In the order bias, scale, axes, field, accelerometer; where T's split is not separable, bias, T, field,
  /// accelerometer.
  std::vector<GroupChange> groups;
  double heading_max_deg = 0.0, heading_rms_deg = 0.0;  ///< all groups together
  std::string largest;        ///< the group whose change alone costs the most heading
  bool separable = true;      ///< scale and axes compared apart (neither T fitted as a general matrix)
  std::string not_separable;  ///< when not separable: what cannot be told, and why
  MatrixChange T;             ///< T's change as heading sees it (always filled)
};

/// Compares calibration `a` (old) with `b` (new). The heading effect is the error that correcting with `a`
/// gives on noise-free readings of a compass whose true parameters are `b` (with only that group of `b` for
/// the per-group figures), level through 360 deg in 5 deg steps and at pitch and roll of +-30 and +-60 deg.
/// With `options` saying that either T was fitted as a general matrix, scale and axes give way to one group
/// "T" (T of b in place of a's, whatever its split) and the diff says what is not separable.
CalibrationDiff compare_calibrations(const Compass& a, const Compass& b, const CompareOptions& options = {});

}  // namespace compasscal
