#pragma once
// Step (a) of the error-separation method (paper section 3.3; docs/method-error-separation.md, E1-E3):
// sweeps about one platform axis, and the harmonic model of a sensor's output against the turning angle.
//
// While the platform turns about one axis by alpha with the other encoders fixed, R_l_b = P Rot(alpha, a) Q,
// and the output of sensor axis i is exactly harmonic in alpha (E2):
//   out_i(alpha) = c0 + c1 cos(alpha) + s1 sin(alpha),
//   c1 = g_i . Q^T w_perp,  s1 = -g_i . Q^T (a x w),  w = P^T H_l,  w_perp = w - (a.w) a,  g_i = k_i u_i.
// The angle of maximum output is atan2(s1, c1), its amplitude hypot(c1, s1). Fitting all positions by least
// squares is far more precise than picking the largest sample.

#include "compasscal/core/model.hpp"

#include <span>
#include <string>
#include <vector>

namespace compasscal {

/// out(alpha) = c0 + c1 cos(alpha) + s1 sin(alpha), fitted by least squares, with the covariance of
/// (c0, c1, s1) from the residuals.
struct HarmonicFit {
  double c0 = 0.0, c1 = 0.0, s1 = 0.0;
  double residual_std = 0.0;  ///< sqrt(SSR / (n - 3)); 0 when n == 3
  Mat3 covariance = Mat3::Zero();
  int n = 0;

  double amplitude() const;
  /// Angle of maximum output, degrees in [0, 360).
  double max_angle_deg() const;
};

/// Fits the harmonic model. Preconditions: angle and out have the same size, at least 3 distinct angles.
HarmonicFit fit_harmonic(std::span<const double> angle_rad, std::span<const double> out);

/// A set of platform positions that differ only in one encoder (the turning axis).
struct Sweep {
  int turning_axis = 2;               ///< 0: x_p (roll), 1: y_p (pitch), 2: z_p (azimuth)
  Vec3 fixed_enc_deg = Vec3::Zero();  ///< the mean of the two fixed encoders; the turning one is 0 here
  std::vector<std::size_t> members;   ///< indices into the positions given to find_sweeps
  std::vector<std::string> phases;    ///< the phases its positions came from
  /// The platform's chain split about the turning axis at the fixed encoders: R_l_b = P Rot(alpha, a) Q (E2).
  PlatformModel::Split chain;

  const Mat3& P() const { return chain.P; }
  const Mat3& Q() const { return chain.Q; }
  const Vec3& a() const { return chain.a; }
};

struct SweepSearchOptions {
  int min_positions = 6;            ///< at least this many distinct angles
  double max_gap_deg = 120.0;       ///< largest gap between consecutive angles round the circle
  double same_angle_tol_deg = 0.1;  ///< fixed encoders within this of each other are "the same" setting

  bool validate(std::string* error) const;
};

/// Finds the sweeps among positions given by their encoder angles (x, y, z), degrees, on `platform`.
/// Positions whose fixed encoders agree within the tolerance (on the circle) form one sweep; a position may
/// belong to several sweeps (the level zero position lies on all three). A hand-set platform's small setting
/// differences within a sweep are ignored here (the sweep's chain is that of the mean setting); step (c) uses
/// every position's own.
std::vector<Sweep> find_sweeps(const std::vector<Vec3>& enc_deg, const PlatformModel& platform = {},
                               const SweepSearchOptions& options = {});

/// "x_p", "y_p" or "z_p".
const char* platform_axis_name(int axis);

}  // namespace compasscal
