#include "compasscal/calibration/joint.hpp"

#include "checks.hpp"
#include "compasscal/core/forward_model.hpp"
#include "compasscal/core/phases.hpp"
#include "joint_internal.hpp"
#include "joint_run.hpp"
#include "loss_function.hpp"

#include <ceres/ceres.h>
#include <ceres/manifold.h>
#include <ceres/sphere_manifold.h>
#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <set>
#include <sstream>

namespace compasscal {

namespace {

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

ceres::Problem::Options problem_options() {
  ceres::Problem::Options popt;
  popt.manifold_ownership = ceres::TAKE_OWNERSHIP;
  popt.loss_function_ownership = ceres::TAKE_OWNERSHIP;
  return popt;
}

/// The convergence tolerances of the fit on the encoders.
constexpr detail::SolverTolerances kEncoderTolerances{1e-14, 1e-14, 1e-12};

}  // namespace

std::optional<PlatformErrorChoice> platform_errors_from_string(const std::string& text, std::string* error) {
  PlatformErrorChoice c;
  if (text == "auto") return c;
  if (text == "none") {
    c.mode = PlatformErrorChoice::Mode::kNone;
    return c;
  }
  c.mode = PlatformErrorChoice::Mode::kListed;
  for (const std::string& n : split_list(text)) {
    const int i = platform_error_index(n);
    if (i < 0) {
      if (error)
        *error = fmt::format("platform error '{}' is not one of auto, none or a list of {}", n,
                             fmt::join(kPlatformErrorNames, ", "));
      return std::nullopt;
    }
    c.listed.push_back(PlatformError(i));
  }
  return c;
}

std::string to_string(const PlatformErrorChoice& choice) {
  if (choice.mode == PlatformErrorChoice::Mode::kAuto) return "auto";
  if (choice.mode == PlatformErrorChoice::Mode::kNone) return "none";
  std::vector<std::string> names;
  for (const PlatformError e : choice.listed) names.emplace_back(kPlatformErrorNames[e]);
  return fmt::format("{}", fmt::join(names, ","));
}

bool JointOptions::validate(std::string* error) const {
  auto fail = [&](std::string m) {
    if (error) *error = std::move(m);
    return false;
  };
  if (!(loss_scale > 0.0) || !std::isfinite(loss_scale))
    return fail("the loss scale must be a positive number");
  if (!(outlier_sigma > 0.0) || !std::isfinite(outlier_sigma))
    return fail("the outlier threshold must be a positive number");
  if (max_iterations < 1) return fail("the iteration limit must be at least 1");
  if (!(reference_std_deg >= 0.0 && reference_std_deg <= 10.0))
    return fail("the reference attitudes' noise must be a number of degrees in [0, 10]");
  if (!(min_identifiability > 0.0 && min_identifiability < 1.0))
    return fail("the identifiability threshold must lie in (0, 1)");
  for (const PlatformError e : platform_errors.listed)
    if (!(e >= 0 && e < kPlatformErrorCount))
      return fail(fmt::format("platform error {} is not one of the {} platform errors", int(e),
                              int(kPlatformErrorCount)));
  return start.validate(error);
}

namespace detail::joint {

using St = CalibrationStatus;

JointRun::JointRun(const JointOptions& options, const Session& session, std::string method,
                   std::chrono::steady_clock::time_point started)
    : options_(options), session_(session), started_(started), problem_(problem_options()) {
  res_.method = std::move(method);
}

CalibrationResult JointRun::run() {
  using Step = Refused (JointRun::*)();
  for (Step step :
       {&JointRun::start, &JointRun::measure_noise, &JointRun::weigh_positions, &JointRun::build_problem,
        &JointRun::choose_platform_errors, &JointRun::solve, &JointRun::choose_right_handed_solution,
        &JointRun::measure_residuals, &JointRun::compute_covariance, &JointRun::fill_compass,
        &JointRun::fill_parameters, &JointRun::check_declination})
    if (Refused r = (this->*step)()) {
      res_.status = r->status;
      res_.hint = std::move(r->hint);
      res_.message = "joint: " + r->message;
      return std::move(res_);
    }
  finish();
  return std::move(res_);
}

/// The positions used for fitting and the start: error separation on the mounting-0 positions (it also
/// screens saturation and disturbances). Where it refuses the protocol rather than the data (too few
/// positions or no sweeps it can use: a designed plan, `plan --positions`), the closed-form linear start on
/// every position.
Refused JointRun::start() {
  for (const PositionGroup& g : group_by_position(session_))
    if (g.phase != kPhaseEval) groups_.push_back(g);
  start_ = ErrorSeparationCalibrator(options_.start).calibrate(session_);
  if (!start_.ok() && (start_.status == St::kInsufficientData || start_.status == St::kNotIdentifiable)) {
    CalibrationResult lin = linear_start_result(session_, groups_, options_.start);
    if (!lin.ok())
      return Refusal{
          lin.status,
          fmt::format("neither error separation ({}) nor the closed-form start ({}) can start the fit",
                      start_.message, lin.message),
          lin.hint};
    res_.notes.push_back("started from the closed-form linear solution on every position: " + start_.message);
    start_ = std::move(lin);
    linear_start_ = true;
  }
  if (!start_.ok())
    return Refusal{start_.status, "the start (error separation on mounting 0) failed: " + start_.message,
                   start_.hint};
  for (const PositionGroup& g : groups_) mountings_.insert(is_first_mounting(g.mounting) ? "0" : g.mounting);
  return {};
}

/// The noise of one reading: pooled over the repeats of every position used.
Refused JointRun::measure_noise() {
  const PooledNoise mag = pooled_noise(groups_, true);
  sigma_mag_ = mag.std_dev();
  sigma_acc_ = pooled_noise(groups_, false).std_dev();
  CalibrationQuality& q = res_.quality;
  q = start_.quality;
  if (mag.dof() == 0) {
    sigma_mag_ = start_.quality.mag_noise_lsb;
    sigma_acc_ = start_.quality.acc_noise_lsb;
    res_.notes.push_back(
        "no repeated readings: the noise that weights the fit is the error-separation residuals' estimate; "
        "read "
        "each position several times to measure it");
  }
  // A floor keeps noise-free (simulated) data finite: a millionth of the outputs' swing.
  double mag_swing = 0.0, acc_swing = 0.0;
  for (const PositionGroup& g : groups_) {
    mag_swing = std::max(mag_swing, (g.mean_mag() - start_.compass.mag.bias_lsb).cwiseAbs().maxCoeff());
    acc_swing = std::max(acc_swing, g.mean_acc().cwiseAbs().maxCoeff());
  }
  sigma_mag_ = std::max(sigma_mag_, 1e-6 * mag_swing);
  sigma_acc_ = std::max(sigma_acc_, 1e-6 * acc_swing);
  q.mag_noise_lsb = sigma_mag_;
  q.acc_noise_lsb = sigma_acc_;
  q.positions_used = int(groups_.size());
  q.readings_used = 0;
  q.repeats_min = std::numeric_limits<int>::max();
  q.repeats_max = 0;
  return {};
}

/// Each position's averaged outputs, weighted by sqrt(n) / sigma; enough positions for the parameters.
Refused JointRun::weigh_positions() {
  CalibrationQuality& q = res_.quality;
  positions_.reserve(groups_.size());
  for (const PositionGroup& g : groups_) {
    const std::optional<Mat3> turn = mounting_turn(g.mounting);
    if (!turn)
      return Refusal{St::kInsufficientData,
                     fmt::format("position {}: unknown mounting '{}'", g.position, g.mounting),
                     {g.phase, g.position, g.readings.front()->line, "mounting"}};
    Position p;
    p.group = &g;
    p.enc_deg = g.enc_deg;
    p.turn = *turn;
    p.mag = g.mean_mag();
    p.acc = g.mean_acc();
    const double n = double(g.readings.size());
    p.weight_mag = std::sqrt(n) / sigma_mag_;
    p.weight_acc = std::sqrt(n) / sigma_acc_;
    positions_.push_back(p);
    q.readings_used += int(g.readings.size());
    q.repeats_min = std::min(q.repeats_min, int(g.readings.size()));
    q.repeats_max = std::max(q.repeats_max, int(g.readings.size()));
  }
  const int n_params_core = options_.soft_iron ? 9 + 3 + 9 + 3 + 2 : 3 + 6 + 3 + 9 + 3 + 2;
  if (int(positions_.size()) * 6 < 2 * (n_params_core + kPlatformErrorCount))
    return Refusal{
        St::kInsufficientData,
        fmt::format("only {} calibration positions: too few for the {} parameters of the joint fit",
                    positions_.size(), n_params_core + kPlatformErrorCount)};
  return {};
}

ceres::LossFunction* JointRun::make_loss() const {
  // Each position's six residuals are one block: a disturbed position is down-weighted as a whole. The loss
  // acts on the block's squared norm; it leaves the quadratic where the RMS residual reaches loss_scale.
  return make_ceres_loss(options_.loss, options_.loss_scale * std::sqrt(6.0));
}

/// The residuals with their chain-rule Jacobians; JointOptions::autodiff: the autodiff functors (the
/// reference the chain rule is tested against).
ceres::CostFunction* JointRun::make_cost(const Position* p, bool general) const {
  if (!options_.autodiff) return new PositionCost(p, general);
  if (general)
    return new ceres::AutoDiffCostFunction<GeneralResidual, 6, 9, 3, 9, 3, 2, kPlatformErrorCount>(
        new GeneralResidual{p});
  return new ceres::AutoDiffCostFunction<AxesResidual, 6, 3, 3, 3, 3, 3, 9, 3, 2, kPlatformErrorCount>(
      new AxesResidual{p});
}

/// The parameter blocks from the start, and one residual block per position.
Refused JointRun::build_problem() {
  Blocks& x = x_;
  x.soft_iron = options_.soft_iron;
  const Compass& s0 = start_.compass;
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

  blocks_ = x.list();
  for (auto [p, n] : blocks_) problem_.AddParameterBlock(p, n);
  if (!x.soft_iron)
    for (auto& ui : x.u) problem_.SetManifold(ui, new ceres::SphereManifold<3>());
  for (const Position& p : positions_) {
    if (x.soft_iron)
      ids_.push_back(
          problem_.AddResidualBlock(make_cost(&p, true), make_loss(), x.t, x.b, x.A, x.A0, x.di, x.e));
    else
      ids_.push_back(problem_.AddResidualBlock(make_cost(&p, false), make_loss(), x.k, x.u[0], x.u[1], x.u[2],
                                               x.b, x.A, x.A0, x.di, x.e));
  }
  return {};
}

/// Which platform errors the session determines: a rank test on the Jacobian at the start, core first; the
/// others held.
Refused JointRun::choose_platform_errors() {
  ceres::Problem::EvaluateOptions eo;
  for (auto [p, n] : blocks_) eo.parameter_blocks.push_back(p);
  eo.apply_loss_function = false;
  ceres::CRSMatrix crs;
  problem_.Evaluate(eo, nullptr, nullptr, nullptr, &crs);
  const Eigen::MatrixXd J = dense(crs);
  const int n_core = int(J.cols()) - kPlatformErrorCount;
  std::vector<int> cols;
  for (int c = 0; c < n_core; ++c) cols.push_back(c);
  if (identifiability(J, cols) < options_.min_identifiability)
    return Refusal{St::kNotIdentifiable,
                   "the sensors' parameters and the field are not all determined by these positions (the "
                   "Jacobian at the start is rank deficient); use the default protocol of `plan`"};
  std::vector<int> wanted;
  const bool automatic = options_.platform_errors.mode == PlatformErrorChoice::Mode::kAuto;
  if (automatic)
    for (int i = 0; i < kPlatformErrorCount; ++i) wanted.push_back(i);
  else
    for (const PlatformError e : options_.platform_errors.listed) wanted.push_back(e);
  for (int i : wanted) {
    cols.push_back(n_core + i);
    if (identifiability(J, cols) >= options_.min_identifiability) {
      free_platform_.push_back(i);
      continue;
    }
    cols.pop_back();
    if (!automatic)
      return Refusal{
          St::kNotIdentifiable,
          fmt::format("the platform error {} is not determined by this session{}", kPlatformErrorNames[i],
                      i >= kMountX ? ": the case's mount is confounded with the rotation of the sensor "
                                     "triads relative to the case unless the case is mounted more "
                                     "than once (turned in its fixture, `plan --mountings`)"
                                   : ""),
          {"", 0, 0, std::string("platform_") + kPlatformErrorNames[i]}};
  }
  JointReport& jr = res_.report->emplace<JointReport>();
  jr.loss = options_.loss;
  jr.soft_iron = options_.soft_iron;
  jr.mountings.assign(mountings_.begin(), mountings_.end());
  for (int i = 0; i < kPlatformErrorCount; ++i)
    if (std::find(free_platform_.begin(), free_platform_.end(), i) == free_platform_.end()) {
      held_platform_.push_back(i);
      jr.platform_held.push_back(kPlatformErrorNames[i]);
    } else {
      jr.platform_freed.push_back(kPlatformErrorNames[i]);
    }
  if (held_platform_.size() == std::size_t(kPlatformErrorCount))
    problem_.SetParameterBlockConstant(x_.e);
  else if (!held_platform_.empty())
    problem_.SetManifold(x_.e, new ceres::SubsetManifold(kPlatformErrorCount, held_platform_));
  return {};
}

/// J4: the weights follow the residuals' real scatter. The repeats see the sensor's noise, not the
/// environment's (a field that changes with the pose, a platform error not modelled): where the normalised
/// residuals' robust scatter s (1.4826 x their median absolute value, per sensor) exceeds kScatterRescale,
/// that sensor's weights are divided by s and the fit solved again (at most three times), so that the
/// robust loss's knee sits at loss_scale times the real scatter and does not down-weight every position.
Refused JointRun::solve() {
  JointReport& jr = std::get<JointReport>(*res_.report);
  const ceres::Solver::Options so = joint_solver_options(options_.max_iterations, kEncoderTolerances);
  constexpr double kScatterRescale = 1.2;
  Eigen::Vector2d scatter_total(1.0, 1.0);
  double initial_cost = -1.0;
  for (int pass = 0; pass < 4; ++pass) {
    ceres::Solve(so, &problem_, &summary_);
    if (initial_cost < 0.0) initial_cost = summary_.initial_cost;
    jr.iterations += int(summary_.iterations.size()) - 1;
    if (summary_.termination_type != ceres::CONVERGENCE && summary_.termination_type != ceres::USER_SUCCESS)
      break;
    std::vector<double> rm, ra;
    for (const ceres::ResidualBlockId id : ids_) {
      double r[6];
      problem_.EvaluateResidualBlock(id, false, nullptr, r, nullptr);
      rm.insert(rm.end(), r, r + 3);
      ra.insert(ra.end(), r + 3, r + 6);
    }
    const Eigen::Vector2d sc(robust_scale(rm), robust_scale(ra));
    if (pass == 3 || (sc[0] <= kScatterRescale && sc[1] <= kScatterRescale)) break;
    for (int k = 0; k < 2; ++k) scatter_total[k] *= std::max(1.0, sc[k]);
    for (Position& p : positions_) {
      p.weight_mag /= std::max(1.0, sc[0]);
      p.weight_acc /= std::max(1.0, sc[1]);
    }
  }
  if (scatter_total[0] > 1.0 || scatter_total[1] > 1.0)
    res_.notes.push_back(fmt::format(
        "the residuals scatter {:.3g} x (magnetometer) and {:.3g} x (accelerometer) the repeats' noise: the "
        "weights follow that scatter (the environment, not the sensor's noise, limits this calibration)",
        scatter_total[0], scatter_total[1]));
  jr.termination = ceres::TerminationTypeToString(summary_.termination_type);
  jr.initial_cost = initial_cost;
  jr.final_cost = summary_.final_cost;
  // NO_CONVERGENCE is "usable" to Ceres, not to us: the iterate is wherever the limit stopped it.
  if (summary_.termination_type != ceres::CONVERGENCE && summary_.termination_type != ceres::USER_SUCCESS)
    return Refusal{St::kNotConverged,
                   fmt::format("the solver stopped without converging ({} after {} iterations: {})",
                               jr.termination, jr.iterations, summary_.message)};
  return {};
}

/// J2: a right-handed triad with positive sensitivities. (T, H) and (-T, -H) give the same readings (the
/// accelerometer does not see H), so the sign belongs to the model, not to the start: k_i > 0 (a negative
/// gain is the same T with the axis turned round), then det T > 0, else T and H are negated together -- the
/// same cost, the mirrored solution's twin.
Refused JointRun::choose_right_handed_solution() {
  Blocks& x = x_;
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
    res_.notes.push_back(
        "the solve ended at the mirrored solution (T, H) -> (-T, -H) (a left-handed triad); the right-handed "
        "one, with the same fit, is returned");
  }
  return {};
}

/// The residuals without the loss: chi2 and the outliers.
Refused JointRun::measure_residuals() {
  JointReport& jr = std::get<JointReport>(*res_.report);
  double chi2 = 0.0, chi2_inliers = 0.0;
  int n_inliers = 0;
  const std::unique_ptr<ceres::LossFunction> loss(make_loss());
  for (std::size_t k = 0; k < positions_.size(); ++k) {
    double cost = 0.0;
    double r[6];
    problem_.EvaluateResidualBlock(ids_[k], false, &cost, r, nullptr);
    double s = 0.0;
    for (double v : r) s += v * v;
    chi2 += s;
    const double rms = std::sqrt(s / 6.0);
    if (rms > options_.outlier_sigma) {
      double rho[3] = {s, 1.0, 0.0};
      if (loss) loss->Evaluate(s, rho);
      const PositionGroup& g = *positions_[k].group;
      jr.outliers.push_back({g.position, g.phase, g.mounting, g.readings.front()->line, rms, rho[1]});
    } else {
      chi2_inliers += s;
      ++n_inliers;
    }
  }
  std::sort(jr.outliers.begin(), jr.outliers.end(),
            [](const Outlier& a, const Outlier& b) { return a.normalised_residual > b.normalised_residual; });
  jr.residuals = int(positions_.size()) * 6;
  jr.free_parameters = summary_.num_effective_parameters_reduced > 0
                           ? summary_.num_effective_parameters_reduced
                           : summary_.num_effective_parameters;
  const int dof = std::max(1, jr.residuals - jr.free_parameters);
  jr.chi2_dof = chi2 / dof;
  chi2_dof_inliers_ = chi2_inliers / std::max(1, 6 * n_inliers - jr.free_parameters);
  return {};
}

void JointRun::finish() {
  const JointReport& jr = std::get<JointReport>(*res_.report);
  res_.assumptions = {
      options_.soft_iron ? "T a general 3x3 matrix (soft iron fixed to the body absorbed): its split into "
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
    res_.notes.push_back(fmt::format("platform errors estimated: {}", fmt::join(jr.platform_freed, ", ")));
  if (!jr.platform_held.empty())
    res_.notes.push_back(fmt::format(
        "platform errors held at the assumed values (not determined by this session{}): {}",
        options_.platform_errors.mode == PlatformErrorChoice::Mode::kAuto ? "" : ", or not asked for",
        fmt::join(jr.platform_held, ", ")));
  const bool mount_held =
      std::any_of(held_platform_.begin(), held_platform_.end(), [](int i) { return i >= kMountX; });
  if (mount_held)
    res_.notes.push_back(
        "the case's mount on the roll stage is held: with the case in one mounting it is confounded with the "
        "rotation of the sensor triads relative to the case, so the axes found are relative to the fixture; "
        "mount the case more than once (`plan`'s default protocol: mountings 0, z180, x180) to separate "
        "them");
  for (const Outlier& o : jr.outliers)
    res_.notes.push_back(fmt::format(
        "position {} (phase {}, mounting {}{}) misfits by {:.1f} x the noise{}", o.position, o.phase,
        o.mounting, o.line ? fmt::format(", line {}", o.line) : "", o.normalised_residual,
        options_.loss == Loss::kNone
            ? ""
            : fmt::format(": down-weighted by the {} loss to {:.3g}", to_string(options_.loss), o.weight)));
  res_.notes.push_back(
      fmt::format("started from {}; {} after {} iterations",
                  linear_start_ ? "the closed-form linear solution" : "error separation on mounting 0",
                  jr.termination, jr.iterations));
  std::get<JointReport>(*res_.report).solve_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started_).count();
  res_.status = St::kOk;
  res_.message =
      fmt::format("calibrated from {} positions ({} readings{}), chi2 per dof {:.3f}",
                  res_.quality.positions_used, res_.quality.readings_used,
                  mountings_.size() > 1 ? fmt::format(", {} mountings", mountings_.size()) : "", jr.chi2_dof);
}

}  // namespace detail::joint

CalibrationResult JointCalibrator::calibrate(const Session& session) const {
  const auto started = std::chrono::steady_clock::now();
  auto refuse = [&](CalibrationStatus status, std::string m) {
    CalibrationResult res;
    res.method = name();
    res.status = status;
    res.message = "joint: " + m;
    return res;
  };
  std::string error;
  if (!options_.validate(&error)) return refuse(CalibrationStatus::kBadOptions, "bad options: " + error);
  if (!session.has_platform && session.has_reference())
    return detail::calibrate_joint_with_reference(session, options_);
  if (!session.has_platform)
    return refuse(CalibrationStatus::kInsufficientData,
                  std::string(kNeedsPlatformColumns) +
                      ", or reference attitudes (ref_heading_deg, ref_pitch_deg, ref_roll_deg or ref_qw, "
                      "ref_qx, ref_qy, ref_qz) in their place");
  if (!session.has_acc)
    return refuse(CalibrationStatus::kInsufficientData,
                  "the session has no accelerometer columns: the joint fit estimates both triads together");
  return detail::joint::JointRun(options_, session, name(), started).run();
}

}  // namespace compasscal
