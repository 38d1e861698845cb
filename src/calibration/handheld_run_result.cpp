// The hand-held calibration's checks of the fit (field magnitude, dip, rests), the magnetometer's lag, and
// the result written from the fit: the compass, the parameter vector with its covariance, and the words.

#include "handheld_run.hpp"

#include "handheld_residual.hpp"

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

Vec3 rotation_vector_deg(const Mat3& R) {
  const Eigen::AngleAxisd aa(R);
  return rad2deg(aa.angle()) * aa.axis();
}

}  // namespace

/// K3, K4: the field magnitude and the dip angle of the readings (docs/method-handheld-checks.md). A
/// finding whose outlying readings are at most max_disturbed_fraction of those checked is a note
/// (ellipsoid-ml's robust loss down-weights them); more is a refusal. A magnitude spread throughout refuses
/// the ellipsoid models and is a note for the sphere and the readings as recorded. A dip finding refuses
/// only an aligned fit; an aligned fit whose readings at rest scatter in angle beyond what rest allows is
/// refused (the readings taken as at rest were in motion).
Step HandheldRun::check_spreads() {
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
  const bool robust = model_ == HandheldModel::kEllipsoidMl && o_.loss != Loss::kNone && !recorded_;
  const bool loose = model_ == HandheldModel::kSphere || recorded_;
  const SpreadLimits limits;
  const SpreadCheck mc = field_magnitude_check(*cs, h, limits);
  rep().magnitude_outliers = int(mc.outliers);
  if (!mc.segments.empty()) rep().magnitude_worst_span = mc.segments.front().where();
  const bool mag_wide = mc.median > 0 && mc.robust_std / mc.median > limits.max_relative_spread;
  if (Step x = judge_spread(mc, samples_.size(), mag_wide, !(mag_wide && loose), robust, "field magnitude"))
    return x;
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
              by_segments_ ? "" : " (use --at-rest segments, and rest the case still in several attitudes)"),
          "align");
    if (Step x = judge_spread(dc, at_rest, false, rep().aligned, robust, "dip angle")) return x;
  }
  measure_spreads(h);
  return std::nullopt;
}

/// A spread check's finding (if any) refused, where it may refuse and the finding is `wide` (throughout) or
/// its outliers are more than max_disturbed_fraction of the `checked` readings; else a note, which says
/// whether a `robust` loss down-weights them.
Step HandheldRun::judge_spread(const SpreadCheck& c, std::size_t checked, bool wide, bool may_refuse,
                               bool robust, const char* what) {
  if (!c.finding) return std::nullopt;
  const double fraction = checked ? double(c.outliers) / double(checked) : 0.0;
  if (may_refuse && (wide || fraction > o_.max_disturbed_fraction))
    return refuse(c.finding->status,
                  wide ? c.finding->message
                       : fmt::format("{} ({:.0f} % of the readings beyond the noise: more than the {:.0f} % "
                                     "a robust fit can set aside)",
                                     c.finding->message, 100 * fraction, 100 * o_.max_disturbed_fraction),
                  c.finding->hint.parameter, c.finding->hint.line);
  r_.notes.push_back(fmt::format(
      "{}: {}{}", what, c.finding->message,
      wide     ? ""
      : robust ? fmt::format(" ({:.1f} % of the readings; the robust loss down-weights them)", 100 * fraction)
               : fmt::format(" ({:.1f} % of the readings; {} has no robust loss, so they pull the fit: use "
                             "ellipsoid-ml)",
                             100 * fraction, rep().model)));
  return std::nullopt;
}

/// The spreads of the calibrated field's magnitude (relative) and of its angle to gravity at rest (deg).
void HandheldRun::measure_spreads(const std::vector<Vec3>& h) {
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
}

/// HH14: the magnetometer's lag behind the accelerometer, where the session has times and motion.
void HandheldRun::estimate_magnetometer_lag() {
  if (!s_.has_time || !s_.has_acc) return;
  // The direction of the specific force needs no calibration: the raw one where the accelerometer is not
  // calibrated, |f| judged against its median.
  double unit = 1.0;
  if (!acc_calibrated_) {
    std::vector<double> norms;
    norms.reserve(rows_.size());
    for (const Reading* x : rows_) norms.push_back(x->acc.norm());
    std::nth_element(norms.begin(), norms.begin() + long(norms.size() / 2), norms.end());
    unit = norms[norms.size() / 2];
  }
  if (!(unit > 0.0)) return;
  std::vector<double> t;
  std::vector<Vec3> h, down;
  t.reserve(rows_.size());
  h.reserve(rows_.size());
  down.reserve(rows_.size());
  for (const Reading* x : rows_) {
    t.push_back(x->t_s);
    h.push_back(sol_.L * (x->mag - sol_.b));
    const Vec3 f = calibrated_acc(*x);
    const double norm = f.norm();
    down.push_back(std::abs(norm / unit - 1.0) <= 0.05 && norm > 0 ? Vec3(-f / norm) : Vec3(Vec3::Zero()));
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
void HandheldRun::write_compass() {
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
void HandheldRun::write_parameters() {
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
void HandheldRun::add_accelerometer_uncertainty(Eigen::MatrixXd* C) const {
  // Per reading at rest: X = (w / sigma^2) dr/dx (the rows of handheld_residual.hpp) and Y = dr/dtheta, with
  // dr/df = -(u - down (down . u)) / |f| (down = -f / |f|, f = A a + A0, dr/ddown = u).
  const double inv_sig2 = 1.0 / (pr_.dip_sigma * pr_.dip_sigma), cos_i = std::cos(sol_.I);
  const RobustLoss loss = RobustLoss::named(o_.loss, o_.loss_scale);
  Eigen::Matrix<double, 13, 12> M = Eigen::Matrix<double, 13, 12>::Zero();
  Eigen::Matrix<double, Eigen::Dynamic, 13, 0, kRowBatch, 13> X;
  Eigen::Matrix<double, Eigen::Dynamic, 12, 0, kRowBatch, 12> Y;
  for_each_row_batch(sol_.L, sol_.b, sol_.I, fit_, true, true,
                     [&](const RowBatch& x, const MlRow<RowArray>& row) {
                       const int nb = x.size;
                       RowArray s(nb), inv_f(nb), a[3];
                       for (int c = 0; c < 3; ++c) a[c].resize(nb);
                       for (int i = 0; i < nb; ++i) {
                         const Vec3 acc = rows_[fit_index_[x.first + std::size_t(i)]]->acc;
                         for (int c = 0; c < 3; ++c) a[c][i] = acc[c];
                         inv_f[i] = x.has_down[i] > 0.0 ? 1.0 / (A_ * acc + A0_).norm() : 0.0;
                         double rho[3];
                         loss.evaluate(row.r[i] * row.r[i] * inv_sig2, rho, false);
                         s[i] = x.has_down[i] * rho[1] * inv_sig2;
                       }
                       const RowArray ud = row.u[0] * x.down[0] + row.u[1] * x.down[1] + row.u[2] * x.down[2];
                       X.resize(nb, 13);
                       Y.resize(nb, 12);
                       for (int i = 0; i < 3; ++i) {
                         const RowArray p = -(row.u[i] - x.down[i] * ud) * inv_f;
                         for (int j = 0; j < 3; ++j) Y.col(3 * i + j) = (p * a[j]).matrix();
                         Y.col(9 + i) = p.matrix();
                       }
                       for (int c = 0; c < 9; ++c) X.col(c) = (s * row.dr_dL[c]).matrix();
                       for (int c = 0; c < 3; ++c) X.col(9 + c) = (s * row.dr_db[c]).matrix();
                       X.col(12) = (-cos_i * s).matrix();
                       M.noalias() += X.transpose() * Y;
                     });
  const Eigen::Matrix<double, 13, 12> S = -sol_.covariance * M;
  C->topLeftCorner(13, 13) += S * acc_cov_ * S.transpose();
  C->topRightCorner(13, 12) = S * acc_cov_;
  C->bottomLeftCorner(12, 13) = (S * acc_cov_).transpose();
}

/// Quality, assumptions, notes and the one-line summary.
void HandheldRun::write_words() {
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
  if (h.heading_frame == HeadingFrame::kAccelerometerAxes)
    r_.notes.push_back(
        "heading is relative to the accelerometer's own axes, not the case's: where the accelerometer is "
        "rotated in the case, heading is off by that rotation");
  if (!h.aligned && h.model != "none")
    r_.notes.push_back(
        "not aligned: the ellipsoid cannot see the rotation of the magnetometer triad relative to the case "
        "and the accelerometer; heading is off by that rotation (1-2 deg on typical compasses): " +
        (o_.align == HandheldAlign::kNone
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

}  // namespace compasscal::handheld_detail
