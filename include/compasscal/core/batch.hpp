#pragma once
// Heading, pitch and roll for a block of readings with one calibration: the correction is prepared once
// (the magnetometer's matrix factorised, docs/model.md M3 and M4), then applied reading by reading with no
// allocation. The single-reading calls of heading.hpp stay; this is the same arithmetic for many readings.
//
// For each reading, with the calibration's b, Mk, Mo, S (M3) and A, A0 (M4):
//   f_b = A * acc_raw + A0                                          (M4, paper eq. 12)
//   h_b = S^-1 Mo^-1 Mk^-1 (mag_raw - b)                            (M3, paper eq. 11; up to `stage`)
//   pitch = atan2(f_x, sqrt(f_y^2 + f_z^2)),  roll = atan2(-f_y, -f_z)                    (H1)
//   h_h = Ry(pitch) Rx(roll) h_b                                                          (H2)
//   psi_m = atan2(-h_h,y, h_h,x), mapped to [0, 360) deg                                  (H3)
// Frames, units and ranges as in heading.hpp: heading in [0, 360), pitch in [-90, 90], roll in (-180, 180],
// all in degrees.

#include "compasscal/core/heading.hpp"
#include "compasscal/core/model.hpp"

#include <Eigen/LU>

#include <span>

namespace compasscal {

/// How the angles are computed.
enum class BatchArithmetic {
  /// Bit for bit the result of solve_heading / solve_heading_level: H2 built from the sines and cosines of
  /// the pitch and roll angles, the library's atan2 and hypot. About 150 ns a reading.
  kExact,
  /// The same equations with the trigonometry of H2 done algebraically (cos roll = -f_z / r, sin roll =
  /// -f_y / r, cos pitch = r / |f|, sin pitch = f_x / |f| with r = sqrt(f_y^2 + f_z^2)) and a table-reduced
  /// atan2 (fast_atan2). Agrees with kExact to about 1e-13 deg; several times faster.
  kFast,
};

/// atan2(y, x) in (-pi, pi] for finite arguments, within a few units in the last place of std::atan2
/// (tested to 9e-16 rad absolute, two units in the last place of pi): the octant is reduced to t = min/max in
/// [0, 1], t to u = (t - c) / (1 + t c) with c = k/8 the nearest eighth (|u| <= 1/16), and atan(u) summed as
/// its Taylor series to u^15. atan2(0, 0) and non-finite arguments are left to std::atan2.
double fast_atan2(double y, double x);

/// The calibration prepared for many readings. Precondition: the calibration's matrices are invertible (as
/// io::read_compass guarantees).
class HeadingBatch {
 public:
  explicit HeadingBatch(const Compass& cal, MagStage stage = MagStage::kAll,
                        BatchArithmetic arithmetic = BatchArithmetic::kExact);

  /// out[i] from mag_raw[i] and acc_raw[i]. Precondition: the three spans have the same size.
  void solve(std::span<const Vec3> mag_raw, std::span<const Vec3> acc_raw,
             std::span<HeadingSolution> out) const;
  /// The same for a compass held level (pitch = roll = 0). Precondition: the spans have the same size.
  void solve_level(std::span<const Vec3> mag_raw, std::span<HeadingSolution> out) const;

  /// One reading (the calls above, for one).
  HeadingSolution solve(const Vec3& mag_raw, const Vec3& acc_raw) const;
  HeadingSolution solve_level(const Vec3& mag_raw) const;

  /// h_b from a raw magnetometer output, corrected up to the stage (M3).
  Vec3 correct_mag(const Vec3& mag_raw) const;

 private:
  MagStage stage_;
  BatchArithmetic arithmetic_;
  Vec3 bias_lsb_;
  Vec3 sensitivity_lsb_per_unit_;
  Eigen::PartialPivLU<Mat3> axes_soft_iron_lu_;  ///< Mo S, factorised once (kExact: as correct() does)
  Mat3 mag_inverse_;                             ///< S^-1 Mo^-1 Mk^-1 (kFast)
  Mat3 acc_matrix_;
  Vec3 acc_offset_g_;
};

/// Heading, pitch and roll of every reading: out[i] = solve_heading(cal, mag_raw[i], acc_raw[i], stage) with
/// the calibration prepared once (HeadingBatch). Precondition: the spans have the same size.
void apply(const Compass& cal, std::span<const Vec3> mag_raw, std::span<const Vec3> acc_raw,
           std::span<HeadingSolution> out, MagStage stage = MagStage::kAll,
           BatchArithmetic arithmetic = BatchArithmetic::kExact);

}  // namespace compasscal
