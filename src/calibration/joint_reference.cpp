// The joint method on reference attitudes in place of encoders (docs/method-joint.md J8): a session whose
// rows carry R_r_b (motion capture, a navigation-grade INS), the magnetometer fitted on the one forward model
//   m_p = T R_p^T H_r(D, I) + b                                                          (M1, M3)
// with T a general 3 x 3 matrix (sensitivities, the triad's axes and their rotation against the reference's
// body frame, soft iron), b, and the field's direction H_r in the reference's level frame r. Each point's
// residual is whitened by its covariance, the reading noise and the reference's attitude noise:
//   C_p = sigma_m^2 I + sigma_ref^2 (T [h_p]x)(T [h_p]x)^T,   h_p = R_p^T H_r             (J8)
// (a small turn n of the true attitude against the reference, R = R_p Exp(n), moves h_b by [h_b]x n), the
// whole scaled by the residuals' own robust scatter (the weights follow the real misfit, not an assumed one).

#include "checks.hpp"
#include "compasscal/core/forward_model.hpp"
#include "compasscal/core/phases.hpp"
#include "handheld_select.hpp"
#include "joint_internal.hpp"
#include "joint_run.hpp"
#include "loss_function.hpp"

#include <ceres/ceres.h>
#include <fmt/format.h>
#include <fmt/ranges.h>

#include <Eigen/Cholesky>
#include <Eigen/Dense>
#include <Eigen/SVD>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>

namespace compasscal::detail {

namespace {

/// The convergence tolerances of the fit on reference attitudes.
constexpr SolverTolerances kReferenceTolerances{1e-12, 1e-12, 1e-10};

/// One point of the fit: a position's mean reading and mean reference.
struct RefPoint {
  const PositionGroup* group = nullptr;
  Mat3 R = Mat3::Identity();  ///< R_r_b
  Vec3 mag = Vec3::Zero();    ///< mean output, LSB
  Mat3 W = Mat3::Identity();  ///< whitening: W^T W = C_p^-1
  double t_s = 0.0;
};

/// r = W (m - T R^T H(D, I) - b), T row-major.
struct RefResidual {
  const RefPoint* p;
  template <typename S>
  bool operator()(const S* t, const S* b, const S* di, S* r) const {
    const Matrix3T<S> Tm = Eigen::Map<const Eigen::Matrix<S, 3, 3, Eigen::RowMajor>>(t);
    const Vector3T<S> h = p->R.transpose().template cast<S>() * field_direction(di[0], di[1]);
    const Vector3T<S> m = Tm * h + Eigen::Map<const Vector3T<S>>(b);
    const Vector3T<S> d = p->mag.template cast<S>() - m;
    const Vector3T<S> w = p->W.template cast<S>() * d;
    for (int i = 0; i < 3; ++i) r[i] = w[i];
    return true;
  }
};

/// The names of the fit's 14 parameters, in the order of the blocks t (9), b (3), di (2).
std::string parameter_name(int c) {
  static const char* axes = "xyz";
  if (c < 9) return fmt::format("mag_T_{}{}", axes[c / 3], axes[c % 3]);
  if (c < 12) return fmt::format("mag_b_{}", axes[c - 9]);
  return c == 12 ? "field_D" : "field_I";
}

Mat3 skew(const Vec3& v) {
  Mat3 K;
  K << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  return K;
}

/// The closed-form start (J4 on reference attitudes): m_p = X vec(R_p^T) + b is linear in the nine products
/// T_ij H_k and b; the rank-one split gives T and H. Returns the reason when the attitudes do not determine
/// it.
std::optional<std::string> linear_start(const std::vector<RefPoint>& pts, Mat3* T, Vec3* b, Vec3* H) {
  const Eigen::Index n = Eigen::Index(pts.size());
  Eigen::MatrixXd D(n, 10), M(n, 3);
  for (Eigen::Index p = 0; p < n; ++p) {
    const Mat3 Rt = pts[std::size_t(p)].R.transpose();
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k) D(p, 3 * j + k) = Rt(j, k);
    D(p, 9) = 1.0;
    M.row(p) = pts[std::size_t(p)].mag.transpose();
  }
  Eigen::VectorXd sc = D.colwise().norm().transpose();
  for (Eigen::Index c = 0; c < sc.size(); ++c)
    if (sc[c] == 0.0) sc[c] = 1.0;
  const Eigen::MatrixXd Ds = D * sc.cwiseInverse().asDiagonal();
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(Ds, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const auto& sv = svd.singularValues();
  if (sv[sv.size() - 1] < 1e-6 * sv[0])
    return "the reference attitudes do not turn the compass through enough orientations for the closed-form "
           "start (the nine entries of R^T and the offset are not separable: turn it about every axis)";
  const Eigen::MatrixXd X = sc.cwiseInverse().asDiagonal() * svd.solve(M);
  Eigen::Matrix<double, 9, 3> Y;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k) Y(3 * i + j, k) = X(3 * j + k, i);
  split_rank_one(Y, T, H);
  *b = X.row(9).transpose();
  return std::nullopt;
}

using joint::Refusal;
using joint::Refused;
using St = CalibrationStatus;

/// The number of points the fit needs: 14 parameters, with room to judge the misfit.
constexpr int kMinPoints = 20;

ceres::Problem::Options reference_problem_options() {
  ceres::Problem::Options popt;
  popt.loss_function_ownership = ceres::TAKE_OWNERSHIP;
  return popt;
}

/// One joint fit on reference attitudes as a run of named steps: each fills its part of the result or
/// refuses, and the first refusal ends the calibration. Holds pointers into itself (the problem's blocks and
/// costs): neither copied nor moved.
class JointReferenceRun {
 public:
  JointReferenceRun(const JointOptions& options, const Session& session);
  JointReferenceRun(const JointReferenceRun&) = delete;
  JointReferenceRun& operator=(const JointReferenceRun&) = delete;

  /// The steps in order.
  CalibrationResult run();

 private:
  Refused collect_points();
  Refused start();
  Refused balance_points();
  Refused measure_noise();
  Refused build_problem();
  Refused check_identifiability();
  Refused solve();
  Refused choose_right_handed_solution();
  Refused measure_residuals();
  Refused measure_correlation();
  Refused compute_covariance();
  Refused fill_compass();
  Refused check_declination();
  /// What was assumed and found.
  void finish();

  /// The robust loss on one point's three residuals; null for "none".
  ceres::LossFunction* make_loss() const;
  /// The two noises from the residuals at the current estimate (J8).
  void estimate_noise();
  /// Each point's whitening from the current estimate (J8), times 1 / s.
  void set_weights(double s);
  /// T of the current estimate.
  Mat3 current_T() const;

  const JointOptions& options_;
  const Session& session_;
  const std::chrono::steady_clock::time_point started_;
  CalibrationResult res_;
  std::vector<PositionGroup> groups_;  ///< the positions with a reference outside the eval phase
  int without_ = 0;                    ///< positions without a reference attitude, left out
  std::vector<RefPoint> pts_;
  int balanced_from_ = 0;  ///< the points before balancing (J8), 0 when not balanced
  /// The estimate: T row-major, b, (D, I) in radians; in memory di_, b_, t_, the order in which
  /// ceres::Covariance takes the blocks (by address), which sets the covariance's last bits.
  double di_[2] = {}, b_[3] = {}, t_[9] = {};
  Mat3 T_start_ = Mat3::Identity();
  int dof_ = 0;  ///< degrees of freedom of the repeats
  double sigma_repeats_ = 0.0, sigma_floor_ = 0.0;
  double sigma_mag_ = 0.0;    ///< noise of one reading, LSB
  double sigma_ref_ = 0.0;    ///< noise of the reference's attitude, rad
  std::vector<double> comp_;  ///< residual components
  ceres::Problem problem_;
  std::vector<ceres::ResidualBlockId> ids_;
  JointReport* jr_ = nullptr;
  double s_total_ = 1.0;  ///< the whitened residuals' remaining robust scatter
  int solves_ = 0;
  std::vector<Vec3> white_;  ///< each point's whitened residual at the solution
  std::vector<Outlier> outliers_;
  int downweighted_ = 0;
  double chi2_dof_inliers_ = 0.0;
  double rho1_ = 0.0, correlation_factor_ = 1.0;
  double misfit_ = 1.0;
  Eigen::MatrixXd S_;  ///< covariance of (t, b, di)
};

JointReferenceRun::JointReferenceRun(const JointOptions& options, const Session& session)
    : options_(options),
      session_(session),
      started_(std::chrono::steady_clock::now()),
      problem_(reference_problem_options()) {
  res_.method = "joint";
}

CalibrationResult JointReferenceRun::run() {
  using Step = Refused (JointReferenceRun::*)();
  for (Step step :
       {&JointReferenceRun::collect_points, &JointReferenceRun::start, &JointReferenceRun::balance_points,
        &JointReferenceRun::measure_noise, &JointReferenceRun::build_problem,
        &JointReferenceRun::check_identifiability, &JointReferenceRun::solve,
        &JointReferenceRun::choose_right_handed_solution, &JointReferenceRun::measure_residuals,
        &JointReferenceRun::measure_correlation, &JointReferenceRun::compute_covariance,
        &JointReferenceRun::fill_compass, &JointReferenceRun::check_declination})
    if (Refused r = (this->*step)()) {
      res_.status = r->status;
      res_.hint = std::move(r->hint);
      res_.message = "joint: " + r->message;
      res_.parameters = {};
      return std::move(res_);
    }
  finish();
  return std::move(res_);
}

Mat3 JointReferenceRun::current_T() const {
  return Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(t_);
}

/// The points: every position outside the eval phase whose readings carry a reference; enough of them, and
/// none clipped.
Refused JointReferenceRun::collect_points() {
  for (const PositionGroup& g : group_by_position(session_)) {
    if (g.phase == kPhaseEval) continue;
    PositionGroup used = g;
    used.readings.clear();
    for (const Reading* r : g.readings)
      if (r->has_reference) used.readings.push_back(r);
    if (used.readings.empty()) {
      ++without_;
      continue;
    }
    groups_.push_back(std::move(used));
  }
  if (int(groups_.size()) < kMinPoints)
    return Refusal{
        St::kInsufficientData,
        fmt::format("only {} readings with a reference attitude: at least {} are needed for the 14 "
                    "parameters of the magnetometer and the field",
                    groups_.size(), kMinPoints)};
  const double mag_saturation = saturation_levels(session_, options_.start.mag_saturation_lsb, 0.0).mag;
  if (auto clipped = find_clipped_readings(session_, mag_saturation, 0.0))
    return Refusal{St::kSaturated, *clipped};
  pts_.resize(groups_.size());
  for (std::size_t i = 0; i < groups_.size(); ++i) {
    pts_[i].group = &groups_[i];
    pts_[i].R = groups_[i].mean_reference();
    pts_[i].mag = groups_[i].mean_mag();
    pts_[i].t_s = groups_[i].readings.front()->t_s;
  }
  return {};
}

/// The closed-form start, and from it the starting residuals.
Refused JointReferenceRun::start() {
  Mat3 T0;
  Vec3 b0, H0;
  if (auto why = linear_start(pts_, &T0, &b0, &H0)) return Refusal{St::kNotIdentifiable, *why};
  for (int i = 0; i < 3; ++i) {
    b_[i] = b0[i];
    for (int j = 0; j < 3; ++j) t_[3 * i + j] = T0(i, j);
  }
  di_[0] = std::atan2(H0.y(), H0.x());
  di_[1] = std::asin(std::clamp(H0.z(), -1.0, 1.0));
  T_start_ = T0;
  comp_.reserve(3 * pts_.size());
  for (const RefPoint& p : pts_)
    for (double v : Vec3(p.mag - T0 * (p.R.transpose() * H0) - b0)) comp_.push_back(v);
  return {};
}

/// A log (every point one reading) balanced over the field's directions in the body frame, h_p = R_p^T H_r
/// at the start (J8; the cube map of HH11): a rest of a minute no longer outweighs the turns. The directions
/// come from the reference and the start's field alone, so a distortion of the magnetometer does not change
/// which points are kept. Positions with repeats (a platform or a robot) are kept as they are.
Refused JointReferenceRun::balance_points() {
  for (const RefPoint& p : pts_)
    if (p.group->readings.size() > 1) return {};
  const Vec3 H = field_direction(di_[0], di_[1]);
  std::vector<Vec3> dirs;
  dirs.reserve(pts_.size());
  for (const RefPoint& p : pts_) dirs.push_back(p.R.transpose() * H);
  const std::vector<std::size_t> kept = handheld_detail::balance_by_direction(dirs);
  if (kept.size() == pts_.size() || int(kept.size()) < kMinPoints) return {};
  balanced_from_ = int(pts_.size());
  std::vector<RefPoint> pts;
  std::vector<double> comp;
  pts.reserve(kept.size());
  comp.reserve(3 * kept.size());
  for (std::size_t k : kept) {
    pts.push_back(pts_[k]);
    comp.insert(comp.end(), comp_.begin() + std::ptrdiff_t(3 * k), comp_.begin() + std::ptrdiff_t(3 * k + 3));
  }
  pts_ = std::move(pts);
  comp_ = std::move(comp);
  return {};
}

/// Noise of one reading: the pooled spread of repeats when positions have them, else the start's residuals.
Refused JointReferenceRun::measure_noise() {
  const PooledNoise repeats = pooled_noise(groups_, true);
  dof_ = repeats.dof();
  sigma_repeats_ = repeats.std_dev();
  const double scale_T = T_start_.norm() / std::sqrt(3.0);
  sigma_floor_ = 1e-9 * scale_T;  // noise-free data stays finite
  sigma_mag_ = std::max(dof_ > 0 ? sigma_repeats_ : robust_scale(comp_), sigma_floor_);
  sigma_ref_ = deg2rad(options_.reference_std_deg);
  estimate_noise();
  if (dof_ == 0)
    res_.notes.push_back(
        "no repeated readings: the reading noise that weights the fit is the residuals' robust scatter along "
        "the predicted field; the weights then follow the fit's own robust scatter");
  return {};
}

// Along the predicted field T h only the reading noise acts (a turn moves m across it), across it the
// reading noise and the attitude noise |T h| sigma_ref. sigma_m is the robust scatter along (or the repeats'
// noise), the attitude's noise the excess across, and never less than the reference's stated noise.
void JointReferenceRun::estimate_noise() {
  const Mat3 T = current_T();
  const Vec3 H = field_direction(di_[0], di_[1]);
  std::vector<double> along, across;
  double m2 = 0.0;
  for (const RefPoint& p : pts_) {
    const Vec3 mh = T * (p.R.transpose() * H);
    const Vec3 n = mh.normalized();
    const Vec3 r = p.mag - mh - Vec3(b_[0], b_[1], b_[2]);
    const double w = std::sqrt(double(p.group->readings.size()));
    along.push_back(w * n.dot(r));
    const Vec3 perp = r - n * n.dot(r);
    const Vec3 e1 = n.unitOrthogonal(), e2 = n.cross(e1);
    across.push_back(w * e1.dot(perp));
    across.push_back(w * e2.dot(perp));
    m2 += mh.squaredNorm();
  }
  const double s_along = robust_scale(along), s_across = robust_scale(across);
  sigma_mag_ = std::max(dof_ > 0 ? sigma_repeats_ : s_along, sigma_floor_);
  const double excess = std::max(0.0, s_across * s_across - sigma_mag_ * sigma_mag_);
  sigma_ref_ = std::max(deg2rad(options_.reference_std_deg), std::sqrt(excess / (m2 / double(pts_.size()))));
}

// s: the residuals' robust scatter in their units.
void JointReferenceRun::set_weights(double s) {
  const Mat3 T = current_T();
  const Vec3 H = field_direction(di_[0], di_[1]);
  for (RefPoint& p : pts_) {
    const Mat3 G = T * skew(p.R.transpose() * H);
    const double n = double(p.group->readings.size());
    const Mat3 C =
        (sigma_mag_ * sigma_mag_ / n) * Mat3::Identity() + sigma_ref_ * sigma_ref_ * G * G.transpose();
    const Eigen::LLT<Mat3> llt(C * s * s);
    p.W = llt.matrixL().solve(Mat3::Identity());  // L^-1: (L^-1)^T L^-1 = C^-1
  }
}

ceres::LossFunction* JointReferenceRun::make_loss() const {
  const double loss_a = options_.loss_scale * std::sqrt(3.0);
  return make_ceres_loss(options_.loss, loss_a);
}

/// The blocks t (9), b (3), di (2), and one residual block of three per point.
Refused JointReferenceRun::build_problem() {
  problem_.AddParameterBlock(t_, 9);
  problem_.AddParameterBlock(b_, 3);
  problem_.AddParameterBlock(di_, 2);
  ids_.reserve(pts_.size());
  for (const RefPoint& p : pts_)
    ids_.push_back(problem_.AddResidualBlock(
        new ceres::AutoDiffCostFunction<RefResidual, 3, 9, 3, 2>(new RefResidual{&p}), make_loss(), t_, b_,
        di_));
  return {};
}

/// What the attitudes determine: the rank of the Jacobian at the start, every parameter named.
Refused JointReferenceRun::check_identifiability() {
  set_weights(1.0);
  ceres::Problem::EvaluateOptions eo;
  eo.parameter_blocks = {t_, b_, di_};
  eo.apply_loss_function = false;
  ceres::CRSMatrix crs;
  problem_.Evaluate(eo, nullptr, nullptr, nullptr, &crs);
  const Eigen::MatrixXd J = dense(crs);
  std::vector<int> cols(14);
  for (int c = 0; c < 14; ++c) cols[std::size_t(c)] = c;
  if (identifiability(J, cols) >= options_.min_identifiability) return {};
  std::vector<std::string> names;
  for (int c : least_determined_columns(J, cols)) names.push_back(parameter_name(c));
  return Refusal{St::kNotIdentifiable,
                 fmt::format("the reference attitudes do not determine {} (the Jacobian at the start is rank "
                             "deficient along it): turn the compass about every axis",
                             fmt::join(names, " together with ")),
                 {"", 0, 0, names.empty() ? "" : names.front()}};
}

/// Solve; then the two noises again from the residuals at the solution, and solved again until they change
/// by less than 5 % (at most four solves), so that the weights and the loss's knee (loss_scale times the
/// scatter) follow the real misfit.
Refused JointReferenceRun::solve() {
  const ceres::Solver::Options so = joint_solver_options(options_.max_iterations, kReferenceTolerances);
  ceres::Solver::Summary summary;
  JointReport& jr = res_.report->emplace<JointReport>();
  jr_ = &jr;
  jr.loss = options_.loss;
  jr.soft_iron = true;
  jr.reference_attitudes = true;
  for (int passes = 0; passes < 4; ++passes) {
    const double m_before = sigma_mag_, r_before = sigma_ref_;
    if (passes > 0) estimate_noise();
    if (passes > 0 && std::abs(sigma_mag_ / m_before - 1.0) < 0.05 &&
        std::abs(sigma_ref_ / std::max(r_before, 1e-12) - 1.0) < 0.05)
      break;
    set_weights(1.0);
    ceres::Solve(so, &problem_, &summary);
    ++solves_;
    jr.iterations += int(summary.iterations.size()) - 1;
    if (summary.termination_type != ceres::CONVERGENCE) break;
  }
  if (summary.termination_type == ceres::CONVERGENCE) {
    comp_.clear();
    for (const ceres::ResidualBlockId id : ids_) {
      double r[3];
      problem_.EvaluateResidualBlock(id, false, nullptr, r, nullptr);
      comp_.insert(comp_.end(), r, r + 3);
    }
    const double sc = robust_scale(comp_);
    if (sc > 0.0) s_total_ = sc;
  }
  jr.termination = ceres::TerminationTypeToString(summary.termination_type);
  jr.initial_cost = summary.initial_cost;
  jr.final_cost = summary.final_cost;
  if (summary.termination_type != ceres::CONVERGENCE)
    return Refusal{
        St::kNotConverged,
        fmt::format(
            "the solver stopped without converging ({} after {} iterations, from the "
            "closed-form start: {}); try the fit without a robust loss, or leave out the disturbed readings",
            jr.termination, jr.iterations, summary.message)};
  set_weights(s_total_);  // the final weights at the solution
  return {};
}

/// The right-handed triad (J8): (T, H) and (-T, -H) fit alike; the model takes det T > 0.
Refused JointReferenceRun::choose_right_handed_solution() {
  if (current_T().determinant() < 0.0) {
    for (double& v : t_) v = -v;
    di_[0] += kPi;
    di_[1] = -di_[1];
  }
  return {};
}

/// Misfit and down-weighted points.
Refused JointReferenceRun::measure_residuals() {
  double chi2 = 0.0, chi2_inliers = 0.0;
  int n_inliers = 0;
  std::unique_ptr<ceres::LossFunction> loss(make_loss());
  white_.resize(pts_.size());
  for (std::size_t k = 0; k < pts_.size(); ++k) {
    double r[3];
    problem_.EvaluateResidualBlock(ids_[k], false, nullptr, r, nullptr);
    white_[k] = Vec3(r[0], r[1], r[2]);
    const double sq = white_[k].squaredNorm();
    chi2 += sq;
    const double rms = std::sqrt(sq / 3.0);
    if (rms > options_.outlier_sigma) {
      double rho[3] = {sq, 1.0, 0.0};
      if (loss) loss->Evaluate(sq, rho);
      downweighted_ += rho[1] < 0.5;
      const PositionGroup& g = *pts_[k].group;
      outliers_.push_back({g.position, g.phase, g.mounting, g.readings.front()->line, rms, rho[1]});
    } else {
      chi2_inliers += sq;
      ++n_inliers;
    }
  }
  std::sort(outliers_.begin(), outliers_.end(),
            [](const Outlier& a, const Outlier& c) { return a.normalised_residual > c.normalised_residual; });
  JointReport& jr = *jr_;
  jr.residuals = 3 * int(pts_.size());
  jr.free_parameters = 14;
  jr.chi2_dof = chi2 / std::max(1, jr.residuals - jr.free_parameters);
  chi2_dof_inliers_ = chi2_inliers / std::max(1, 3 * n_inliers - jr.free_parameters);
  return {};
}

/// Residuals correlated in time (readings close together share the motion's errors): the AR(1) factor
/// (1 + rho) / (1 - rho) of the lag-one autocorrelation of the whitened residuals in time order inflates the
/// covariance, as the effective number of independent points n (1 - rho) / (1 + rho) would.
Refused JointReferenceRun::measure_correlation() {
  double num = 0.0, den = 0.0;
  for (std::size_t k = 0; k < white_.size(); ++k) {
    den += white_[k].squaredNorm();
    if (k > 0) num += white_[k].dot(white_[k - 1]);
  }
  rho1_ = den > 0 ? std::clamp(num / den, 0.0, 0.99) : 0.0;
  correlation_factor_ = (1.0 + rho1_) / (1.0 - rho1_);
  return {};
}

/// The covariance of (t, b, di), scaled by the misfit and the correlation in time.
Refused JointReferenceRun::compute_covariance() {
  ceres::Covariance::Options co;
  co.algorithm_type = ceres::DENSE_SVD;
  co.num_threads = 1;
  ceres::Covariance covariance(co);
  const std::vector<const double*> blocks = {t_, b_, di_};
  const int sizes[3] = {9, 3, 2}, offs[3] = {0, 9, 12};
  std::vector<std::pair<const double*, const double*>> pairs;
  for (int i = 0; i < 3; ++i)
    for (int j = i; j < 3; ++j) pairs.push_back({blocks[std::size_t(i)], blocks[std::size_t(j)]});
  if (!covariance.Compute(pairs, &problem_))
    return Refusal{
        St::kNotIdentifiable,
        "the covariance of the solution could not be computed: the attitudes do not determine every "
        "parameter of T, b and the field's direction"};
  S_ = Eigen::MatrixXd::Zero(14, 14);
  for (int i = 0; i < 3; ++i)
    for (int j = i; j < 3; ++j) {
      Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> c(sizes[i], sizes[j]);
      covariance.GetCovarianceBlock(blocks[std::size_t(i)], blocks[std::size_t(j)], c.data());
      S_.block(offs[i], offs[j], sizes[i], sizes[j]) = c;
      if (i != j) S_.block(offs[j], offs[i], sizes[j], sizes[i]) = c.transpose();
    }
  misfit_ = std::max(1.0, chi2_dof_inliers_);
  S_ *= misfit_ * correlation_factor_;
  if (rho1_ > 0.05)
    res_.notes.push_back(fmt::format(
        "the residuals are correlated in time (lag-one autocorrelation {:.2f}): the standard errors are "
        "scaled by {:.2f}, as for {:.0f} independent points of {}",
        rho1_, std::sqrt(correlation_factor_), double(pts_.size()) / correlation_factor_, pts_.size()));
  return {};
}

/// The estimate and its parameter vector (P1): T whole, b, D and I; the accelerometer not estimated.
Refused JointReferenceRun::fill_compass() {
  const Mat3 T = current_T();
  Compass& c = res_.compass;
  c.name = "joint calibration (reference attitudes)";
  for (int i = 0; i < 3; ++i) {
    c.mag.sensitivity_lsb_per_unit[i] = T.row(i).norm();
    c.mag.axes.row(i) = T.row(i).normalized();
    c.mag.bias_lsb[i] = b_[i];
  }
  c.mag.soft_iron = Mat3::Identity();
  c.mag.noise_lsb = sigma_mag_ * s_total_;
  res_.notes.push_back(
      fmt::format("noise from the residuals: {:.3g} LSB per reading along the field, and the reference's "
                  "attitudes {:.3g} "
                  "deg per axis ({:g} deg stated)",
                  sigma_mag_ * s_total_, rad2deg(sigma_ref_) * s_total_, options_.reference_std_deg));
  const Vec3 H = field_direction(di_[0], di_[1]);
  c.field.declination_deg = rad2deg(std::atan2(H.y(), H.x()));
  c.field.inclination_deg = rad2deg(std::asin(std::clamp(H.z(), -1.0, 1.0)));
  c.field.magnitude = 1.0;
  c.field.unit = "He";
  ParameterVector pv = core_parameters(c.mag, c.acc, c.field);
  Eigen::MatrixXd M = Eigen::MatrixXd::Zero(kCoreParameterCount, 14);
  for (int k = 0; k < 12; ++k) M(kParamMagT + k, k) = 1.0;  // T row by row, then b: the same order
  M(kParamD, 12) = 180.0 / kPi;
  M(kParamI, 13) = 180.0 / kPi;
  pv.covariance = M * S_ * M.transpose();
  res_.parameters = std::move(pv);
  return {};
}

/// Undetermined: the heading offset (D here) with a standard error beyond what heading can use, or a field
/// too near vertical.
Refused JointReferenceRun::check_declination() {
  const Field& field = res_.compass.field;
  const double D_std = res_.parameters.std_dev(kParamD);
  const DataCheckLimits limits;
  if (!(D_std <= limits.max_declination_std_deg))
    return Refusal{
        St::kNotIdentifiable,
        fmt::format("the angle from the reference's north to the field's horizontal component (D = "
                    "{:.1f} +- {:.1f} deg) is not determined to {} deg: the attitudes or the field "
                    "do not give north",
                    field.declination_deg, D_std, limits.max_declination_std_deg),
        {"", 0, 0, "field_D"}};
  if (std::abs(field.inclination_deg) > 90.0 - limits.min_inclination_margin_deg)
    return Refusal{
        St::kNotIdentifiable,
        fmt::format("the field's inclination {:.2f} deg is within 1 deg of vertical: no horizontal "
                    "field to find north by",
                    field.inclination_deg),
        {"", 0, 0, "field_I"}};
  return {};
}

void JointReferenceRun::finish() {
  JointReport& jr = *jr_;
  CalibrationQuality& q = res_.quality;
  q.positions_used = int(pts_.size());
  q.repeats_min = q.repeats_max = 1;
  for (const RefPoint& p : pts_) {
    const int n = int(p.group->readings.size());
    q.readings_used += n;
    q.repeats_min = std::min(q.repeats_min, n);
    q.repeats_max = std::max(q.repeats_max, n);
  }
  jr.balanced_points = balanced_from_ > 0 ? int(pts_.size()) : 0;
  q.mag_noise_lsb = res_.compass.mag.noise_lsb;
  jr.outliers.assign(outliers_.begin(),
                     outliers_.begin() + std::ptrdiff_t(std::min<std::size_t>(5, outliers_.size())));

  res_.assumptions = {
      "the reference attitudes R_r_b are the case's attitude in a level frame r (x the reference's north, z "
      "down), with a noise of " +
          fmt::format("{:g}", options_.reference_std_deg) + " deg per axis",
      "T a general 3x3 matrix: sensitivities, the triad's axes and their rotation against the reference's "
      "body frame, soft iron fixed to the body; its split into these is not separable from magnetometer data",
      "a right-handed triad (det T > 0): (T, H) and (-T, -H) give the same readings",
      "the field and the sensor errors constant over the session; the field unit is the field's own "
      "magnitude "
      "(|H| = 1)",
      "the magnetometer synchronous with the reference (compensate a lag before)",
      "the evaluation phase is never used for fitting"};
  res_.notes.push_back(fmt::format(
      "D is the angle from the reference's north to the field's horizontal component (clockwise): the "
      "magnetic declination only when the reference's north is true north; heading against the reference "
      "needs it, heading against magnetic north does not"));
  res_.notes.push_back(
      "the accelerometer is not calibrated by reference attitudes: A = I, A0 = 0 (the session's "
      "accelerometer "
      "as read, in g), held; its figures are not estimated");
  if (without_ > 0)
    res_.notes.push_back(fmt::format("{} positions without a reference attitude left out", without_));
  if (balanced_from_ > 0)
    res_.notes.push_back(fmt::format(
        "{} of {} readings kept, balanced over the field's directions in the body frame (a cube map of 96 "
        "cells: no attitude held long outweighs the turns)",
        pts_.size(), balanced_from_));
  if (!outliers_.empty())
    res_.notes.push_back(fmt::format(
        "{} of {} points misfit by more than {:g} x the scatter ({} down-weighted below 0.5 by the {} loss); "
        "the worst on line {} ({:.1f} x)",
        outliers_.size(), pts_.size(), options_.outlier_sigma, downweighted_, to_string(options_.loss),
        outliers_.front().line, outliers_.front().normalised_residual));
  res_.notes.push_back(fmt::format(
      "started from the closed-form linear solution; the weights follow the noises estimated from the "
      "residuals ({} solves, remaining robust scatter {:.3g}); {} after {} iterations",
      solves_, s_total_, jr.termination, jr.iterations));
  if (misfit_ > 1.5)
    res_.notes.push_back(
        fmt::format("the fit's misfit is {:.2f} x the scatter (chi2 per degree of freedom): the standard "
                    "errors are scaled "
                    "by its root",
                    misfit_));
  jr.solve_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started_).count();
  res_.status = St::kOk;
  res_.message = fmt::format("calibrated from {} reference attitudes ({} readings), chi2 per dof {:.3f}",
                             q.positions_used, q.readings_used, jr.chi2_dof);
}

}  // namespace

CalibrationResult calibrate_joint_with_reference(const Session& session, const JointOptions& options) {
  JointReferenceRun run(options, session);
  return run.run();
}

}  // namespace compasscal::detail
