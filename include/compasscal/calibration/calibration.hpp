#pragma once
// One interface for every calibration method (house style 3): Options with defaults and validate(); a factory
// by method name; calibrate(const Session&) returning the parameters plus a summary of what was done, what
// was assumed and how good it is. Data that cannot determine the parameters is an expected outcome: ok =
// false and a message that says what is missing and which phase of the protocol would supply it.

#include "compasscal/calibration/accelerometer.hpp"
#include "compasscal/calibration/harmonic.hpp"
#include "compasscal/calibration/response.hpp"
#include "compasscal/core/model.hpp"
#include "compasscal/core/session.hpp"

#include <array>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace compasscal {

/// The spread of the repeated readings at one position.
struct RepeatSpread {
  int position = 0;
  std::string phase;
  int repeats = 0;
  Vec3 mag_std_lsb = Vec3::Zero();  ///< sample standard deviation of the repeats, per axis
  Vec3 acc_std_lsb = Vec3::Zero();
};

/// Step (a) per sweep: the harmonic fit of each sensor axis.
struct SweepReport {
  Sweep sweep;
  std::array<HarmonicFit, 3> axes;
};

struct CalibrationQuality {
  int positions_used = 0;  ///< platform positions used for fitting (the evaluation phase never is)
  int readings_used = 0;
  int repeats_min = 0, repeats_max = 0;  ///< readings averaged per position
  double mag_noise_lsb = 0.0;            ///< pooled within-position standard deviation of one reading
  double acc_noise_lsb = 0.0;
  double worst_repeat_ratio = 0.0;  ///< largest per-position repeat std / the median one (per axis)
  int worst_repeat_position = 0;
  std::vector<RepeatSpread> repeats;

  std::array<LinearFit, 3> response;  ///< step (c): k, b per axis with standard errors
  Vec3 axis_std_deg = Vec3::Zero();   ///< step (b): 1-sigma angular uncertainty of each sensor axis
  double declination_std_deg = 0.0, inclination_std_deg = 0.0;
  Vec3 harmonic_gain_lsb = Vec3::Zero();  ///< |k_i u_i| from the harmonics: a cross-check of k from step (c)
  std::vector<SweepReport> sweeps;
  double harmonic_chi2_dof = 0.0;  ///< step (b) misfit per degree of freedom (about 1 when the model holds)

  std::optional<AccelCalibrationResult> acc;
};

struct CalibrationResult {
  bool ok = false;
  std::string message;  ///< why it failed, or a one-line summary
  std::string method;
  Compass compass;  ///< the estimated parameters (field: D and I as estimated, magnitude 1 unit)
  CalibrationQuality quality;
  std::vector<std::string> assumptions;
  std::vector<std::string> notes;  ///< what was done beyond the minimum (e.g. extra accelerometer positions)
};

/// Every calibration method.
class Calibrator {
 public:
  virtual ~Calibrator() = default;
  virtual std::string name() const = 0;
  virtual CalibrationResult calibrate(const Session& session) const = 0;
};

}  // namespace compasscal
