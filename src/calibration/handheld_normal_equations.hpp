#pragma once
// The hand-held fit's normal equations (docs/method-handheld.md HH10): Ceres's Corrector on scalar rows (the
// losses are loss_function.hpp's), the normal equations of many such rows (NormalSums), and the one Ceres
// residual block that stands for all of them (NormalEquationsCost). Internal to handheld_fit.cpp.

#include "handheld_fit.hpp"

#include <ceres/ceres.h>

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <utility>
#include <vector>

namespace compasscal::handheld_detail {

inline RobustScale corrector(double r, const double rho[3]) {
  const double s = r * r;
  const double sqrt_rho1 = std::sqrt(rho[1]);
  // Ceres's Corrector: the plain scaling by sqrt(rho') where rho'' <= 0 (which includes every case of
  // rho' + 2 rho'' s <= 0) or s = 0; else residual sqrt(rho') / (1 - alpha) r and Jacobian
  // sqrt(rho') (J - alpha / s r r^T J), which for one residual is sqrt(rho') (1 - alpha) J, with
  // alpha = 1 - sqrt(1 + 2 s rho'' / rho').
  if (s == 0.0 || rho[2] <= 0.0) return {sqrt_rho1, sqrt_rho1, rho[0]};
  const double alpha = 1.0 - std::sqrt(1.0 + 2.0 * s * rho[2] / rho[1]);
  return {sqrt_rho1 / (1.0 - alpha), sqrt_rho1 * (1.0 - alpha), rho[0]};
}

/// HH10: the normal equations of many scalar rows (a residual and its Jacobian over K columns), each
/// robustified as Ceres's Corrector does; the rows are gathered in batches for one rank update each.
template <int K>
class NormalSums {
 public:
  void reset() {
    H_.setZero();
    g_.setZero();
    rho_ = 0.0;
    product_ = 1.0;
    fill_ = 0;
  }
  /// HH10b: with newton, in add_rows (add() is the Corrector's alone), a row's weight in H is the loss's own
  /// curvature along it, kappa = d^2/dr^2 (rho(r^2) / 2) = rho' + 2 s rho'', where that is at least
  /// kNewtonMin rho' (inside the loss's knee), and rho' (the Corrector's, an upper bound of the loss) beyond;
  /// g is the same (sum rho' r j). Newton's model near the optimum, the Corrector's safe one for the rows
  /// beyond the knee far from it. Used by the minimisation only: the covariance keeps the Corrector's H.
  static constexpr double kNewtonMin = 0.01;
  void set_newton(bool newton) { newton_ = newton; }
  /// The row (w r, w j) robustified; its cost is summed when need_cost.
  void add(double r, const Eigen::Matrix<double, K, 1>& j, double w, const RobustLoss& loss, bool need_cost) {
    r *= w;
    double rho[3];
    loss.evaluate(r * r, rho, false);
    if (need_cost) add_rho(r * r, loss, rho);
    const RobustScale c = corrector(r, rho);
    B_.col(fill_) = (w * c.jacobian_scale) * j;
    R_[fill_] = c.residual_scale * r;
    if (++fill_ == kBatch) flush();
  }
  void add_cost(double r, const RobustLoss& loss) {
    double rho[3];
    loss.evaluate(r * r, rho, false);
    add_rho(r * r, loss, rho);
  }
  /// HH10c: rows at once: row i is (w_i r_i, w_i J.row(i)), robustified as add() does (a row of weight 0
  /// adds nothing). For the losses of RobustLoss (rho'' <= 0 everywhere) the Corrector is the plain scaling
  /// by sqrt(rho'), so the loss is evaluated over the rows in Eigen's packets.
  template <typename Rows, typename Vector>
  void add_rows(const Eigen::MatrixBase<Rows>& J, const Eigen::ArrayBase<Vector>& r_in,
                const Eigen::ArrayBase<Vector>& w, const RobustLoss& loss, bool need_cost) {
    flush();
    using Array = Eigen::Array<double, Eigen::Dynamic, 1, 0, 2 * kBatch, 1>;
    const Array r = w * r_in, s = r.square();
    Array rho1, rho2;
    if (loss.kind == RobustLoss::Kind::kCauchy) {
      const Array inv = (1.0 + s * loss.inv_a2).inverse();
      rho1 = inv.max(std::numeric_limits<double>::min());
      rho2 = -loss.inv_a2 * inv.square();
    } else if (loss.kind == RobustLoss::Kind::kHuber) {
      const double a2 = loss.a * loss.a;
      const Array root_s = s.sqrt();
      const auto out = s > a2;
      rho1 = out.select((loss.a / root_s).max(std::numeric_limits<double>::min()), 1.0);
      rho2 = out.select(-rho1 / (2.0 * s), 0.0);
    } else {
      rho1 = Array::Ones(r.size());
      rho2 = Array::Zero(r.size());
    }
    if (need_cost)
      for (Eigen::Index i = 0; i < r.size(); ++i) {
        double rho[3] = {0.0, rho1[i], rho2[i]};
        if (loss.kind == RobustLoss::Kind::kHuber)
          rho[0] = s[i] > loss.a * loss.a ? 2.0 * loss.a * std::sqrt(s[i]) - loss.a * loss.a : s[i];
        else if (loss.kind == RobustLoss::Kind::kNone)
          rho[0] = s[i];
        add_rho(s[i], loss, rho);  // (Cauchy's from s alone)
      }
    Array jac_scale, res_scale;
    if (newton_) {
      const Array kappa = rho1 + 2.0 * s * rho2;
      const Array root = (kappa >= kNewtonMin * rho1).select(kappa, rho1).sqrt();
      jac_scale = w * root;
      res_scale = rho1 / root;
    } else {
      jac_scale = w * rho1.sqrt();
      res_scale = rho1.sqrt();
    }
    const Eigen::Matrix<double, Eigen::Dynamic, K, 0, 2 * kBatch, K> B =
        jac_scale.matrix().asDiagonal() * J.derived();
    H_.template selfadjointView<Eigen::Lower>().rankUpdate(B.transpose());
    g_.noalias() += B.transpose() * (res_scale * r).matrix();
  }
  static constexpr int kBatch = 128;
  /// sum rho(r_k^2) (twice the cost)
  double rho() const { return rho_ + cauchy_a2_ * std::log(product_); }
  /// sum J_k^T J_k and sum J_k^T r_k of the robustified rows
  Eigen::Matrix<double, K, K> H() {
    flush();
    return H_.template selfadjointView<Eigen::Lower>();
  }
  Eigen::Matrix<double, K, 1> g() {
    flush();
    return g_;
  }

 private:
  void flush() {
    if (fill_ == 0) return;
    H_.template selfadjointView<Eigen::Lower>().rankUpdate(B_.leftCols(fill_));
    g_.noalias() += B_.leftCols(fill_) * R_.head(fill_);
    fill_ = 0;
  }
  Eigen::Matrix<double, K, K> H_ = Eigen::Matrix<double, K, K>::Zero();
  Eigen::Matrix<double, K, 1> g_ = Eigen::Matrix<double, K, 1>::Zero();
  Eigen::Matrix<double, K, kBatch> B_;
  Eigen::Matrix<double, kBatch, 1> R_;
  /// rho(s) summed; Cauchy's a^2 log(1 + s / a^2) as a^2 log of the product of the (1 + s / a^2), folded
  /// into rho_ before it could overflow: one logarithm per many rows instead of one per row.
  void add_rho(double s, const RobustLoss& loss, const double rho[3]) {
    if (loss.kind != RobustLoss::Kind::kCauchy) {
      rho_ += rho[0];
      return;
    }
    cauchy_a2_ = loss.a * loss.a;
    const double factor = 1.0 + s * (1.0 / cauchy_a2_);  // as Ceres's CauchyLoss
    if (factor > 1e100) {
      rho_ += cauchy_a2_ * std::log(factor);
      return;
    }
    product_ *= factor;
    if (product_ > 1e200) rho_ += cauchy_a2_ * std::log(product_), product_ = 1.0;
  }
  double rho_ = 0.0;
  double product_ = 1.0;
  double cauchy_a2_ = 0.0;
  int fill_ = 0;
  bool newton_ = false;
};

/// HH10: one Ceres residual block that stands for all the rows of a problem through their normal equations.
/// With H = sum J_k^T J_k = M^T M (M square) and g = sum J_k^T r_k = M^T y, the block returns the residuals
/// [y, c] with the Jacobian [M, 0] and c^2 = sum rho_k - |y|^2: Ceres's cost (0.5 sum rho_k), gradient
/// (M^T y = g), Gauss-Newton matrix (M^T M = H), Jacobi scaling (the column norms of M, sqrt(diag H)) and
/// model decrease are those of the problem of one block per row, so its trust-region steps are too. A
/// cost-only evaluation (no Jacobian asked) returns [0, ..., 0, sqrt(sum rho_k)].
template <int K>
class NormalEquationsCost : public ceres::CostFunction {
 public:
  /// rows(parameters, sums, with_jacobian, need_cost) adds every row (or, without the Jacobian, its cost
  /// alone); P maps the parameter blocks' values (in order) to the rows' K columns. A Jacobian asked at the
  /// point of the last cost-only evaluation (Ceres's trust region does that after accepting a step) reuses
  /// its cost.
  using Rows = std::function<void(const double* const*, NormalSums<K>*, bool, bool)>;
  NormalEquationsCost(const std::vector<int>& block_sizes, Eigen::Matrix<double, K, Eigen::Dynamic> P,
                      Rows rows, bool newton = true)
      : P_(std::move(P)), rows_(std::move(rows)), newton_(newton) {
    sums_.set_newton(newton);
    for (int s : block_sizes) mutable_parameter_block_sizes()->push_back(s);
    set_num_residuals(int(P_.cols()) + 1);
  }
  bool Evaluate(const double* const* parameters, double* residuals, double** jacobians) const override {
    const int np = int(P_.cols());
    x_.clear();
    for (std::size_t k = 0; k < parameter_block_sizes().size(); ++k)
      x_.insert(x_.end(), parameters[k], parameters[k] + parameter_block_sizes()[k]);
    const bool known = jacobians != nullptr && cost_known_ && x_ == cost_x_;
    sums_.reset();
    rows_(parameters, &sums_, jacobians != nullptr, !known);
    const double rho = known ? cost_rho_ : sums_.rho();
    if (!std::isfinite(rho)) return false;
    if (jacobians == nullptr) {
      cost_x_ = x_, cost_rho_ = rho, cost_known_ = true;
      for (int i = 0; i < np; ++i) residuals[i] = 0.0;
      residuals[np] = std::sqrt(rho);
      return true;
    }
    Eigen::MatrixXd M;
    Eigen::VectorXd y;
    factor(&M, &y);
    if (newton_ && y.squaredNorm() > rho) {
      // HH10b: Newton's H is too small here for Ceres's Gauss-Newton model, whose least value is
      // 0.5 (sum rho - g^T H^-1 g): the Corrector's rows instead, for which g^T H^-1 g <= sum rho (below).
      sums_.set_newton(false);
      sums_.reset();
      rows_(parameters, &sums_, true, false);
      sums_.set_newton(true);
      factor(&M, &y);
    }
    for (int i = 0; i < np; ++i) residuals[i] = y[i];
    // With the Corrector's rows sum r_k'^2 <= sum rho_k for the losses offered (rho'' <= 0: r'^2 = rho' s <=
    // rho(s) for concave rho with rho(0) = 0), and |y|^2 <= sum r_k'^2 (a projection); Newton's rows are
    // used only where |y|^2 <= sum rho_k too.
    residuals[np] = std::sqrt(std::max(0.0, rho - y.squaredNorm()));
    int col = 0;
    for (std::size_t k = 0; k < parameter_block_sizes().size(); ++k) {
      const int bs = parameter_block_sizes()[k];
      if (jacobians[k] != nullptr) {
        for (int i = 0; i < np; ++i)
          for (int c = 0; c < bs; ++c) jacobians[k][i * bs + c] = M(i, col + c);
        for (int c = 0; c < bs; ++c) jacobians[k][np * bs + c] = 0.0;
      }
      col += bs;
    }
    return true;
  }

 private:
  /// M and y from the sums: the Cholesky factor of H with its columns scaled to unit diagonal (L and b differ
  /// by many orders of magnitude), or its eigen-decomposition where H is singular.
  void factor(Eigen::MatrixXd* M, Eigen::VectorXd* y) const {
    const int np = int(P_.cols());
    const Eigen::MatrixXd H = P_.transpose() * sums_.H() * P_;
    const Eigen::VectorXd g = P_.transpose() * sums_.g();
    const Eigen::VectorXd D = H.diagonal().cwiseSqrt().cwiseMax(1e-300).cwiseInverse();
    const Eigen::MatrixXd Hs = D.asDiagonal() * H * D.asDiagonal();
    const Eigen::LLT<Eigen::MatrixXd> llt(Hs);
    if (llt.info() == Eigen::Success) {
      *M = Eigen::MatrixXd(llt.matrixU()) * D.cwiseInverse().asDiagonal();
      *y = llt.matrixL().solve(D.asDiagonal() * g);
      return;
    }
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(Hs);
    const double top = std::max(0.0, eig.eigenvalues().maxCoeff());
    Eigen::VectorXd s(np), si(np);
    for (int i = 0; i < np; ++i) {
      const double l = eig.eigenvalues()[i];
      s[i] = l > 1e-14 * top ? std::sqrt(l) : 0.0;
      si[i] = s[i] > 0.0 ? 1.0 / s[i] : 0.0;
    }
    *M = s.asDiagonal() * eig.eigenvectors().transpose() * D.cwiseInverse().asDiagonal();
    *y = si.asDiagonal() * eig.eigenvectors().transpose() * (D.asDiagonal() * g);
  }
  Eigen::Matrix<double, K, Eigen::Dynamic> P_;
  Rows rows_;
  bool newton_ = false;
  mutable NormalSums<K> sums_;
  mutable std::vector<double> x_, cost_x_;
  mutable double cost_rho_ = 0.0;
  mutable bool cost_known_ = false;
};

}  // namespace compasscal::handheld_detail
