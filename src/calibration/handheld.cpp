#include "compasscal/calibration/handheld.hpp"

#include "compasscal/calibration/handheld_checks.hpp"

#include "compasscal/core/phases.hpp"
#include "compasscal/core/poses.hpp"
#include "handheld_fit.hpp"

#include <fmt/format.h>

#include <Eigen/Dense>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>

namespace compasscal {

using handheld_detail::FitSample;
using handheld_detail::MlProblem;
using handheld_detail::MlSolution;
using handheld_detail::Shape;

const char* to_string(HandheldModel model) {
  switch (model) {
    case HandheldModel::kSphere:
      return "sphere";
    case HandheldModel::kEllipsoid:
      return "ellipsoid";
    case HandheldModel::kEllipsoidMl:
      return "ellipsoid-ml";
    case HandheldModel::kAuto:
      return "auto";
  }
  return "?";
}

std::optional<HandheldModel> handheld_model_from_string(const std::string& name) {
  for (HandheldModel m :
       {HandheldModel::kSphere, HandheldModel::kEllipsoid, HandheldModel::kEllipsoidMl, HandheldModel::kAuto})
    if (name == to_string(m)) return m;
  return std::nullopt;
}

bool HandheldCalibrationOptions::validate(std::string* error) const {
  auto fail = [error](std::string m) {
    if (error) *error = std::move(m);
    return false;
  };
  if (align != "default" && align != "accel" && align != "none")
    return fail(fmt::format("align '{}': default, accel or none", align));
  if (loss != "cauchy" && loss != "huber" && loss != "none")
    return fail(fmt::format("loss '{}': cauchy, huber or none", loss));
  if (!(loss_scale > 0.0)) return fail("the loss scale must be positive");
  if (max_iterations < 1) return fail("max_iterations must be at least 1");
  if (min_samples < 12) return fail("min_samples must be at least 12 (the 12 parameters of an aligned fit)");
  if (!(min_sphere_coverage >= 0.0 && min_sphere_coverage <= min_ellipsoid_coverage &&
        min_ellipsoid_coverage <= full_coverage && full_coverage <= 1.0))
    return fail(
        "coverage thresholds: 0 <= min_sphere_coverage <= min_ellipsoid_coverage <= full_coverage <= 1");
  if (!(max_disturbed_fraction >= 0.0 && max_disturbed_fraction < 1.0))
    return fail("max_disturbed_fraction must be in [0, 1)");
  if (!(shape_prior > 0.0)) return fail("the shape prior must be positive");
  if (!(static_tolerance_g > 0.0 && static_tolerance_g < 0.5))
    return fail("the static tolerance must be between 0 and 0.5 g");
  if (at_rest != "auto" && at_rest != "segments" && at_rest != "readings")
    return fail(fmt::format("at rest '{}': auto, segments or readings", at_rest));
  return true;
}

bool fit_sphere(const std::vector<Vec3>& m, Vec3* b, double* r) {
  if (m.size() < 4) return false;
  // |m|^2 = 2 b.m + c, c = r^2 - |b|^2, centred on the mean for conditioning.
  Vec3 mean = Vec3::Zero();
  for (const Vec3& x : m) mean += x / double(m.size());
  Eigen::Matrix4d N = Eigen::Matrix4d::Zero();
  Eigen::Vector4d rhs = Eigen::Vector4d::Zero();
  for (const Vec3& x : m) {
    const Vec3 d = x - mean;
    const Eigen::Vector4d row(2 * d.x(), 2 * d.y(), 2 * d.z(), 1.0);
    N += row * row.transpose();
    rhs += row * d.squaredNorm();
  }
  const Eigen::FullPivLU<Eigen::Matrix4d> lu(N);
  if (lu.rank() < 4) return false;
  const Eigen::Vector4d x = lu.solve(rhs);
  const Vec3 bc = x.head<3>();
  const double r2 = x[3] + bc.squaredNorm();
  if (!(r2 > 0.0)) return false;
  *b = mean + bc;
  *r = std::sqrt(r2);
  return true;
}

namespace {
/// The mean c of the readings and their RMS distance s from it (the normalisation x' = (x - c) / s of the
/// algebraic fits); false when s is not positive.
bool centre_and_spread(const std::vector<Vec3>& m, Vec3* c, double* s) {
  *c = Vec3::Zero();
  for (const Vec3& x : m) *c += x / double(m.size());
  *s = 0.0;
  for (const Vec3& x : m) *s += (x - *c).squaredNorm() / double(m.size());
  *s = std::sqrt(*s);
  return *s > 0.0;
}
}  // namespace

bool fit_diagonal(const std::vector<Vec3>& m, Vec3* b, Vec3* q) {
  if (m.size() < 6) return false;
  // Normalised coordinates x' = (x - c) / s; a x^2 + b y^2 + c z^2 + 2 p x + 2 q y + 2 r z = 1 by linear
  // least squares, then the centre x0_i = -p_i / a_i and sum a_i (x_i - x0_i)^2 = G = 1 + sum a_i x0_i^2.
  Vec3 c;
  double s = 0.0;
  if (!centre_and_spread(m, &c, &s)) return false;
  using Vec6 = Eigen::Matrix<double, 6, 1>;
  Eigen::Matrix<double, 6, 6> N = Eigen::Matrix<double, 6, 6>::Zero();
  Vec6 rhs = Vec6::Zero();
  for (const Vec3& xr : m) {
    const Vec3 x = (xr - c) / s;
    Vec6 row;
    row << x.x() * x.x(), x.y() * x.y(), x.z() * x.z(), 2 * x.x(), 2 * x.y(), 2 * x.z();
    N += row * row.transpose();
    rhs += row;
  }
  const Eigen::FullPivLU<Eigen::Matrix<double, 6, 6>> lu(N);
  if (lu.rank() < 6) return false;
  const Vec6 v = lu.solve(rhs);
  const Vec3 a = v.head<3>();
  if (!(a.minCoeff() > 0.0)) return false;
  const Vec3 x0 = -v.tail<3>().cwiseQuotient(a);
  const double G = 1.0 + a.dot(x0.cwiseProduct(x0));
  if (!(G > 0.0)) return false;
  *b = c + s * x0;
  *q = a / (G * s * s);
  return b->allFinite() && q->allFinite();
}

bool fit_ellipsoid(const std::vector<Vec3>& m, Vec3* b, Mat3* Q) {
  if (m.size() < 9) return false;
  // Normalised coordinates x' = (x - c) / s for conditioning; the quadric
  //   a x^2 + b y^2 + c z^2 + 2f yz + 2g xz + 2h xy + 2p x + 2q y + 2r z + d = 0
  // fitted with the constraint 4J - I^2 = 1 (I = a + b + c, J = ab + bc + ca - f^2 - g^2 - h^2), Li and
  // Griffiths 2004: the eigenvector of C1^-1 (S11 - S12 S22^-1 S21) with the positive eigenvalue.
  Vec3 c;
  double s = 0.0;
  if (!centre_and_spread(m, &c, &s)) return false;
  using Mat10 = Eigen::Matrix<double, 10, 10>;
  // S = sum D D^T over the design rows, gathered in batches for one rank update each.
  constexpr int kBatch = 128;
  Mat10 S = Mat10::Zero();
  Eigen::Matrix<double, 10, kBatch> D;
  const double inv_s = 1.0 / s;
  int fill = 0;
  for (std::size_t k = 0; k < m.size(); ++k) {
    const Vec3 x = (m[k] - c) * inv_s;
    D.col(fill) << x.x() * x.x(), x.y() * x.y(), x.z() * x.z(), 2 * x.y() * x.z(), 2 * x.x() * x.z(),
        2 * x.x() * x.y(), 2 * x.x(), 2 * x.y(), 2 * x.z(), 1.0;
    if (++fill == kBatch || k + 1 == m.size()) {
      S.selfadjointView<Eigen::Lower>().rankUpdate(D.leftCols(fill));
      fill = 0;
    }
  }
  S = S.selfadjointView<Eigen::Lower>();
  using Mat6 = Eigen::Matrix<double, 6, 6>;
  Mat6 C1 = Mat6::Zero();
  C1.topLeftCorner<3, 3>() << -1, 1, 1, 1, -1, 1, 1, 1, -1;
  C1.bottomRightCorner<3, 3>() = -4.0 * Eigen::Matrix3d::Identity();
  const Mat6 S11 = S.topLeftCorner<6, 6>();
  const Eigen::Matrix<double, 6, 4> S12 = S.topRightCorner<6, 4>();
  const Eigen::Matrix4d S22 = S.bottomRightCorner<4, 4>();
  const Eigen::FullPivLU<Eigen::Matrix4d> lu22(S22);
  if (lu22.rank() < 4) return false;
  const Eigen::Matrix<double, 4, 6> S22_S21 = lu22.solve(S12.transpose());
  const Mat6 Mred = S11 - S12 * S22_S21;
  const Eigen::EigenSolver<Mat6> es(C1.inverse() * Mred);
  // The eigenvector with v^T C1 v > 0 (an ellipsoid) and the least misfit v^T Mred v / v^T C1 v: the
  // positive eigenvalue of Li and Griffiths, chosen so that exact data (misfit 0, an eigenvalue that rounding
  // may make slightly negative) still give it.
  int best = -1;
  double best_cost = 0.0;
  for (int i = 0; i < 6; ++i) {
    if (std::abs(es.eigenvalues()[i].imag()) > 1e-9 * std::abs(es.eigenvalues()[i].real())) continue;
    const Eigen::Matrix<double, 6, 1> v = es.eigenvectors().col(i).real();
    const double c = v.dot(C1 * v);
    if (!(c > 0.0)) continue;
    const double cost = v.dot(Mred * v) / c;
    if (best < 0 || cost < best_cost) best = i, best_cost = cost;
  }
  if (best < 0) return false;
  const Eigen::Matrix<double, 6, 1> v1 = es.eigenvectors().col(best).real();
  const Eigen::Vector4d v2 = -S22_S21 * v1;
  Mat3 A;
  A << v1[0], v1[5], v1[4], v1[5], v1[1], v1[3], v1[4], v1[3], v1[2];
  const Vec3 n = v2.head<3>();
  const Eigen::FullPivLU<Mat3> luA(A);
  if (luA.rank() < 3) return false;
  const Vec3 bn = -luA.solve(n);
  const double k = bn.dot(A * bn) - v2[3];
  if (!(std::abs(k) > 0.0)) return false;
  const Mat3 Qn = A / k;  // (x' - bn)^T Qn (x' - bn) = 1
  const Eigen::SelfAdjointEigenSolver<Mat3> eig(Qn);
  if (!(eig.eigenvalues().minCoeff() > 0.0)) return false;
  *b = c + s * bn;
  *Q = Qn / (s * s);
  return b->allFinite() && Q->allFinite();
}

Mat3 ellipsoid_matrix(const Mat3& Q) {
  const Eigen::SelfAdjointEigenSolver<Mat3> eig(Q);
  return eig.eigenvectors() * eig.eigenvalues().cwiseSqrt().cwiseInverse().asDiagonal() *
         eig.eigenvectors().transpose();
}

namespace {

/// Median of |x| times 1.4826: a standard deviation robust to outliers.
double robust_sigma(std::vector<double> x) {
  if (x.empty()) return 0.0;
  for (double& v : x) v = std::abs(v);
  std::nth_element(x.begin(), x.begin() + long(x.size() / 2), x.end());
  return 1.4826 * x[x.size() / 2];
}

/// The symmetric square root's inverse: L = Q^(1/2).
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

CalibrationResult refuse(CalibrationResult r, CalibrationStatus status, std::string message,
                         std::string parameter = {}, std::size_t line = 0) {
  r.status = status;
  r.message = std::move(message);
  r.hint.parameter = std::move(parameter);
  r.hint.line = line;
  return r;
}

}  // namespace

CalibrationResult HandheldCalibrator::calibrate(const Session& session) const {
  const HandheldCalibrationOptions& o = options_;
  CalibrationResult r;
  r.method = to_string(o.model);
  std::string error;
  if (!o.validate(&error)) return refuse(r, CalibrationStatus::kBadOptions, error);
  HandheldReport& rep = r.handheld.emplace();

  // The readings fitted: every row but the platform protocol's evaluation phase.
  std::vector<const Reading*> rows;
  rows.reserve(session.readings.size());
  for (const Reading& x : session.readings)
    if (x.phase != kPhaseEval) rows.push_back(&x);
  if (int(rows.size()) < o.min_samples)
    return refuse(
        r, CalibrationStatus::kInsufficientData,
        fmt::format("{} readings: the hand-held methods need {} or more, in as many orientations of "
                    "the case as possible",
                    rows.size(), o.min_samples));
  // K5: saturation at a known level (the session's metadata) or clipping at an unknown one.
  if (const auto f = saturation_finding(session))
    return refuse(r, f->status, f->message, f->hint.parameter, f->hint.line);

  // HH6: the static pose segments, runs of consecutive readings of one pose name.
  std::map<std::string, int> placements;
  std::vector<int> segment_of(rows.size(), -1);
  std::string previous;
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const Reading* x = rows[i];
    if (!x->pose.empty() && !is_pose_name(x->pose))
      return refuse(
          r, CalibrationStatus::kInsufficientData,
          fmt::format("pose '{}' is not one of level, back, left, right, nose_up, nose_down", x->pose),
          "pose", x->line);
    if (!x->pose.empty() && x->pose != previous) {
      PoseSegment g;
      g.pose = x->pose;
      g.placement = placements[x->pose]++;
      g.first_line = x->line;
      rep.poses.push_back(g);
    }
    previous = x->pose;
    if (x->pose.empty()) continue;
    PoseSegment& g = rep.poses.back();
    segment_of[i] = int(rep.poses.size()) - 1;
    ++g.readings;
    g.mean_acc += x->acc;
    g.mean_mag += x->mag;
  }
  // Noise per reading from the pose segments' repeats (pooled within-segment standard deviation per axis).
  double mag_ss = 0.0, acc_ss = 0.0;
  int dof = 0;
  for (PoseSegment& g : rep.poses) {
    g.mean_acc /= g.readings;
    g.mean_mag /= g.readings;
    dof += 3 * (g.readings - 1);
  }
  for (std::size_t i = 0; i < rows.size(); ++i)
    if (segment_of[i] >= 0) {
      const PoseSegment& g = rep.poses[std::size_t(segment_of[i])];
      mag_ss += (rows[i]->mag - g.mean_mag).squaredNorm();
      acc_ss += (rows[i]->acc - g.mean_acc).squaredNorm();
    }
  const double mag_noise = dof > 0 ? std::sqrt(mag_ss / dof) : 0.0;
  const double acc_noise = dof > 0 ? std::sqrt(acc_ss / dof) : 0.0;

  // HH6 / HH7: the accelerometer.
  Mat3 A = Mat3::Identity();
  Vec3 A0 = Vec3::Zero();
  Eigen::Matrix<double, 12, 12> acc_cov = Eigen::Matrix<double, 12, 12>::Zero();
  bool acc_calibrated = false;
  rep.accel_protocol = "none";
  rep.heading_frame = "magnetometer";
  if (session.has_acc && !rep.poses.empty()) {
    const handheld_detail::PoseFit pf = handheld_detail::fit_poses(rep.poses, acc_noise);
    if (pf.ok) {
      A = pf.A;
      A0 = pf.A0;
      acc_cov = pf.covariance;
      acc_calibrated = true;
      rep.accel_protocol = pf.tilt_fitted ? "six-poses-twice" : "six-poses";
      rep.surface_tilt_deg = pf.tilt_deg;
      rep.pose_residual_rms_g = pf.residual_rms_g;
      rep.heading_frame = "case";
      r.notes.push_back(
          pf.tilt_fitted
              ? fmt::format("accelerometer: 12 parameters against the case from the six poses, each placed "
                            "twice turned 180 deg; the surface's tilt fitted as a nuisance: {:.3f} deg",
                            pf.tilt_deg)
              : "accelerometer: 12 parameters against the case from the six poses, each placed once: a "
                "surface "
                "out of level by t tilts the accelerometer's frame by about t (place each pose twice, turned "
                "180 deg about the vertical, to cancel it)");
    } else {
      r.notes.push_back("the poses do not calibrate the accelerometer: " + pf.message);
    }
  }
  // HH7: which readings are at rest. Where the readings outside the poses hold static segments (K6: runs of
  // 10 or more consecutive readings whose accelerometer axes stay within a band of 6 sigma, the band capped
  // at static_tolerance_g so that a session of single readings at unrelated attitudes has none), a log that
  // rests between turns, only the readings in those segments (and the poses) are; else each reading is taken
  // by its calibrated |f| alone. Either way a reading at rest has |f| within static_tolerance_g of 1 g.
  std::vector<char> in_rest(rows.size(), 0);
  bool by_segments = false;
  if (session.has_acc && o.at_rest != "readings") {
    Session free;
    free.readings.reserve(rows.size());
    free.has_acc = true;
    free.has_time = session.has_time;
    std::vector<std::size_t> row_of;
    std::vector<double> norms;
    for (std::size_t i = 0; i < rows.size(); ++i)
      if (segment_of[i] < 0) {
        free.readings.push_back(*rows[i]);
        row_of.push_back(i);
        norms.push_back(rows[i]->acc.norm());
      }
    if (norms.size() >= 10) {
      std::nth_element(norms.begin(), norms.begin() + long(norms.size() / 2), norms.end());
      StaticOptions so;
      so.acc_noise =
          std::min(estimate_noise(free, true), o.static_tolerance_g * norms[norms.size() / 2] / so.k_noise);
      std::size_t resting = 0;
      for (const StaticSegment& g : static_segments(free, so)) {
        ++rep.static_segments;
        for (std::size_t k = g.span.first; k <= g.span.last; ++k) in_rest[row_of[k]] = 1;
        resting += g.span.count();
      }
      by_segments = o.at_rest == "segments" || (o.at_rest == "auto" && resting >= 12);
    }
    if (o.at_rest == "segments" && !by_segments)
      return refuse(r, CalibrationStatus::kInsufficientData,
                    "--at-rest segments: fewer than 10 readings outside the poses, so no static segment");
    for (std::size_t i = 0; i < rows.size(); ++i)
      if (segment_of[i] >= 0) in_rest[i] = 1;
  }
  auto may_be_at_rest = [&](std::size_t i) { return !by_segments || in_rest[i]; };
  if (session.has_acc && !acc_calibrated) {
    // HH7: the readings at rest are those whose calibrated |f| is within static_tolerance_g of 1 g (among
    // those of the static segments when the rule above found them); found by fitting all, keeping those,
    // and fitting again (twice).
    std::vector<Vec3> acc;
    for (std::size_t i = 0; i < rows.size(); ++i)
      if (may_be_at_rest(i)) acc.push_back(rows[i]->acc);
    handheld_detail::StaticFit sf = handheld_detail::fit_static(acc);
    for (int pass = 0; pass < 2 && sf.ok; ++pass) {
      std::vector<Vec3> still;
      for (const Vec3& a : acc)
        if (std::abs((sf.A * a + sf.A0).norm() - 1.0) <= o.static_tolerance_g) still.push_back(a);
      sf = handheld_detail::fit_static(still);
    }
    if (sf.ok) {
      A = sf.A;
      A0 = sf.A0;
      acc_cov = sf.covariance;
      acc_calibrated = true;
      rep.accel_protocol = by_segments ? "static-segments" : "static-readings";
      rep.heading_frame = "accelerometer-axes";
      r.notes.push_back(
          "accelerometer: offset and scale of each axis only, from the readings at rest (" +
          (by_segments ? fmt::format("in {} static segments, ", rep.static_segments) : std::string()) +
          fmt::format("|f| within {} g", o.static_tolerance_g) +
          " of 1 g); its rotation to the case is unknown, so heading is relative to the accelerometer's own "
          "axes (rest the case on its six faces, the `pose` column, to calibrate it against the case)");
    } else {
      r.notes.push_back("accelerometer not calibrated: " + sf.message);
    }
  }
  std::vector<FitSample> samples;
  std::vector<Vec3> mags;
  std::vector<Vec3> downs;
  samples.reserve(rows.size());
  mags.reserve(rows.size());
  downs.reserve(rows.size());
  for (std::size_t i = 0; i < rows.size(); ++i) {
    FitSample x;
    x.m = rows[i]->mag;
    x.line = rows[i]->line;
    if (acc_calibrated && may_be_at_rest(i)) {
      const Vec3 f = A * rows[i]->acc + A0;
      if (std::abs(f.norm() - 1.0) <= o.static_tolerance_g && f.norm() > 0.0) {
        x.has_down = true;
        x.down = -f.normalized();
        downs.push_back(x.down);
        ++rep.static_readings;
      }
    }
    samples.push_back(x);
    mags.push_back(x.m);
  }
  rep.samples = int(samples.size());

  // HH5's rule: alignment needs the down direction to vary about every body axis.
  double down_spread = 0.0;
  if (downs.size() >= 12) {
    Vec3 mean = Vec3::Zero();
    for (const Vec3& d : downs) mean += d / double(downs.size());
    Mat3 C = Mat3::Zero();
    for (const Vec3& d : downs) C += (d - mean) * (d - mean).transpose() / double(downs.size());
    down_spread = Eigen::SelfAdjointEigenSolver<Mat3>(C).eigenvalues().minCoeff();
  }
  const bool can_align = acc_calibrated && downs.size() >= 12 && down_spread >= 0.02;
  const std::string why_not_align =
      !session.has_acc    ? "the session has no accelerometer columns"
      : !acc_calibrated   ? "the accelerometer could not be calibrated"
      : downs.size() < 12 ? fmt::format("{} readings at rest: 12 or more are needed", downs.size())
                          : fmt::format(
                                "the attitudes do not vary enough (smallest variance of the down "
                                "direction {:.3f}, 0.02 needed: tilt the case about every axis)",
                                down_spread);
  if (o.align == "accel" && !can_align)
    return refuse(r, CalibrationStatus::kNotIdentifiable,
                  "the rotation between magnetometer and accelerometer is not determined: " + why_not_align,
                  "align");
  rep.aligned = o.align == "accel" || (o.align == "default" && can_align);
  rep.align_reason = rep.aligned
                         ? "the magnetometer rotated into the accelerometer's frame from the constant "
                           "field-gravity angle, the dip estimated"
                     : o.align == "none" ? "alignment not asked for"
                                         : "not aligned: " + why_not_align;

  // HH2: the sphere, always (the start, the coverage and auto's fallback).
  Vec3 b0;
  double r0 = 0.0;
  if (!fit_sphere(mags, &b0, &r0))
    return refuse(r, CalibrationStatus::kNotIdentifiable,
                  "the magnetometer readings do not determine a sphere (too few, or all in one plane)",
                  "mag_b");
  rep.radius_lsb = r0;
  // K1: the coverage of the field's directions in the case (m - b of the sphere) decides what the readings
  // determine; the advice is in terms of the down direction when there is an accelerometer (what a person
  // turning the case sees), else of the field's direction.
  std::vector<Vec3> field_dirs, down_dirs;
  field_dirs.reserve(rows.size());
  down_dirs.reserve(session.has_acc ? rows.size() : 0);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    field_dirs.push_back(samples[i].m - b0);
    if (session.has_acc) down_dirs.push_back(-(A * rows[i]->acc + A0));
  }
  const DirectionCoverage field_cov = direction_coverage(field_dirs, DirectionKind::kField);
  const DirectionCoverage down_cov =
      session.has_acc ? direction_coverage(down_dirs, DirectionKind::kDown) : DirectionCoverage{};
  const DirectionCoverage& words_cov = session.has_acc && !down_cov.missing.empty() ? down_cov : field_cov;
  rep.coverage = field_cov.score;
  rep.coverage_cells = field_cov.cells_hit;
  rep.coverage_cells_total = field_cov.cells;
  rep.down_coverage = session.has_acc ? down_cov.score : -1.0;
  for (const MissingRegion& m : words_cov.missing) rep.missing_directions.push_back(m.advice);
  {
    const bool sphere_only = o.model == HandheldModel::kSphere || o.model == HandheldModel::kAuto;
    const double need = sphere_only ? o.min_sphere_coverage : o.min_ellipsoid_coverage;
    if (auto f = coverage_finding(field_cov, DirectionKind::kField, {1, need, 4})) {
      std::string msg = fmt::format(
          "{}: {}", sphere_only ? "the sphere is not determined" : "the ellipsoid is not determined",
          f->message);
      if (&words_cov == &down_cov)
        msg += fmt::format("; the accelerometer's direction of gravity covers {} of {} directions: {}",
                           down_cov.cells_hit, down_cov.cells, advice_of(down_cov));
      return refuse(r, f->status, msg, f->hint.parameter);
    }
  }

  HandheldModel model = o.model;
  if (model == HandheldModel::kAuto) {
    if (rep.coverage < o.min_ellipsoid_coverage) {
      model = HandheldModel::kSphere;
      rep.auto_reason = fmt::format(
          "sphere: the readings cover {:.0f} % of the directions, below {:.0f} %: an "
          "ellipsoid would not be determined",
          100 * rep.coverage, 100 * o.min_ellipsoid_coverage);
    } else {
      model = HandheldModel::kEllipsoidMl;
      rep.regularised = rep.coverage < o.full_coverage;
      rep.auto_reason =
          rep.regularised
              ? fmt::format(
                    "ellipsoid-ml regularised toward the sphere (prior {} on each element of the shape): "
                    "the readings cover {:.0f} % of the directions, below {:.0f} %, so the shape is "
                    "only partly determined and the offset must not be worse than the sphere's",
                    o.shape_prior, 100 * rep.coverage, 100 * o.full_coverage)
              : fmt::format("ellipsoid-ml: the readings cover {:.0f} % of the directions",
                            100 * rep.coverage);
    }
    rep.auto_reason += rep.aligned ? ", aligned to the accelerometer" : "; " + rep.align_reason;
    r.notes.push_back("auto: " + rep.auto_reason);
  }
  rep.model = to_string(model);
  {
    // K2: three readings per parameter of the model fitted (the shape, the offset, and with the alignment
    // its rotation and the dip).
    const int p = (model == HandheldModel::kSphere ? 4 : 9) + (rep.aligned ? 4 : 0);
    if (auto f = too_few_samples(samples.size(), p, rep.model + (rep.aligned ? " aligned" : "")))
      return refuse(r, f->status, f->message, "samples");
  }

  MlSolution sol;
  sol.b = b0;
  sol.L = Mat3::Identity() / r0;
  Shape shape = Shape::kScalar;
  if (model != HandheldModel::kSphere) {
    Vec3 be;
    Mat3 Q;
    if (fit_ellipsoid(mags, &be, &Q)) {
      sol.b = be;
      sol.L = sqrt_of(Q);
    } else if (model == HandheldModel::kEllipsoid) {
      return refuse(r, CalibrationStatus::kNotIdentifiable,
                    "the readings do not determine an ellipsoid (the algebraic fit is not one): cover more "
                    "directions, or use the sphere",
                    "mag_T");
    }
    shape = Shape::kSymmetric;
  }
  if (rep.aligned) {
    sol.I = mean_dip(samples, sol.L, sol.b);
    // For ellipsoid-ml only its start (on at most 1000 readings at rest), which the ML fit refines on all.
    sol.L = handheld_detail::align_rotation(samples, sol.L, sol.b, &sol.I, false,
                                            model == HandheldModel::kEllipsoidMl ? 1000 : 0) *
            sol.L;
    shape = Shape::kGeneral;
  }
  auto sigmas = [&](const MlSolution& x, MlProblem* p) {
    std::vector<double> g, d;
    handheld_detail::ml_residuals(x.L, x.b, x.I, samples, &g, &d);
    p->mag_sigma_lsb = std::max(robust_sigma(g), 1e-9 * r0);
    p->dip_sigma = std::max(robust_sigma(d), 1e-9);
  };
  MlProblem pr;
  pr.shape = shape;
  pr.dip = rep.aligned;
  pr.loss = o.loss;
  pr.loss_scale = o.loss_scale;
  pr.shape_prior = rep.regularised ? o.shape_prior : 0.0;
  pr.prior_radius = r0;
  pr.max_iterations = model == HandheldModel::kEllipsoidMl ? o.max_iterations : 0;
  sigmas(sol, &pr);
  const std::string ml_start =
      fmt::format("{}{}", shape != Shape::kScalar ? "the algebraic ellipsoid fit" : "the sphere fit",
                  rep.aligned ? ", aligned to the accelerometer" : "");
  auto not_converged = [&](const MlSolution& x) {
    return fmt::format(
        "the maximum-likelihood fit stopped without converging ({} after {} of at most {} iterations, "
        "started from {}): try the ellipsoid or sphere method, the fit without the alignment, or a session "
        "that covers more of the field's directions (this one: {:.0f} % of the cells)",
        x.termination, x.iterations, o.max_iterations, ml_start, 100.0 * rep.coverage);
  };
  if (model == HandheldModel::kEllipsoidMl) {
    // HH4: solved with the noise estimated at the start, then the noise re-estimated (robustly) at the
    // solution for the covariance.
    pr.covariance = false;  // the covariance follows, with the noise re-estimated
    sol = handheld_detail::solve_ml(pr, samples, sol);
    pr.covariance = true;
    if (!sol.converged) return refuse(r, CalibrationStatus::kNotConverged, not_converged(sol));
    sigmas(sol, &pr);
  }
  const MlSolution solved = sol;
  pr.max_iterations = 0;
  sol = handheld_detail::solve_ml(pr, samples, sol);
  sol.termination = solved.termination;
  sol.iterations = solved.iterations;
  sol.seconds += solved.seconds;
  if (!sol.converged) return refuse(r, CalibrationStatus::kNotConverged, not_converged(sol));
  if (!(sol.L.determinant() > 0.0))
    return refuse(r, CalibrationStatus::kNotIdentifiable, "the fitted magnetometer matrix is singular",
                  "mag_T");
  rep.termination = sol.termination;
  rep.iterations = sol.iterations;
  rep.chi2_dof = sol.chi2_dof;
  rep.downweighted = sol.downweighted;
  rep.solve_seconds = sol.seconds;
  rep.mag_sigma_lsb = pr.mag_sigma_lsb;
  if (!rep.aligned) sol.I = mean_dip(samples, sol.L, sol.b);
  rep.dip_deg = rad2deg(sol.I);
  rep.dip_sigma_deg = rad2deg(pr.dip_sigma / std::max(1e-6, std::cos(sol.I)));
  // K3, K4: the field magnitude and the dip angle of the fitted readings (docs/method-handheld-checks.md).
  // The rule: a finding whose outlying readings are at most max_disturbed_fraction of those checked is a note
  // (ellipsoid-ml's robust loss down-weights them; sphere and ellipsoid say that they have none); more is a
  // refusal, the robust loss cannot save it. A magnitude spread throughout refuses the ellipsoid models (the
  // constant-field model does not hold) and is a note for the sphere (its own misfit). A dip finding refuses
  // only an aligned fit (unaligned, the dip also carries the rotation the fit cannot see).
  {
    Session fitted;
    const Session* cs = &session;
    if (rows.size() != session.readings.size()) {
      fitted = session;
      fitted.readings.clear();
      for (const Reading* x : rows) fitted.readings.push_back(*x);
      cs = &fitted;
    }
    std::vector<Vec3> h, f;
    h.reserve(samples.size());
    f.reserve(samples.size());
    std::size_t at_rest = 0;
    for (const FitSample& x : samples) {
      h.push_back(sol.L * (x.m - sol.b));
      f.push_back(x.has_down ? Vec3(-x.down) : Vec3(Vec3::Zero()));
      at_rest += x.has_down;
    }
    const bool robust = model == HandheldModel::kEllipsoidMl && o.loss != "none";
    const SpreadLimits limits;
    auto judge = [&](const SpreadCheck& c, std::size_t checked, bool wide, bool may_refuse,
                     const char* what) -> std::optional<CalibrationResult> {
      if (!c.finding) return std::nullopt;
      const double fraction = checked ? double(c.outliers) / double(checked) : 0.0;
      if (may_refuse && (wide || fraction > o.max_disturbed_fraction))
        return refuse(
            r, c.finding->status,
            wide ? c.finding->message
                 : fmt::format("{} ({:.0f} % of the readings beyond the noise: more than the {:.0f} % "
                               "a robust fit can set aside)",
                               c.finding->message, 100 * fraction, 100 * o.max_disturbed_fraction),
            c.finding->hint.parameter, c.finding->hint.line);
      r.notes.push_back(fmt::format(
          "{}: {}{}", what, c.finding->message,
          wide ? ""
          : robust
              ? fmt::format(" ({:.1f} % of the readings; the robust loss down-weights them)", 100 * fraction)
              : fmt::format(" ({:.1f} % of the readings; {} has no robust loss, so they pull the fit: use "
                            "ellipsoid-ml)",
                            100 * fraction, rep.model)));
      return std::nullopt;
    };
    const SpreadCheck mc = field_magnitude_check(*cs, h, limits);
    rep.magnitude_outliers = int(mc.outliers);
    if (!mc.segments.empty()) rep.magnitude_worst_span = mc.segments.front().where();
    const bool mag_wide = mc.median > 0 && mc.robust_std / mc.median > limits.max_relative_spread;
    if (auto x = judge(mc, samples.size(), mag_wide, !(mag_wide && model == HandheldModel::kSphere),
                       "field magnitude"))
      return *x;
    if (at_rest > 0) {
      const SpreadCheck dc = dip_check(*cs, h, f, limits);
      rep.dip_outliers = int(dc.outliers);
      if (!dc.segments.empty()) rep.dip_worst_span = dc.segments.front().where();
      if (auto x = judge(dc, at_rest, false, rep.aligned && dc.robust_std <= limits.max_dip_spread_deg,
                         "dip angle"))
        return *x;
    }
  }
  {
    double sum = 0, sq = 0, asum = 0, asq = 0;
    int na = 0;
    for (const FitSample& s : samples) {
      const double h = (sol.L * (s.m - sol.b)).norm();
      sum += h;
      sq += h * h;
      if (s.has_down) {
        const double a =
            rad2deg(std::asin(std::clamp((sol.L * (s.m - sol.b)).normalized().dot(s.down), -1.0, 1.0)));
        asum += a;
        asq += a * a;
        ++na;
      }
    }
    const double n = double(samples.size());
    rep.magnitude_spread = std::sqrt(std::max(0.0, sq / n - (sum / n) * (sum / n))) / (sum / n);
    rep.dip_spread_deg = na > 1 ? std::sqrt(std::max(0.0, asq / na - (asum / na) * (asum / na))) : 0.0;
  }

  // The compass: T = L^-1 = Mk Mo (S = I), the field in the local field's magnitude (He).
  const Mat3 T = sol.L.inverse();
  Compass& c = r.compass;
  c.name = "handheld";
  c.mag.bias_lsb = sol.b;
  for (int i = 0; i < 3; ++i) {
    c.mag.sensitivity_lsb_per_unit[i] = T.row(i).norm();
    c.mag.axes.row(i) = T.row(i).normalized();
  }
  c.mag.noise_lsb = mag_noise > 0.0 ? mag_noise : pr.mag_sigma_lsb;
  c.acc.matrix = A;
  c.acc.offset_g = A0;
  c.acc.noise_lsb = acc_noise;
  c.field.declination_deg = 0.0;
  c.field.inclination_deg = rep.dip_deg;
  c.field.magnitude = 1.0;
  c.field.unit = "He";

  // P1: the core 26, then align_rot_x/y/z (the rotation U of L's polar decomposition, deg) and the surface
  // tilt. Covariance: J C J^T with C that of [vec L, b, I, vec A, A0] (HH5b: the cross terms where aligned)
  // and J by central differences in L (T = L^-1 and U are not linear in L), exact for the rest.
  ParameterVector& pv = r.parameters;
  pv = core_parameters(c.mag, c.acc, c.field);
  pv.value.conservativeResize(kCoreParameterCount + 3);
  const char* rot[3] = {"align_rot_x", "align_rot_y", "align_rot_z"};
  const Vec3 rv = rotation_vector_deg(polar_rotation(sol.L));
  for (int i = 0; i < 3; ++i) {
    pv.names.push_back(rot[i]);
    pv.units.push_back("deg");
    pv.value[kCoreParameterCount + i] = rv[i];
  }
  const bool tilt = rep.surface_tilt_deg >= 0.0;
  if (tilt) {
    pv.names.push_back("surface_tilt");
    pv.units.push_back("deg");
    pv.value.conservativeResize(pv.size());
    pv.value[pv.size() - 1] = rep.surface_tilt_deg;
  }
  {
    const int np = pv.size();
    Eigen::MatrixXd Cin = Eigen::MatrixXd::Zero(25, 25);
    if (sol.covariance_ok) Cin.topLeftCorner(13, 13) = sol.covariance;
    Cin.bottomRightCorner(12, 12) = acc_cov;
    if (sol.covariance_ok && rep.aligned && !acc_cov.isZero(0.0)) {
      // HH5b: the accelerometer's uncertainty carried into the magnetometer's estimate. The down directions
      // of the dip residuals come from the calibrated accelerometer theta = [vec A, A0], so to first order
      // the estimate x = [vec L, b, I] moves by S dtheta, S = -C_x M, M = sum_k w_k (dr_k/dx)^T (dr_k/dtheta)
      // / sigma^2 over the dip residuals, C_x the covariance at a fixed accelerometer and w_k the robust
      // loss's weight; then cov(x) = C_x + S C_theta S^T and cov(x, theta) = S C_theta.
      // The rows of the dip residuals at rest, weighted, gathered as columns for one product.
      const double sig2 = pr.dip_sigma * pr.dip_sigma, c2 = o.loss_scale * o.loss_scale;
      const double sin_i = std::sin(sol.I), cos_i = std::cos(sol.I);
      const bool cauchy = o.loss == "cauchy", huber = o.loss == "huber";
      std::size_t n_rest = 0;
      for (const FitSample& x : samples) n_rest += x.has_down;
      Eigen::Matrix<double, 13, Eigen::Dynamic> X(13, Eigen::Index(n_rest));
      Eigen::Matrix<double, 12, Eigen::Dynamic> Y(12, Eigen::Index(n_rest));
      const Mat3 Lt = sol.L.transpose();
      Eigen::Index col = 0;
      for (std::size_t i = 0; i < samples.size(); ++i) {
        const FitSample& x = samples[i];
        if (!x.has_down) continue;
        const Vec3 a = rows[i]->acc, d = x.m - sol.b, w = sol.L * d;
        const double nw = w.norm(), nf = (A * a + A0).norm();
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
      const Eigen::Matrix<double, 13, 12> S = -sol.covariance * M;
      Cin.topLeftCorner(13, 13) += S * acc_cov * S.transpose();
      Cin.topRightCorner(13, 12) = S * acc_cov;
      Cin.bottomLeftCorner(12, 13) = (S * acc_cov).transpose();
    }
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
    for (int i = 0; i < 9; ++i) x0[i] = sol.L(i / 3, i % 3);
    x0.segment<3>(9) = sol.b;
    x0[12] = sol.I;
    for (int i = 0; i < 9; ++i) x0[13 + i] = A(i / 3, i % 3);
    x0.segment<3>(22) = A0;
    // b, I, A and A0 pass to the outputs linearly (I in degrees): their columns exactly; L's by differences.
    Eigen::MatrixXd J = Eigen::MatrixXd::Zero(np, 25);
    for (int i = 0; i < 3; ++i) J(kParamMagB + i, 9 + i) = 1.0;
    J(kParamI, 12) = rad2deg(1.0);
    for (int i = 0; i < 12; ++i) J(kParamAccA + i, 13 + i) = 1.0;
    for (int k = 0; k < 9; ++k) {
      if (Cin(k, k) <= 0.0) continue;
      const double h = 1e-6 * std::max(std::abs(x0[k]), std::sqrt(Cin(k, k)));
      Eigen::VectorXd xp = x0, xm = x0;
      xp[k] += h;
      xm[k] -= h;
      J.col(k) = (outputs(xp) - outputs(xm)) / (2 * h);
    }
    pv.covariance = J * Cin * J.transpose();
    if (!sol.covariance_ok)
      r.notes.push_back(
          "the magnetometer's covariance is not available: the data do not determine every "
          "parameter of the model (rank deficient)");
    if (tilt) pv.covariance(np - 1, np - 1) = 0.0;  // the tilt's own spread is not propagated
  }

  // Quality and the words.
  CalibrationQuality& q = r.quality;
  q.readings_used = rep.samples;
  q.positions_used = rep.samples;
  q.repeats_min = 1;
  q.repeats_max = 1;
  for (const PoseSegment& g : rep.poses) q.repeats_max = std::max(q.repeats_max, g.readings);
  q.mag_noise_lsb = mag_noise > 0.0 ? mag_noise : pr.mag_sigma_lsb;  // without poses: the fit's residual
  q.acc_noise_lsb = acc_noise;
  r.assumptions = {
      "the field is constant in magnitude and direction over the session (no moving magnets, no iron nearby "
      "changing)",
      "the magnetometer is linear: raw = T h_b + b (docs/model.md M3), soft iron fixed to the case is part "
      "of T",
      "the declination is not observable without an azimuth reference: D is held at 0 (set it from a chart "
      "to get true heading)",
      "T is in LSB per local field magnitude (He): a hand-held session does not see the field's strength"};
  if (rep.aligned)
    r.assumptions.push_back(
        "readings with |f| within " + fmt::format("{}", o.static_tolerance_g) +
        " g of 1 g are at rest, so the accelerometer measures gravity alone (the dip constraint)");
  if (rep.heading_frame == "accelerometer-axes")
    r.notes.push_back(
        "heading is relative to the accelerometer's own axes, not the case's: where the "
        "accelerometer is rotated in the case, heading is off by that rotation");
  else if (rep.heading_frame == "magnetometer" || !rep.aligned)
    r.notes.push_back(
        "not aligned: the ellipsoid cannot see the rotation of the magnetometer triad relative "
        "to the case and the accelerometer; heading is off by that rotation (1-2 deg on typical "
        "compasses): use --align accel with accelerometer columns and varied attitudes");
  r.notes.push_back("declination not estimated (no azimuth reference): heading is magnetic heading");
  if (rep.coverage < 1.0 || (session.has_acc && down_cov.score < 1.0))
    r.notes.push_back(
        fmt::format("coverage: the field's direction in {} of {} cells ({:.0f} %){}; to fill the gaps: {}",
                    rep.coverage_cells, rep.coverage_cells_total, 100 * rep.coverage,
                    session.has_acc ? fmt::format(", gravity's direction in {} of {} ({:.0f} %)",
                                                  down_cov.cells_hit, down_cov.cells, 100 * down_cov.score)
                                    : std::string(),
                    advice_of(words_cov)));
  if (rep.downweighted > 0)
    r.notes.push_back(
        fmt::format("{} readings down-weighted by the robust loss (residual beyond {} sigma): a "
                    "disturbance or motion",
                    rep.downweighted, o.loss_scale));
  r.status = CalibrationStatus::kOk;
  r.message = fmt::format(
      "{}{}, {} readings, accelerometer {}; field magnitude spread {:.2f} %, dip {:.3f} "
      "+- {:.3f} deg (spread {:.3f} deg)",
      rep.model, rep.aligned ? " aligned to the accelerometer" : "", rep.samples, rep.accel_protocol,
      100 * rep.magnitude_spread, rep.dip_deg, pv.std_dev(kParamI), rep.dip_spread_deg);
  return r;
}

}  // namespace compasscal
