#include "checks.hpp"
#include "compasscal/core/forward_model.hpp"
#include "joint_internal.hpp"
#include "joint_run.hpp"

#include <fmt/format.h>

#include <Eigen/Dense>
#include <Eigen/SVD>

#include <cmath>

namespace compasscal::detail::joint {

namespace {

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
  for (int i = 0; i < 3; ++i) {
    out->mag.sensitivity_lsb_per_unit[i] = T.row(i).norm();
    out->mag.axes.row(i) = T.row(i).normalized();
    out->mag.bias_lsb[i] = Xm(9, i);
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
  auto saturation = [&](double given, const char* key) {
    return given > 0 ? given : metadata_number(session, key);
  };
  if (auto clipped =
          find_clipped_readings(session, saturation(options.mag_saturation_lsb, "mag_saturation_lsb"),
                                saturation(options.acc_saturation_lsb, "acc_saturation_lsb")))
    return refuse(CalibrationStatus::kSaturated, *clipped);
  if (auto why = linear_start(groups, options.platform, &r.compass))
    return refuse(CalibrationStatus::kNotIdentifiable, *why);
  CalibrationQuality& q = r.quality;
  int dof = 0;
  q.mag_noise_lsb = pooled_std(groups, true, &dof);
  q.acc_noise_lsb = pooled_std(groups, false, nullptr);
  if (dof == 0) {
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
