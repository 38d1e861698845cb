#include "compasscal/evaluation/error_budget.hpp"

#include "compasscal/core/forward_model.hpp"
#include "compasscal/core/heading.hpp"

#include <ceres/jet.h>

#include <algorithm>
#include <cmath>

namespace compasscal {

const char* to_string(BudgetGroup g) {
  switch (g) {
    case BudgetGroup::kBias:
      return "bias";
    case BudgetGroup::kScale:
      return "scale";
    case BudgetGroup::kAxes:
      return "axes";
    case BudgetGroup::kDeclination:
      return "declination";
    case BudgetGroup::kAccelerometer:
      return "accelerometer";
    case BudgetGroup::kMagNoise:
      return "mag_noise";
    case BudgetGroup::kAccNoise:
      return "acc_noise";
    case BudgetGroup::kPlatform:
      return "platform";
  }
  return "?";
}

namespace {

double normal_quantile(double p) {
  // Bisection on the normal CDF; p in (0, 1).
  double lo = -10.0, hi = 10.0;
  for (int i = 0; i < 200; ++i) {
    const double mid = 0.5 * (lo + hi);
    (0.5 * std::erfc(-mid / std::sqrt(2.0)) < p ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

/// Expected largest |error| among n independent errors of this RMS (Blom's plotting position, B3).
double expected_max_factor(int n) {
  if (n <= 1) return std::sqrt(2.0 / kPi);
  const double q = (n - 0.375) / (n + 0.25);
  return normal_quantile(0.5 * (1.0 + q));
}

// The inputs of one heading, in the order of the derivative vector (B2): the core calibration parameters,
// then the raw magnetometer and accelerometer readings, then a small turn of the case about each body axis.
constexpr int kReadMag = kCoreParameterCount, kReadAcc = kReadMag + 3, kTurn = kReadAcc + 3,
              kInputs = kTurn + 3;
using Jet = ceres::Jet<double, kInputs>;

/// Derivative of the heading error (deg) at attitude R_l_b with respect to every input (B1-B2): the readings
/// are those the calibration itself predicts there; against the platform the reference is yaw - D.
Eigen::Matrix<double, kInputs, 1> heading_gradient(const Compass& cal, const ParameterVector& p,
                                                   const Mat3& R_l_b, bool against_platform) {
  std::array<Jet, kInputs> x;
  for (int i = 0; i < kCoreParameterCount; ++i) x[std::size_t(i)] = Jet(p.value[i], i);
  const Vec3 mag = cal.mag.distort(R_l_b.transpose() * cal.field.H_l());
  const Vec3 acc = cal.acc.raw_from_specific_force(specific_force_at_rest<double>(R_l_b));
  for (int i = 0; i < 3; ++i) {
    x[std::size_t(kReadMag + i)] = Jet(mag[i], kReadMag + i);
    x[std::size_t(kReadAcc + i)] = Jet(acc[i], kReadAcc + i);
    x[std::size_t(kTurn + i)] = Jet(0.0, kTurn + i);
  }
  Matrix3T<Jet> T, A;
  Vector3T<Jet> b, A0, m, a, turn;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      T(i, j) = x[std::size_t(kParamMagT + 3 * i + j)];
      A(i, j) = x[std::size_t(kParamAccA + 3 * i + j)];
    }
    b[i] = x[std::size_t(kParamMagB + i)];
    A0[i] = x[std::size_t(kParamAccA0 + i)];
    turn[i] = x[std::size_t(kTurn + i)];
  }
  // A small turn of the true attitude, R -> R (I + [turn]x), changes the readings by the calibration's own
  // model (linear in the turn).
  Matrix3T<Jet> K;
  K << Jet(0.0), -turn.z(), turn.y(), turn.z(), Jet(0.0), -turn.x(), -turn.y(), turn.x(), Jet(0.0);
  const Vector3T<Jet> h_turn = K.transpose() * (R_l_b.transpose() * cal.field.H_l()).cast<Jet>();
  const Vector3T<Jet> f_turn = K.transpose() * specific_force_at_rest<double>(R_l_b).cast<Jet>();
  for (int i = 0; i < 3; ++i) {
    m[i] = x[std::size_t(kReadMag + i)];
    a[i] = x[std::size_t(kReadAcc + i)];
  }
  m += cal.mag.matrix().cast<Jet>() * h_turn;
  a += cal.acc.matrix.inverse().cast<Jet>() * f_turn;
  const Vector3T<Jet> h_b = T.inverse() * (m - b);
  const Vector3T<Jet> f_b = A * a + A0;
  Jet psi = heading_rad(h_b, f_b) * Jet(180.0 / kPi);
  // Against the platform the reference heading is yaw - D: its derivative with respect to D is -1, so the
  // error's is +1.
  if (against_platform) psi += x[std::size_t(kParamD)];
  Eigen::Matrix<double, kInputs, 1> g = psi.v;
  for (int i = kTurn; i < kInputs; ++i) g[i] *= kPi / 180.0;  // per degree of turn
  return g;
}

/// Which platform errors a calibration estimated (P1: `platform_<name>` after the core parameters, with a
/// variance > 0); the others it held.
struct PlatformSplit {
  bool in_covariance = false;  ///< the parameter vector carries the platform errors
  std::array<bool, kPlatformErrorCount> estimated{};
};

PlatformSplit platform_split(const ParameterVector& p) {
  PlatformSplit s;
  if (p.size() < kCoreParameterCount + kPlatformErrorCount) return s;
  for (int i = 0; i < kPlatformErrorCount; ++i)
    if (p.names[std::size_t(kCoreParameterCount + i)] != std::string("platform_") + kPlatformErrorNames[i])
      return s;
  s.in_covariance = true;
  for (int i = 0; i < kPlatformErrorCount; ++i)
    s.estimated[std::size_t(i)] = p.std_dev(kCoreParameterCount + i) > 0.0;
  return s;
}

/// The turn of the case about each body axis per unit of each platform error at these encoders (M2):
/// R(e + de) = R(e) (I + [W de]x) to first order, W = vee(R^T dR/de) at the calibration's platform errors.
Eigen::Matrix<double, 3, kPlatformErrorCount> platform_turn_jacobian(const PlatformModel& platform,
                                                                     const Vec3& enc_deg) {
  using JetE = ceres::Jet<double, kPlatformErrorCount>;
  const std::array<double, kPlatformErrorCount> e0 = platform.errors_rad();
  std::array<JetE, kPlatformErrorCount> e;
  for (int i = 0; i < kPlatformErrorCount; ++i) e[std::size_t(i)] = JetE(e0[std::size_t(i)], i);
  const Matrix3T<JetE> R = platform_attitude<JetE>(enc_deg, e.data());
  Mat3 R0;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) R0(r, c) = R(r, c).a;
  Eigen::Matrix<double, 3, kPlatformErrorCount> W;
  for (int i = 0; i < kPlatformErrorCount; ++i) {
    Mat3 dR;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) dR(r, c) = R(r, c).v[i];
    const Mat3 K = R0.transpose() * dR;  // skew-symmetric: [w]x
    W.col(i) = 0.5 * Vec3(K(2, 1) - K(1, 2), K(0, 2) - K(2, 0), K(1, 0) - K(0, 1));
  }
  return W;
}

/// Variance of the heading at one attitude by group, and in all (with the parameters' correlations).
/// `enc_deg`: the position's encoders, for the platform errors of a calibration that carries them.
std::array<double, kBudgetGroupCount> heading_variance(const Compass& cal, const CalibrationUncertainty& u,
                                                       const PlatformSplit& split, const Mat3& R_l_b,
                                                       const Vec3& enc_deg, int readings,
                                                       bool against_platform, double* total) {
  const ParameterVector& p = u.parameters;
  const Eigen::Matrix<double, kInputs, 1> g = heading_gradient(cal, p, R_l_b, against_platform);
  const Eigen::Index n = split.in_covariance ? p.value.size() : kCoreParameterCount;
  const Eigen::MatrixXd C = p.covariance.topLeftCorner(n, n);
  std::array<double, kBudgetGroupCount> var{};
  auto quad = [&](const Eigen::VectorXd& v) { return v.dot(C * v); };
  auto part = [&](int from, int len) {
    Eigen::VectorXd v = Eigen::VectorXd::Zero(n);
    v.segment(from, len) = g.segment(from, len);
    return v;
  };
  var[int(BudgetGroup::kBias)] = quad(part(kParamMagB, 3));
  // T's rows split along each sensor axis (scale) and across it (the axis's direction).
  Eigen::VectorXd scale = Eigen::VectorXd::Zero(n), axes = scale;
  const Mat3 Tm = cal.mag.matrix();
  for (int i = 0; i < 3; ++i) {
    const Vec3 ui = Tm.row(i).transpose().normalized();
    const Vec3 gi = g.segment<3>(kParamMagT + 3 * i);
    scale.segment<3>(kParamMagT + 3 * i) = ui * ui.dot(gi);
    axes.segment<3>(kParamMagT + 3 * i) = gi - ui * ui.dot(gi);
  }
  var[int(BudgetGroup::kScale)] = quad(scale);
  var[int(BudgetGroup::kAxes)] = quad(axes);
  Eigen::VectorXd accel = part(kParamAccA, 12);
  var[int(BudgetGroup::kAccelerometer)] = quad(accel);
  var[int(BudgetGroup::kDeclination)] = against_platform ? quad(part(kParamD, 1)) : 0.0;
  const double n_rep = std::max(1, readings);
  var[int(BudgetGroup::kMagNoise)] =
      g.segment<3>(kReadMag).squaredNorm() * u.mag_noise_lsb * u.mag_noise_lsb / n_rep;
  var[int(BudgetGroup::kAccNoise)] =
      g.segment<3>(kReadAcc).squaredNorm() * u.acc_noise_lsb * u.acc_noise_lsb / n_rep;
  Eigen::VectorXd all = Eigen::VectorXd::Zero(n);
  all.head(kCoreParameterCount) = g.head(kCoreParameterCount);
  if (!against_platform) all[kParamD] = 0.0;
  const double s2 = u.platform_std_deg * u.platform_std_deg;
  double held = 0.0;  // the platform errors the calibration did not estimate, at the assumed uncertainty
  if (!split.in_covariance) {
    // The calibration estimated no platform error: the assumed uncertainty as a turn about each body axis.
    held = g.segment<3>(kTurn).squaredNorm() * s2;
    var[int(BudgetGroup::kPlatform)] = held;
  } else {
    // The heading error's derivative with respect to each platform error (deg per deg): the true attitude
    // turns by W de from the one the errors give. A held error gets the assumed uncertainty; an estimated
    // one enters against the platform only, through the reference attitude the estimate gives (its
    // derivative is then -W^T g_turn), with its correlations with the sensors' parameters.
    const Eigen::Matrix<double, kPlatformErrorCount, 1> g_e =
        platform_turn_jacobian(cal.platform, enc_deg).transpose() * g.segment<3>(kTurn);
    Eigen::VectorXd v = Eigen::VectorXd::Zero(n);
    for (int i = 0; i < kPlatformErrorCount; ++i) {
      if (split.estimated[std::size_t(i)]) {
        if (against_platform) v[kCoreParameterCount + i] = all[kCoreParameterCount + i] = -g_e[i];
      } else {
        held += g_e[i] * g_e[i] * s2;
      }
    }
    var[int(BudgetGroup::kPlatform)] = quad(v) + held;
  }
  *total = quad(all) + var[int(BudgetGroup::kMagNoise)] + var[int(BudgetGroup::kAccNoise)] + held;
  return var;
}

}  // namespace

CalibrationUncertainty uncertainty_of(const CalibrationResult& r) {
  CalibrationUncertainty u;
  u.parameters = r.parameters;
  u.mag_noise_lsb = r.quality.mag_noise_lsb;
  u.acc_noise_lsb = r.quality.acc_noise_lsb;
  return u;
}

ErrorBudget predict_error_budget(const Compass& cal, const CalibrationUncertainty& u, const Evaluation& ev,
                                 bool against_platform) {
  ErrorBudget b;
  b.platform_std_deg = u.platform_std_deg;
  for (const AttitudeGroup& a : ev.attitudes) {
    BudgetRow r;
    r.pitch_deg = a.pitch_deg;
    r.roll_deg = a.roll_deg;
    r.measured_rms_deg = a.heading[int(MagStage::kAll)].rms;
    r.measured_max_deg = a.heading[int(MagStage::kAll)].max;
    b.rows.push_back(r);
  }
  std::vector<std::array<double, kBudgetGroupCount>> sums(b.rows.size());
  std::vector<double> totals(b.rows.size(), 0.0);
  std::array<double, kBudgetGroupCount> total_sum{};
  double grand_total = 0.0;
  int total_n = 0;
  CalibrationUncertainty uc = u;
  if (uc.parameters.size() < kCoreParameterCount)
    uc.parameters = core_parameters(cal.mag, cal.acc, cal.field);
  const PlatformSplit split = platform_split(uc.parameters);
  b.platform_in_covariance = split.in_covariance;
  for (int i = 0; i < kPlatformErrorCount; ++i)
    if (split.in_covariance)
      (split.estimated[std::size_t(i)] ? b.platform_estimated : b.platform_held)
          .push_back(kPlatformErrorNames[i]);
  for (const EvaluatedPosition& p : ev.positions) {
    // The attitude at which the compass is used: the reference one (heading_ref is magnetic, yaw = heading +
    // D).
    const Mat3 R = R_l_b_from_euler(deg2rad(p.heading_ref_deg + cal.field.declination_deg),
                                    deg2rad(p.pitch_ref_deg), deg2rad(p.roll_ref_deg));
    double total = 0.0;
    const auto var = heading_variance(cal, uc, split, R, p.enc_deg, p.readings, against_platform, &total);
    for (int g = 0; g < kBudgetGroupCount; ++g) sums[p.attitude][g] += var[g], total_sum[g] += var[g];
    totals[p.attitude] += total;
    grand_total += total;
    ++b.rows[p.attitude].n;
    ++total_n;
  }
  // Each group's own share; the total is the whole quadratic form, with the correlations between groups.
  auto finish = [](const std::array<double, kBudgetGroupCount>& s, double t, int n,
                   std::array<double, kBudgetGroupCount>* rms, double* total, BudgetGroup* dominant) {
    double best = -1.0;
    for (int g = 0; g < kBudgetGroupCount; ++g) {
      (*rms)[g] = std::sqrt(s[g] / std::max(1, n));
      if ((*rms)[g] > best) best = (*rms)[g], *dominant = BudgetGroup(g);
    }
    *total = std::sqrt(std::max(0.0, t) / std::max(1, n));
  };
  for (std::size_t k = 0; k < b.rows.size(); ++k) {
    BudgetRow& r = b.rows[k];
    finish(sums[k], totals[k], r.n, &r.group_rms_deg, &r.predicted_rms_deg, &r.dominant);
    r.predicted_max_deg = r.predicted_rms_deg * expected_max_factor(r.n);
  }
  std::array<double, kBudgetGroupCount> rms{};
  finish(total_sum, grand_total, total_n, &rms, &b.predicted_rms_deg, &b.dominant);
  b.measured_rms_deg = ev.heading[int(MagStage::kAll)].rms;
  return b;
}

}  // namespace compasscal
