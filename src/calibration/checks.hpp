#pragma once
// Checks on a session and on a calibration's outcome that catch silent garbage: results that would come
// out with exit 0 and look plausible but are not determined by the data. Each returns the reason to refuse
// (or to note), empty when all is well. Used by the error-separation calibrator; free functions so that any
// method can call them.

#include "compasscal/core/session.hpp"

#include <optional>
#include <string>

namespace compasscal {

/// The saturation levels of the sensors (LSB; 0: unknown) that the checks for clipped readings use.
struct SaturationLevels {
  double mag = 0.0, acc = 0.0;
};
/// Each sensor's level: the given one when positive (a method's option), else the session's
/// "# mag_saturation_lsb:" / "# acc_saturation_lsb:" metadata when it is a positive finite number, else 0.
SaturationLevels saturation_levels(const Session& session, double mag_given, double acc_given);

/// The limits of the checks below, with their reasons.
struct DataCheckLimits {
  /// Readings sitting exactly at one axis's largest (or smallest) value, from at least this many positions,
  /// are taken as clipped: noise makes two positions' readings coincide now and then, three or more sharing
  /// the extreme value is a ceiling.
  int clipped_min_positions = 3;
  /// ... and at least this fraction of the readings (and 5 of them), so that a coarsely quantised session
  /// whose extreme is hit by a handful of repeats is not refused.
  double clipped_min_fraction = 0.01;
  /// The largest 1-sigma uncertainty of the declination accepted, deg: beyond it D is undetermined (an
  /// inclination near +-90 deg leaves almost no horizontal field to take a direction from).
  double max_declination_std_deg = 5.0;
  /// The closest an estimated inclination may come to +-90 deg, deg.
  double min_inclination_margin_deg = 1.0;
};

/// Readings clipped by the sensor although the session does not say at which level (no saturation
/// metadata): many readings at one extreme value of an axis. `mag_saturation_lsb` and `acc_saturation_lsb`
/// are the known levels (0: unknown); an axis whose level is known is left to the caller's own check.
std::optional<std::string> find_clipped_readings(const Session& session, double mag_saturation_lsb,
                                                 double acc_saturation_lsb,
                                                 const DataCheckLimits& limits = {});

/// The reason the declination is undetermined by an estimate (D, I and their 1-sigma uncertainties), if it
/// is.
std::optional<std::string> undetermined_declination(double declination_deg, double declination_std_deg,
                                                    double inclination_deg,
                                                    const DataCheckLimits& limits = {});

/// A note when the noise was estimated from too few repeats to trust (`dof` degrees of freedom: one for a
/// single pair of repeats).
std::optional<std::string> few_repeats_note(double dof);

}  // namespace compasscal
