#include "checks.hpp"
#include "compasscal/core/forward_model.hpp"
#include "joint_internal.hpp"
#include "joint_run.hpp"

#include <fmt/format.h>

#include <Eigen/Dense>
#include <Eigen/SVD>

#include <cmath>
#include <limits>
#include <vector>

namespace compasscal::detail::joint {

namespace {

/// The searched field direction replaces the closed-form one when its residual sum of squares is below this
/// fraction of the closed form's (J4b): a clear gain, so that a well-determined protocol keeps its exact
/// closed-form start.
constexpr double kSearchedStartGain = 0.5;

/// The magnetometer's residual sum of squares over the positions for a field direction H (|H| = 1) on the
/// assumed platform, with T and b solved linearly: m_p = T v_p + b, v_p = R_p^T H, four unknowns per sensor
/// axis (its row of T and its bias). Fills *T and *b when not null; infinity when the v_p do not determine
/// them (fewer than four positions not in one plane).
double field_direction_cost(const std::vector<Mat3>& Rt, const Eigen::MatrixXd& M, const Vec3& H, Mat3* T,
                            Vec3* b) {
  Eigen::Matrix4d AtA = Eigen::Matrix4d::Zero();
  Eigen::Matrix<double, 4, 3> AtM = Eigen::Matrix<double, 4, 3>::Zero();
  for (std::size_t p = 0; p < Rt.size(); ++p) {
    Eigen::Vector4d a;
    a << Rt[p] * H, 1.0;
    AtA += a * a.transpose();
    AtM += a * M.row(Eigen::Index(p));
  }
  const Eigen::LDLT<Eigen::Matrix4d> ldlt(AtA);
  const Eigen::Vector4d d = ldlt.vectorD().cwiseAbs();
  if (ldlt.info() != Eigen::Success || !(d.minCoeff() > 1e-9 * d.maxCoeff()))
    return std::numeric_limits<double>::infinity();
  const Eigen::Matrix<double, 4, 3> X = ldlt.solve(AtM);
  double cost = 0.0;
  for (std::size_t p = 0; p < Rt.size(); ++p) {
    Eigen::Vector4d a;
    a << Rt[p] * H, 1.0;
    cost += (M.row(Eigen::Index(p)) - a.transpose() * X).squaredNorm();
  }
  if (T) *T = X.topRows<3>().transpose();
  if (b) *b = X.row(3).transpose();
  return cost;
}

/// J4b: the field direction that fits the positions best, by a search over the sphere (a Fibonacci lattice
/// of 4000 directions, about 3.2 deg apart, then a local search halving its step down to 0.001 deg) with T
/// and b linear for each; H and -H fit alike, the one that makes det T > 0 is returned.
Vec3 best_field_direction(const std::vector<Mat3>& Rt, const Eigen::MatrixXd& M, double* cost) {
  constexpr int kLattice = 4000;
  const double golden = kPi * (3.0 - std::sqrt(5.0));
  Vec3 best = Vec3::UnitX();
  double best_cost = std::numeric_limits<double>::infinity();
  for (int i = 0; i < kLattice; ++i) {
    const double z = 1.0 - (2.0 * i + 1.0) / kLattice, r = std::sqrt(1.0 - z * z);
    const Vec3 H(r * std::cos(golden * i), r * std::sin(golden * i), z);
    const double c = field_direction_cost(Rt, M, H, nullptr, nullptr);
    if (c < best_cost) best_cost = c, best = H;
  }
  for (double step = deg2rad(2.0); step > deg2rad(1e-3); step /= 2.0) {
    for (bool moved = true; moved;) {
      moved = false;
      const Vec3 e1 = best.unitOrthogonal(), e2 = best.cross(e1);
      for (const Vec3& dir : {e1, Vec3(-e1), e2, Vec3(-e2)}) {
        const Vec3 H = (best + std::tan(step) * dir).normalized();
        const double c = field_direction_cost(Rt, M, H, nullptr, nullptr);
        if (c < best_cost) best_cost = c, best = H, moved = true;
      }
    }
  }
  *cost = best_cost;
  return best;
}

/// The closed-form linear start (docs/method-joint.md J4), for a protocol whose positions error separation
/// cannot use (no sweeps): on the assumed platform, m_p,i = sum_jk T_ij H_k (R_p^T)_jk + b_i is linear in
/// the nine products X_i = t_i H^T and b_i for each sensor axis i; the stacked [X_x; X_y; X_z] = tau H^T is
/// rank one, and its leading singular pair gives H (|H| = 1) and T's rows. f_p = -R_p^T e_z = A a_p + A0 is
/// linear in A and A0. The sign of (T, H) is fixed by det(T) > 0 (a right-handed triad).
std::optional<std::string> linear_start(const std::vector<PositionGroup>& groups,
                                        const PlatformModel& platform, Compass* out) {
  const Eigen::Index n = Eigen::Index(groups.size());
  Eigen::MatrixXd Dm(n, 10), Da(n, 4), M(n, 3), F(n, 3);
  for (Eigen::Index p = 0; p < n; ++p) {
    const PositionGroup& g = groups[std::size_t(p)];
    const Mat3 R = platform.R_l_b(g.enc_deg, mounting_turn(g.mounting).value_or(Mat3::Identity()));
    const Mat3 Rt = R.transpose();
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k) Dm(p, 3 * j + k) = Rt(j, k);
    Dm(p, 9) = 1.0;
    const Vec3 a = g.mean_acc();
    Da.row(p) << a.x(), a.y(), a.z(), 1.0;
    M.row(p) = g.mean_mag().transpose();
    F.row(p) = specific_force_at_rest<double>(R).transpose();
  }
  auto solve = [](const Eigen::MatrixXd& A, const Eigen::MatrixXd& y, Eigen::MatrixXd* x) {
    // Columns scaled to unit norm for the rank test, as the joint fit's identifiability.
    Eigen::VectorXd sc = A.colwise().norm().transpose();
    for (Eigen::Index c = 0; c < sc.size(); ++c)
      if (sc[c] == 0.0) sc[c] = 1.0;
    const Eigen::MatrixXd As = A * sc.cwiseInverse().asDiagonal();
    const Eigen::JacobiSVD<Eigen::MatrixXd> svd(As, Eigen::ComputeThinU | Eigen::ComputeThinV);
    const auto& sv = svd.singularValues();
    if (sv.size() < A.cols() || sv[sv.size() - 1] < 1e-6 * sv[0]) return false;
    *x = sc.cwiseInverse().asDiagonal() * svd.solve(y);
    return true;
  };
  Eigen::MatrixXd Xm, Xa;
  if (!solve(Dm, M, &Xm))
    return "the positions do not turn the compass through enough attitudes for the closed-form start of the "
           "magnetometer (at least 10 positions spanning the rotations)";
  if (!solve(Da, F, &Xa))
    return "the positions do not turn the accelerometer through enough attitudes for the closed-form start "
           "(each body axis up and down)";
  Eigen::Matrix<double, 9, 3> Y;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k) Y(3 * i + j, k) = Xm(3 * j + k, i);
  Mat3 T;
  Vec3 H;
  detail::split_rank_one(Y, &T, &H);
  Vec3 b = Xm.row(9).transpose();
  // J4b: with few distinct attitudes the linear system is barely determined and its rank-one split may sit
  // far from the solution (a start from which the joint fit ends in a wrong minimum): the field direction
  // searched over the sphere, T and b linear for each, replaces it where it fits the readings better.
  std::vector<Mat3> Rt(groups.size());
  for (std::size_t p = 0; p < groups.size(); ++p)
    Rt[p] = platform.R_l_b(groups[p].enc_deg, mounting_turn(groups[p].mounting).value_or(Mat3::Identity()))
                .transpose();
  const double closed_form_cost = field_direction_cost(Rt, M, H, nullptr, nullptr);
  double searched_cost = 0.0;
  const Vec3 searched = best_field_direction(Rt, M, &searched_cost);
  if (searched_cost < kSearchedStartGain * closed_form_cost) {
    H = searched;
    field_direction_cost(Rt, M, H, &T, &b);
    if (T.determinant() < 0.0) T = -T, H = -H;
  }
  for (int i = 0; i < 3; ++i) {
    out->mag.sensitivity_lsb_per_unit[i] = T.row(i).norm();
    out->mag.axes.row(i) = T.row(i).normalized();
    out->mag.bias_lsb[i] = b[i];
    for (int j = 0; j < 3; ++j) out->acc.matrix(i, j) = Xa(j, i);
    out->acc.offset_g[i] = Xa(3, i);
  }
  out->mag.soft_iron = Mat3::Identity();
  out->field.declination_deg = rad2deg(std::atan2(H.y(), H.x()));
  out->field.inclination_deg = rad2deg(std::asin(std::clamp(H.z(), -1.0, 1.0)));
  out->field.magnitude = 1.0;
  out->field.unit = "He";
  out->platform = platform;
  return std::nullopt;
}

/// The start's result when error separation cannot use the protocol: the closed-form solution, the
/// session screened for clipped readings, the noise from the repeats (else from the fit's residuals).
}  // namespace

CalibrationResult linear_start_result(const Session& session, const std::vector<PositionGroup>& groups,
                                      const ErrorSeparationOptions& options) {
  CalibrationResult r;
  auto refuse = [&](CalibrationStatus st, std::string m) {
    r.status = st;
    r.message = std::move(m);
    return r;
  };
  if (groups.size() < 10)
    return refuse(CalibrationStatus::kInsufficientData,
                  fmt::format("only {} calibration positions, at least 10 are needed", groups.size()));
  for (const PositionGroup& g : groups)
    if (!mounting_turn(g.mounting))
      return refuse(CalibrationStatus::kInsufficientData,
                    fmt::format("position {}: unknown mounting '{}'", g.position, g.mounting));
  const SaturationLevels levels =
      saturation_levels(session, options.mag_saturation_lsb, options.acc_saturation_lsb);
  if (auto clipped = find_clipped_readings(session, levels.mag, levels.acc))
    return refuse(CalibrationStatus::kSaturated, *clipped);
  if (auto why = linear_start(groups, options.platform, &r.compass))
    return refuse(CalibrationStatus::kNotIdentifiable, *why);
  CalibrationQuality& q = r.quality;
  const PooledNoise mag = pooled_noise(groups, true);
  q.mag_noise_lsb = mag.std_dev();
  q.acc_noise_lsb = pooled_noise(groups, false).std_dev();
  if (mag.dof() == 0) {
    // No repeats: the closed-form fit's residuals stand in (they also hold the platform's errors).
    double sm = 0.0, sa = 0.0;
    for (const PositionGroup& g : groups) {
      const Mat3 R = options.platform.R_l_b(g.enc_deg, *mounting_turn(g.mounting));
      sm += (g.mean_mag() - r.compass.mag.distort(R.transpose() * r.compass.field.H_l())).squaredNorm();
      sa += (g.mean_acc() - r.compass.acc.raw_from_specific_force(specific_force_at_rest<double>(R)))
                .squaredNorm();
    }
    const double n = 3.0 * double(groups.size());
    q.mag_noise_lsb = std::sqrt(sm / n);
    q.acc_noise_lsb = std::sqrt(sa / n);
  }
  r.status = CalibrationStatus::kOk;
  return r;
}

}  // namespace compasscal::detail::joint
