#include "handheld_fit.hpp"

#include <ceres/ceres.h>
#include <fmt/format.h>

#include <Eigen/Dense>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <memory>

namespace compasscal::handheld_detail {

int shape_size(Shape s) {
  return s == Shape::kScalar ? 1 : s == Shape::kSymmetric ? 6 : 9;
}

namespace {

/// L from the shape's parameters (symmetric: xx, yy, zz, xy, xz, yz).
template <Shape S, typename T>
Matrix3T<T> shape_matrix_t(const T* p) {
  Matrix3T<T> L;
  if constexpr (S == Shape::kScalar) {
    L.setZero();
    L(0, 0) = L(1, 1) = L(2, 2) = p[0];
  } else if constexpr (S == Shape::kSymmetric) {
    L << p[0], p[3], p[4], p[3], p[1], p[5], p[4], p[5], p[2];
  } else {
    L << p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8];
  }
  return L;
}
template <typename T>
Matrix3T<T> shape_matrix_t(Shape s, const T* p) {
  if (s == Shape::kScalar) return shape_matrix_t<Shape::kScalar>(p);
  if (s == Shape::kSymmetric) return shape_matrix_t<Shape::kSymmetric>(p);
  return shape_matrix_t<Shape::kGeneral>(p);
}

/// HH4: the first-order geometric distance of m to the ellipsoid |L (m - b)| = 1, in LSB.
template <typename T>
T geometric(const Matrix3T<T>& L, const T* b, const Vec3& m) {
  using std::sqrt;
  const Vector3T<T> d(T(m.x()) - b[0], T(m.y()) - b[1], T(m.z()) - b[2]);
  const Vector3T<T> w = L * d;
  const T n = sqrt(w.squaredNorm());
  const Vector3T<T> grad = L.transpose() * w / n;  // d|w|/dm
  return (n - T(1)) / sqrt(grad.squaredNorm());
}

/// HH5: cos of the angle between the calibrated field and down, minus sin I.
template <typename T>
T dip(const Matrix3T<T>& L, const T* b, const T& I, const Vec3& m, const Vec3& down) {
  using std::sin;
  using std::sqrt;
  const Vector3T<T> d(T(m.x()) - b[0], T(m.y()) - b[1], T(m.z()) - b[2]);
  const Vector3T<T> w = L * d;
  return w.dot(down.cast<T>()) / sqrt(w.squaredNorm()) - sin(I);
}

template <Shape S>
struct MagCost {
  Vec3 m;
  double inv_sigma;
  template <typename T>
  bool operator()(const T* l, const T* b, T* r) const {
    r[0] = geometric(shape_matrix_t<S>(l), b, m) * T(inv_sigma);
    return true;
  }
};

template <Shape S>
struct DipCost {
  Vec3 m, down;
  double inv_sigma;
  template <typename T>
  bool operator()(const T* l, const T* b, const T* I, T* r) const {
    r[0] = dip(shape_matrix_t<S>(l), b, I[0], m, down) * T(inv_sigma);
    return true;
  }
};

/// HH8: the shape held toward the sphere of radius r: (r^2 L^T L - I)_ij / (2 sigma), i <= j (rotation-free).
template <Shape S>
struct PriorCost {
  double r2, inv_sigma;
  template <typename T>
  bool operator()(const T* l, T* res) const {
    const Matrix3T<T> L = shape_matrix_t<S>(l);
    const Matrix3T<T> E = T(r2) * (L.transpose() * L) - Matrix3T<T>::Identity();
    int k = 0;
    for (int i = 0; i < 3; ++i)
      for (int j = i; j < 3; ++j) res[k++] = E(i, j) * T(0.5 * inv_sigma);
    return true;
  }
};

template <Shape S>
constexpr int kSize = S == Shape::kScalar      ? 1
                      : S == Shape::kSymmetric ? 6
                                               : 9;

template <Shape S>
ceres::CostFunction* mag_cost(const Vec3& m, double inv_sigma) {
  return new ceres::AutoDiffCostFunction<MagCost<S>, 1, kSize<S>, 3>(new MagCost<S>{m, inv_sigma});
}
template <Shape S>
ceres::CostFunction* dip_cost(const FitSample& x, double inv_sigma) {
  return new ceres::AutoDiffCostFunction<DipCost<S>, 1, kSize<S>, 3, 1>(
      new DipCost<S>{x.m, x.down, inv_sigma});
}
template <Shape S>
ceres::CostFunction* prior_cost(double r2, double inv_sigma) {
  return new ceres::AutoDiffCostFunction<PriorCost<S>, 6, kSize<S>>(new PriorCost<S>{r2, inv_sigma});
}

ceres::CostFunction* make_mag(Shape s, const Vec3& m, double inv_sigma) {
  if (s == Shape::kScalar) return mag_cost<Shape::kScalar>(m, inv_sigma);
  if (s == Shape::kSymmetric) return mag_cost<Shape::kSymmetric>(m, inv_sigma);
  return mag_cost<Shape::kGeneral>(m, inv_sigma);
}
ceres::CostFunction* make_dip(Shape s, const FitSample& x, double inv_sigma) {
  if (s == Shape::kScalar) return dip_cost<Shape::kScalar>(x, inv_sigma);
  if (s == Shape::kSymmetric) return dip_cost<Shape::kSymmetric>(x, inv_sigma);
  return dip_cost<Shape::kGeneral>(x, inv_sigma);
}
ceres::CostFunction* make_prior(Shape s, double r2, double inv_sigma) {
  if (s == Shape::kScalar) return prior_cost<Shape::kScalar>(r2, inv_sigma);
  if (s == Shape::kSymmetric) return prior_cost<Shape::kSymmetric>(r2, inv_sigma);
  return prior_cost<Shape::kGeneral>(r2, inv_sigma);
}

/// d vec(L) / d p: L is linear in its parameters.
Eigen::MatrixXd shape_jacobian(Shape s) {
  const int n = shape_size(s);
  Eigen::MatrixXd G(9, n);
  for (int k = 0; k < n; ++k) {
    std::vector<double> e(std::size_t(n), 0.0);
    e[std::size_t(k)] = 1.0;
    const Mat3 L = shape_matrix_t(s, e.data());
    for (int i = 0; i < 9; ++i) G(i, k) = L(i / 3, i % 3);
  }
  return G;
}

}  // namespace

Mat3 shape_matrix(Shape s, const double* p) {
  return shape_matrix_t(s, p);
}

std::vector<double> shape_parameters(Shape s, const Mat3& L) {
  if (s == Shape::kScalar) return {L.trace() / 3.0};
  if (s == Shape::kSymmetric) {
    const Mat3 S = 0.5 * (L + L.transpose());
    return {S(0, 0), S(1, 1), S(2, 2), S(0, 1), S(0, 2), S(1, 2)};
  }
  return {L(0, 0), L(0, 1), L(0, 2), L(1, 0), L(1, 1), L(1, 2), L(2, 0), L(2, 1), L(2, 2)};
}

double geometric_residual_lsb(const Mat3& L, const Vec3& b, const Vec3& m) {
  return geometric<double>(L, b.data(), m);
}

double dip_residual(const Mat3& L, const Vec3& b, double I, const FitSample& s) {
  return dip<double>(L, b.data(), I, s.m, s.down);
}

MlSolution solve_ml(const MlProblem& pr, const std::vector<FitSample>& samples, const MlSolution& start) {
  const auto t0 = std::chrono::steady_clock::now();
  const Shape s = pr.shape;
  std::vector<double> l = shape_parameters(s, start.L);
  Vec3 b = start.b;
  double I = start.I;
  ceres::Problem::Options popt;
  popt.loss_function_ownership = ceres::TAKE_OWNERSHIP;
  popt.disable_all_safety_checks = true;  // thousands of blocks, all built here
  ceres::Problem problem(popt);
  auto loss = [&]() -> ceres::LossFunction* {
    if (pr.loss == "cauchy") return new ceres::CauchyLoss(pr.loss_scale);
    if (pr.loss == "huber") return new ceres::HuberLoss(pr.loss_scale);
    return nullptr;
  };
  std::vector<ceres::ResidualBlockId> mag_ids;
  int n_res = 0;
  for (const FitSample& x : samples) {
    mag_ids.push_back(
        problem.AddResidualBlock(make_mag(s, x.m, 1.0 / pr.mag_sigma_lsb), loss(), l.data(), b.data()));
    ++n_res;
    if (pr.dip && x.has_down) {
      problem.AddResidualBlock(make_dip(s, x, 1.0 / pr.dip_sigma), loss(), l.data(), b.data(), &I);
      ++n_res;
    }
  }
  if (pr.shape_prior > 0.0)
    problem.AddResidualBlock(make_prior(s, pr.prior_radius * pr.prior_radius, 1.0 / pr.shape_prior), nullptr,
                             l.data());
  MlSolution out = start;
  if (pr.max_iterations > 0) {
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;  // 13 parameters, thousands of residuals
    so.max_num_iterations = pr.max_iterations;
    so.logging_type = ceres::SILENT;
    so.function_tolerance = 1e-9;
    so.parameter_tolerance = 1e-9;
    ceres::Solver::Summary summary;
    ceres::Solve(so, &problem, &summary);
    out.termination = ceres::TerminationTypeToString(summary.termination_type);
    out.converged = summary.termination_type == ceres::CONVERGENCE;
    out.iterations = int(summary.iterations.size()) - 1;
  } else {
    out.termination = "NOT_SOLVED";
    out.converged = true;
  }
  out.L = shape_matrix(s, l.data());
  out.b = b;
  out.I = pr.dip ? I : start.I;
  // The covariance: (J^T J)^-1 of the loss-weighted Jacobian at the estimate, mapped to [vec(L), b, I].
  std::vector<double*> blocks = {l.data(), b.data()};
  if (pr.dip) blocks.push_back(&I);
  ceres::Problem::EvaluateOptions eo;
  eo.parameter_blocks = blocks;
  double cost = 0.0;
  std::vector<double> residuals;
  ceres::CRSMatrix crs;
  problem.Evaluate(eo, &cost, &residuals, nullptr, &crs);
  const int n = shape_size(s), np = n + 3 + (pr.dip ? 1 : 0);
  // J^T J accumulated row by row from the sparse Jacobian (no dense copy of thousands of rows), its columns
  // then scaled to unit norm: L (about 1 / gain) and b (LSB) differ by many orders of magnitude.
  Eigen::MatrixXd JtJ = Eigen::MatrixXd::Zero(crs.num_cols, crs.num_cols);
  for (int r = 0; r < crs.num_rows; ++r)
    for (int k = crs.rows[std::size_t(r)]; k < crs.rows[std::size_t(r) + 1]; ++k)
      for (int k2 = crs.rows[std::size_t(r)]; k2 < crs.rows[std::size_t(r) + 1]; ++k2)
        JtJ(crs.cols[std::size_t(k)], crs.cols[std::size_t(k2)]) +=
            crs.values[std::size_t(k)] * crs.values[std::size_t(k2)];
  const Eigen::VectorXd scale = JtJ.diagonal().cwiseSqrt().cwiseMax(1e-300).cwiseInverse();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(scale.asDiagonal() * JtJ * scale.asDiagonal());
  const double top = eig.eigenvalues().maxCoeff();
  out.covariance = Eigen::MatrixXd::Zero(13, 13);
  out.covariance_ok = top > 0.0 && eig.eigenvalues().minCoeff() > 1e-12 * top;
  if (out.covariance_ok) {
    const Eigen::MatrixXd Cs =
        eig.eigenvectors() * eig.eigenvalues().cwiseInverse().asDiagonal() * eig.eigenvectors().transpose();
    const Eigen::MatrixXd C = scale.asDiagonal() * Cs * scale.asDiagonal();
    Eigen::MatrixXd G = Eigen::MatrixXd::Zero(13, np);
    G.block(0, 0, 9, n) = shape_jacobian(s);
    G.block(9, n, 3, 3).setIdentity();
    if (pr.dip) G(12, n + 3) = 1.0;
    out.covariance = G * C * G.transpose();
  }
  const int dof = std::max(1, n_res - np);
  out.chi2_dof = 2.0 * cost / dof;
  out.downweighted = 0;
  for (const FitSample& x : samples)
    if (std::abs(geometric_residual_lsb(out.L, out.b, x.m)) > pr.loss_scale * pr.mag_sigma_lsb)
      ++out.downweighted;
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

PoseFit fit_poses(const std::vector<PoseSegment>& segments, double acc_sigma_lsb) {
  PoseFit f;
  std::map<std::string, int> index;
  for (int p = 0; p < 6; ++p) index[kPoseNames[p]] = p;
  std::array<int, 6> placements{};
  for (const PoseSegment& g : segments) {
    const auto it = index.find(g.pose);
    if (it == index.end()) {
      f.message = fmt::format("'{}' (line {}) is not one of the six poses", g.pose, g.first_line);
      return f;
    }
    ++placements[std::size_t(it->second)];
  }
  for (int p = 0; p < 6; ++p)
    if (placements[std::size_t(p)] == 0) {
      f.message =
          fmt::format("the pose '{}' is missing (the six poses determine the accelerometer)", kPoseNames[p]);
      return f;
    }
  f.tilt_fitted = *std::min_element(placements.begin(), placements.end()) >= 2;
  // Unknowns: vec(A) row by row (9), A0 (3), and with the tilt c_p (2 per pose): the tilt seen by the case in
  // pose p is E_p c_p, E_p the two body axes across the pose's up direction, with sign + on even and - on odd
  // placements (each turned 180 deg about the vertical from the previous one).
  const int nx = 12 + (f.tilt_fitted ? 12 : 0);
  const int neq = 3 * int(segments.size());
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(neq, nx);
  Eigen::VectorXd y(neq);
  Eigen::VectorXd row_scale = Eigen::VectorXd::Ones(neq);
  for (std::size_t j = 0; j < segments.size(); ++j) {
    const PoseSegment& g = segments[j];
    const int p = index.at(g.pose);
    const Vec3 up = -(pose_attitude(g.pose).transpose() * Vec3::UnitZ());  // f_b at rest (C7)
    int k_up = 0;
    up.cwiseAbs().maxCoeff(&k_up);
    const int e1 = (k_up + 1) % 3, e2 = (k_up + 2) % 3;
    const double sign = g.placement % 2 == 0 ? 1.0 : -1.0;
    for (int i = 0; i < 3; ++i) {
      const int r = 3 * int(j) + i;
      for (int k = 0; k < 3; ++k) J(r, 3 * i + k) = g.mean_acc[k];
      J(r, 9 + i) = 1.0;
      if (f.tilt_fitted) {
        if (i == e1) J(r, 12 + 2 * p) = -sign;
        if (i == e2) J(r, 12 + 2 * p + 1) = -sign;
      }
      y[r] = up[i];
      row_scale[r] = std::sqrt(double(std::max(1, g.readings)));
    }
  }
  // Two passes: unweighted, then each equation weighted by sqrt(n) / (sigma_lsb |A_i|) (the noise of a
  // segment mean on axis i of f_b).
  Eigen::VectorXd x = J.colPivHouseholderQr().solve(y);
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(J);
  if (qr.rank() < nx) {
    f.message = "the pose means do not determine the accelerometer (rank deficient)";
    return f;
  }
  Eigen::VectorXd w = row_scale;
  for (int r = 0; r < neq; ++r) {
    const int i = r % 3;
    const double gain = Eigen::Vector3d(x[3 * i], x[3 * i + 1], x[3 * i + 2]).norm();
    w[r] /= std::max(1e-300, (acc_sigma_lsb > 0.0 ? acc_sigma_lsb : 1.0) * gain);
  }
  const Eigen::MatrixXd Jw = w.asDiagonal() * J;
  x = Jw.colPivHouseholderQr().solve(w.asDiagonal() * y);
  const Eigen::VectorXd res = J * x - y;
  f.residual_rms_g = std::sqrt(res.squaredNorm() / neq);
  Eigen::MatrixXd C = (Jw.transpose() * Jw).inverse();
  if (!(acc_sigma_lsb > 0.0)) {
    // No noise figure: the weighted residuals' own variance, when there are degrees of freedom.
    const double wr = (w.asDiagonal() * res).squaredNorm();
    C *= neq > nx ? wr / (neq - nx) : 0.0;
  }
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k) f.A(i, k) = x[3 * i + k];
  f.A0 = x.segment<3>(9);
  f.covariance = C.topLeftCorner<12, 12>();
  if (f.tilt_fitted) {
    double sq = 0.0;
    for (int p = 0; p < 6; ++p) sq += x.segment<2>(12 + 2 * p).squaredNorm() / 6.0;
    f.tilt_deg = rad2deg(std::asin(std::min(1.0, std::sqrt(sq))));
  }
  f.ok = f.A.determinant() != 0.0 && f.A.allFinite();
  if (!f.ok) f.message = "the pose means give a singular accelerometer matrix";
  return f;
}

namespace {
struct StaticCost {
  Vec3 a;
  template <typename T>
  bool operator()(const T* s, const T* a0, T* r) const {
    using std::sqrt;
    const Vector3T<T> f(s[0] * T(a.x()) + a0[0], s[1] * T(a.y()) + a0[1], s[2] * T(a.z()) + a0[2]);
    r[0] = sqrt(f.squaredNorm()) - T(1);
    return true;
  }
};
}  // namespace

StaticFit fit_static(const std::vector<Vec3>& acc_raw) {
  StaticFit f;
  if (acc_raw.size() < 12) {
    f.message =
        fmt::format("{} readings at rest: 12 or more are needed for the accelerometer's offset and scale",
                    acc_raw.size());
    return f;
  }
  std::vector<double> norms;
  for (const Vec3& a : acc_raw) norms.push_back(a.norm());
  std::nth_element(norms.begin(), norms.begin() + long(norms.size() / 2), norms.end());
  const double g_lsb = norms[norms.size() / 2];
  if (!(g_lsb > 0.0)) {
    f.message = "the accelerometer reads zero";
    return f;
  }
  double s[3] = {1.0 / g_lsb, 1.0 / g_lsb, 1.0 / g_lsb}, a0[3] = {0, 0, 0};
  ceres::Problem problem;
  for (const Vec3& a : acc_raw)
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<StaticCost, 1, 3, 3>(new StaticCost{a}), nullptr,
                             s, a0);
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_QR;
  so.logging_type = ceres::SILENT;
  so.max_num_iterations = 50;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  ceres::CRSMatrix crs;
  double cost = 0.0;
  problem.Evaluate(ceres::Problem::EvaluateOptions(), &cost, nullptr, nullptr, &crs);
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(crs.num_rows, 6);
  for (int r = 0; r < crs.num_rows; ++r)
    for (int k = crs.rows[std::size_t(r)]; k < crs.rows[std::size_t(r) + 1]; ++k)
      J(r, crs.cols[std::size_t(k)]) = crs.values[std::size_t(k)];
  const Eigen::MatrixXd H = J.transpose() * J;
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(H);
  if (!(eig.eigenvalues().minCoeff() > 1e-9 * eig.eigenvalues().maxCoeff())) {
    f.message = "the readings at rest do not turn each accelerometer axis both up and down";
    return f;
  }
  const int n = int(acc_raw.size());
  f.residual_std_g = std::sqrt(2.0 * cost / std::max(1, n - 6));
  const Eigen::MatrixXd C = H.inverse() * f.residual_std_g * f.residual_std_g;
  f.A = Vec3(s[0], s[1], s[2]).asDiagonal();
  f.A0 = Vec3(a0[0], a0[1], a0[2]);
  const int ia[3] = {0, 4, 8};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      f.covariance(ia[i], ia[j]) = C(i, j);
      f.covariance(9 + i, 9 + j) = C(3 + i, 3 + j);
      f.covariance(ia[i], 9 + j) = f.covariance(9 + j, ia[i]) = C(i, 3 + j);
    }
  f.ok = summary.termination_type == ceres::CONVERGENCE;
  if (!f.ok) f.message = "the accelerometer's offset and scale fit did not converge";
  return f;
}

}  // namespace compasscal::handheld_detail
