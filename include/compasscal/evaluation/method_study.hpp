#pragma once
// A Monte Carlo study of the calibration methods (`compasscal compare`).
// Every method on the same simulated sessions: in each trial, one platform session of the protocol (the plan,
// with its eval phase) and, when a hand-held session maker is given, one hand-held session, both of the same
// true compass with the trial's seed. The platform methods (error-separation, joint) calibrate on the
// platform session, the others on the hand-held session; every calibration is evaluated against the truth on
// the same eval readings (evaluate() with the truth, the eval phase), beside the true calibration on them
// (the noise floor). Trials run on a pool of threads; each trial's seed depends only on the study's seed and
// the trial's number, and results are gathered in trial order, so the figures do not depend on the thread
// count.

#include "compasscal/calibration/methods.hpp"
#include "compasscal/core/model.hpp"
#include "compasscal/core/session.hpp"
#include "compasscal/sim/plan.hpp"

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace compasscal {

/// Whether a method calibrates on the platform protocol (error-separation, joint) or on a hand-held session.
bool is_platform_method(const std::string& method);

struct StudyOptions {
  /// Names for make_calibrator, each optionally with the hand-held alignment: "ellipsoid-ml:accel" (the
  /// magnetometer rotated into the accelerometer's frame), "ellipsoid-ml:none" (not), "ellipsoid-ml" (the
  /// method's default). The entry is the row's label.
  std::vector<std::string> methods;
  MethodOptions method_options;
  int trials = 20;
  std::uint64_t seed = 1;
  int threads = 0;                      ///< 0: std::thread::hardware_concurrency()
  Plan plan = default_plan();           ///< the protocol, with its eval phase
  int repeats = PlanOptions{}.repeats;  ///< readings per platform position (the default protocol's)
  /// Each trial on a compass of its own, drawn around the given one (perturbed_compass): a compass no
  /// method has seen.
  bool perturb = false;
  /// Makes the hand-held session of a trial (e.g. simulate_handheld); empty: hand-held methods are refused.
  std::function<Session(const Compass& truth, std::uint64_t seed)> handheld_session;
  /// Called after each trial with (trials done, trials), from one thread at a time.
  std::function<void(int, int)> progress;

  bool validate(std::string* error) const;
};

/// Max and RMS of heading errors over a set of eval positions, pooled over trials: `max` the largest over all
/// trials, `mean_max` the mean of each trial's max, `rms` the RMS of all errors together.
struct PooledError {
  double max = 0.0, mean_max = 0.0, rms = 0.0;
  int n = 0;
};

/// The figures of one method over all trials.
struct MethodStudy {
  std::string method;   ///< the entry of StudyOptions::methods
  std::string session;  ///< "platform" or "handheld"
  int trials_ok = 0, trials_failed = 0;
  std::string first_failure;         ///< the first refusal's status and message
  PooledError level, tilted60, all;  ///< heading error (deg) at level, at pitch and roll +-60 deg, everywhere
  PooledError floor_level, floor_tilted60, floor_all;  ///< the true calibration on the same eval readings
  /// Parameter errors, RMS over the trials that succeeded: the magnetometer's bias in field units (|b_est -
  /// b_true| through the true T^-1), its matrix T relative to the truth's (Frobenius, after the best common
  /// scale, since hand-held methods normalise the field), the inclination (deg), the accelerometer's offset
  /// (g) and its matrix A relative to the truth's.
  double mag_bias_error = 0.0, mag_matrix_error = 0.0, inclination_error_deg = 0.0;
  double acc_offset_error_g = 0.0, acc_matrix_error = 0.0;
  double seconds_mean = 0.0, seconds_median = 0.0;  ///< wall time per calibration (on a busy pool)
};

struct Study {
  std::string compass;  ///< the truth's name
  int trials = 0;
  std::uint64_t seed = 1;
  int threads = 1;
  int eval_positions = 0;            ///< per trial
  std::vector<MethodStudy> methods;  ///< in the order asked
};

/// A compass drawn around `base` from `seed` (compare --perturb): each sensitivity times (1 + N(0, 0.03)),
/// each bias plus N(0, 0.1) times its axis's sensitivity (a tenth of the field), each sensor axis turned by
/// N(0, 1 deg) about each body axis (then renormalised), the accelerometer's matrix turned by N(0, 1 deg)
/// about each axis and scaled by (1 + N(0, 0.01)) per axis, its offset plus N(0, 0.01 g) per axis, the
/// inclination uniform in
/// [-70, 70] deg and the declination in [-30, 30] deg; noise, resolution, saturation and platform kept.
Compass perturbed_compass(const Compass& base, std::uint64_t seed);

/// Runs the study on `truth`. Throws std::invalid_argument for options that fail validate().
Study run_study(const Compass& truth, const StudyOptions& options);

}  // namespace compasscal
