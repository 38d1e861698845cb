// The hand-held calibration's steps that fit the sphere, balance the readings, judge the candidates, fit
// the chosen model with its covariance and judge it against the readings as recorded.

#include "handheld_run.hpp"

#include "compasscal/core/phases.hpp"
#include "compasscal/core/poses.hpp"

#include <fmt/format.h>

#include <Eigen/Dense>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>

namespace compasscal::handheld_detail {

namespace {

/// The symmetric square root: L = Q^(1/2).
Mat3 sqrt_of(const Mat3& Q) {
  const Eigen::SelfAdjointEigenSolver<Mat3> eig(Q);
  return eig.eigenvectors() * eig.eigenvalues().cwiseSqrt().asDiagonal() * eig.eigenvectors().transpose();
}

double mean_dip(const std::vector<FitSample>& samples, const Mat3& L, const Vec3& b) {
  double sum = 0.0;
  int n = 0;
  for (const FitSample& x : samples)
    if (x.has_down) {
      sum += std::asin(std::clamp((L * (x.m - b)).normalized().dot(x.down), -1.0, 1.0));
      ++n;
    }
  return n ? sum / n : 0.0;
}

/// The departure of L from a multiple of a rotation, as 5 numbers (the traceless part of P / (tr P / 3) - I,
/// L = U P): zero for the sphere and for the readings as recorded.
Eigen::Matrix<double, 5, 1> shape_departure(const Mat3& L) {
  const Mat3 P = polar_rotation(L).transpose() * L;
  const Mat3 S = 0.5 * (P + P.transpose()) / (P.trace() / 3.0) - Mat3::Identity();
  Eigen::Matrix<double, 5, 1> s;
  s << S(0, 0), S(1, 1), S(0, 1), S(0, 2), S(1, 2);
  return s;
}

}  // namespace

/// HH2 and K1: the sphere (the start, the coverage and auto's fallback), and the coverage of the field's
/// directions that decides what the readings determine.
Step HandheldRun::fit_sphere_and_coverage() {
  std::vector<Vec3> mags;
  mags.reserve(samples_.size());
  for (const FitSample& x : samples_) mags.push_back(x.m);
  if (!fit_sphere(mags, &b0_, &r0_))
    return refuse(CalibrationStatus::kNotIdentifiable,
                  "the magnetometer readings do not determine a sphere (too few, or all in one plane)",
                  "mag_b");
  rep().radius_lsb = r0_;
  std::vector<Vec3> field_dirs, down_dirs;
  field_dirs.reserve(rows_.size());
  for (std::size_t i = 0; i < rows_.size(); ++i) {
    field_dirs.push_back(samples_[i].m - b0_);
    if (s_.has_acc) down_dirs.push_back(-calibrated_acc(*rows_[i]));
  }
  field_cov_ = direction_coverage(field_dirs, DirectionKind::kField);
  if (s_.has_acc) down_cov_ = direction_coverage(down_dirs, DirectionKind::kDown);
  words_down_ = s_.has_acc && !down_cov_.missing.empty();
  const DirectionCoverage& words = words_down_ ? down_cov_ : field_cov_;
  rep().coverage = field_cov_.score;
  rep().coverage_cells = field_cov_.cells_hit;
  rep().coverage_cells_total = field_cov_.cells;
  rep().down_coverage = s_.has_acc ? down_cov_.score : -1.0;
  for (const MissingRegion& m : words.missing) rep().missing_directions.push_back(m.advice);
  const bool sphere_only = o_.model == HandheldModel::kSphere || o_.model == HandheldModel::kAuto;
  const double need = sphere_only ? o_.min_sphere_coverage : o_.min_ellipsoid_coverage;
  if (auto f = coverage_finding(field_cov_, DirectionKind::kField, {1, need, 4})) {
    std::string msg = fmt::format(
        "{}: {}", sphere_only ? "the sphere is not determined" : "the ellipsoid is not determined",
        f->message);
    if (words_down_)
      msg += fmt::format("; the accelerometer's direction of gravity covers {} of {} directions: {}",
                         down_cov_.cells_hit, down_cov_.cells, advice_of(down_cov_));
    return refuse(f->status, msg, f->hint.parameter);
  }
  return std::nullopt;
}

/// HH11: the readings the models are fitted to, balanced over the field's directions.
Step HandheldRun::balance() {
  std::vector<Vec3> dirs;
  dirs.reserve(samples_.size());
  for (const FitSample& x : samples_) dirs.push_back(x.m - b0_);
  const std::vector<std::size_t> kept = balance_by_direction(dirs);
  std::vector<char> keep(samples_.size(), 0);
  for (const std::size_t k : kept) keep[k] = 1;
  // The readings at rest all stay for the dip residual; those the balance drops lose their geometric one.
  fit_.clear();
  fit_index_.clear();
  for (std::size_t i = 0; i < samples_.size(); ++i)
    if (keep[i] || samples_[i].has_down) {
      fit_.push_back(samples_[i]);
      fit_.back().mag_weight = keep[i] ? 1.0 : 0.0;
      fit_index_.push_back(i);
    }
  rep().balanced_samples = int(kept.size());
  return std::nullopt;
}

/// A candidate's fit for the cross-validation (HH12).
std::optional<CandidateFit> HandheldRun::fit_candidate(HandheldModel model,
                                                       const std::vector<FitSample>& x) const {
  const std::vector<Vec3> m = weighted_mags(x);
  if (m.size() < 12) return std::nullopt;
  CandidateFit f;
  if (model == HandheldModel::kAuto) {  // the readings as recorded
    double mean = 0.0;
    for (const Vec3& v : m) mean += v.norm() / double(m.size());
    if (!(mean > 0.0)) return std::nullopt;
    f.L = Mat3::Identity() / mean;
    return f;
  }
  double r = 0.0;
  if (!fit_sphere(m, &f.b, &r)) return std::nullopt;
  f.L = Mat3::Identity() / r;
  if (model == HandheldModel::kSphere) return f;
  Mat3 Q;
  if (!fit_ellipsoid(m, &f.b, &Q)) return std::nullopt;
  f.L = sqrt_of(Q);
  if (model == HandheldModel::kEllipsoid) return f;
  MlProblem pr = problem(Shape::kSymmetric, false, 20);
  MlSolution start;
  start.L = f.L;
  start.b = f.b;
  set_sigmas(start, x, &pr);
  pr.covariance = false;
  const MlSolution sol = solve_ml(pr, x, start);
  f.L = sol.L;
  f.b = sol.b;
  return f;
}

MlProblem HandheldRun::problem(Shape shape, bool dip, int max_iterations) const {
  MlProblem pr;
  pr.shape = shape;
  pr.dip = dip;
  pr.loss = o_.loss;
  pr.loss_scale = o_.loss_scale;
  pr.shape_prior = rep_regularised_ ? o_.shape_prior : 0.0;
  pr.prior_radius = r0_;
  pr.max_iterations = max_iterations;
  return pr;
}

/// The magnetometer readings whose geometric residual counts (HH11).
std::vector<Vec3> HandheldRun::weighted_mags(const std::vector<FitSample>& x) {
  std::vector<Vec3> m;
  m.reserve(x.size());
  for (const FitSample& s : x)
    if (s.mag_weight > 0.0) m.push_back(s.m);
  return m;
}

void HandheldRun::set_sigmas(const MlSolution& x, const std::vector<FitSample>& samples, MlProblem* p) const {
  std::vector<double> all, g, d;
  ml_residuals(x.L, x.b, x.I, samples, &all, &d);
  for (std::size_t k = 0; k < all.size(); ++k)
    if (samples[k].mag_weight > 0.0) g.push_back(all[k]);
  p->mag_sigma_lsb = std::max(robust_sigma(g), 1e-9 * r0_);
  p->dip_sigma = std::max(robust_sigma(d), 1e-9);
}

/// HH8, HH12: the model. A named method is fitted as named; auto judges the candidates on readings they
/// were not fitted to, and takes the simplest whose held-out score is within one standard error of the
/// best's (the readings as recorded are judged after the fit, HH13).
Step HandheldRun::choose_model() {
  model_ = o_.model;
  if (model_ != HandheldModel::kAuto) return std::nullopt;
  std::vector<HandheldModel> ladder = {HandheldModel::kSphere};
  if (rep().coverage >= o_.min_ellipsoid_coverage) {
    ladder.push_back(HandheldModel::kEllipsoidMl);
    ladder.push_back(HandheldModel::kEllipsoid);
    rep_regularised_ = rep().coverage < o_.full_coverage;
  }
  recorded_cv_ = cross_validate(
      fit_, [&](const std::vector<FitSample>& x) { return fit_candidate(HandheldModel::kAuto, x); },
      o_.cv_blocks);
  rep().candidates.push_back({"none", recorded_cv_.magnitude_rms, recorded_cv_.dip_rms_deg, false});
  std::vector<CrossValidation> cvs;
  for (const HandheldModel m : ladder) {
    cvs.push_back(cross_validate(
        fit_, [&](const std::vector<FitSample>& x) { return fit_candidate(m, x); }, o_.cv_blocks));
    rep().candidates.push_back({to_string(m), cvs.back().magnitude_rms, cvs.back().dip_rms_deg, false});
  }
  std::size_t best = 0;
  for (std::size_t i = 1; i < cvs.size(); ++i)
    if (cvs[i].ok && (!cvs[best].ok || cvs[i].magnitude_rms < cvs[best].magnitude_rms)) best = i;
  std::size_t chosen = best;
  const double best_ms = cvs[best].magnitude_rms * cvs[best].magnitude_rms;
  for (std::size_t i = 0; i < best; ++i)
    if (cvs[i].ok &&
        cvs[i].magnitude_rms * cvs[i].magnitude_rms <= best_ms + paired_standard_error(cvs[i], cvs[best])) {
      chosen = i;
      break;
    }
  model_ = ladder[chosen];
  // The ML ellipsoid and the algebraic one have the same parameters: the ML one where they tie.
  if (model_ == HandheldModel::kEllipsoid) model_ = HandheldModel::kEllipsoidMl;
  chosen_cv_ = cvs[chosen];
  rep().auto_reason = fmt::format(
      "{}: of the candidates fitted to 9 of {} blocks of readings in turn and scored on the block held out "
      "(|h| relative to its mean, RMS {}), the simplest within one standard error of the best",
      to_string(model_), o_.cv_blocks, [&] {
        std::string s;
        for (std::size_t i = 0; i < ladder.size(); ++i)
          s += fmt::format("{}{} {:.3f} %", i ? ", " : "", to_string(ladder[i]), 100 * cvs[i].magnitude_rms);
        return s;
      }());
  if (rep_regularised_ && model_ == HandheldModel::kEllipsoidMl)
    rep().auto_reason += fmt::format(
        "; regularised toward the sphere (prior {} on each element of the shape): the readings cover "
        "{:.0f} "
        "% of the directions, below {:.0f} %",
        o_.shape_prior, 100 * rep().coverage, 100 * o_.full_coverage);
  return std::nullopt;
}

/// HH2-HH5: the chosen model fitted (its start, then, for ellipsoid-ml, the ML solve) and its covariance.
Step HandheldRun::fit_model() {
  rep().model = to_string(model_);
  // K2: three readings per parameter of the model fitted (the shape, the offset, and with the alignment
  // its rotation and the dip).
  const int p = (model_ == HandheldModel::kSphere ? 4 : 9) + (rep().aligned ? 4 : 0);
  const std::vector<Vec3> mags = weighted_mags(fit_);
  if (auto f = too_few_samples(mags.size(), p, rep().model + (rep().aligned ? " aligned" : "")))
    return refuse(f->status, f->message, "samples");
  Shape shape = Shape::kScalar;
  if (Step x = start_model(mags, &shape)) return x;
  pr_ = problem(shape, rep().aligned, model_ == HandheldModel::kEllipsoidMl ? o_.max_iterations : 0);
  rep().regularised = pr_.shape_prior > 0.0;
  set_sigmas(sol_, fit_, &pr_);
  const std::string start = rep().aligned ? "the algebraic ellipsoid fit, aligned to the accelerometer"
                                          : "the algebraic ellipsoid fit";
  if (model_ == HandheldModel::kEllipsoidMl) {
    // HH4: solved with the noise estimated at the start, then the noise re-estimated (robustly) at the
    // solution for the covariance.
    pr_.covariance = false;
    sol_ = solve_ml(pr_, fit_, sol_);
    pr_.covariance = true;
    if (!sol_.converged) return not_converged(start);
    set_sigmas(sol_, fit_, &pr_);
  }
  const MlSolution solved = sol_;
  pr_.max_iterations = 0;
  sol_ = solve_ml(pr_, fit_, sol_);
  sol_.termination = solved.termination;
  sol_.iterations = solved.iterations;
  sol_.seconds += solved.seconds;
  if (!sol_.converged) return not_converged(start);
  if (!(sol_.L.determinant() > 0.0))
    return refuse(CalibrationStatus::kNotIdentifiable, "the fitted magnetometer matrix is singular", "mag_T");
  rep().termination = sol_.termination;
  rep().iterations = sol_.iterations;
  rep().chi2_dof = sol_.chi2_dof;
  rep().downweighted = sol_.downweighted;
  rep().solve_seconds = sol_.seconds;
  rep().mag_sigma_lsb = pr_.mag_sigma_lsb;
  rep().dip_measured = !downs_.empty();
  if (!rep().aligned) sol_.I = mean_dip(fit_, sol_.L, sol_.b);
  rep().dip_deg = rep().dip_measured ? rad2deg(sol_.I) : NAN;
  rep().dip_sigma_deg = rad2deg(pr_.dip_sigma / std::max(1e-6, std::cos(sol_.I)));
  honest_covariance();
  return std::nullopt;
}

/// The chosen model's start on the readings `mags`: the sphere, for the ellipsoids the algebraic ellipsoid,
/// and with the alignment its rotation to the accelerometer; `shape_out` receives the shape the ML problem
/// parametrises.
Step HandheldRun::start_model(const std::vector<Vec3>& mags, Shape* shape_out) {
  Vec3 bs;
  double rs = 0.0;
  if (!fit_sphere(mags, &bs, &rs)) bs = b0_, rs = r0_;
  sol_.b = bs;
  sol_.L = Mat3::Identity() / rs;
  Shape& shape = *shape_out;
  shape = Shape::kScalar;
  if (model_ != HandheldModel::kSphere) {
    Vec3 be;
    Mat3 Q;
    if (fit_ellipsoid(mags, &be, &Q)) {
      sol_.b = be;
      sol_.L = sqrt_of(Q);
    } else if (model_ == HandheldModel::kEllipsoid) {
      return refuse(CalibrationStatus::kNotIdentifiable,
                    "the readings do not determine an ellipsoid (the algebraic fit is not one): cover more "
                    "directions, or use the sphere",
                    "mag_T");
    }
    shape = Shape::kSymmetric;
  }
  if (rep().aligned) {
    sol_.I = mean_dip(fit_, sol_.L, sol_.b);
    // For ellipsoid-ml only its start (on at most 1000 readings at rest), which the ML fit refines on all.
    sol_.L = align_rotation(fit_, sol_.L, sol_.b, &sol_.I, false,
                            model_ == HandheldModel::kEllipsoidMl ? 1000 : 0) *
             sol_.L;
    shape = Shape::kGeneral;
  }
  return std::nullopt;
}

CalibrationResult HandheldRun::not_converged(const std::string& start) const {
  return refuse(
      CalibrationStatus::kNotConverged,
      fmt::format("the maximum-likelihood fit stopped without converging ({} after {} of at most {} "
                  "iterations, started from {}): try the ellipsoid or sphere method, the fit "
                  "without the alignment, or a session that covers more of the field's directions "
                  "(this one: {:.0f} % of the cells)",
                  sol_.termination, sol_.iterations, o_.max_iterations, start, 100.0 * rep_c()),
      "mag_T");
}

/// HH13: the covariance of [vec L, b, I] for readings correlated in time and a field that varies beyond the
/// noise: the fit's own, inflated for the residuals' correlation, plus the systematic part.
void HandheldRun::honest_covariance() {
  std::vector<double> e;
  e.reserve(fit_.size());
  for (const FitSample& x : fit_)
    if (x.mag_weight > 0.0) e.push_back((sol_.L * (x.m - sol_.b)).norm() - 1.0);
  // The misfit's RMS over the readings within 5 robust sigma (those beyond, the robust loss sets aside): a
  // field that varies over the session shows in the tails as much as in the core.
  const double core = robust_sigma(e);
  double ss = 0.0;
  std::size_t used = 0;
  for (const double x : e)
    if (std::abs(x) <= 5.0 * core) ss += x * x, ++used;
  const double total = used ? std::sqrt(ss / double(used)) : core;
  // The noise of |h| from successive readings (differences of a rotation-invariant quantity: motion does
  // not enter), over every reading in file order.
  std::vector<double> d;
  for (std::size_t k = 1; k < samples_.size(); ++k)
    d.push_back((sol_.L * (samples_[k].m - sol_.b)).norm() - (sol_.L * (samples_[k - 1].m - sol_.b)).norm());
  const double noise = robust_sigma(d) / std::sqrt(2.0);
  // The excess variance only where it is beyond its own sampling error (one standard error of a robust
  // variance estimate from n residuals, about 1.65 sqrt(2 / n) of it): a clean session adds nothing.
  const double excess = total * total - noise * noise;
  const double excess_se = 1.65 * std::sqrt(2.0 / double(std::max<std::size_t>(1, e.size()))) * noise * noise;
  rep().systematic_sigma = excess > excess_se ? std::sqrt(excess) : 0.0;
  rep().correlation_inflation = correlation_inflation(e);
  if (!sol_.covariance_ok) return;
  sol_.covariance = rep().correlation_inflation * sol_.covariance +
                    systematic_covariance(pr_, fit_, sol_, rep().systematic_sigma);
}

/// HH13: auto returns the readings as recorded where the correction is not larger than what the session's
/// own field variation and noise could make (a chi^2 test of the offset and the shape's departure from a
/// sphere at the significance option), or where it predicts the held-out readings no better.
Step HandheldRun::judge_against_recorded() {
  if (o_.model != HandheldModel::kAuto || !sol_.covariance_ok) return std::nullopt;
  const bool with_shape = model_ != HandheldModel::kSphere;
  const int dof = with_shape ? 8 : 3;
  Eigen::MatrixXd C;
  Eigen::VectorXd t;
  const double chi2 = correction_chi2(with_shape, dof, &C, &t);
  rep().offset_significance = chi2;
  rep().offset_significance_limit = chi2_quantile(dof, o_.significance);
  const bool predicts_better =
      !recorded_cv_.ok || !chosen_cv_.ok || chosen_cv_.magnitude_rms < recorded_cv_.magnitude_rms;
  if (with_shape && rep().coverage < o_.full_coverage) {
    // HH13: with the directions partly covered, the shape must be shown: its departure from a sphere
    // alone (5) against its quantile, else the sphere, whose offset a partial shape cannot pull.
    const Eigen::MatrixXd Cs = C.bottomRightCorner(5, 5);
    const Eigen::VectorXd ts = t.tail(5);
    const double chi2_shape = ts.dot(Cs.completeOrthogonalDecomposition().solve(ts));
    if (chi2_shape <= chi2_quantile(5, o_.significance)) {
      rep().auto_reason += fmt::format(
          "; then the sphere: the directions are {:.0f} % covered and the shape's departure from a sphere "
          "is "
          "not shown (chi^2 {:.1f} over 5, {:.1f} needed)",
          100 * rep().coverage, chi2_shape, chi2_quantile(5, o_.significance));
      model_ = HandheldModel::kSphere;
      rep_regularised_ = false;
      for (auto& c : rep().candidates) c.chosen = false;
      if (Step x = fit_model()) return x;
      return judge_against_recorded();
    }
  }
  if (chi2 > rep().offset_significance_limit && predicts_better) {
    for (auto& c : rep().candidates) c.chosen = c.model == to_string(model_);
    return std::nullopt;
  }
  take_recorded(with_shape, predicts_better, chi2, dof);
  return std::nullopt;
}

/// The correction's significance: chi^2 of its offset and, `with_shape`, its shape's departure from a sphere
/// (`dof` of them, in `t_out`) against their covariance (`C_out`).
double HandheldRun::correction_chi2(bool with_shape, int dof, Eigen::MatrixXd* C_out,
                                    Eigen::VectorXd* t_out) const {
  auto theta = [&](const Mat3& L, const Vec3& b) {
    Eigen::VectorXd t(dof);
    t.head<3>() = b;
    if (with_shape) t.tail<5>() = shape_departure(L);
    return t;
  };
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(dof, 12);
  J.block<3, 3>(0, 9).setIdentity();
  if (with_shape)
    for (int k = 0; k < 9; ++k) {
      const double h = 1e-6 * std::max(1e-12, sol_.L.cwiseAbs().maxCoeff());
      Mat3 Lp = sol_.L, Lm = sol_.L;
      Lp(k / 3, k % 3) += h;
      Lm(k / 3, k % 3) -= h;
      J.block<5, 1>(3, k) = (shape_departure(Lp) - shape_departure(Lm)) / (2 * h);
    }
  Eigen::MatrixXd& C = *C_out;
  C = J * sol_.covariance.topLeftCorner(12, 12) * J.transpose();
  Eigen::VectorXd& t = *t_out;
  t = theta(sol_.L, sol_.b);
  return t.dot(C.completeOrthogonalDecomposition().solve(t));
}

/// Auto's choice of the readings as recorded (HH13), and why: the correction not significant, or predicting
/// the held-out readings no better.
void HandheldRun::take_recorded(bool with_shape, bool predicts_better, double chi2, int dof) {
  for (auto& c : rep().candidates) c.chosen = c.model == "none";
  rep().auto_reason = fmt::format(
      "none: the readings as recorded. {}'s correction (offset {:.3g} LSB{}) {}; so the session does not "
      "show "
      "the magnetometer to need it (the field varies by {:.2f} % beyond the noise over the session, which "
      "a "
      "fit takes for a correction)",
      to_string(model_), sol_.b.norm(),
      with_shape ? fmt::format(", shape {:.2f} % from a sphere", 100 * shape_departure(sol_.L).norm()) : "",
      !predicts_better ? fmt::format("predicts the held-out readings no better ({:.3f} % against {:.3f} %)",
                                     100 * chosen_cv_.magnitude_rms, 100 * recorded_cv_.magnitude_rms)
                       : fmt::format("is within what the session's own variation could make (chi^2 {:.1f} "
                                     "over {} parameters, {:.1f} needed at {:g})",
                                     chi2, dof, rep().offset_significance_limit, o_.significance),
      100 * rep().systematic_sigma);
  recorded_ = true;
  rep().model = "none";
  rep().aligned = false;
  rep().align_reason = "not aligned: the readings as recorded are returned";
  rep().regularised = false;
  double mean = 0.0;
  const std::vector<Vec3> mags = weighted_mags(fit_);
  for (const Vec3& m : mags) mean += m.norm() / double(mags.size());
  sol_.L = Mat3::Identity() / mean;
  sol_.b = Vec3::Zero();
  sol_.I = mean_dip(fit_, sol_.L, sol_.b);
  rep().dip_deg = rep().dip_measured ? rad2deg(sol_.I) : NAN;
}

}  // namespace compasscal::handheld_detail
