#include "joint_internal.hpp"

#include <Eigen/SVD>

#include <algorithm>
#include <cmath>

namespace compasscal::detail {

ceres::Solver::Options joint_solver_options(int max_iterations, const SolverTolerances& tolerances) {
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = max_iterations;
  so.function_tolerance = tolerances.function;
  so.gradient_tolerance = tolerances.gradient;
  so.parameter_tolerance = tolerances.parameter;
  so.num_threads = 1;
  so.logging_type = ceres::SILENT;
  return so;
}

Eigen::MatrixXd dense(const ceres::CRSMatrix& m) {
  Eigen::MatrixXd d = Eigen::MatrixXd::Zero(m.num_rows, m.num_cols);
  for (int r = 0; r < m.num_rows; ++r)
    for (int i = m.rows[std::size_t(r)]; i < m.rows[std::size_t(r) + 1]; ++i)
      d(r, m.cols[std::size_t(i)]) = m.values[std::size_t(i)];
  return d;
}

double robust_scale(std::vector<double> v) {
  if (v.empty()) return 0.0;
  for (double& x : v) x = std::abs(x);
  const auto mid = v.begin() + std::ptrdiff_t(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return 1.4826 * *mid;
}

/// Smallest / largest singular value of the columns `cols` of J, each scaled to unit norm.
double identifiability(const Eigen::MatrixXd& J, const std::vector<int>& cols) {
  Eigen::MatrixXd S(J.rows(), Eigen::Index(cols.size()));
  for (std::size_t c = 0; c < cols.size(); ++c) {
    const double n = J.col(cols[c]).norm();
    S.col(Eigen::Index(c)) = n > 0 ? Eigen::VectorXd(J.col(cols[c]) / n) : Eigen::VectorXd(J.col(cols[c]));
  }
  // The singular values of S are those of R in S = Q R: a Householder QR, then the SVD of the small R.
  if (S.rows() < S.cols()) return 0.0;
  const Eigen::HouseholderQR<Eigen::MatrixXd> qr(S);
  const Eigen::MatrixXd R = qr.matrixQR().topRows(S.cols()).triangularView<Eigen::Upper>();
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(R);
  const auto& s = svd.singularValues();
  return s.size() == 0 || s[0] <= 0 ? 0.0 : s[s.size() - 1] / s[0];
}

std::vector<int> least_determined_columns(const Eigen::MatrixXd& J, const std::vector<int>& cols) {
  Eigen::MatrixXd S(J.rows(), Eigen::Index(cols.size()));
  for (std::size_t c = 0; c < cols.size(); ++c) {
    const double n = J.col(cols[c]).norm();
    S.col(Eigen::Index(c)) = n > 0 ? Eigen::VectorXd(J.col(cols[c]) / n) : Eigen::VectorXd(J.col(cols[c]));
  }
  if (S.cols() == 0) return {};
  // The right singular vectors of S are those of R in S = Q R.
  Eigen::MatrixXd R = Eigen::MatrixXd::Zero(S.cols(), S.cols());
  if (S.rows() >= S.cols()) {
    const Eigen::HouseholderQR<Eigen::MatrixXd> qr(S);
    R = qr.matrixQR().topRows(S.cols()).triangularView<Eigen::Upper>();
  } else {
    R.topRows(S.rows()) = S;
  }
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(R, Eigen::ComputeFullV);
  const Eigen::VectorXd v = svd.matrixV().col(S.cols() - 1).cwiseAbs();
  std::vector<int> out;
  for (Eigen::Index c = 0; c < v.size(); ++c)
    if (v[c] >= v.maxCoeff() / 3.0) out.push_back(cols[std::size_t(c)]);
  std::sort(out.begin(), out.end(), [&](int a, int b) {
    const auto ia = std::find(cols.begin(), cols.end(), a) - cols.begin();
    const auto ib = std::find(cols.begin(), cols.end(), b) - cols.begin();
    return v[ia] > v[ib];
  });
  return out;
}

void split_rank_one(const Eigen::Matrix<double, 9, 3>& Y, Mat3* T, Vec3* H) {
  const Eigen::JacobiSVD<Eigen::Matrix<double, 9, 3>> svd(Y, Eigen::ComputeFullU | Eigen::ComputeFullV);
  *H = svd.matrixV().col(0);
  const Eigen::Matrix<double, 9, 1> tau = svd.singularValues()[0] * svd.matrixU().col(0);
  for (int i = 0; i < 3; ++i) T->row(i) = tau.segment<3>(3 * i).transpose();
  if (T->determinant() < 0.0) *T = -*T, *H = -*H;
}

}  // namespace compasscal::detail
