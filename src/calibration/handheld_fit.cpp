#include "handheld_fit.hpp"
#include "handheld_normal_equations.hpp"
#include "handheld_residual.hpp"

#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <fmt/format.h>

#include <Eigen/Dense>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <limits>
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

template <Shape S>
struct MagCost {
  Vec3 m;
  double inv_sigma;
  template <typename T>
  bool operator()(const T* l, const T* b, T* r) const {
    MlRow<T> row;
    ml_row<T, T, double>(shape_matrix_t<S>(l), b, T(0.0), m.data(), nullptr, false, false, &row);
    r[0] = row.e * T(inv_sigma);
    return true;
  }
};

template <Shape S>
struct DipCost {
  Vec3 m, down;
  double inv_sigma;
  template <typename T>
  bool operator()(const T* l, const T* b, const T* I, T* r) const {
    using std::sin;
    const T dn[3] = {T(down.x()), T(down.y()), T(down.z())};
    MlRow<T> row;
    ml_row<T, T, double>(shape_matrix_t<S>(l), b, sin(I[0]), m.data(), dn, true, false, &row);
    r[0] = row.r * T(inv_sigma);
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

/// The rows of HH4-HH5 (every reading's geometric residual, and at rest its dip residual) at (l, b, I), each
/// divided by its sigma and weighted (HH11), kRowBatch readings at a time (HH10c).
void ml_rows(const MlProblem& pr, const std::vector<FitSample>& samples, const RobustLoss& loss,
             const double* l, const double* b, double I, NormalSums<13>* sums, bool with_jacobian,
             bool need_cost) {
  static_assert(NormalSums<13>::kBatch == kRowBatch);
  const double wm = 1.0 / pr.mag_sigma_lsb, wd = 1.0 / pr.dip_sigma, cos_i = std::cos(I);
  const bool dip = pr.dip;
  Eigen::Matrix<double, Eigen::Dynamic, 13, 0, 2 * kRowBatch, 13> J;
  Eigen::Array<double, Eigen::Dynamic, 1, 0, 2 * kRowBatch, 1> r, w;
  auto add = [&](const RowBatch& x, const MlRow<RowArray>& row) {
    const int nb = x.size, rows = dip ? 2 * nb : nb;
    r.resize(rows);
    w.resize(rows);
    r.head(nb) = row.e;
    w.head(nb) = wm * x.mag_weight;
    if (dip) {
      r.tail(nb) = row.r;
      w.tail(nb) = wd * x.has_down;
    }
    if (!with_jacobian) {
      for (Eigen::Index k = 0; k < rows; ++k) sums->add_cost(r[k] * w[k], loss);
      return;
    }
    J.resize(rows, 13);
    for (int c = 0; c < 9; ++c) J.col(c).head(nb) = row.de_dL[c].matrix();
    for (int c = 0; c < 3; ++c) J.col(9 + c).head(nb) = row.de_db[c].matrix();
    J.col(12).head(nb).setZero();
    if (dip) {
      for (int c = 0; c < 9; ++c) J.col(c).tail(nb) = row.dr_dL[c].matrix();
      for (int c = 0; c < 3; ++c) J.col(9 + c).tail(nb) = row.dr_db[c].matrix();
      J.col(12).tail(nb).setConstant(-cos_i);
    }
    sums->add_rows(J, r, w, loss, need_cost);
  };
  for_each_row_batch(shape_matrix_t(pr.shape, l), Vec3(b[0], b[1], b[2]), I, samples, dip, with_jacobian,
                     add);
}

}  // namespace

Eigen::Matrix<double, 13, Eigen::Dynamic> ml_parameter_map(const MlProblem& pr) {
  const int n = shape_size(pr.shape), np = n + 3 + (pr.dip ? 1 : 0);
  Eigen::Matrix<double, 13, Eigen::Dynamic> P = Eigen::MatrixXd::Zero(13, np);
  P.block(0, 0, 9, n) = shape_jacobian(pr.shape);
  P.block(9, n, 3, 3).setIdentity();
  if (pr.dip) P(12, n + 3) = 1.0;
  return P;
}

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

void ml_residuals(const Mat3& L, const Vec3& b, double I, const std::vector<FitSample>& samples,
                  std::vector<double>* geometric, std::vector<double>* dip) {
  geometric->clear();
  geometric->reserve(samples.size());
  if (dip) dip->clear();
  for_each_row_batch(L, b, I, samples, dip != nullptr, false,
                     [&](const RowBatch& x, const MlRow<RowArray>& row) {
                       for (int i = 0; i < x.size; ++i) {
                         geometric->push_back(row.e[i]);
                         if (dip && x.has_down[i] > 0.0) dip->push_back(row.r[i]);
                       }
                     });
}

RobustScale robust_scale(double r, const double rho[3]) {
  return corrector(r, rho);
}

namespace {

/// J^T J of the loss-weighted Jacobian at the estimate (l, b, I) over the parameters of `blocks`, and the
/// cost there (`cost_out`): from the problem's per-sample blocks, else from the analytic rows with the
/// prior's.
Eigen::MatrixXd normal_matrix(const MlProblem& pr, const std::vector<FitSample>& samples,
                              const RobustLoss& loss, ceres::Problem* problem,
                              const std::vector<double*>& blocks, ceres::CostFunction* prior, const double* l,
                              const Vec3& b, double I, double* cost_out) {
  Eigen::MatrixXd JtJ;
  double& cost = *cost_out;
  const int n = shape_size(pr.shape);
  if (pr.per_sample_blocks) {
    ceres::Problem::EvaluateOptions eo;
    eo.parameter_blocks = blocks;
    std::vector<double> residuals;
    ceres::CRSMatrix crs;
    problem->Evaluate(eo, &cost, &residuals, nullptr, &crs);
    // J^T J accumulated row by row from the sparse Jacobian (no dense copy of thousands of rows).
    JtJ = Eigen::MatrixXd::Zero(crs.num_cols, crs.num_cols);
    for (int r = 0; r < crs.num_rows; ++r)
      for (int k = crs.rows[std::size_t(r)]; k < crs.rows[std::size_t(r) + 1]; ++k)
        for (int k2 = crs.rows[std::size_t(r)]; k2 < crs.rows[std::size_t(r) + 1]; ++k2)
          JtJ(crs.cols[std::size_t(k)], crs.cols[std::size_t(k2)]) +=
              crs.values[std::size_t(k)] * crs.values[std::size_t(k2)];
  } else {
    // The same sums from the analytic rows, and the prior's rows (automatic differentiation) added.
    NormalSums<13> sums;
    ml_rows(pr, samples, loss, l, b.data(), I, &sums, true, true);
    const Eigen::Matrix<double, 13, Eigen::Dynamic> P = ml_parameter_map(pr);
    JtJ = P.transpose() * sums.H() * P;
    cost = 0.5 * sums.rho();
    if (prior) {
      double res[6], jac[6 * 9];
      double* jacs[1] = {jac};
      const double* params[1] = {l};
      prior->Evaluate(params, res, jacs);
      const Eigen::Map<const Eigen::Matrix<double, 6, Eigen::Dynamic, Eigen::RowMajor>> Jp(jac, 6, n);
      JtJ.topLeftCorner(n, n) += Jp.transpose() * Jp;
      cost += 0.5 * Eigen::Map<const Eigen::Matrix<double, 6, 1>>(res).squaredNorm();
    }
  }
  return JtJ;
}

}  // namespace

MlSolution solve_ml(const MlProblem& pr, const std::vector<FitSample>& samples, const MlSolution& start) {
  const auto t0 = std::chrono::steady_clock::now();
  const Shape s = pr.shape;
  std::vector<double> l = shape_parameters(s, start.L);
  Vec3 b = start.b;
  double I = start.I;
  const RobustLoss loss = RobustLoss::named(pr.loss, pr.loss_scale);
  ceres::Problem::Options popt;
  popt.loss_function_ownership = ceres::TAKE_OWNERSHIP;
  popt.disable_all_safety_checks = true;  // thousands of blocks, all built here
  ceres::Problem problem(popt);
  std::vector<double*> blocks = {l.data(), b.data()};
  if (pr.dip) blocks.push_back(&I);
  int n_res = 0;
  for (const FitSample& x : samples) n_res += (x.mag_weight > 0.0 ? 1 : 0) + (pr.dip && x.has_down ? 1 : 0);
  const int n = shape_size(s), np = n + 3 + (pr.dip ? 1 : 0);
  if (pr.per_sample_blocks) {
    for (const FitSample& x : samples) {
      if (x.mag_weight > 0.0)
        problem.AddResidualBlock(make_mag(s, x.m, x.mag_weight / pr.mag_sigma_lsb),
                                 make_ceres_loss(pr.loss, pr.loss_scale), l.data(), b.data());
      if (pr.dip && x.has_down)
        problem.AddResidualBlock(make_dip(s, x, 1.0 / pr.dip_sigma), make_ceres_loss(pr.loss, pr.loss_scale),
                                 l.data(), b.data(), &I);
    }
  } else {
    std::vector<int> sizes = {n, 3};
    if (pr.dip) sizes.push_back(1);
    problem.AddResidualBlock(
        new NormalEquationsCost<13>(
            sizes, ml_parameter_map(pr),
            [&pr, &samples, &loss](const double* const* p, NormalSums<13>* sums, bool jac, bool need_cost) {
              ml_rows(pr, samples, loss, p[0], p[1], pr.dip ? p[2][0] : 0.0, sums, jac, need_cost);
            }),
        nullptr, blocks);
  }
  ceres::CostFunction* prior =
      pr.shape_prior > 0.0 ? make_prior(s, pr.prior_radius * pr.prior_radius, 1.0 / pr.shape_prior) : nullptr;
  if (prior) problem.AddResidualBlock(prior, nullptr, l.data());
  MlSolution out = start;
  if (pr.max_iterations > 0) {
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
    so.max_num_iterations = pr.max_iterations;
    so.logging_type = ceres::SILENT;
    so.function_tolerance = pr.cost_tolerance / (0.5 * std::max(1, n_res));
    so.parameter_tolerance = 1e-9;
    ceres::Solver::Summary summary;
    ceres::Solve(so, &problem, &summary);
    out.termination = ceres::TerminationTypeToString(summary.termination_type);
    out.converged = summary.termination_type == ceres::CONVERGENCE;
    out.iterations = int(summary.iterations.size()) - 1;
    out.initial_cost = summary.initial_cost;
  } else {
    out.termination = "NOT_SOLVED";
    out.converged = true;
  }
  out.L = shape_matrix(s, l.data());
  out.b = b;
  out.I = pr.dip ? I : start.I;
  if (!pr.covariance) {
    out.covariance = Eigen::MatrixXd::Zero(13, 13);
    out.covariance_ok = false;
    out.chi2_dof = 0.0;
    out.downweighted = 0;
    out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return out;
  }
  // The covariance: (J^T J)^-1 of the loss-weighted Jacobian at the estimate, mapped to [vec(L), b, I].
  double cost = 0.0;
  const Eigen::MatrixXd JtJ =
      normal_matrix(pr, samples, loss, &problem, blocks, prior, l.data(), b, I, &cost);
  // Its columns scaled to unit norm: L (about 1 / gain) and b (LSB) differ by many orders of magnitude.
  const Eigen::VectorXd scale = JtJ.diagonal().cwiseSqrt().cwiseMax(1e-300).cwiseInverse();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(scale.asDiagonal() * JtJ * scale.asDiagonal());
  const double top = eig.eigenvalues().maxCoeff();
  out.covariance = Eigen::MatrixXd::Zero(13, 13);
  out.covariance_ok = top > 0.0 && eig.eigenvalues().minCoeff() > 1e-12 * top;
  if (out.covariance_ok) {
    const Eigen::MatrixXd Cs =
        eig.eigenvectors() * eig.eigenvalues().cwiseInverse().asDiagonal() * eig.eigenvectors().transpose();
    const Eigen::MatrixXd C = scale.asDiagonal() * Cs * scale.asDiagonal();
    const Eigen::MatrixXd G = ml_parameter_map(pr);
    out.covariance = G * C * G.transpose();
  }
  const int dof = std::max(1, n_res - np);
  out.chi2_dof = 2.0 * cost / dof;
  out.downweighted = 0;
  std::vector<double> geometric;
  ml_residuals(out.L, out.b, out.I, samples, &geometric, nullptr);
  for (std::size_t k = 0; k < geometric.size(); ++k)
    if (samples[k].mag_weight > 0.0 && std::abs(geometric[k]) > pr.loss_scale * pr.mag_sigma_lsb)
      ++out.downweighted;
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

namespace {

/// HH5's fixed-shape rows: r_k = (U(a) w_k) . down_k - sin I over [a (angle-axis, 3), I], with
/// d(U w)/da = -[U w]x J_l(a) (J_l the left Jacobian of SO(3)), so dr/da = J_l(a)^T (U w x down).
struct RotationDipCost {
  Vec3 w, down;
  template <typename T>
  bool operator()(const T* r, const T* I, T* res) const {
    using std::sin;
    const T wt[3] = {T(w.x()), T(w.y()), T(w.z())};
    T uw[3];
    ceres::AngleAxisRotatePoint(r, wt, uw);
    res[0] = uw[0] * T(down.x()) + uw[1] * T(down.y()) + uw[2] * T(down.z()) - sin(I[0]);
    return true;
  }
};

}  // namespace

Mat3 so3_left_jacobian(const Vec3& a) {
  const double t = a.norm();
  Mat3 X;
  X << 0, -a.z(), a.y(), a.z(), 0, -a.x(), -a.y(), a.x(), 0;
  // (1 - cos t) / t^2 and (t - sin t) / t^3, by their series below 1e-4 rad
  const double c1 = t < 1e-4 ? 0.5 - t * t / 24.0 : (1.0 - std::cos(t)) / (t * t);
  const double c2 = t < 1e-4 ? 1.0 / 6.0 - t * t / 120.0 : (t - std::sin(t)) / (t * t * t);
  return Mat3::Identity() + c1 * X + c2 * X * X;
}

Mat3 align_rotation(const std::vector<FitSample>& samples, const Mat3& L, const Vec3& b, double* I,
                    bool per_sample_blocks, std::size_t max_rows) {
  double a[3] = {0, 0, 0};
  // (w_k, down_k), of at most max_rows readings at rest evenly spaced through the log (0: all).
  std::size_t at_rest = 0;
  for (const FitSample& x : samples) at_rest += x.has_down;
  const std::size_t stride =
      max_rows == 0 ? 1 : std::max<std::size_t>(1, (at_rest + max_rows - 1) / max_rows);
  std::vector<std::pair<Vec3, Vec3>> rows;
  std::size_t k = 0;
  for (const FitSample& x : samples)
    if (x.has_down && k++ % stride == 0) rows.emplace_back((L * (x.m - b)).normalized(), x.down);
  ceres::Problem problem;
  if (per_sample_blocks) {
    for (const auto& [w, down] : rows)
      problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<RotationDipCost, 1, 3, 1>(new RotationDipCost{w, down}),
          make_ceres_loss(Loss::kCauchy, 0.01), a, I);
  } else {
    const RobustLoss loss = RobustLoss::named(Loss::kCauchy, 0.01);
    Eigen::Matrix<double, 4, Eigen::Dynamic> P = Eigen::Matrix4d::Identity();
    problem.AddResidualBlock(
        new NormalEquationsCost<4>(
            {3, 1}, P,
            [&rows, loss](const double* const* p, NormalSums<4>* sums, bool jac, bool need_cost) {
              const Vec3 av(p[0][0], p[0][1], p[0][2]);
              Mat3 U;
              ceres::AngleAxisToRotationMatrix(p[0], ceres::ColumnMajorAdapter3x3(U.data()));
              const double sin_i = std::sin(p[1][0]), cos_i = std::cos(p[1][0]);
              const Mat3 JlT = so3_left_jacobian(av).transpose();
              Eigen::Vector4d j;
              j[3] = -cos_i;
              for (const auto& [w, down] : rows) {
                const Vec3 uw = U * w;
                const double r = uw.dot(down) - sin_i;
                if (!jac) {
                  sums->add_cost(r, loss);
                  continue;
                }
                j.head<3>() = JlT * uw.cross(down);
                sums->add(r, j, 1.0, loss, need_cost);
              }
            },
            false),
        nullptr, a, I);
  }
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
  so.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  Mat3 U;
  ceres::AngleAxisToRotationMatrix(a, ceres::ColumnMajorAdapter3x3(U.data()));
  return U;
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
