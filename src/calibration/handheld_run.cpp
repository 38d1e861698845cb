#include "handheld_run.hpp"

#include "handheld_checks.hpp"

#include "compasscal/core/phases.hpp"
#include "compasscal/core/poses.hpp"
#include "handheld_fit.hpp"
#include "handheld_select.hpp"

#include <fmt/format.h>

#include <Eigen/Dense>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>

namespace compasscal::handheld_detail {

namespace {

/// Median of |x| times 1.4826: a standard deviation robust to outliers.
double robust_sigma(std::vector<double> x) {
  if (x.empty()) return 0.0;
  for (double& v : x) v = std::abs(v);
  std::nth_element(x.begin(), x.begin() + long(x.size() / 2), x.end());
  return 1.4826 * x[x.size() / 2];
}

/// The symmetric square root: L = Q^(1/2).
Mat3 sqrt_of(const Mat3& Q) {
  const Eigen::SelfAdjointEigenSolver<Mat3> eig(Q);
  return eig.eigenvectors() * eig.eigenvalues().cwiseSqrt().asDiagonal() * eig.eigenvectors().transpose();
}

/// The rotation of L's polar decomposition L = U P (P symmetric positive definite).
Mat3 polar_rotation(const Mat3& L) {
  const Eigen::JacobiSVD<Mat3> svd(L, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Mat3 U = svd.matrixU() * svd.matrixV().transpose();
  if (U.determinant() < 0) {
    Mat3 D = Mat3::Identity();
    D(2, 2) = -1;
    U = svd.matrixU() * D * svd.matrixV().transpose();
  }
  return U;
}

Vec3 rotation_vector_deg(const Mat3& R) {
  const Eigen::AngleAxisd aa(R);
  return rad2deg(aa.angle()) * aa.axis();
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

/// "turn it nose down (...); roll it onto its left side (...)": the advice of a coverage's largest missing
/// regions, at most `max` of them.
std::string advice_of(const DirectionCoverage& c, std::size_t max = 4) {
  std::string out;
  for (std::size_t i = 0; i < c.missing.size() && i < max; ++i) out += (i ? "; " : "") + c.missing[i].advice;
  return out;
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

using Step = std::optional<CalibrationResult>;  // a refusal, or nullopt to go on

class HandheldRun {
 public:
  HandheldRun(const HandheldCalibrationOptions& options, const Session& session) : o_(options), s_(session) {
    r_.method = to_string(o_.model);
  }

  CalibrationResult run() {
    std::string error;
    if (!o_.validate(&error)) return refuse(CalibrationStatus::kBadOptions, error);
    r_.handheld.emplace();
    for (Step (HandheldRun::*step)() :
         {&HandheldRun::select_rows, &HandheldRun::check_saturation, &HandheldRun::find_poses,
          &HandheldRun::accelerometer_from_poses, &HandheldRun::find_rests,
          &HandheldRun::accelerometer_from_rests, &HandheldRun::collect_samples,
          &HandheldRun::decide_alignment, &HandheldRun::fit_sphere_and_coverage, &HandheldRun::balance,
          &HandheldRun::choose_model, &HandheldRun::fit_model, &HandheldRun::judge_against_recorded,
          &HandheldRun::check_spreads})
      if (Step refusal = (this->*step)()) return *refusal;
    estimate_magnetometer_lag();
    write_compass();
    write_parameters();
    write_words();
    return r_;
  }

 private:
  HandheldReport& rep() { return *r_.handheld; }

  CalibrationResult refuse(CalibrationStatus status, std::string message, std::string parameter = {},
                           std::size_t line = 0) const {
    CalibrationResult r = r_;
    r.status = status;
    r.message = std::move(message);
    r.hint.parameter = std::move(parameter);
    r.hint.line = line;
    return r;
  }

  /// The readings fitted: every row but the platform protocol's evaluation phase.
  Step select_rows() {
    rows_.reserve(s_.readings.size());
    for (const Reading& x : s_.readings)
      if (x.phase != kPhaseEval) rows_.push_back(&x);
    if (int(rows_.size()) < o_.min_samples)
      return refuse(CalibrationStatus::kInsufficientData,
                    fmt::format("{} readings: the hand-held methods need {} or more, in as many orientations "
                                "of the case as possible",
                                rows_.size(), o_.min_samples));
    return std::nullopt;
  }

  /// K5: saturation at a known level (the options, else the session's metadata) or clipping at an unknown
  /// one.
  Step check_saturation() {
    if (const auto f = saturation_finding(s_, o_.mag_saturation_lsb, o_.acc_saturation_lsb))
      return refuse(f->status, f->message, f->hint.parameter, f->hint.line);
    return std::nullopt;
  }

  /// HH6: the static pose segments, runs of consecutive readings of one pose name; the noise per reading from
  /// their repeats (pooled within-segment standard deviation per axis).
  Step find_poses() {
    std::map<std::string, int> placements;
    segment_of_.assign(rows_.size(), -1);
    std::string previous;
    for (std::size_t i = 0; i < rows_.size(); ++i) {
      const Reading* x = rows_[i];
      if (!x->pose.empty() && !is_pose_name(x->pose))
        return refuse(
            CalibrationStatus::kInsufficientData,
            fmt::format("pose '{}' is not one of level, back, left, right, nose_up, nose_down", x->pose),
            "pose", x->line);
      if (!x->pose.empty() && x->pose != previous) {
        PoseSegment g;
        g.pose = x->pose;
        g.placement = placements[x->pose]++;
        g.first_line = x->line;
        rep().poses.push_back(g);
      }
      previous = x->pose;
      if (x->pose.empty()) continue;
      PoseSegment& g = rep().poses.back();
      segment_of_[i] = int(rep().poses.size()) - 1;
      ++g.readings;
      g.mean_acc += x->acc;
      g.mean_mag += x->mag;
    }
    double mag_ss = 0.0, acc_ss = 0.0;
    int dof = 0;
    for (PoseSegment& g : rep().poses) {
      g.mean_acc /= g.readings;
      g.mean_mag /= g.readings;
      dof += 3 * (g.readings - 1);
    }
    for (std::size_t i = 0; i < rows_.size(); ++i)
      if (segment_of_[i] >= 0) {
        const PoseSegment& g = rep().poses[std::size_t(segment_of_[i])];
        mag_ss += (rows_[i]->mag - g.mean_mag).squaredNorm();
        acc_ss += (rows_[i]->acc - g.mean_acc).squaredNorm();
      }
    mag_noise_ = dof > 0 ? std::sqrt(mag_ss / dof) : 0.0;
    acc_noise_ = dof > 0 ? std::sqrt(acc_ss / dof) : 0.0;
    return std::nullopt;
  }

  /// HH6: the accelerometer's 12 parameters against the case from the poses.
  Step accelerometer_from_poses() {
    rep().accel_protocol = "none";
    rep().heading_frame = "magnetometer";
    if (!s_.has_acc || rep().poses.empty() || o_.acc_calibration == "given") return std::nullopt;
    const PoseFit pf = fit_poses(rep().poses, acc_noise_);
    if (!pf.ok) {
      r_.notes.push_back("the poses do not calibrate the accelerometer: " + pf.message);
      acc_failure_ = pf.message;
      return std::nullopt;
    }
    A_ = pf.A;
    A0_ = pf.A0;
    acc_cov_ = pf.covariance;
    acc_calibrated_ = true;
    rep().accel_protocol = pf.tilt_fitted ? "six-poses-twice" : "six-poses";
    rep().surface_tilt_deg = pf.tilt_deg;
    rep().pose_residual_rms_g = pf.residual_rms_g;
    rep().heading_frame = "case";
    r_.notes.push_back(
        pf.tilt_fitted
            ? fmt::format("accelerometer: 12 parameters against the case from the six poses, each placed "
                          "twice turned 180 deg; the surface's tilt fitted as a nuisance: {:.3f} deg",
                          pf.tilt_deg)
            : "accelerometer: 12 parameters against the case from the six poses, each placed once: a surface "
              "out of level by t tilts the accelerometer's frame by about t (place each pose twice, turned "
              "180 deg about the vertical, to cancel it)");
    return std::nullopt;
  }

  /// HH7: which readings are at rest. The poses are; of the others, those of the static segments (K6: runs of
  /// 10 or more consecutive readings whose accelerometer axes stay within a band of 6 sigma, capped at
  /// static_tolerance_g). `readings` takes any reading by its calibrated |f| alone, which a reading in motion
  /// can pass; `auto` takes the segments where they hold 12 readings or more, and single readings only in a
  /// session without times (readings taken one at a time, each at rest by protocol).
  Step find_rests() {
    in_rest_.assign(rows_.size(), 0);
    if (!s_.has_acc) return std::nullopt;
    std::size_t resting = 0;
    if (o_.at_rest != "readings") {
      Session free;
      free.readings.reserve(rows_.size());
      free.has_acc = true;
      free.has_time = s_.has_time;
      std::vector<std::size_t> row_of;
      std::vector<double> norms;
      for (std::size_t i = 0; i < rows_.size(); ++i)
        if (segment_of_[i] < 0) {
          free.readings.push_back(*rows_[i]);
          row_of.push_back(i);
          norms.push_back(rows_[i]->acc.norm());
        }
      if (norms.size() >= 10) {
        std::nth_element(norms.begin(), norms.begin() + long(norms.size() / 2), norms.end());
        StaticOptions so;
        so.acc_noise = std::min(estimate_noise(free, true),
                                o_.static_tolerance_g * norms[norms.size() / 2] / so.k_noise);
        for (const StaticSegment& g : static_segments(free, so)) {
          ++rep().static_segments;
          for (std::size_t k = g.span.first; k <= g.span.last; ++k) in_rest_[row_of[k]] = 1;
          resting += g.span.count();
        }
      }
      by_segments_ = o_.at_rest == "segments" || resting >= 12;
      if (o_.at_rest == "segments" && norms.size() < 10)
        return refuse(CalibrationStatus::kInsufficientData,
                      "--at-rest segments: fewer than 10 readings outside the poses, so no static segment");
    }
    for (std::size_t i = 0; i < rows_.size(); ++i)
      if (segment_of_[i] >= 0) in_rest_[i] = 1;
    return std::nullopt;
  }

  bool may_be_at_rest(std::size_t i) const { return !by_segments_ || in_rest_[i]; }

  /// HH7: without poses, the accelerometer's offset and scale per axis from the readings at rest; or, asked
  /// for, the accelerometer as given (already in g).
  Step accelerometer_from_rests() {
    if (!s_.has_acc || acc_calibrated_) return std::nullopt;
    std::vector<Vec3> acc;
    for (std::size_t i = 0; i < rows_.size(); ++i)
      if (may_be_at_rest(i)) acc.push_back(rows_[i]->acc);
    if (o_.acc_calibration == "given") {
      std::vector<double> norms;
      for (const Vec3& a : acc) norms.push_back(a.norm());
      const double med = norms.empty() ? 0.0 : robust_sigma(norms) / 1.4826;
      if (!(std::abs(med - 1.0) <= 0.05))
        return refuse(CalibrationStatus::kBadOptions,
                      norms.empty()
                          ? std::string("the accelerometer as given: no reading at rest to check its unit by")
                          : fmt::format("the accelerometer as given: its readings at rest have |f| = {:.4g} "
                                        "(median), not 1 g; give its unit (--acc-unit m/s2 for m/s^2) or let "
                                        "compasscal calibrate it",
                                        med),
                      "acc_unit");
      acc_calibrated_ = true;
      rep().accel_protocol = "given";
      rep().heading_frame = "accelerometer-axes";
      r_.notes.push_back(fmt::format(
          "accelerometer used as given (|f| at rest {:.4f} g, median): its own errors are not estimated, and "
          "heading is relative to its axes",
          med));
      return std::nullopt;
    }
    // The readings at rest are those whose calibrated |f| is within static_tolerance_g of 1 g: found by
    // fitting all, keeping those, and fitting again (twice).
    StaticFit sf = fit_static(acc);
    for (int pass = 0; pass < 2 && sf.ok; ++pass) {
      std::vector<Vec3> still;
      for (const Vec3& a : acc)
        if (std::abs((sf.A * a + sf.A0).norm() - 1.0) <= o_.static_tolerance_g) still.push_back(a);
      sf = fit_static(still);
    }
    if (!sf.ok) {
      acc_failure_ = fmt::format(
          "{} (from {} readings at rest{})", sf.message, acc.size(),
          by_segments_ ? fmt::format(" in {} static segments", rep().static_segments) : std::string());
      r_.notes.push_back("accelerometer not calibrated: " + acc_failure_);
      return std::nullopt;
    }
    A_ = sf.A;
    A0_ = sf.A0;
    acc_cov_ = sf.covariance;
    acc_calibrated_ = true;
    rep().accel_protocol = by_segments_ ? "static-segments" : "static-readings";
    rep().heading_frame = "accelerometer-axes";
    r_.notes.push_back(
        "accelerometer: offset and scale of each axis only, from the readings at rest (" +
        (by_segments_ ? fmt::format("in {} static segments, ", rep().static_segments) : std::string()) +
        fmt::format("|f| within {} g", o_.static_tolerance_g) +
        " of 1 g); its rotation to the case is unknown, so heading is relative to the accelerometer's own "
        "axes (rest the case on its six faces, the `pose` column, to calibrate it against the case)");
    return std::nullopt;
  }

  Vec3 calibrated_acc(const Reading& x) const { return A_ * x.acc + A0_; }

  /// Every reading as a sample of the fit; at rest, with its calibrated down direction.
  Step collect_samples() {
    samples_.reserve(rows_.size());
    for (std::size_t i = 0; i < rows_.size(); ++i) {
      FitSample x;
      x.m = rows_[i]->mag;
      x.line = rows_[i]->line;
      if (acc_calibrated_ && may_be_at_rest(i)) {
        const Vec3 f = calibrated_acc(*rows_[i]);
        if (std::abs(f.norm() - 1.0) <= o_.static_tolerance_g && f.norm() > 0.0) {
          x.has_down = true;
          x.down = -f.normalized();
          downs_.push_back(x.down);
          ++rep().static_readings;
        }
      }
      samples_.push_back(x);
    }
    rep().samples = int(samples_.size());
    return std::nullopt;
  }

  /// HH5's rule: the alignment needs the down direction at rest to vary about every body axis.
  Step decide_alignment() {
    double down_spread = 0.0;
    if (downs_.size() >= 12) {
      Vec3 mean = Vec3::Zero();
      for (const Vec3& d : downs_) mean += d / double(downs_.size());
      Mat3 C = Mat3::Zero();
      for (const Vec3& d : downs_) C += (d - mean) * (d - mean).transpose() / double(downs_.size());
      down_spread = Eigen::SelfAdjointEigenSolver<Mat3>(C).eigenvalues().minCoeff();
    }
    const bool can_align = acc_calibrated_ && downs_.size() >= 12 && down_spread >= 0.02;
    const std::string rests = by_segments_
                                  ? fmt::format("{} readings at rest ({} static segments, {} poses)",
                                                downs_.size(), rep().static_segments, rep().poses.size())
                                  : fmt::format("{} readings at rest (by |f| alone)", downs_.size());
    why_not_align_ =
        !s_.has_acc ? "the session has no accelerometer columns"
        : !acc_calibrated_
            ? "the accelerometer is not calibrated: " + acc_failure_ +
                  "; rest the case still on its six faces (the `pose` column) to calibrate it, or, if it is "
                  "already calibrated (in g, or m/s^2 read with --acc-unit m/s2), use it as given "
                  "(--acc-calibration given)"
        : downs_.size() < 12
            ? fmt::format(
                  "{}: 12 or more are needed (in motion the accelerometer measures more than gravity, "
                  "so only readings at rest can align)",
                  rests)
            : fmt::format(
                  "the {} are all in nearly one attitude (smallest variance of the down direction "
                  "{:.4f}, 0.02 needed): rest the case still in several attitudes, tilted about every "
                  "axis",
                  rests, down_spread);
    if (o_.align == "accel" && !can_align)
      return refuse(
          CalibrationStatus::kNotIdentifiable,
          "the rotation between magnetometer and accelerometer is not determined: " + why_not_align_,
          "align");
    rep().aligned = o_.align == "accel" || (o_.align == "default" && can_align);
    rep().align_reason = rep().aligned ? "the magnetometer rotated into the accelerometer's frame from the "
                                         "constant field-gravity angle, the dip estimated"
                         : o_.align == "none" ? "alignment not asked for"
                                              : "not aligned: " + why_not_align_;
    return std::nullopt;
  }

  /// HH2 and K1: the sphere (the start, the coverage and auto's fallback), and the coverage of the field's
  /// directions that decides what the readings determine.
  Step fit_sphere_and_coverage() {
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
  Step balance() {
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
  std::optional<CandidateFit> fit_candidate(HandheldModel model, const std::vector<FitSample>& x) const {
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

  MlProblem problem(Shape shape, bool dip, int max_iterations) const {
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
  static std::vector<Vec3> weighted_mags(const std::vector<FitSample>& x) {
    std::vector<Vec3> m;
    m.reserve(x.size());
    for (const FitSample& s : x)
      if (s.mag_weight > 0.0) m.push_back(s.m);
    return m;
  }

  void set_sigmas(const MlSolution& x, const std::vector<FitSample>& samples, MlProblem* p) const {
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
  Step choose_model() {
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
            s +=
                fmt::format("{}{} {:.3f} %", i ? ", " : "", to_string(ladder[i]), 100 * cvs[i].magnitude_rms);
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
  Step fit_model() {
    rep().model = to_string(model_);
    // K2: three readings per parameter of the model fitted (the shape, the offset, and with the alignment
    // its rotation and the dip).
    const int p = (model_ == HandheldModel::kSphere ? 4 : 9) + (rep().aligned ? 4 : 0);
    const std::vector<Vec3> mags = weighted_mags(fit_);
    if (auto f = too_few_samples(mags.size(), p, rep().model + (rep().aligned ? " aligned" : "")))
      return refuse(f->status, f->message, "samples");
    Vec3 bs;
    double rs = 0.0;
    if (!fit_sphere(mags, &bs, &rs)) bs = b0_, rs = r0_;
    sol_.b = bs;
    sol_.L = Mat3::Identity() / rs;
    Shape shape = Shape::kScalar;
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
      return refuse(CalibrationStatus::kNotIdentifiable, "the fitted magnetometer matrix is singular",
                    "mag_T");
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

  CalibrationResult not_converged(const std::string& start) const {
    return refuse(
        CalibrationStatus::kNotConverged,
        fmt::format("the maximum-likelihood fit stopped without converging ({} after {} of at most {} "
                    "iterations, started from {}): try the ellipsoid or sphere method, the fit "
                    "without the alignment, or a session that covers more of the field's directions "
                    "(this one: {:.0f} % of the cells)",
                    sol_.termination, sol_.iterations, o_.max_iterations, start, 100.0 * rep_c()),
        "mag_T");
  }
  double rep_c() const { return r_.handheld->coverage; }

  /// HH13: the covariance of [vec L, b, I] for readings correlated in time and a field that varies beyond the
  /// noise: the fit's own, inflated for the residuals' correlation, plus the systematic part.
  void honest_covariance() {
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
      d.push_back((sol_.L * (samples_[k].m - sol_.b)).norm() -
                  (sol_.L * (samples_[k - 1].m - sol_.b)).norm());
    const double noise = robust_sigma(d) / std::sqrt(2.0);
    // The excess variance only where it is beyond its own sampling error (one standard error of a robust
    // variance estimate from n residuals, about 1.65 sqrt(2 / n) of it): a clean session adds nothing.
    const double excess = total * total - noise * noise;
    const double excess_se =
        1.65 * std::sqrt(2.0 / double(std::max<std::size_t>(1, e.size()))) * noise * noise;
    rep().systematic_sigma = excess > excess_se ? std::sqrt(excess) : 0.0;
    rep().correlation_inflation = correlation_inflation(e);
    if (!sol_.covariance_ok) return;
    sol_.covariance = rep().correlation_inflation * sol_.covariance +
                      systematic_covariance(pr_, fit_, sol_, rep().systematic_sigma);
  }

  /// HH13: auto returns the readings as recorded where the correction is not larger than what the session's
  /// own field variation and noise could make (a chi^2 test of the offset and the shape's departure from a
  /// sphere at the significance option), or where it predicts the held-out readings no better.
  Step judge_against_recorded() {
    if (o_.model != HandheldModel::kAuto || !sol_.covariance_ok) return std::nullopt;
    const bool with_shape = model_ != HandheldModel::kSphere;
    const int dof = with_shape ? 8 : 3;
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
    const Eigen::MatrixXd C = J * sol_.covariance.topLeftCorner(12, 12) * J.transpose();
    const Eigen::VectorXd t = theta(sol_.L, sol_.b);
    const double chi2 = t.dot(C.completeOrthogonalDecomposition().solve(t));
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
    return std::nullopt;
  }

  /// K3, K4: the field magnitude and the dip angle of the readings (docs/method-handheld-checks.md). A
  /// finding whose outlying readings are at most max_disturbed_fraction of those checked is a note
  /// (ellipsoid-ml's robust loss down-weights them); more is a refusal. A magnitude spread throughout refuses
  /// the ellipsoid models and is a note for the sphere and the readings as recorded. A dip finding refuses
  /// only an aligned fit; an aligned fit whose readings at rest scatter in angle beyond what rest allows is
  /// refused (the readings taken as at rest were in motion).
  Step check_spreads() {
    Session fitted;
    const Session* cs = &s_;
    if (rows_.size() != s_.readings.size()) {
      fitted = s_;
      fitted.readings.clear();
      for (const Reading* x : rows_) fitted.readings.push_back(*x);
      cs = &fitted;
    }
    std::vector<Vec3> h, f;
    h.reserve(samples_.size());
    f.reserve(samples_.size());
    std::size_t at_rest = 0;
    for (const FitSample& x : samples_) {
      h.push_back(sol_.L * (x.m - sol_.b));
      f.push_back(x.has_down ? Vec3(-x.down) : Vec3(Vec3::Zero()));
      at_rest += x.has_down;
    }
    const bool robust = model_ == HandheldModel::kEllipsoidMl && o_.loss != "none" && !recorded_;
    const bool loose = model_ == HandheldModel::kSphere || recorded_;
    const SpreadLimits limits;
    auto judge = [&](const SpreadCheck& c, std::size_t checked, bool wide, bool may_refuse,
                     const char* what) -> Step {
      if (!c.finding) return std::nullopt;
      const double fraction = checked ? double(c.outliers) / double(checked) : 0.0;
      if (may_refuse && (wide || fraction > o_.max_disturbed_fraction))
        return refuse(
            c.finding->status,
            wide ? c.finding->message
                 : fmt::format("{} ({:.0f} % of the readings beyond the noise: more than the {:.0f} % "
                               "a robust fit can set aside)",
                               c.finding->message, 100 * fraction, 100 * o_.max_disturbed_fraction),
            c.finding->hint.parameter, c.finding->hint.line);
      r_.notes.push_back(fmt::format(
          "{}: {}{}", what, c.finding->message,
          wide ? ""
          : robust
              ? fmt::format(" ({:.1f} % of the readings; the robust loss down-weights them)", 100 * fraction)
              : fmt::format(" ({:.1f} % of the readings; {} has no robust loss, so they pull the fit: use "
                            "ellipsoid-ml)",
                            100 * fraction, rep().model)));
      return std::nullopt;
    };
    const SpreadCheck mc = field_magnitude_check(*cs, h, limits);
    rep().magnitude_outliers = int(mc.outliers);
    if (!mc.segments.empty()) rep().magnitude_worst_span = mc.segments.front().where();
    const bool mag_wide = mc.median > 0 && mc.robust_std / mc.median > limits.max_relative_spread;
    if (Step x = judge(mc, samples_.size(), mag_wide, !(mag_wide && loose), "field magnitude")) return x;
    if (at_rest > 0) {
      const SpreadCheck dc = dip_check(*cs, h, f, limits);
      rep().dip_outliers = int(dc.outliers);
      if (!dc.segments.empty()) rep().dip_worst_span = dc.segments.front().where();
      // In motion the angle scatters by several degrees; at rest by the sensors' noise (a few tenths).
      // Readings taken as at rest by |f| alone are judged by the plain spread too.
      if (rep().aligned && (dc.robust_std > 0.5 * limits.max_dip_spread_deg ||
                            (!by_segments_ && dc.std > limits.max_dip_spread_deg)))
        return refuse(
            CalibrationStatus::kNotIdentifiable,
            fmt::format(
                "the rotation between magnetometer and accelerometer is not determined: the field-"
                "gravity angle scatters by {:.2f} deg (robust {:.2f} deg) over the {} readings taken as "
                "at rest, beyond what a compass at rest shows; they were in motion, where the "
                "accelerometer measures more than gravity{}",
                dc.std, dc.robust_std, at_rest,
                by_segments_ ? ""
                             : " (use --at-rest segments, and rest the case still in several attitudes)"),
            "align");
      if (Step x = judge(dc, at_rest, false, rep().aligned, "dip angle")) return x;
    }
    double sum = 0, sq = 0, asum = 0, asq = 0;
    int na = 0;
    for (std::size_t k = 0; k < h.size(); ++k) {
      const double n = h[k].norm();
      sum += n;
      sq += n * n;
      if (samples_[k].has_down) {
        const double a = rad2deg(std::asin(std::clamp(h[k].normalized().dot(samples_[k].down), -1.0, 1.0)));
        asum += a;
        asq += a * a;
        ++na;
      }
    }
    const double n = double(h.size());
    rep().magnitude_spread = std::sqrt(std::max(0.0, sq / n - (sum / n) * (sum / n))) / (sum / n);
    rep().dip_spread_deg = na > 1 ? std::sqrt(std::max(0.0, asq / na - (asum / na) * (asum / na))) : NAN;
    return std::nullopt;
  }

  /// HH14: the magnetometer's lag behind the accelerometer, where the session has times and motion.
  void estimate_magnetometer_lag() {
    if (!s_.has_time || !s_.has_acc) return;
    // The direction of the specific force needs no calibration: the raw one where the accelerometer is not
    // calibrated, |f| judged against its median.
    std::vector<double> norms;
    for (const Reading* x : rows_) norms.push_back(calibrated_acc(*x).norm());
    std::nth_element(norms.begin(), norms.begin() + long(norms.size() / 2), norms.end());
    const double unit = acc_calibrated_ ? 1.0 : norms[norms.size() / 2];
    if (!(unit > 0.0)) return;
    std::vector<double> t;
    std::vector<Vec3> h, down;
    for (std::size_t i = 0; i < rows_.size(); ++i) {
      t.push_back(rows_[i]->t_s);
      h.push_back(sol_.L * (rows_[i]->mag - sol_.b));
      const Vec3 f = calibrated_acc(*rows_[i]);
      down.push_back(std::abs(f.norm() / unit - 1.0) <= 0.05 && f.norm() > 0 ? Vec3(-f.normalized())
                                                                             : Vec3(Vec3::Zero()));
    }
    if (const auto lag = estimate_lag(t, h, down)) {
      rep().mag_lag_s = lag->lag_s;
      if (std::abs(lag->lag_s) > 0.0)
        r_.notes.push_back(fmt::format(
            "the magnetometer's readings lag the accelerometer's by {:.1f} ms (the field-gravity angle is "
            "most "
            "constant over {} readings near 1 g with the magnetometer shifted so: spread {:.2f} deg against "
            "{:.2f} deg unshifted); in motion, heading from these readings carries that lag",
            1e3 * lag->lag_s, lag->readings, lag->angle_std_deg, lag->angle_std_at_zero_deg));
    }
  }

  /// The compass: T = L^-1 = Mk Mo (S = I), the field in the local field's magnitude (He).
  void write_compass() {
    const Mat3 T = sol_.L.inverse();
    Compass& c = r_.compass;
    c.name = "handheld";
    c.mag.bias_lsb = sol_.b;
    for (int i = 0; i < 3; ++i) {
      c.mag.sensitivity_lsb_per_unit[i] = T.row(i).norm();
      c.mag.axes.row(i) = T.row(i).normalized();
    }
    c.mag.noise_lsb = mag_noise_ > 0.0 ? mag_noise_ : pr_.mag_sigma_lsb;
    c.acc.matrix = A_;
    c.acc.offset_g = A0_;
    c.acc.noise_lsb = acc_noise_;
    c.field.declination_deg = 0.0;
    c.field.inclination_deg = rep().dip_measured ? rep().dip_deg : 0.0;
    c.field.magnitude = 1.0;
    c.field.unit = "He";
  }

  /// P1: the core 26, then align_rot_x/y/z (the rotation U of L's polar decomposition, deg) and the surface
  /// tilt. Covariance: J C J^T with C that of [vec L, b, I, vec A, A0] (HH5b: the cross terms where aligned)
  /// and J by central differences in L (T = L^-1 and U are not linear in L), exact for the rest.
  void write_parameters() {
    ParameterVector& pv = r_.parameters;
    const Compass& c = r_.compass;
    pv = core_parameters(c.mag, c.acc, c.field);
    pv.value.conservativeResize(kCoreParameterCount + 3);
    const char* rot[3] = {"align_rot_x", "align_rot_y", "align_rot_z"};
    const Vec3 rv = rotation_vector_deg(polar_rotation(sol_.L));
    for (int i = 0; i < 3; ++i) {
      pv.names.push_back(rot[i]);
      pv.units.push_back("deg");
      pv.value[kCoreParameterCount + i] = rv[i];
    }
    const bool tilt = rep().surface_tilt_deg >= 0.0;
    if (tilt) {
      pv.names.push_back("surface_tilt");
      pv.units.push_back("deg");
      pv.value.conservativeResize(pv.size());
      pv.value[pv.size() - 1] = rep().surface_tilt_deg;
    }
    const int np = pv.size();
    Eigen::MatrixXd C = Eigen::MatrixXd::Zero(25, 25);
    if (sol_.covariance_ok) C.topLeftCorner(13, 13) = sol_.covariance;
    C.bottomRightCorner(12, 12) = acc_cov_;
    if (sol_.covariance_ok && rep().aligned && !acc_cov_.isZero(0.0)) add_accelerometer_uncertainty(&C);
    if (!rep().dip_measured) C(12, 12) = 0.0;
    auto outputs = [&](const Eigen::VectorXd& x) {
      Mat3 L;
      for (int i = 0; i < 9; ++i) L(i / 3, i % 3) = x[i];
      const Mat3 Ti = L.inverse();
      Eigen::VectorXd y = Eigen::VectorXd::Zero(np);
      for (int i = 0; i < 9; ++i) y[kParamMagT + i] = Ti(i / 3, i % 3);
      y.segment<3>(kParamMagB) = x.segment<3>(9);
      y.segment<12>(kParamAccA) = x.segment<12>(13);
      y[kParamI] = rad2deg(x[12]);
      y.segment<3>(kCoreParameterCount) = rotation_vector_deg(polar_rotation(L));
      return y;
    };
    Eigen::VectorXd x0(25);
    for (int i = 0; i < 9; ++i) x0[i] = sol_.L(i / 3, i % 3);
    x0.segment<3>(9) = sol_.b;
    x0[12] = sol_.I;
    for (int i = 0; i < 9; ++i) x0[13 + i] = A_(i / 3, i % 3);
    x0.segment<3>(22) = A0_;
    // b, I, A and A0 pass to the outputs linearly (I in degrees): their columns exactly; L's by differences.
    Eigen::MatrixXd J = Eigen::MatrixXd::Zero(np, 25);
    for (int i = 0; i < 3; ++i) J(kParamMagB + i, 9 + i) = 1.0;
    J(kParamI, 12) = rad2deg(1.0);
    for (int i = 0; i < 12; ++i) J(kParamAccA + i, 13 + i) = 1.0;
    for (int k = 0; k < 9; ++k) {
      if (C(k, k) <= 0.0) continue;
      const double h = 1e-6 * std::max(std::abs(x0[k]), std::sqrt(C(k, k)));
      Eigen::VectorXd xp = x0, xm = x0;
      xp[k] += h;
      xm[k] -= h;
      J.col(k) = (outputs(xp) - outputs(xm)) / (2 * h);
    }
    pv.covariance = J * C * J.transpose();
    if (!sol_.covariance_ok)
      r_.notes.push_back(
          "the magnetometer's covariance is not available: the data do not determine every parameter of the "
          "model (rank deficient)");
    if (tilt) pv.covariance(np - 1, np - 1) = 0.0;  // the tilt's own spread is not propagated
  }

  /// HH5b: the accelerometer's uncertainty carried into the magnetometer's estimate. The down directions of
  /// the dip residuals come from the calibrated accelerometer theta = [vec A, A0], so to first order the
  /// estimate x = [vec L, b, I] moves by S dtheta, S = -C_x M, M = sum_k w_k (dr_k/dx)^T (dr_k/dtheta) /
  /// sigma^2 over the dip residuals, C_x the covariance at a fixed accelerometer and w_k the robust loss's
  /// weight; then cov(x) = C_x + S C_theta S^T and cov(x, theta) = S C_theta.
  void add_accelerometer_uncertainty(Eigen::MatrixXd* C) const {
    const double sig2 = pr_.dip_sigma * pr_.dip_sigma, c2 = o_.loss_scale * o_.loss_scale;
    const double sin_i = std::sin(sol_.I), cos_i = std::cos(sol_.I);
    const bool cauchy = o_.loss == "cauchy", huber = o_.loss == "huber";
    std::size_t n_rest = 0;
    for (const FitSample& x : fit_) n_rest += x.has_down;
    Eigen::Matrix<double, 13, Eigen::Dynamic> X(13, Eigen::Index(n_rest));
    Eigen::Matrix<double, 12, Eigen::Dynamic> Y(12, Eigen::Index(n_rest));
    const Mat3 Lt = sol_.L.transpose();
    Eigen::Index col = 0;
    for (std::size_t i = 0; i < fit_.size(); ++i) {
      const FitSample& x = fit_[i];
      if (!x.has_down) continue;
      const Vec3 a = rows_[fit_index_[i]]->acc, d = x.m - sol_.b, w = sol_.L * d;
      const double nw = w.norm(), nf = (A_ * a + A0_).norm();
      const Vec3 u = w / nw;
      const double ud = u.dot(x.down), e2 = (ud - sin_i) * (ud - sin_i) / sig2;
      const double weight = cauchy ? 1.0 / (1.0 + e2 / c2) : huber && e2 > c2 ? std::sqrt(c2 / e2) : 1.0;
      const Vec3 g = (x.down - u * ud) / nw;              // d(u.down)/dw
      const Vec3 p = -(u - x.down * x.down.dot(u)) / nf;  // d(u.down)/df, down = -f/|f|
      const double s = weight / sig2;
      for (int k = 0; k < 9; ++k) {
        X(k, col) = s * g[k / 3] * d[k % 3];
        Y(k, col) = p[k / 3] * a[k % 3];
      }
      X.block<3, 1>(9, col) = -s * (Lt * g);
      X(12, col) = -s * cos_i;
      Y.block<3, 1>(9, col) = p;
      ++col;
    }
    const Eigen::Matrix<double, 13, 12> M = X * Y.transpose();
    const Eigen::Matrix<double, 13, 12> S = -sol_.covariance * M;
    C->topLeftCorner(13, 13) += S * acc_cov_ * S.transpose();
    C->topRightCorner(13, 12) = S * acc_cov_;
    C->bottomLeftCorner(12, 13) = (S * acc_cov_).transpose();
  }

  /// Quality, assumptions, notes and the one-line summary.
  void write_words() {
    HandheldReport& h = rep();
    CalibrationQuality& q = r_.quality;
    q.readings_used = h.samples;
    q.positions_used = h.samples;
    q.repeats_min = 1;
    q.repeats_max = 1;
    for (const PoseSegment& g : h.poses) q.repeats_max = std::max(q.repeats_max, g.readings);
    q.mag_noise_lsb = mag_noise_ > 0.0 ? mag_noise_ : pr_.mag_sigma_lsb;  // without poses: the fit's residual
    q.acc_noise_lsb = acc_noise_;
    r_.assumptions = {
        "the field is constant in magnitude and direction over the session (no moving magnets, no iron "
        "nearby "
        "changing); where it is not, its variation beyond the noise enters the uncertainty (HH13)",
        "the magnetometer is linear: raw = T h_b + b (docs/model.md M3), soft iron fixed to the case is part "
        "of T",
        "the declination is not observable without an azimuth reference: D is held at 0 (set it from a chart "
        "to get true heading)",
        "T is in LSB per local field magnitude (He): a hand-held session does not see the field's strength"};
    if (h.aligned)
      r_.assumptions.push_back(
          "readings at rest (" + std::string(by_segments_ ? "static segments and poses" : "|f| within ") +
          (by_segments_ ? std::string() : fmt::format("{} g of 1 g", o_.static_tolerance_g)) +
          ") measure gravity alone (the dip constraint)");
    if (h.model == "none")
      r_.notes.push_back("auto: " + h.auto_reason);
    else if (!h.auto_reason.empty())
      r_.notes.push_back("auto: " + h.auto_reason +
                         (h.aligned ? ", aligned to the accelerometer" : "; " + h.align_reason));
    if (h.heading_frame == "accelerometer-axes")
      r_.notes.push_back(
          "heading is relative to the accelerometer's own axes, not the case's: where the accelerometer is "
          "rotated in the case, heading is off by that rotation");
    if (!h.aligned && h.model != "none")
      r_.notes.push_back(
          "not aligned: the ellipsoid cannot see the rotation of the magnetometer triad relative to the case "
          "and the accelerometer; heading is off by that rotation (1-2 deg on typical compasses): " +
          (o_.align == "none"
               ? std::string("use --align accel with accelerometer columns and varied attitudes at rest")
               : why_not_align_));
    r_.notes.push_back("declination not estimated (no azimuth reference): heading is magnetic heading");
    if (!h.dip_measured)
      r_.notes.push_back("dip not estimated: no reading at rest with a calibrated accelerometer");
    if (h.coverage < 1.0 || (s_.has_acc && down_cov_.score < 1.0))
      r_.notes.push_back(
          fmt::format("coverage: the field's direction in {} of {} cells ({:.0f} %){}; to fill the gaps: {}",
                      h.coverage_cells, h.coverage_cells_total, 100 * h.coverage,
                      s_.has_acc ? fmt::format(", gravity's direction in {} of {} ({:.0f} %)",
                                               down_cov_.cells_hit, down_cov_.cells, 100 * down_cov_.score)
                                 : std::string(),
                      advice_of(words_down_ ? down_cov_ : field_cov_)));
    if (h.downweighted > 0 && !recorded_)
      r_.notes.push_back(fmt::format(
          "{} readings down-weighted by the robust loss (residual beyond {} sigma): a disturbance or motion",
          h.downweighted, o_.loss_scale));
    r_.status = CalibrationStatus::kOk;
    const ParameterVector& pv = r_.parameters;
    r_.message = fmt::format(
        "{}{}, {} readings ({} balanced over directions), accelerometer {}; field magnitude spread {:.2f} "
        "%{}",
        h.model == "none" ? "none (the readings as recorded)" : h.model,
        h.aligned ? " aligned to the accelerometer" : "", h.samples, h.balanced_samples, h.accel_protocol,
        100 * h.magnitude_spread,
        h.dip_measured ? fmt::format(", dip {:.3f} +- {:.3f} deg (spread {:.3f} deg)", h.dip_deg,
                                     pv.std_dev(kParamI), h.dip_spread_deg)
                       : std::string(", dip not measured"));
  }

  const HandheldCalibrationOptions& o_;
  const Session& s_;
  CalibrationResult r_;
  std::vector<const Reading*> rows_;
  std::vector<int> segment_of_;
  double mag_noise_ = 0.0, acc_noise_ = 0.0;
  Mat3 A_ = Mat3::Identity();
  Vec3 A0_ = Vec3::Zero();
  Eigen::Matrix<double, 12, 12> acc_cov_ = Eigen::Matrix<double, 12, 12>::Zero();
  bool acc_calibrated_ = false;
  std::string acc_failure_ = "the session's readings at rest do not determine it";
  std::vector<char> in_rest_;
  bool by_segments_ = false;
  std::vector<FitSample> samples_, fit_;
  std::vector<std::size_t> fit_index_;  ///< each of fit_'s index in samples_ and rows_
  std::vector<Vec3> downs_;
  std::string why_not_align_;
  Vec3 b0_ = Vec3::Zero();
  double r0_ = 0.0;
  DirectionCoverage field_cov_, down_cov_;
  bool words_down_ = false;
  HandheldModel model_ = HandheldModel::kEllipsoidMl;
  bool rep_regularised_ = false;
  CrossValidation recorded_cv_, chosen_cv_;
  bool recorded_ = false;
  MlProblem pr_;
  MlSolution sol_;
};

}  // namespace

CalibrationResult run_handheld(const HandheldCalibrationOptions& options, const Session& session) {
  return HandheldRun(options, session).run();
}

}  // namespace compasscal::handheld_detail
