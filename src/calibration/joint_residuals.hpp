#pragma once
// The joint fit's residual model on the platform's encoders (docs/method-joint.md): one static position's six
// normalised residuals (magnetometer and accelerometer) as a function of the parameter blocks, as autodiff
// functors (the tests' reference) and with chain-rule Jacobians (PositionCost, what the fit uses), and the
// parameter blocks themselves. Internal to joint.cpp and its units.

#include "compasscal/core/forward_model.hpp"
#include "compasscal/core/session.hpp"

#include <ceres/ceres.h>

#include <utility>
#include <vector>

namespace compasscal::detail::joint {

/// One static position as the fit sees it.
struct Position {
  const PositionGroup* group = nullptr;
  Vec3 enc_deg = Vec3::Zero();
  Mat3 turn = Mat3::Identity();
  Vec3 mag = Vec3::Zero(), acc = Vec3::Zero();  ///< averaged outputs, LSB
  double weight_mag = 1.0, weight_acc = 1.0;    ///< sqrt(n) / sigma
};

/// The six normalised residuals of one position, given T as a matrix.
template <typename T>
void position_residuals(const Position& p, const Matrix3T<T>& T_mag, const T* b, const T* A, const T* A0,
                        const T* di, const T* e, T* r) {
  const Matrix3T<T> R = platform_attitude<T>(p.enc_deg, e, p.turn);
  const Vector3T<T> h_b = R.transpose() * field_direction(di[0], di[1]);
  const Vector3T<T> m = magnetometer_output<T>(T_mag, Eigen::Map<const Vector3T<T>>(b), h_b);
  const Matrix3T<T> Am = Eigen::Map<const Eigen::Matrix<T, 3, 3, Eigen::RowMajor>>(A);
  const Vector3T<T> a =
      accelerometer_output<T>(Am, Eigen::Map<const Vector3T<T>>(A0), specific_force_at_rest(R));
  for (int i = 0; i < 3; ++i) {
    r[i] = (T(p.mag[i]) - m[i]) * T(p.weight_mag);
    r[3 + i] = (T(p.acc[i]) - a[i]) * T(p.weight_acc);
  }
}

/// T = diag(k) [u_x; u_y; u_z], the axes unit vectors on the sphere.
struct AxesResidual {
  const Position* p;
  template <typename T>
  bool operator()(const T* k, const T* ux, const T* uy, const T* uz, const T* b, const T* A, const T* A0,
                  const T* di, const T* e, T* r) const {
    Matrix3T<T> Tm;
    const T* u[3] = {ux, uy, uz};
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) Tm(i, j) = k[i] * u[i][j];
    position_residuals(*p, Tm, b, A, A0, di, e, r);
    return true;
  }
};

/// T a general matrix (row-major), soft iron absorbed.
struct GeneralResidual {
  const Position* p;
  template <typename T>
  bool operator()(const T* t, const T* b, const T* A, const T* A0, const T* di, const T* e, T* r) const {
    const Matrix3T<T> Tm = Eigen::Map<const Eigen::Matrix<T, 3, 3, Eigen::RowMajor>>(t);
    position_residuals(*p, Tm, b, A, A0, di, e, r);
    return true;
  }
};

/// The same residuals with their Jacobians by the chain rule (the speed of the fit: the autodiff functors
/// above carry 37 derivatives through the whole platform chain): only R(e) is differentiated by ceres::Jet,
/// in the eight platform errors; then h = R^T H(D, I), m = T h + b, f = -R^T e_z, a = A^-1 (f - A0), with
/// d(A^-1) = -A^-1 dA A^-1. Blocks as AxesResidual (k, u_x, u_y, u_z, ...) or GeneralResidual (t, ...).
class PositionCost final : public ceres::CostFunction {
 public:
  PositionCost(const Position* p, bool general_T) : p_(p), general_(general_T) {
    set_num_residuals(6);
    std::vector<int32_t>* sizes = mutable_parameter_block_sizes();
    if (general_)
      *sizes = {9, 3, 9, 3, 2, kPlatformErrorCount};
    else
      *sizes = {3, 3, 3, 3, 3, 9, 3, 2, kPlatformErrorCount};
  }

  bool Evaluate(double const* const* x, double* r, double** jac) const override {
    const int o = general_ ? 1 : 4;  // index of the block b
    const double* b = x[o];
    const double* Ap = x[o + 1];
    const double* A0 = x[o + 2];
    const double* di = x[o + 3];
    const double* e = x[o + 4];
    Mat3 Tm;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) Tm(i, j) = general_ ? x[0][3 * i + j] : x[0][i] * x[1 + i][j];
    using JetE = ceres::Jet<double, kPlatformErrorCount>;
    std::array<JetE, kPlatformErrorCount> eJ;
    for (int k = 0; k < kPlatformErrorCount; ++k) eJ[std::size_t(k)] = JetE(e[k], k);
    const Matrix3T<JetE> RJ = platform_attitude<JetE>(p_->enc_deg, eJ.data(), p_->turn);
    Mat3 R;
    std::array<Mat3, kPlatformErrorCount> dR;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) {
        R(i, j) = RJ(i, j).a;
        for (int k = 0; k < kPlatformErrorCount; ++k) dR[std::size_t(k)](i, j) = RJ(i, j).v[k];
      }
    const double cD = std::cos(di[0]), sD = std::sin(di[0]), cI = std::cos(di[1]), sI = std::sin(di[1]);
    const Vec3 H(cI * cD, cI * sD, sI), dH_dD(-cI * sD, cI * cD, 0.0), dH_dI(-sI * cD, -sI * sD, cI);
    const Vec3 h = R.transpose() * H;
    const Vec3 m = Tm * h + Vec3(b[0], b[1], b[2]);
    const Mat3 A = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(Ap);
    const Mat3 Ainv = A.inverse();
    const Vec3 f = -R.row(2).transpose();
    const Vec3 a = Ainv * (f - Vec3(A0[0], A0[1], A0[2]));
    for (int i = 0; i < 3; ++i) {
      r[i] = (p_->mag[i] - m[i]) * p_->weight_mag;
      r[3 + i] = (p_->acc[i] - a[i]) * p_->weight_acc;
    }
    if (!jac) return true;
    const double wm = -p_->weight_mag, wa = -p_->weight_acc;
    auto J = [&](int block, int cols) {
      return jac[block]
                 ? Eigen::Map<Eigen::Matrix<double, 6, Eigen::Dynamic, Eigen::RowMajor>>(jac[block], 6, cols)
                 : Eigen::Map<Eigen::Matrix<double, 6, Eigen::Dynamic, Eigen::RowMajor>>(nullptr, 6, cols);
    };
    if (general_) {
      if (jac[0]) {
        auto Jt = J(0, 9);
        Jt.setZero();
        for (int i = 0; i < 3; ++i)
          for (int j = 0; j < 3; ++j) Jt(i, 3 * i + j) = wm * h[j];
      }
    } else {
      if (jac[0]) {
        auto Jk = J(0, 3);
        Jk.setZero();
        for (int i = 0; i < 3; ++i) Jk(i, i) = wm * Vec3(x[1 + i][0], x[1 + i][1], x[1 + i][2]).dot(h);
      }
      for (int i = 0; i < 3; ++i)
        if (jac[1 + i]) {
          auto Ju = J(1 + i, 3);
          Ju.setZero();
          Ju.row(i) = wm * x[0][i] * h.transpose();
        }
    }
    if (jac[o]) {
      auto Jb = J(o, 3);
      Jb.setZero();
      Jb.topRows<3>() = wm * Mat3::Identity();
    }
    if (jac[o + 1]) {
      auto JA = J(o + 1, 9);
      JA.setZero();
      for (int j = 0; j < 3; ++j)
        for (int k = 0; k < 3; ++k) JA.block<3, 1>(3, 3 * j + k) = -wa * Ainv.col(j) * a[k];
    }
    if (jac[o + 2]) {
      auto JA0 = J(o + 2, 3);
      JA0.setZero();
      JA0.bottomRows<3>() = -wa * Ainv;
    }
    if (jac[o + 3]) {
      auto Jdi = J(o + 3, 2);
      Jdi.setZero();
      Jdi.block<3, 1>(0, 0) = wm * Tm * (R.transpose() * dH_dD);
      Jdi.block<3, 1>(0, 1) = wm * Tm * (R.transpose() * dH_dI);
    }
    if (jac[o + 4]) {
      auto Je = J(o + 4, kPlatformErrorCount);
      for (int k = 0; k < kPlatformErrorCount; ++k) {
        const Mat3& dRk = dR[std::size_t(k)];
        Je.block<3, 1>(0, k) = wm * Tm * (dRk.transpose() * H);
        Je.block<3, 1>(3, k) = wa * Ainv * (-dRk.row(2).transpose());
      }
    }
    return true;
  }

 private:
  const Position* p_;
  bool general_;
};

/// The parameter blocks of the problem.
struct Blocks {
  double k[3], u[3][3], t[9], b[3], A[9], A0[3], di[2], e[kPlatformErrorCount];
  bool soft_iron = false;

  /// In the order of the problem's blocks, with their sizes.
  std::vector<std::pair<double*, int>> list() {
    std::vector<std::pair<double*, int>> v;
    if (soft_iron)
      v.push_back({t, 9});
    else {
      v.push_back({k, 3});
      for (auto& ui : u) v.push_back({ui, 3});
    }
    for (auto [p, n] : {std::pair<double*, int>{b, 3}, {A, 9}, {A0, 3}, {di, 2}, {e, kPlatformErrorCount}})
      v.push_back({p, n});
    return v;
  }
  Mat3 T() const {
    Mat3 m;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) m(i, j) = soft_iron ? t[3 * i + j] : k[i] * u[i][j];
    return m;
  }
};

}  // namespace compasscal::detail::joint
