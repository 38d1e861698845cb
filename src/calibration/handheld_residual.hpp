#pragma once
// The hand-held model's residuals (docs/method-handheld.md HH4, HH5) and their derivatives (HH10), written
// once over the scalar: double (one reading), ceres::Jet (automatic differentiation: the per-residual
// reference formulation and the tests' oracle), or an Eigen array over a batch of readings (HH10c, the fit,
// its covariance, HH5b's accelerometer term and HH13's systematic part). Internal to the hand-held methods.

#include "handheld_fit.hpp"

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <type_traits>
#include <vector>

namespace compasscal::handheld_detail {

namespace row_math {
template <typename S>
inline constexpr bool kIsArray = std::is_base_of_v<Eigen::ArrayBase<S>, S>;
template <typename S>
S inverse(const S& x) {
  if constexpr (kIsArray<S>)
    return x.inverse();
  else
    return 1.0 / x;
}
template <typename S>
S sqrt(const S& x) {
  if constexpr (kIsArray<S>) {
    return x.sqrt();
  } else {
    using std::sqrt;
    return sqrt(x);
  }
}
}  // namespace row_math

/// A reading's rows (or a batch's, each member an array over the readings): HH4's geometric residual e, in
/// LSB, and HH5's dip residual r, with their derivatives by [vec(L) row by row (9), b (3)] (dr/dI = -cos I);
/// e_per_scale = de/deps where w = L (m - b) becomes (1 + eps) w (HH13); u = w / |w| = dr/ddown (HH5b).
template <typename S>
struct MlRow {
  S e, r;
  S u[3];
  S de_dL[9], de_db[3], e_per_scale;
  S dr_dL[9], dr_db[3];
};

/// HH4-HH5 at (L, b, sin I, cos I) for the raw magnetometer output m and, with dip, the down direction: the
/// residuals, and with derivatives their derivatives. P is L's scalar, S a reading's (P itself, or an array
/// over readings where P is double); m is S or double.
///   e = (n - 1) / g,  w = L d,  d = m - b,  n = |w|,  u = w / n,  q = L^T u,  g = |q|
///   de/dL = a1 d^T - a2 q^T,  de/db = (k L^T p - q) / g,  k = e / g,  p = (I - u u^T) L q / n,
///   a1 = (u - k p) / g,  a2 = (k / g) u
///   r = u . down - sin I:  dr/dL = v d^T,  dr/db = -L^T v,  v = (I - u u^T) down / n
template <typename P, typename S, typename M>
void ml_row(const Eigen::Matrix<P, 3, 3>& L, const P* b, const P& sin_i, const M* m, const S* down, bool dip,
            bool derivatives, MlRow<S>* out) {
  using row_math::inverse;
  MlRow<S>& o = *out;
  const S d[3] = {m[0] - b[0], m[1] - b[1], m[2] - b[2]};
  S w[3], q[3];
  for (int i = 0; i < 3; ++i) w[i] = L(i, 0) * d[0] + L(i, 1) * d[1] + L(i, 2) * d[2];
  const S n = row_math::sqrt<S>(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]), inv_n = inverse<S>(n);
  for (int i = 0; i < 3; ++i) o.u[i] = w[i] * inv_n;
  for (int j = 0; j < 3; ++j) q[j] = L(0, j) * o.u[0] + L(1, j) * o.u[1] + L(2, j) * o.u[2];
  const S inv_g = inverse<S>(row_math::sqrt<S>(q[0] * q[0] + q[1] * q[1] + q[2] * q[2]));
  o.e = (n - 1.0) * inv_g;
  S ud{};
  if (dip) {
    ud = o.u[0] * down[0] + o.u[1] * down[1] + o.u[2] * down[2];
    o.r = ud - sin_i;
  }
  if (!derivatives) return;
  S Lq[3], p[3];
  for (int i = 0; i < 3; ++i) Lq[i] = L(i, 0) * q[0] + L(i, 1) * q[1] + L(i, 2) * q[2];
  const S uLq = o.u[0] * Lq[0] + o.u[1] * Lq[1] + o.u[2] * Lq[2];
  for (int i = 0; i < 3; ++i) p[i] = (Lq[i] - o.u[i] * uLq) * inv_n;
  const S k = o.e * inv_g, kg = k * inv_g;
  for (int i = 0; i < 3; ++i) {
    const S a1 = (o.u[i] - k * p[i]) * inv_g, a2 = kg * o.u[i];
    for (int j = 0; j < 3; ++j) o.de_dL[3 * i + j] = a1 * d[j] - a2 * q[j];
  }
  for (int j = 0; j < 3; ++j) {
    const S Ltp = L(0, j) * p[0] + L(1, j) * p[1] + L(2, j) * p[2];
    o.de_db[j] = (k * Ltp - q[j]) * inv_g;
  }
  o.e_per_scale = n * inv_g;
  if (!dip) return;
  S v[3];
  for (int i = 0; i < 3; ++i) v[i] = (down[i] - o.u[i] * ud) * inv_n;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) o.dr_dL[3 * i + j] = v[i] * d[j];
  for (int j = 0; j < 3; ++j) o.dr_db[j] = -(L(0, j) * v[0] + L(1, j) * v[1] + L(2, j) * v[2]);
}

/// HH10c: the readings in batches of kRowBatch, their inputs as arrays over the batch.
inline constexpr int kRowBatch = 128;
using RowArray = Eigen::Array<double, Eigen::Dynamic, 1, 0, kRowBatch, 1>;
struct RowBatch {
  std::size_t first = 0;  ///< the batch's first sample
  int size = 0;
  RowArray m[3], down[3];
  RowArray has_down;    ///< 1 for a reading with a down direction (with dip), else 0
  RowArray mag_weight;  ///< FitSample::mag_weight
};

/// Calls f(batch, rows) for the samples in batches of kRowBatch: the rows of ml_row at (L, b, I).
template <typename F>
void for_each_row_batch(const Mat3& L, const Vec3& b, double I, const std::vector<FitSample>& samples,
                        bool dip, bool derivatives, F&& f) {
  RowBatch x;
  MlRow<RowArray> rows;
  const double sin_i = std::sin(I);
  for (std::size_t first = 0; first < samples.size(); first += kRowBatch) {
    const int nb = int(std::min<std::size_t>(kRowBatch, samples.size() - first));
    x.first = first;
    x.size = nb;
    for (int c = 0; c < 3; ++c) x.m[c].resize(nb), x.down[c].resize(nb);
    x.has_down.resize(nb);
    x.mag_weight.resize(nb);
    for (int i = 0; i < nb; ++i) {
      const FitSample& s = samples[first + std::size_t(i)];
      for (int c = 0; c < 3; ++c) x.m[c][i] = s.m[c], x.down[c][i] = s.down[c];
      x.has_down[i] = dip && s.has_down ? 1.0 : 0.0;
      x.mag_weight[i] = s.mag_weight;
    }
    ml_row(L, b.data(), sin_i, x.m, x.down, dip, derivatives, &rows);
    f(static_cast<const RowBatch&>(x), static_cast<const MlRow<RowArray>&>(rows));
  }
}

}  // namespace compasscal::handheld_detail
