#include "compasscal/calibration/accelerometer.hpp"

#include "compasscal/core/phases.hpp"

#include <fmt/format.h>
#include <Eigen/QR>
#include <Eigen/SVD>

#include <cmath>

namespace compasscal {

namespace {

/// A body direction counts as excited when the reference specific force varies along it by at least this RMS
/// over the positions (1e-3 g is a tilt of about 0.06 deg): below it [raw 1] has rank < 4 in all but rounding
/// and platform imperfection.
constexpr double kMinReferenceSpread_g = 1e-3;
/// A raw output column whose spread is below this fraction of its magnitude does not vary (a dead axis).
constexpr double kMinRelativeRawSpread = 1e-12;
/// Column-scaled raw outputs with singular values in a smaller ratio than this are collinear.
constexpr double kMinRawConditionRatio = 1e-9;

constexpr const char* kAddAccelPhase = "add the accel phase: six positions with each body axis up and down";

std::string describe_direction(const Vec3& v) {
  Eigen::Index i = 0;
  v.cwiseAbs().maxCoeff(&i);
  if (std::abs(v[i]) > 0.99) return fmt::format("body {}", "xyz"[i]);
  const Vec3 u = v[i] < 0 ? Vec3(-v) : v;
  return fmt::format("the body direction ({:.2f}, {:.2f}, {:.2f})", u.x(), u.y(), u.z());
}

/// The SVD of a tall n x 3 matrix M (n >= 3) through the 3 x 3 R of its QR decomposition: M = Q R and
/// R = U S V^T give M = (Q U) S V^T, the same singular values S and right singular vectors V. Eigen's SVD of
/// a matrix with dynamic rows would instead instantiate its QR preconditioners, the most expensive code of
/// this layer to compile (docs/development.md, "Build time"), for the same result.
Eigen::JacobiSVD<Mat3> svd_of_tall(const Eigen::MatrixX3d& m, unsigned options) {
  const Eigen::HouseholderQR<Eigen::MatrixX3d> qr(m);
  const Mat3 R = qr.matrixQR().topRows<3>().triangularView<Eigen::Upper>();
  return Eigen::JacobiSVD<Mat3>(R, options);
}

AccelCalibrationResult refuse(AccelCalibrationResult r, std::string message) {
  r.ok = false;
  r.message = std::move(message);
  return r;
}

}  // namespace

AccelCalibrationResult calibrate_accelerometer(const std::vector<StaticPosition>& positions) {
  AccelCalibrationResult r;
  const Eigen::Index n = Eigen::Index(positions.size());
  r.positions_used = int(n);
  for (const StaticPosition& p : positions) r.accel_phase_positions += p.phase == kPhaseAccel;
  if (n < 6)
    return refuse(
        r, fmt::format("{} static position{}; the six-position method (paper eq. 12) needs at least 6: {}", n,
                       n == 1 ? "" : "s", kAddAccelPhase));

  Eigen::MatrixX3d raw(n, 3), f_ref(n, 3);
  for (Eigen::Index i = 0; i < n; ++i) {
    const StaticPosition& p = positions[std::size_t(i)];
    if (!p.acc_raw_mean.allFinite() || !p.R_l_b.allFinite())
      return refuse(r, fmt::format("position {}: the raw output or the attitude is not finite", p.position));
    if (p.readings < 1) return refuse(r, fmt::format("position {}: no readings", p.position));
    raw.row(i) = p.acc_raw_mean.transpose();
    // f_b = R_l_b^T (0, 0, -1) g: minus the third row of R_l_b.
    f_ref.row(i) = -p.R_l_b.row(2);
  }

  // Rank of [raw 1] = 1 + rank of the centred raw outputs, and (raw being an affine image of f_ref through an
  // invertible A) = 1 + rank of the centred reference. The reference is noise-free, so its spread decides.
  const Eigen::RowVector3d f_mean = f_ref.colwise().mean();
  const Eigen::MatrixX3d f_c = f_ref.rowwise() - f_mean;
  const Eigen::JacobiSVD<Mat3> svd_f = svd_of_tall(f_c, Eigen::ComputeFullV);
  const Vec3 spread_g = svd_f.singularValues() / std::sqrt(double(n));  // RMS along each principal direction
  int excited = 0;
  for (int k = 0; k < 3; ++k) excited += spread_g[k] >= kMinReferenceSpread_g;
  if (excited < 3) {
    const Mat3 V = svd_f.matrixV();
    std::string what;
    if (excited == 0)
      what = "is the same at every position (e.g. all level)";
    else if (excited == 1)
      what = fmt::format("varies only along {}", describe_direction(V.col(0)));
    else
      what = fmt::format("never varies along {}", describe_direction(V.col(2)));
    return refuse(
        r, fmt::format("the {} static positions do not determine the 12 accelerometer parameters: the "
                       "specific force from the platform's attitude {} (the design [raw 1] has rank {} "
                       "< 4); {}",
                       n, what, excited + 1, kAddAccelPhase));
  }

  const Eigen::RowVector3d raw_mean = raw.colwise().mean();
  const Eigen::MatrixX3d raw_c = raw.rowwise() - raw_mean;
  Vec3 scale;
  for (int j = 0; j < 3; ++j) {
    scale[j] = std::sqrt(raw_c.col(j).squaredNorm() / double(n));
    if (!(scale[j] > kMinRelativeRawSpread * raw.col(j).cwiseAbs().maxCoeff()))
      return refuse(r,
                    fmt::format("raw output {} is the same at every position although the attitude changes "
                                "(a dead or clipped sensor axis?): the design [raw 1] has rank < 4",
                                "xyz"[j]));
  }
  const Eigen::MatrixX3d raw_s = raw_c * scale.cwiseInverse().asDiagonal();
  const Vec3 sv = svd_of_tall(raw_s, 0).singularValues();
  if (!(sv[2] > kMinRawConditionRatio * sv[0]))
    return refuse(r,
                  "the raw outputs vary along fewer than three independent directions although the attitude "
                  "changes (a dead or clipped sensor axis?): the design [raw 1] has rank < 4");

  // Centred, column-scaled problem raw_s * B = f_c, B = diag(scale) * A^T; then A0 = f_mean - A * raw_mean.
  const Eigen::HouseholderQR<Eigen::MatrixX3d> qr(raw_s);
  const Mat3 B = qr.solve(f_c);
  const Mat3 A = scale.cwiseInverse().asDiagonal() * B;  // = A^T
  r.model = AccelerometerModel{};
  r.model.matrix = A.transpose();
  r.model.offset_g = (f_mean - raw_mean * A).transpose();

  // OLS covariance per body axis j: s_j^2 (D^T D)^-1 with D = [raw 1]. In the centred form the slopes and the
  // centred intercept are uncorrelated: Cov(A_j) = s_j^2 (raw_c^T raw_c)^-1 and
  // Var(A0_j) = s_j^2 (1/n + raw_mean (raw_c^T raw_c)^-1 raw_mean^T), the line formula in three dimensions.
  const Mat3 R_qr = qr.matrixQR().topRows<3>().triangularView<Eigen::Upper>();
  const Mat3 R_inv = R_qr.triangularView<Eigen::Upper>().solve(Mat3::Identity());
  const Mat3 S_inv = scale.cwiseInverse().asDiagonal();
  const Mat3 cov_unit = S_inv * (R_inv * R_inv.transpose()) * S_inv;  // (raw_c^T raw_c)^-1
  const Eigen::MatrixX3d f_fit = (raw * r.model.matrix.transpose()).rowwise() + r.model.offset_g.transpose();
  const Eigen::MatrixX3d e = f_fit - f_ref;
  const double dof = double(n - 4);
  const double a0_factor = 1.0 / double(n) + (raw_mean * cov_unit * raw_mean.transpose())(0, 0);
  for (int j = 0; j < 3; ++j) {
    const double s2 = e.col(j).squaredNorm() / dof;
    r.matrix_std.row(j) = (s2 * cov_unit.diagonal()).cwiseSqrt().transpose();
    r.offset_std_g[j] = std::sqrt(s2 * a0_factor);
  }
  r.residual_rms_g = std::sqrt(e.squaredNorm() / double(3 * n));
  r.ok = true;
  return r;
}

}  // namespace compasscal
