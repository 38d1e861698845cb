// The hand-held calibration's steps that select the readings, calibrate the accelerometer (from the poses or
// the rests), find the readings at rest and decide the alignment; the helpers the steps share.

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

double robust_sigma(std::vector<double> x) {
  if (x.empty()) return 0.0;
  for (double& v : x) v = std::abs(v);
  std::nth_element(x.begin(), x.begin() + long(x.size() / 2), x.end());
  return 1.4826 * x[x.size() / 2];
}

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

std::string advice_of(const DirectionCoverage& c, std::size_t max) {
  std::string out;
  for (std::size_t i = 0; i < c.missing.size() && i < max; ++i) out += (i ? "; " : "") + c.missing[i].advice;
  return out;
}

CalibrationResult HandheldRun::run() {
  std::string error;
  if (!o_.validate(&error)) return refuse(CalibrationStatus::kBadOptions, error);
  r_.report->emplace<HandheldReport>();
  for (Step (HandheldRun::*step)() :
       {&HandheldRun::select_rows, &HandheldRun::check_saturation, &HandheldRun::find_poses,
        &HandheldRun::accelerometer_from_poses, &HandheldRun::find_rests,
        &HandheldRun::accelerometer_from_rests, &HandheldRun::collect_samples, &HandheldRun::decide_alignment,
        &HandheldRun::fit_sphere_and_coverage, &HandheldRun::balance, &HandheldRun::choose_model,
        &HandheldRun::fit_model, &HandheldRun::judge_against_recorded, &HandheldRun::check_spreads})
    if (Step refusal = (this->*step)()) return *refusal;
  estimate_magnetometer_lag();
  write_compass();
  write_parameters();
  write_words();
  return r_;
}

CalibrationResult HandheldRun::refuse(CalibrationStatus status, std::string message, std::string parameter,
                                      std::size_t line) const {
  CalibrationResult r = r_;
  r.status = status;
  r.message = std::move(message);
  r.hint.parameter = std::move(parameter);
  r.hint.line = line;
  return r;
}

/// The readings fitted: every row but the platform protocol's evaluation phase.
Step HandheldRun::select_rows() {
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
Step HandheldRun::check_saturation() {
  if (const auto f = saturation_finding(s_, o_.mag_saturation_lsb, o_.acc_saturation_lsb))
    return refuse(f->status, f->message, f->hint.parameter, f->hint.line);
  return std::nullopt;
}

/// HH6: the static pose segments, runs of consecutive readings of one pose name; the noise per reading from
/// their repeats (pooled within-segment standard deviation per axis).
Step HandheldRun::find_poses() {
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
  PooledNoise mag, acc;
  for (PoseSegment& g : rep().poses) {
    g.mean_acc /= g.readings;
    g.mean_mag /= g.readings;
    mag.add_group(g.readings);
    acc.add_group(g.readings);
  }
  for (std::size_t i = 0; i < rows_.size(); ++i)
    if (segment_of_[i] >= 0) {
      const PoseSegment& g = rep().poses[std::size_t(segment_of_[i])];
      mag.add(rows_[i]->mag, g.mean_mag);
      acc.add(rows_[i]->acc, g.mean_acc);
    }
  mag_noise_ = mag.std_dev();
  acc_noise_ = acc.std_dev();
  return std::nullopt;
}

/// HH6: the accelerometer's 12 parameters against the case from the poses.
Step HandheldRun::accelerometer_from_poses() {
  rep().accel_protocol = "none";
  rep().heading_frame = HeadingFrame::kMagnetometer;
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
  rep().heading_frame = HeadingFrame::kCase;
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
Step HandheldRun::find_rests() {
  in_rest_.assign(rows_.size(), 0);
  if (!s_.has_acc) return std::nullopt;
  std::size_t resting = 0;
  if (o_.at_rest != AtRest::kReadings) {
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
      so.acc_noise =
          std::min(estimate_noise(free, true), o_.static_tolerance_g * norms[norms.size() / 2] / so.k_noise);
      for (const StaticSegment& g : static_segments(free, so)) {
        ++rep().static_segments;
        for (std::size_t k = g.span.first; k <= g.span.last; ++k) in_rest_[row_of[k]] = 1;
        resting += g.span.count();
      }
    }
    by_segments_ = o_.at_rest == AtRest::kSegments || resting >= 12;
    if (o_.at_rest == AtRest::kSegments && norms.size() < 10)
      return refuse(CalibrationStatus::kInsufficientData,
                    "--at-rest segments: fewer than 10 readings outside the poses, so no static segment");
  }
  for (std::size_t i = 0; i < rows_.size(); ++i)
    if (segment_of_[i] >= 0) in_rest_[i] = 1;
  return std::nullopt;
}

/// HH7: without poses, the accelerometer's offset and scale per axis from the readings at rest; or, asked
/// for, the accelerometer as given (already in g).
Step HandheldRun::accelerometer_from_rests() {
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
    rep().heading_frame = HeadingFrame::kAccelerometerAxes;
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
  rep().heading_frame = HeadingFrame::kAccelerometerAxes;
  r_.notes.push_back(
      "accelerometer: offset and scale of each axis only, from the readings at rest (" +
      (by_segments_ ? fmt::format("in {} static segments, ", rep().static_segments) : std::string()) +
      fmt::format("|f| within {} g", o_.static_tolerance_g) +
      " of 1 g); its rotation to the case is unknown, so heading is relative to the accelerometer's own "
      "axes (rest the case on its six faces, the `pose` column, to calibrate it against the case)");
  return std::nullopt;
}

/// Every reading as a sample of the fit; at rest, with its calibrated down direction.
Step HandheldRun::collect_samples() {
  samples_.reserve(rows_.size());
  downs_.reserve(rows_.size());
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
Step HandheldRun::decide_alignment() {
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
  if (o_.align == HandheldAlign::kAccel && !can_align)
    return refuse(CalibrationStatus::kNotIdentifiable,
                  "the rotation between magnetometer and accelerometer is not determined: " + why_not_align_,
                  "align");
  rep().aligned = o_.align == HandheldAlign::kAccel || (o_.align == HandheldAlign::kDefault && can_align);
  rep().align_reason = rep().aligned ? "the magnetometer rotated into the accelerometer's frame from the "
                                       "constant field-gravity angle, the dip estimated"
                       : o_.align == HandheldAlign::kNone ? "alignment not asked for"
                                                          : "not aligned: " + why_not_align_;
  return std::nullopt;
}

CalibrationResult run_handheld(const HandheldCalibrationOptions& options, const Session& session) {
  return HandheldRun(options, session).run();
}

}  // namespace compasscal::handheld_detail
