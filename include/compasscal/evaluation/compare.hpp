#pragma once
// Re-calibration after integration (paper Fig. 7): what changed between two calibrations, error group by
// error group, and what each change does to heading.

#include "compasscal/core/model.hpp"

#include <string>
#include <vector>

namespace compasscal {

struct GroupChange {
  std::string group;        ///< "bias", "scale", "axes", "field", "accelerometer"
  std::string description;  ///< the change in words and figures
  double size = 0.0;        ///< a scalar size of the change in the group's unit (see description)
  double heading_max_deg = 0.0,
         heading_rms_deg = 0.0;  ///< heading error of A on a compass that is now B, this group only
};

struct CalibrationDiff {
  std::vector<GroupChange> groups;  ///< in the order bias, scale, axes, field, accelerometer
  double heading_max_deg = 0.0, heading_rms_deg = 0.0;  ///< all groups together
  std::string largest;  ///< the group whose change alone costs the most heading
};

/// Compares calibration `a` (old) with `b` (new). The heading effect is the error that correcting with `a`
/// gives on noise-free readings of a compass whose true parameters are `b` (with only that group of `b` for
/// the per-group figures), level through 360 deg in 5 deg steps and at pitch and roll of +-30 and +-60 deg.
CalibrationDiff compare_calibrations(const Compass& a, const Compass& b);

}  // namespace compasscal
