#include "compasscal/calibration/joint.hpp"

#include "compasscal/calibration/checks.hpp"
#include "compasscal/core/forward_model.hpp"
#include "compasscal/core/phases.hpp"
#include "joint_internal.hpp"

#include <ceres/ceres.h>
#include <ceres/manifold.h>
#include <ceres/sphere_manifold.h>
#include <fmt/format.h>
#include <fmt/ranges.h>

#include <Eigen/Dense>
#include <Eigen/SVD>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <set>
#include <sstream>

namespace compasscal {

namespace {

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

double pooled_std(const std::vector<PositionGroup>& groups, bool mag, int* dof_out) {
  double ss = 0.0;
  int dof = 0;
  for (const PositionGroup& g : groups) {
    const int n = int(g.readings.size());
    if (n < 2) continue;
    const Vec3 mean = mag ? g.mean_mag() : g.mean_acc();
    for (const Reading* r : g.readings) ss += ((mag ? r->mag : r->acc) - mean).squaredNorm();
    dof += 3 * (n - 1);
  }
  if (dof_out) *dof_out = dof;
  return dof > 0 ? std::sqrt(ss / dof) : 0.0;
}

Eigen::MatrixXd dense(const ceres::CRSMatrix& m) {
  Eigen::MatrixXd d = Eigen::MatrixXd::Zero(m.num_rows, m.num_cols);
  for (int r = 0; r < m.num_rows; ++r)
    for (int i = m.rows[std::size_t(r)]; i < m.rows[std::size_t(r) + 1]; ++i)
      d(r, m.cols[std::size_t(i)]) = m.values[std::size_t(i)];
  return d;
}

std::vector<std::string> split_list(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ','))
    if (!item.empty()) out.push_back(item);
  return out;
}

int platform_error_index(const std::string& name) {
  for (int i = 0; i < kPlatformErrorCount; ++i)
    if (name == kPlatformErrorNames[i]) return i;
  return -1;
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

}  // namespace

bool JointOptions::validate(std::string* error) const {
  auto fail = [&](std::string m) {
    if (error) *error = std::move(m);
    return false;
  };
  if (loss != "huber" && loss != "cauchy" && loss != "none")
    return fail(fmt::format("loss '{}' is not one of huber, cauchy, none", loss));
  if (!(loss_scale > 0.0) || !std::isfinite(loss_scale))
    return fail("the loss scale must be a positive number");
  if (!(outlier_sigma > 0.0) || !std::isfinite(outlier_sigma))
    return fail("the outlier threshold must be a positive number");
  if (max_iterations < 1) return fail("the iteration limit must be at least 1");
  if (!(reference_std_deg >= 0.0 && reference_std_deg <= 10.0))
    return fail("the reference attitudes' noise must be a number of degrees in [0, 10]");
  if (!(min_identifiability > 0.0 && min_identifiability < 1.0))
    return fail("the identifiability threshold must lie in (0, 1)");
  if (platform_errors != "auto" && platform_errors != "none")
    for (const std::string& n : split_list(platform_errors))
      if (platform_error_index(n) < 0)
        return fail(fmt::format("platform error '{}' is not one of auto, none or a list of {}", n,
                                fmt::join(kPlatformErrorNames, ", ")));
  return start.validate(error);
}

CalibrationResult JointCalibrator::calibrate(const Session& session) const {
  using St = CalibrationStatus;
  const auto t0 = std::chrono::steady_clock::now();
  CalibrationResult res;
  res.method = name();
  auto refuse = [&](St status, std::string m, StatusHint hint = {}) {
    res.status = status;
    res.hint = std::move(hint);
    res.message = "joint: " + m;
    return res;
  };
  std::string error;
  if (!options_.validate(&error)) return refuse(St::kBadOptions, "bad options: " + error);
  if (!session.has_platform && session.has_reference())
    return detail::calibrate_joint_with_reference(session, options_);
  if (!session.has_platform)
    return refuse(St::kInsufficientData,
                  std::string(kNeedsPlatformColumns) +
                      ", or reference attitudes (ref_heading_deg, ref_pitch_deg, ref_roll_deg or ref_qw, "
                      "ref_qx, ref_qy, ref_qz) in their place");
  if (!session.has_acc)
    return refuse(St::kInsufficientData,
                  "the session has no accelerometer columns: the joint fit estimates both triads together");

  const std::vector<PositionGroup> all = group_by_position(session);
  std::vector<PositionGroup> groups;
  for (const PositionGroup& g : all)
    if (g.phase != kPhaseEval) groups.push_back(g);

  // The start: error separation on the mounting-0 positions (it also screens saturation and disturbances).
  // Where it refuses the protocol rather than the data (too few positions or no sweeps it can use: a designed
  // plan, `plan --positions`), the closed-form linear start on every position.
  CalibrationResult start = ErrorSeparationCalibrator(options_.start).calibrate(session);
  bool linear = false;
  if (!start.ok() && (start.status == St::kInsufficientData || start.status == St::kNotIdentifiable)) {
    CalibrationResult lin = linear_start_result(session, groups, options_.start);
    if (!lin.ok())
      return refuse(
          lin.status,
          fmt::format("neither error separation ({}) nor the closed-form start ({}) can start the fit",
                      start.message, lin.message),
          lin.hint);
    res.notes.push_back("started from the closed-form linear solution on every position: " + start.message);
    start = std::move(lin);
    linear = true;
  }
  if (!start.ok()) {
    res.status = start.status;
    res.hint = start.hint;
    res.message = "joint: the start (error separation on mounting 0) failed: " + start.message;
    return res;
  }

  std::set<std::string> mountings;
  for (const PositionGroup& g : groups) mountings.insert(is_first_mounting(g.mounting) ? "0" : g.mounting);

  // Noise of one reading: pooled over the repeats of every position used.
  int dof_mag = 0, dof_acc = 0;
  double sigma_mag = pooled_std(groups, true, &dof_mag);
  double sigma_acc = pooled_std(groups, false, &dof_acc);
  CalibrationQuality& q = res.quality;
  q = start.quality;
  if (dof_mag == 0) {
    sigma_mag = start.quality.mag_noise_lsb;
    sigma_acc = start.quality.acc_noise_lsb;
    res.notes.push_back(
        "no repeated readings: the noise that weights the fit is the error-separation residuals' estimate; "
        "read "
        "each position several times to measure it");
  }
  // A floor keeps noise-free (simulated) data finite: a millionth of the outputs' swing.
  double mag_swing = 0.0, acc_swing = 0.0;
  for (const PositionGroup& g : groups) {
    mag_swing = std::max(mag_swing, (g.mean_mag() - start.compass.mag.bias_lsb).cwiseAbs().maxCoeff());
    acc_swing = std::max(acc_swing, g.mean_acc().cwiseAbs().maxCoeff());
  }
  sigma_mag = std::max(sigma_mag, 1e-6 * mag_swing);
  sigma_acc = std::max(sigma_acc, 1e-6 * acc_swing);
  q.mag_noise_lsb = sigma_mag;
  q.acc_noise_lsb = sigma_acc;
  q.positions_used = int(groups.size());
  q.readings_used = 0;
  q.repeats_min = std::numeric_limits<int>::max();
  q.repeats_max = 0;

  std::vector<Position> pos;
  pos.reserve(groups.size());
  for (const PositionGroup& g : groups) {
    const std::optional<Mat3> turn = mounting_turn(g.mounting);
    if (!turn)
      return refuse(St::kInsufficientData,
                    fmt::format("position {}: unknown mounting '{}'", g.position, g.mounting),
                    {g.phase, g.position, g.readings.front()->line, "mounting"});
    Position p;
    p.group = &g;
    p.enc_deg = g.enc_deg;
    p.turn = *turn;
    p.mag = g.mean_mag();
    p.acc = g.mean_acc();
    const double n = double(g.readings.size());
    p.weight_mag = std::sqrt(n) / sigma_mag;
    p.weight_acc = std::sqrt(n) / sigma_acc;
    pos.push_back(p);
    q.readings_used += int(g.readings.size());
    q.repeats_min = std::min(q.repeats_min, int(g.readings.size()));
    q.repeats_max = std::max(q.repeats_max, int(g.readings.size()));
  }
  const int n_params_core = options_.soft_iron ? 9 + 3 + 9 + 3 + 2 : 3 + 6 + 3 + 9 + 3 + 2;
  if (int(pos.size()) * 6 < 2 * (n_params_core + kPlatformErrorCount))
    return refuse(St::kInsufficientData,
                  fmt::format("only {} calibration positions: too few for the {} parameters of the joint fit",
                              pos.size(), n_params_core + kPlatformErrorCount));

  // Parameter blocks from the start.
  Blocks x;
  x.soft_iron = options_.soft_iron;
  const Compass& s0 = start.compass;
  const Mat3 T0 = s0.mag.matrix();
  for (int i = 0; i < 3; ++i) {
    x.k[i] = T0.row(i).norm();
    for (int j = 0; j < 3; ++j) {
      x.u[i][j] = T0(i, j) / x.k[i];
      x.t[3 * i + j] = T0(i, j);
      x.A[3 * i + j] = s0.acc.matrix(i, j);
    }
    x.b[i] = s0.mag.bias_lsb[i];
    x.A0[i] = s0.acc.offset_g[i];
  }
  x.di[0] = deg2rad(s0.field.declination_deg);
  x.di[1] = deg2rad(s0.field.inclination_deg);
  const auto e_assumed = options_.start.platform.errors_rad();
  std::copy(e_assumed.begin(), e_assumed.end(), x.e);

  ceres::Problem::Options popt;
  popt.manifold_ownership = ceres::TAKE_OWNERSHIP;
  popt.loss_function_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(popt);
  std::vector<std::pair<double*, int>> blocks = x.list();
  for (auto [p, n] : blocks) problem.AddParameterBlock(p, n);
  if (!x.soft_iron)
    for (auto& ui : x.u) problem.SetManifold(ui, new ceres::SphereManifold<3>());
  std::vector<ceres::ResidualBlockId> ids;
  auto make_loss = [&]() -> ceres::LossFunction* {
    // Each position's six residuals are one block: a disturbed position is down-weighted as a whole. The loss
    // acts on the block's squared norm; it leaves the quadratic where the RMS residual reaches loss_scale.
    const double a = options_.loss_scale * std::sqrt(6.0);
    if (options_.loss == "huber") return new ceres::HuberLoss(a);
    if (options_.loss == "cauchy") return new ceres::CauchyLoss(a);
    return nullptr;
  };
  // The residuals with their chain-rule Jacobians; JointOptions::autodiff: the autodiff functors (the
  // reference the chain rule is tested against).
  auto make_cost = [&](const Position* p, bool general) -> ceres::CostFunction* {
    if (!options_.autodiff) return new PositionCost(p, general);
    if (general)
      return new ceres::AutoDiffCostFunction<GeneralResidual, 6, 9, 3, 9, 3, 2, kPlatformErrorCount>(
          new GeneralResidual{p});
    return new ceres::AutoDiffCostFunction<AxesResidual, 6, 3, 3, 3, 3, 3, 9, 3, 2, kPlatformErrorCount>(
        new AxesResidual{p});
  };
  for (const Position& p : pos) {
    if (x.soft_iron)
      ids.push_back(
          problem.AddResidualBlock(make_cost(&p, true), make_loss(), x.t, x.b, x.A, x.A0, x.di, x.e));
    else
      ids.push_back(problem.AddResidualBlock(make_cost(&p, false), make_loss(), x.k, x.u[0], x.u[1], x.u[2],
                                             x.b, x.A, x.A0, x.di, x.e));
  }

  // Which platform errors the session determines: a rank test on the Jacobian at the start, core first.
  std::vector<int> free_platform;
  {
    ceres::Problem::EvaluateOptions eo;
    for (auto [p, n] : blocks) eo.parameter_blocks.push_back(p);
    eo.apply_loss_function = false;
    ceres::CRSMatrix crs;
    problem.Evaluate(eo, nullptr, nullptr, nullptr, &crs);
    const Eigen::MatrixXd J = dense(crs);
    const int n_core = int(J.cols()) - kPlatformErrorCount;
    std::vector<int> cols;
    for (int c = 0; c < n_core; ++c) cols.push_back(c);
    if (detail::identifiability(J, cols) < options_.min_identifiability)
      return refuse(St::kNotIdentifiable,
                    "the sensors' parameters and the field are not all determined by these positions (the "
                    "Jacobian at the start is rank deficient); use the default protocol of `plan`");
    std::vector<int> wanted;
    const bool automatic = options_.platform_errors == "auto";
    if (automatic)
      for (int i = 0; i < kPlatformErrorCount; ++i) wanted.push_back(i);
    else if (options_.platform_errors != "none")
      for (const std::string& n : split_list(options_.platform_errors))
        wanted.push_back(platform_error_index(n));
    for (int i : wanted) {
      cols.push_back(n_core + i);
      if (detail::identifiability(J, cols) >= options_.min_identifiability) {
        free_platform.push_back(i);
        continue;
      }
      cols.pop_back();
      if (!automatic)
        return refuse(
            St::kNotIdentifiable,
            fmt::format("the platform error {} is not determined by this session{}", kPlatformErrorNames[i],
                        i >= kMountX ? ": the case's mount is confounded with the rotation of the sensor "
                                       "triads relative to the case unless the case is mounted more "
                                       "than once (turned in its fixture, `plan --mountings`)"
                                     : ""),
            {"", 0, 0, std::string("platform_") + kPlatformErrorNames[i]});
    }
  }
  JointReport& jr = res.joint.emplace();
  jr.loss = options_.loss;
  jr.soft_iron = options_.soft_iron;
  jr.mountings.assign(mountings.begin(), mountings.end());
  std::vector<int> held;
  for (int i = 0; i < kPlatformErrorCount; ++i)
    if (std::find(free_platform.begin(), free_platform.end(), i) == free_platform.end()) {
      held.push_back(i);
      jr.platform_held.push_back(kPlatformErrorNames[i]);
    } else {
      jr.platform_freed.push_back(kPlatformErrorNames[i]);
    }
  if (held.size() == std::size_t(kPlatformErrorCount))
    problem.SetParameterBlockConstant(x.e);
  else if (!held.empty())
    problem.SetManifold(x.e, new ceres::SubsetManifold(kPlatformErrorCount, held));

  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = options_.max_iterations;
  so.function_tolerance = 1e-14;
  so.gradient_tolerance = 1e-14;
  so.parameter_tolerance = 1e-12;
  so.num_threads = 1;
  so.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  // J4: the weights follow the residuals' real scatter. The repeats see the sensor's noise, not the
  // environment's (a field that changes with the pose, a platform error not modelled): where the normalised
  // residuals' robust scatter s (1.4826 x their median absolute value, per sensor) exceeds
  // kScatterRescale, that sensor's weights are divided by s and the fit solved again (at most three times),
  // so that the robust loss's knee sits at loss_scale times the real scatter and does not down-weight every
  // position.
  constexpr double kScatterRescale = 1.2;
  Eigen::Vector2d scatter_total(1.0, 1.0);
  double initial_cost = -1.0;
  for (int pass = 0; pass < 4; ++pass) {
    ceres::Solve(so, &problem, &summary);
    if (initial_cost < 0.0) initial_cost = summary.initial_cost;
    jr.iterations += int(summary.iterations.size()) - 1;
    if (summary.termination_type != ceres::CONVERGENCE && summary.termination_type != ceres::USER_SUCCESS)
      break;
    std::vector<double> rm, ra;
    for (const ceres::ResidualBlockId id : ids) {
      double r[6];
      problem.EvaluateResidualBlock(id, false, nullptr, r, nullptr);
      rm.insert(rm.end(), r, r + 3);
      ra.insert(ra.end(), r + 3, r + 6);
    }
    const Eigen::Vector2d sc(detail::robust_scale(rm), detail::robust_scale(ra));
    if (pass == 3 || (sc[0] <= kScatterRescale && sc[1] <= kScatterRescale)) break;
    for (int k = 0; k < 2; ++k) scatter_total[k] *= std::max(1.0, sc[k]);
    for (Position& p : pos) {
      p.weight_mag /= std::max(1.0, sc[0]);
      p.weight_acc /= std::max(1.0, sc[1]);
    }
  }
  if (scatter_total[0] > 1.0 || scatter_total[1] > 1.0)
    res.notes.push_back(fmt::format(
        "the residuals scatter {:.3g} x (magnetometer) and {:.3g} x (accelerometer) the repeats' noise: the "
        "weights follow that scatter (the environment, not the sensor's noise, limits this calibration)",
        scatter_total[0], scatter_total[1]));
  jr.termination = ceres::TerminationTypeToString(summary.termination_type);
  jr.initial_cost = initial_cost;
  jr.final_cost = summary.final_cost;
  // NO_CONVERGENCE is "usable" to Ceres, not to us: the iterate is wherever the limit stopped it.
  if (summary.termination_type != ceres::CONVERGENCE && summary.termination_type != ceres::USER_SUCCESS)
    return refuse(St::kNotConverged,
                  fmt::format("the solver stopped without converging ({} after {} iterations: {})",
                              jr.termination, jr.iterations, summary.message));

  // J2: a right-handed triad with positive sensitivities. (T, H) and (-T, -H) give the same readings (the
  // accelerometer does not see H), so the sign belongs to the model, not to the start: k_i > 0 (a negative
  // gain is the same T with the axis turned round), then det T > 0, else T and H are negated together --
  // the same cost, the mirrored solution's twin.
  if (!x.soft_iron)
    for (int i = 0; i < 3; ++i)
      if (x.k[i] < 0.0) {
        x.k[i] = -x.k[i];
        for (double& v : x.u[i]) v = -v;
      }
  if (x.T().determinant() < 0.0) {
    if (x.soft_iron)
      for (double& v : x.t) v = -v;
    else
      for (auto& ui : x.u)
        for (double& v : ui) v = -v;
    x.di[0] += kPi;
    x.di[1] = -x.di[1];
    res.notes.push_back(
        "the solve ended at the mirrored solution (T, H) -> (-T, -H) (a left-handed triad); the right-handed "
        "one, with the same fit, is returned");
  }

  // Residuals without the loss: chi2, the outliers.
  double chi2 = 0.0, chi2_inliers = 0.0;
  int n_inliers = 0;
  const ceres::LossFunction* loss = nullptr;
  std::unique_ptr<ceres::LossFunction> loss_owner(make_loss());
  loss = loss_owner.get();
  for (std::size_t k = 0; k < pos.size(); ++k) {
    double cost = 0.0;
    double r[6];
    problem.EvaluateResidualBlock(ids[k], false, &cost, r, nullptr);
    double s = 0.0;
    for (double v : r) s += v * v;
    chi2 += s;
    const double rms = std::sqrt(s / 6.0);
    if (rms > options_.outlier_sigma) {
      double rho[3] = {s, 1.0, 0.0};
      if (loss) loss->Evaluate(s, rho);
      const PositionGroup& g = *pos[k].group;
      jr.outliers.push_back({g.position, g.phase, g.mounting, g.readings.front()->line, rms, rho[1]});
    } else {
      chi2_inliers += s;
      ++n_inliers;
    }
  }
  std::sort(jr.outliers.begin(), jr.outliers.end(),
            [](const Outlier& a, const Outlier& b) { return a.normalised_residual > b.normalised_residual; });
  jr.residuals = int(pos.size()) * 6;
  jr.free_parameters = summary.num_effective_parameters_reduced > 0 ? summary.num_effective_parameters_reduced
                                                                    : summary.num_effective_parameters;
  const int dof = std::max(1, jr.residuals - jr.free_parameters);
  jr.chi2_dof = chi2 / dof;
  const double chi2_dof_inliers = chi2_inliers / std::max(1, 6 * n_inliers - jr.free_parameters);

  // The covariance of every free block (ambient coordinates), then mapped to the parameter vector.
  std::vector<const double*> cov_blocks;
  std::vector<int> offset;
  int ambient = 0;
  for (auto [p, n] : blocks) {
    if (problem.IsParameterBlockConstant(p)) continue;
    cov_blocks.push_back(p);
    offset.push_back(ambient);
    ambient += n;
  }
  ceres::Covariance::Options co;
  co.algorithm_type = ceres::DENSE_SVD;
  co.num_threads = 1;
  // What is determined is decided on the column-scaled Jacobian below (J3's test); Ceres's own test is on
  // the unscaled J^T J, whose condition the parameters' units (LSB against radians) and the weights'
  // scatter factors alone can take past its default of 1e-14.
  co.min_reciprocal_condition_number = 1e-24;
  ceres::Covariance covariance(co);
  std::vector<std::pair<const double*, const double*>> pairs;
  for (std::size_t i = 0; i < cov_blocks.size(); ++i)
    for (std::size_t j = i; j < cov_blocks.size(); ++j) pairs.push_back({cov_blocks[i], cov_blocks[j]});
  // Which parameter the solution does not determine, by name: the Jacobian at the solution in the blocks'
  // tangent coordinates, tested before Ceres's covariance (whose own refusal names nothing).
  {
    std::vector<std::string> names;
    ceres::Problem::EvaluateOptions eo;
    static const char* ax = "xyz";
    // The subset manifold's tangent coordinates are the free errors in index order.
    std::vector<int> free_sorted = free_platform;
    std::sort(free_sorted.begin(), free_sorted.end());
    for (const double* p : cov_blocks) {
      eo.parameter_blocks.push_back(const_cast<double*>(p));
      const int n = problem.ParameterBlockTangentSize(p);
      for (int k = 0; k < n; ++k) {
        if (p == x.t)
          names.push_back(fmt::format("mag_T_{}{}", ax[k / 3], ax[k % 3]));
        else if (p == x.k)
          names.push_back(fmt::format("the sensitivity of magnetometer axis {}", ax[k]));
        else if (p == x.b)
          names.push_back(fmt::format("mag_b_{}", ax[k]));
        else if (p == x.A)
          names.push_back(fmt::format("acc_A_{}{}", ax[k / 3], ax[k % 3]));
        else if (p == x.A0)
          names.push_back(fmt::format("acc_A0_{}", ax[k]));
        else if (p == x.di)
          names.push_back(k == 0 ? "field_D" : "field_I");
        else if (p == x.e)
          names.push_back(std::string("platform_") + kPlatformErrorNames[free_sorted[std::size_t(k)]]);
        else
          for (int i = 0; i < 3; ++i)
            if (p == x.u[i]) names.push_back(fmt::format("the direction of magnetometer axis {}", ax[i]));
      }
    }
    ceres::CRSMatrix crs;
    eo.apply_loss_function = true;
    problem.Evaluate(eo, nullptr, nullptr, nullptr, &crs);
    const Eigen::MatrixXd J = dense(crs);
    std::vector<int> cols(std::size_t(J.cols()));
    for (std::size_t c = 0; c < cols.size(); ++c) cols[c] = int(c);
    const bool determined = detail::identifiability(J, cols) >= options_.min_identifiability &&
                            covariance.Compute(pairs, &problem);
    if (!determined) {
      std::vector<std::string> weak;
      for (int c : detail::least_determined_columns(J, cols))
        if (std::size_t(c) < names.size() &&
            std::find(weak.begin(), weak.end(), names[std::size_t(c)]) == weak.end())
          weak.push_back(names[std::size_t(c)]);
      if (weak.empty()) weak.push_back("some parameter");
      return refuse(St::kNotIdentifiable,
                    fmt::format("the session does not determine {} at the solution (the Jacobian is rank "
                                "deficient along {}){}",
                                weak.front(), fmt::join(weak, " together with "),
                                jr.platform_freed.empty()
                                    ? ""
                                    : fmt::format("; hold the platform errors it freed ({}) or add positions "
                                                  "that turn the case about other axes",
                                                  fmt::join(jr.platform_freed, ", "))),
                    {"", 0, 0, weak.front()});
    }
  }
  Eigen::MatrixXd S = Eigen::MatrixXd::Zero(ambient, ambient);
  auto size_of = [&](const double* p) {
    for (auto [q2, n] : blocks)
      if (q2 == p) return n;
    return 0;
  };
  for (std::size_t i = 0; i < cov_blocks.size(); ++i)
    for (std::size_t j = i; j < cov_blocks.size(); ++j) {
      const int ni = size_of(cov_blocks[i]), nj = size_of(cov_blocks[j]);
      Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> c(ni, nj);
      covariance.GetCovarianceBlock(cov_blocks[i], cov_blocks[j], c.data());
      S.block(offset[i], offset[j], ni, nj) = c;
      if (i != j) S.block(offset[j], offset[i], nj, ni) = c.transpose();
    }
  // A misfit beyond the noise means the noise understates the errors: scale the covariance by it (from the
  // positions the loss kept), so that the standard errors stay honest.
  if (chi2_dof_inliers > 1.5) {
    S *= chi2_dof_inliers;
    res.notes.push_back(fmt::format(
        "the fit's misfit is {:.2f} x the noise (chi2 per degree of freedom): the standard errors are scaled "
        "by its root; a model error (soft iron, a moving field, an unmodelled platform error)?",
        chi2_dof_inliers));
  }

  // The estimate.
  Compass& c = res.compass;
  c.name = "joint calibration";
  const Mat3 T = x.T();
  for (int i = 0; i < 3; ++i) {
    c.mag.sensitivity_lsb_per_unit[i] = T.row(i).norm();
    c.mag.axes.row(i) = T.row(i).normalized();
    c.mag.bias_lsb[i] = x.b[i];
    c.acc.offset_g[i] = x.A0[i];
    for (int j = 0; j < 3; ++j) c.acc.matrix(i, j) = x.A[3 * i + j];
  }
  c.mag.soft_iron = Mat3::Identity();
  c.mag.noise_lsb = sigma_mag;
  c.acc.noise_lsb = sigma_acc;
  // Bring the field into D in (-180, 180], I in [-90, 90].
  const Vec3 H = field_direction(x.di[0], x.di[1]);
  c.field.declination_deg = rad2deg(std::atan2(H.y(), H.x()));
  c.field.inclination_deg = rad2deg(std::asin(std::clamp(H.z(), -1.0, 1.0)));
  c.field.magnitude = 1.0;
  c.field.unit = "He";
  c.platform = options_.start.platform;
  std::array<double, kPlatformErrorCount> e_est{};
  std::copy(std::begin(x.e), std::end(x.e), e_est.begin());
  c.platform.set_errors_rad(e_est);

  // The parameter vector: a linear map from the ambient blocks.
  ParameterVector pv = core_parameters(c.mag, c.acc, c.field);
  for (int i = 0; i < kPlatformErrorCount; ++i) {
    pv.names.push_back(std::string("platform_") + kPlatformErrorNames[i]);
    pv.units.push_back("deg");
  }
  const int n_out = kCoreParameterCount + kPlatformErrorCount;
  pv.value.conservativeResize(n_out);
  for (int i = 0; i < kPlatformErrorCount; ++i) pv.value[kCoreParameterCount + i] = rad2deg(x.e[i]);
  Eigen::MatrixXd M = Eigen::MatrixXd::Zero(n_out, ambient);
  auto block_offset = [&](const double* p) {
    for (std::size_t i = 0; i < cov_blocks.size(); ++i)
      if (cov_blocks[i] == p) return offset[i];
    return -1;
  };
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      const int row = kParamMagT + 3 * i + j;
      if (x.soft_iron) {
        M(row, block_offset(x.t) + 3 * i + j) = 1.0;
      } else {
        M(row, block_offset(x.k) + i) = x.u[i][j];  // d(k_i u_ij) / dk_i
        M(row, block_offset(x.u[i]) + j) = x.k[i];  // d(k_i u_ij) / du_ij
      }
      M(kParamAccA + 3 * i + j, block_offset(x.A) + 3 * i + j) = 1.0;
    }
  for (int i = 0; i < 3; ++i) {
    M(kParamMagB + i, block_offset(x.b) + i) = 1.0;
    M(kParamAccA0 + i, block_offset(x.A0) + i) = 1.0;
  }
  // D and I in degrees (the normalisation above does not change them locally, I being within (-90, 90)).
  M(kParamD, block_offset(x.di)) = 180.0 / kPi;
  M(kParamI, block_offset(x.di) + 1) = 180.0 / kPi;
  if (const int eo = block_offset(x.e); eo >= 0)
    for (int i = 0; i < kPlatformErrorCount; ++i) M(kCoreParameterCount + i, eo + i) = 180.0 / kPi;
  pv.covariance = M * S * M.transpose();
  res.parameters = std::move(pv);

  // J5: a declination the session does not determine is refused, as error separation refuses it.
  {
    const DataCheckLimits limits;
    const double D_std = res.parameters.std_dev(kParamD);
    if (auto why = undetermined_declination(c.field.declination_deg, D_std, c.field.inclination_deg, limits))
      return refuse(
          St::kNotIdentifiable,
          90.0 - std::abs(c.field.inclination_deg) < limits.min_inclination_margin_deg
              ? *why
              : fmt::format("the declination is not determined: D = {:.1f} +- {:.1f} deg (at most {:g} "
                            "deg accepted), with chi2 per dof {:.3g}: the positions and the fit's "
                            "misfit leave north unknown",
                            c.field.declination_deg, D_std, limits.max_declination_std_deg, jr.chi2_dof),
          {"", 0, 0, "field_D"});
  }

  // What was assumed and found.
  res.assumptions = {options_.soft_iron
                         ? "T a general 3x3 matrix (soft iron fixed to the body absorbed): its split into "
                           "sensitivities, axis "
                           "directions and soft iron is not separable from magnetometer data"
                         : "no soft iron: T = Mk Mo, the sensor axes unit vectors (paper eq. 4)",
                     "static positions; the field and the sensor errors constant over the session",
                     "the field unit is the field's own magnitude (|H| = 1)",
                     "the encoder angles exact; the platform's errors as estimated or held (below)",
                     "a right-handed triad with positive sensitivities (det T > 0): (T, H) and (-T, -H) give "
                     "the same readings",
                     "the evaluation phase is never used for fitting"};
  if (!jr.platform_freed.empty())
    res.notes.push_back(fmt::format("platform errors estimated: {}", fmt::join(jr.platform_freed, ", ")));
  if (!jr.platform_held.empty())
    res.notes.push_back(fmt::format(
        "platform errors held at the assumed values (not determined by this session{}): {}",
        options_.platform_errors == "auto" ? "" : ", or not asked for", fmt::join(jr.platform_held, ", ")));
  const bool mount_held = std::any_of(held.begin(), held.end(), [](int i) { return i >= kMountX; });
  if (mount_held)
    res.notes.push_back(
        "the case's mount on the roll stage is held: with the case in one mounting it is confounded with the "
        "rotation of the sensor triads relative to the case, so the axes found are relative to the fixture; "
        "mount the case more than once (`plan`'s default protocol: mountings 0, z180, x180) to separate "
        "them");
  for (const Outlier& o : jr.outliers)
    res.notes.push_back(fmt::format(
        "position {} (phase {}, mounting {}{}) misfits by {:.1f} x the noise{}", o.position, o.phase,
        o.mounting, o.line ? fmt::format(", line {}", o.line) : "", o.normalised_residual,
        options_.loss == "none"
            ? ""
            : fmt::format(": down-weighted by the {} loss to {:.3g}", options_.loss, o.weight)));
  res.notes.push_back(
      fmt::format("started from {}; {} after {} iterations",
                  linear ? "the closed-form linear solution" : "error separation on mounting 0",
                  jr.termination, jr.iterations));
  jr.solve_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  res.status = St::kOk;
  res.message = fmt::format(
      "calibrated from {} positions ({} readings{}), chi2 per dof {:.3f}", q.positions_used, q.readings_used,
      mountings.size() > 1 ? fmt::format(", {} mountings", mountings.size()) : "", jr.chi2_dof);
  return res;
}

namespace detail {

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

}  // namespace detail

}  // namespace compasscal
