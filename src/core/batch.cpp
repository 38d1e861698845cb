#include "compasscal/core/batch.hpp"

#include "compasscal/core/ensure.hpp"

#include <array>
#include <cmath>

namespace compasscal {

namespace {

/// atan(k/8), k = 0..8, as the library computes them (correctly rounded to within its own accuracy).
const std::array<double, 9>& atan_eighths() {
  static const std::array<double, 9> table = [] {
    std::array<double, 9> t{};
    for (int k = 0; k <= 8; ++k) t[std::size_t(k)] = std::atan(k / 8.0);
    return t;
  }();
  return table;
}

constexpr double kHalfPi = kPi / 2.0;

HeadingSolution finish(double pitch_rad, double roll_rad, double psi_rad) {
  if (psi_rad < 0.0) psi_rad += 2.0 * kPi;
  if (psi_rad >= 2.0 * kPi) psi_rad -= 2.0 * kPi;
  HeadingSolution s;
  s.pitch_deg = rad2deg(pitch_rad);
  s.roll_deg = rad2deg(roll_rad);
  s.heading_deg = wrap_deg_360(rad2deg(psi_rad));
  return s;
}

}  // namespace

double fast_atan2(double y, double x) {
  const double ax = std::fabs(x), ay = std::fabs(y);
  const bool swap = ay > ax;
  const double num = swap ? ax : ay, den = swap ? ay : ax;
  if (!(den > 0.0) || !std::isfinite(den) || std::isnan(num)) return std::atan2(y, x);  // (0, 0), inf, nan
  const double t = num / den;                                                           // [0, 1]
  const int k = int(t * 8.0 + 0.5);
  const double c = k / 8.0;
  // u = (t - c) / (1 + t c), written on num and den for one rounding less; |u| <= 1/16.
  const double u = (num - c * den) / (den + c * num);
  const double u2 = u * u;
  // atan(u) = u - u^3/3 + u^5/5 - ... ; the first omitted term, u^17/17, is below 2^-53 u for |u| <= 1/16.
  double p = -1.0 / 15.0;
  p = p * u2 + 1.0 / 13.0;
  p = p * u2 - 1.0 / 11.0;
  p = p * u2 + 1.0 / 9.0;
  p = p * u2 - 1.0 / 7.0;
  p = p * u2 + 1.0 / 5.0;
  p = p * u2 - 1.0 / 3.0;
  double r = atan_eighths()[std::size_t(k)] + (u + u * u2 * p);  // atan(num / den), [0, pi/4]
  if (swap) r = kHalfPi - r;
  if (x < 0.0) r = kPi - r;
  return std::copysign(r, y);
}

HeadingBatch::HeadingBatch(const Compass& cal, MagStage stage, BatchArithmetic arithmetic)
    : stage_(stage),
      arithmetic_(arithmetic),
      bias_lsb_(cal.mag.bias_lsb),
      sensitivity_lsb_per_unit_(cal.mag.sensitivity_lsb_per_unit),
      axes_soft_iron_lu_(cal.mag.axes * cal.mag.soft_iron),
      acc_matrix_(cal.acc.matrix),
      acc_offset_g_(cal.acc.offset_g) {
  const Mat3 inv_scale = sensitivity_lsb_per_unit_.cwiseInverse().asDiagonal();
  switch (stage) {
    case MagStage::kRaw:
    case MagStage::kBias:
      mag_inverse_ = Mat3::Identity();
      break;
    case MagStage::kBiasScale:
      mag_inverse_ = inv_scale;
      break;
    case MagStage::kAll:
      mag_inverse_ = axes_soft_iron_lu_.inverse() * inv_scale;
      break;
  }
}

Vec3 HeadingBatch::correct_mag(const Vec3& raw) const {
  // kExact repeats MagnetometerModel::correct step by step, so that the result is the same to the bit.
  if (stage_ == MagStage::kRaw) return raw;
  Vec3 h = raw - bias_lsb_;
  if (arithmetic_ == BatchArithmetic::kFast) return mag_inverse_ * h;
  if (stage_ == MagStage::kBias) return h;
  h = h.cwiseQuotient(sensitivity_lsb_per_unit_);
  if (stage_ == MagStage::kBiasScale) return h;
  return axes_soft_iron_lu_.solve(h);
}

HeadingSolution HeadingBatch::solve(const Vec3& mag_raw, const Vec3& acc_raw) const {
  const Vec3 f = acc_matrix_ * acc_raw + acc_offset_g_;
  const Vec3 h = correct_mag(mag_raw);
  if (arithmetic_ == BatchArithmetic::kExact) {
    const Tilt t = tilt_from_specific_force(f);
    return finish(t.pitch_rad, t.roll_rad, magnetic_heading_rad(h, t));
  }
  // H2 without trigonometry: Rx(roll) h then Ry(pitch), with the sines and cosines from f itself.
  const double r2 = f.y() * f.y() + f.z() * f.z();
  const double r = std::sqrt(r2);
  const double n = std::sqrt(r2 + f.x() * f.x());
  const double roll = fast_atan2(-f.y(), -f.z());
  // At r = 0 (pitch +-90 deg, where heading is undefined) the roll of atan2(+-0, +-0) itself.
  const double cr = r > 0.0 ? -f.z() / r : std::cos(roll), sr = r > 0.0 ? -f.y() / r : std::sin(roll);
  const double cp = n > 0.0 ? r / n : 1.0, sp = n > 0.0 ? f.x() / n : 0.0;
  const double hy = cr * h.y() - sr * h.z();  // (Rx(roll) h)_y
  const double hz = sr * h.y() + cr * h.z();  // (Rx(roll) h)_z
  const double hx = cp * h.x() + sp * hz;     // (Ry(pitch) Rx(roll) h)_x
  return finish(fast_atan2(f.x(), r), roll, fast_atan2(-hy, hx));
}

HeadingSolution HeadingBatch::solve_level(const Vec3& mag_raw) const {
  const Vec3 h = correct_mag(mag_raw);
  if (arithmetic_ == BatchArithmetic::kExact) return finish(0.0, 0.0, magnetic_heading_rad(h, Tilt{}));
  return finish(0.0, 0.0, fast_atan2(-h.y(), h.x()));
}

void HeadingBatch::solve(std::span<const Vec3> mag_raw, std::span<const Vec3> acc_raw,
                         std::span<HeadingSolution> out) const {
  COMPASSCAL_ENSURE(mag_raw.size() == acc_raw.size() && mag_raw.size() == out.size(),
                    "%zu magnetometer readings, %zu accelerometer readings, %zu outputs", mag_raw.size(),
                    acc_raw.size(), out.size());
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = solve(mag_raw[i], acc_raw[i]);
}

void HeadingBatch::solve_level(std::span<const Vec3> mag_raw, std::span<HeadingSolution> out) const {
  COMPASSCAL_ENSURE(mag_raw.size() == out.size(), "%zu readings, %zu outputs", mag_raw.size(), out.size());
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = solve_level(mag_raw[i]);
}

void apply(const Compass& cal, std::span<const Vec3> mag_raw, std::span<const Vec3> acc_raw,
           std::span<HeadingSolution> out, MagStage stage, BatchArithmetic arithmetic) {
  HeadingBatch(cal, stage, arithmetic).solve(mag_raw, acc_raw, out);
}

}  // namespace compasscal
