#include "compasscal/calibration/handheld.hpp"

#include "enum_names.hpp"
#include "handheld_checks.hpp"

#include "compasscal/core/phases.hpp"
#include "compasscal/core/poses.hpp"
#include "handheld_fit.hpp"
#include "handheld_run.hpp"

#include <fmt/format.h>

#include <Eigen/Dense>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>

namespace compasscal {

using handheld_detail::FitSample;
using handheld_detail::MlProblem;
using handheld_detail::MlSolution;
using handheld_detail::Shape;

const char* to_string(HandheldModel model) {
  switch (model) {
    case HandheldModel::kSphere:
      return "sphere";
    case HandheldModel::kEllipsoid:
      return "ellipsoid";
    case HandheldModel::kEllipsoidMl:
      return "ellipsoid-ml";
    case HandheldModel::kAuto:
      return "auto";
  }
  return "?";
}

std::optional<HandheldModel> handheld_model_from_string(const std::string& name) {
  for (HandheldModel m :
       {HandheldModel::kSphere, HandheldModel::kEllipsoid, HandheldModel::kEllipsoidMl, HandheldModel::kAuto})
    if (name == to_string(m)) return m;
  return std::nullopt;
}

namespace {
constexpr detail::EnumNames<HandheldAlign, 3> kAlignNames{
    {{HandheldAlign::kDefault, "default"}, {HandheldAlign::kAccel, "accel"}, {HandheldAlign::kNone, "none"}}};
constexpr detail::EnumNames<AtRest, 3> kAtRestNames{
    {{AtRest::kAuto, "auto"}, {AtRest::kSegments, "segments"}, {AtRest::kReadings, "readings"}}};
}  // namespace

const char* to_string(HandheldAlign align) {
  return detail::name_of(kAlignNames, align);
}

std::optional<HandheldAlign> handheld_align_from_string(const std::string& name, std::string* error) {
  return detail::parse_name(kAlignNames, name, "align", error);
}

const char* to_string(AtRest at_rest) {
  return detail::name_of(kAtRestNames, at_rest);
}

std::optional<AtRest> at_rest_from_string(const std::string& name, std::string* error) {
  return detail::parse_name(kAtRestNames, name, "at rest", error);
}

bool HandheldCalibrationOptions::validate(std::string* error) const {
  auto fail = [error](std::string m) {
    if (error) *error = std::move(m);
    return false;
  };
  if (!(loss_scale > 0.0)) return fail("the loss scale must be positive");
  if (max_iterations < 1) return fail("max_iterations must be at least 1");
  if (min_samples < 12) return fail("min_samples must be at least 12 (the 12 parameters of an aligned fit)");
  if (!(min_sphere_coverage >= 0.0 && min_sphere_coverage <= min_ellipsoid_coverage &&
        min_ellipsoid_coverage <= full_coverage && full_coverage <= 1.0))
    return fail(
        "coverage thresholds: 0 <= min_sphere_coverage <= min_ellipsoid_coverage <= full_coverage <= 1");
  if (!(max_disturbed_fraction >= 0.0 && max_disturbed_fraction < 1.0))
    return fail("max_disturbed_fraction must be in [0, 1)");
  if (!(shape_prior > 0.0)) return fail("the shape prior must be positive");
  if (!(static_tolerance_g > 0.0 && static_tolerance_g < 0.5))
    return fail("the static tolerance must be between 0 and 0.5 g");
  if (acc_calibration != "auto" && acc_calibration != "given")
    return fail(fmt::format("accelerometer calibration '{}': auto or given", acc_calibration));
  if (!(mag_saturation_lsb >= 0.0 && acc_saturation_lsb >= 0.0 && std::isfinite(mag_saturation_lsb) &&
        std::isfinite(acc_saturation_lsb)))
    return fail("saturation levels must be finite and not negative");
  if (cv_blocks < 3 || cv_blocks > 100) return fail("cv_blocks must be between 3 and 100");
  if (!(significance > 0.5 && significance < 1.0)) return fail("significance must be between 0.5 and 1");
  return true;
}

bool fit_sphere(const std::vector<Vec3>& m, Vec3* b, double* r) {
  if (m.size() < 4) return false;
  // |m|^2 = 2 b.m + c, c = r^2 - |b|^2, centred on the mean for conditioning.
  Vec3 mean = Vec3::Zero();
  for (const Vec3& x : m) mean += x / double(m.size());
  Eigen::Matrix4d N = Eigen::Matrix4d::Zero();
  Eigen::Vector4d rhs = Eigen::Vector4d::Zero();
  for (const Vec3& x : m) {
    const Vec3 d = x - mean;
    const Eigen::Vector4d row(2 * d.x(), 2 * d.y(), 2 * d.z(), 1.0);
    N += row * row.transpose();
    rhs += row * d.squaredNorm();
  }
  const Eigen::FullPivLU<Eigen::Matrix4d> lu(N);
  if (lu.rank() < 4) return false;
  const Eigen::Vector4d x = lu.solve(rhs);
  const Vec3 bc = x.head<3>();
  const double r2 = x[3] + bc.squaredNorm();
  if (!(r2 > 0.0)) return false;
  *b = mean + bc;
  *r = std::sqrt(r2);
  return true;
}

namespace {
/// The mean c of the readings and their RMS distance s from it (the normalisation x' = (x - c) / s of the
/// algebraic fits); false when s is not positive.
bool centre_and_spread(const std::vector<Vec3>& m, Vec3* c, double* s) {
  *c = Vec3::Zero();
  for (const Vec3& x : m) *c += x / double(m.size());
  *s = 0.0;
  for (const Vec3& x : m) *s += (x - *c).squaredNorm() / double(m.size());
  *s = std::sqrt(*s);
  return *s > 0.0;
}
}  // namespace

bool fit_diagonal(const std::vector<Vec3>& m, Vec3* b, Vec3* q) {
  if (m.size() < 6) return false;
  // Normalised coordinates x' = (x - c) / s; a x^2 + b y^2 + c z^2 + 2 p x + 2 q y + 2 r z = 1 by linear
  // least squares, then the centre x0_i = -p_i / a_i and sum a_i (x_i - x0_i)^2 = G = 1 + sum a_i x0_i^2.
  Vec3 c;
  double s = 0.0;
  if (!centre_and_spread(m, &c, &s)) return false;
  using Vec6 = Eigen::Matrix<double, 6, 1>;
  Eigen::Matrix<double, 6, 6> N = Eigen::Matrix<double, 6, 6>::Zero();
  Vec6 rhs = Vec6::Zero();
  for (const Vec3& xr : m) {
    const Vec3 x = (xr - c) / s;
    Vec6 row;
    row << x.x() * x.x(), x.y() * x.y(), x.z() * x.z(), 2 * x.x(), 2 * x.y(), 2 * x.z();
    N += row * row.transpose();
    rhs += row;
  }
  const Eigen::FullPivLU<Eigen::Matrix<double, 6, 6>> lu(N);
  if (lu.rank() < 6) return false;
  const Vec6 v = lu.solve(rhs);
  const Vec3 a = v.head<3>();
  if (!(a.minCoeff() > 0.0)) return false;
  const Vec3 x0 = -v.tail<3>().cwiseQuotient(a);
  const double G = 1.0 + a.dot(x0.cwiseProduct(x0));
  if (!(G > 0.0)) return false;
  *b = c + s * x0;
  *q = a / (G * s * s);
  return b->allFinite() && q->allFinite();
}

bool fit_ellipsoid(const std::vector<Vec3>& m, Vec3* b, Mat3* Q) {
  if (m.size() < 9) return false;
  // Normalised coordinates x' = (x - c) / s for conditioning; the quadric
  //   a x^2 + b y^2 + c z^2 + 2f yz + 2g xz + 2h xy + 2p x + 2q y + 2r z + d = 0
  // fitted with the constraint 4J - I^2 = 1 (I = a + b + c, J = ab + bc + ca - f^2 - g^2 - h^2), Li and
  // Griffiths 2004: the eigenvector of C1^-1 (S11 - S12 S22^-1 S21) with the positive eigenvalue.
  Vec3 c;
  double s = 0.0;
  if (!centre_and_spread(m, &c, &s)) return false;
  using Mat10 = Eigen::Matrix<double, 10, 10>;
  // S = sum D D^T over the design rows, gathered in batches for one rank update each.
  constexpr int kBatch = 128;
  Mat10 S = Mat10::Zero();
  Eigen::Matrix<double, 10, kBatch> D;
  const double inv_s = 1.0 / s;
  int fill = 0;
  for (std::size_t k = 0; k < m.size(); ++k) {
    const Vec3 x = (m[k] - c) * inv_s;
    D.col(fill) << x.x() * x.x(), x.y() * x.y(), x.z() * x.z(), 2 * x.y() * x.z(), 2 * x.x() * x.z(),
        2 * x.x() * x.y(), 2 * x.x(), 2 * x.y(), 2 * x.z(), 1.0;
    if (++fill == kBatch || k + 1 == m.size()) {
      S.selfadjointView<Eigen::Lower>().rankUpdate(D.leftCols(fill));
      fill = 0;
    }
  }
  S = S.selfadjointView<Eigen::Lower>();
  using Mat6 = Eigen::Matrix<double, 6, 6>;
  Mat6 C1 = Mat6::Zero();
  C1.topLeftCorner<3, 3>() << -1, 1, 1, 1, -1, 1, 1, 1, -1;
  C1.bottomRightCorner<3, 3>() = -4.0 * Eigen::Matrix3d::Identity();
  const Mat6 S11 = S.topLeftCorner<6, 6>();
  const Eigen::Matrix<double, 6, 4> S12 = S.topRightCorner<6, 4>();
  const Eigen::Matrix4d S22 = S.bottomRightCorner<4, 4>();
  const Eigen::FullPivLU<Eigen::Matrix4d> lu22(S22);
  if (lu22.rank() < 4) return false;
  const Eigen::Matrix<double, 4, 6> S22_S21 = lu22.solve(S12.transpose());
  const Mat6 Mred = S11 - S12 * S22_S21;
  const Eigen::EigenSolver<Mat6> es(C1.inverse() * Mred);
  // The eigenvector with v^T C1 v > 0 (an ellipsoid) and the least misfit v^T Mred v / v^T C1 v: the
  // positive eigenvalue of Li and Griffiths, chosen so that exact data (misfit 0, an eigenvalue that rounding
  // may make slightly negative) still give it.
  int best = -1;
  double best_cost = 0.0;
  for (int i = 0; i < 6; ++i) {
    if (std::abs(es.eigenvalues()[i].imag()) > 1e-9 * std::abs(es.eigenvalues()[i].real())) continue;
    const Eigen::Matrix<double, 6, 1> v = es.eigenvectors().col(i).real();
    const double c = v.dot(C1 * v);
    if (!(c > 0.0)) continue;
    const double cost = v.dot(Mred * v) / c;
    if (best < 0 || cost < best_cost) best = i, best_cost = cost;
  }
  if (best < 0) return false;
  const Eigen::Matrix<double, 6, 1> v1 = es.eigenvectors().col(best).real();
  const Eigen::Vector4d v2 = -S22_S21 * v1;
  Mat3 A;
  A << v1[0], v1[5], v1[4], v1[5], v1[1], v1[3], v1[4], v1[3], v1[2];
  const Vec3 n = v2.head<3>();
  const Eigen::FullPivLU<Mat3> luA(A);
  if (luA.rank() < 3) return false;
  const Vec3 bn = -luA.solve(n);
  const double k = bn.dot(A * bn) - v2[3];
  if (!(std::abs(k) > 0.0)) return false;
  const Mat3 Qn = A / k;  // (x' - bn)^T Qn (x' - bn) = 1
  const Eigen::SelfAdjointEigenSolver<Mat3> eig(Qn);
  if (!(eig.eigenvalues().minCoeff() > 0.0)) return false;
  *b = c + s * bn;
  *Q = Qn / (s * s);
  return b->allFinite() && Q->allFinite();
}

Mat3 ellipsoid_matrix(const Mat3& Q) {
  const Eigen::SelfAdjointEigenSolver<Mat3> eig(Q);
  return eig.eigenvectors() * eig.eigenvalues().cwiseSqrt().cwiseInverse().asDiagonal() *
         eig.eigenvectors().transpose();
}

CalibrationResult HandheldCalibrator::calibrate(const Session& session) const {
  return handheld_detail::run_handheld(options_, session);
}

}  // namespace compasscal
