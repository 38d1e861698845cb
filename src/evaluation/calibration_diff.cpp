#include "compasscal/evaluation/calibration_diff.hpp"

#include "compasscal/core/forward_model.hpp"
#include "compasscal/core/heading.hpp"

#include <fmt/format.h>

#include <Eigen/Geometry>
#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <tuple>
#include <utility>

namespace compasscal {

namespace {

/// Heading error (max, rms) of correcting with `cal` readings of a compass whose truth is `truth`.
std::pair<double, double> heading_effect(const Compass& cal, const Compass& truth) {
  double mx = 0.0, sq = 0.0;
  int n = 0;
  const std::pair<double, double> attitudes[] = {{0, 0},   {30, 30},  {30, -30}, {-30, 30}, {-30, -30},
                                                 {60, 60}, {60, -60}, {-60, 60}, {-60, -60}};
  for (auto [p, r] : attitudes)
    for (int k = 0; k < 72; ++k) {
      const double yaw = 5.0 * k;
      const Mat3 R = R_l_b_from_euler(deg2rad(yaw), deg2rad(p), deg2rad(r));
      const Vec3 mag = truth.mag.distort(R.transpose() * truth.field.H_l());
      const Vec3 acc = truth.acc.raw_from_specific_force(R.transpose() * Vec3(0, 0, -1));
      const double e =
          wrap_deg_180(solve_heading(cal, mag, acc).heading_deg - (yaw - truth.field.declination_deg));
      mx = std::max(mx, std::abs(e));
      sq += e * e;
      ++n;
    }
  return {mx, std::sqrt(sq / n)};
}

double angle_deg(const Vec3& a, const Vec3& b) {
  return rad2deg(std::atan2(a.cross(b).norm(), a.dot(b)));
}

}  // namespace

MatrixChange matrix_change(const Mat3& T_a, const Mat3& T_b) {
  MatrixChange m;
  m.relative_change_pct = 100.0 * (T_b - T_a).norm() / std::max(1e-300, T_a.norm());
  const Mat3 E = T_a.inverse() * T_b;
  // Polar decomposition E = R S from the SVD E = U diag(s) V^T: R = U V^T, S = V diag(s) V^T.
  const Eigen::JacobiSVD<Mat3> svd(E, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Vec3 sv = svd.singularValues();
  m.common_scale_pct = 100.0 * (std::cbrt(sv.prod()) - 1.0);
  m.stretch_pct = 100.0 * (sv[0] / std::max(1e-300, sv[2]) - 1.0);
  const Eigen::AngleAxisd r(Mat3(svd.matrixU() * svd.matrixV().transpose()));
  m.rotation_deg = rad2deg(r.angle());
  m.rotation_axis_b = r.axis();
  return m;
}

CalibrationDiff compare_calibrations(const Compass& a, const Compass& b, const CompareOptions& options) {
  CalibrationDiff d;
  d.T = matrix_change(a.mag.matrix(), b.mag.matrix());
  d.separable = !options.a_general_T && !options.b_general_T;
  auto add = [&](const std::string& group, std::string description, double size, const Compass& truth) {
    GroupChange g{group, std::move(description), size, 0.0, 0.0};
    std::tie(g.heading_max_deg, g.heading_rms_deg) = heading_effect(a, truth);
    d.groups.push_back(std::move(g));
  };
  // The truth for one group: a's parameters with that group of b's; the field of a (but for the field group).
  Compass t = a;
  const Vec3 db = b.mag.bias_lsb - a.mag.bias_lsb;
  t.mag.bias_lsb = b.mag.bias_lsb;
  add("bias",
      fmt::format(
          "bias changed by ({:+.1f}, {:+.1f}, {:+.1f}) LSB, |change| = {:.1f} LSB = {:.4f} of the field",
          db.x(), db.y(), db.z(), db.norm(), db.cwiseQuotient(a.mag.sensitivity_lsb_per_unit).norm()),
      db.norm(), t);
  if (d.separable) {
    t = a;
    const Vec3 dk =
        100.0 * (b.mag.sensitivity_lsb_per_unit.cwiseQuotient(a.mag.sensitivity_lsb_per_unit) - Vec3::Ones());
    t.mag.sensitivity_lsb_per_unit = b.mag.sensitivity_lsb_per_unit;
    add("scale",
        fmt::format("sensitivities changed by ({:+.3f}, {:+.3f}, {:+.3f}) %", dk.x(), dk.y(), dk.z()),
        dk.cwiseAbs().maxCoeff(), t);
    t = a;
    Vec3 da;
    for (int i = 0; i < 3; ++i)
      da[i] = angle_deg(a.mag.axes.row(i).transpose(), b.mag.axes.row(i).transpose());
    t.mag.axes = b.mag.axes;
    t.mag.soft_iron = b.mag.soft_iron;
    add("axes",
        fmt::format("sensor axes turned by ({:.4f}, {:.4f}, {:.4f}) deg{}", da.x(), da.y(), da.z(),
                    (a.mag.soft_iron - b.mag.soft_iron).norm() > 1e-12 ? ", soft iron changed" : ""),
        da.maxCoeff(), t);
  } else {
    d.not_separable = fmt::format(
        "{} fitted T as a general matrix (soft iron fixed to the body): its split into sensitivities, "
        "axis directions and soft iron cannot be told from magnetometer data, so scale and axes are not "
        "compared apart; T is compared whole, as heading sees it",
        options.a_general_T && options.b_general_T ? "both calibrations"
        : options.a_general_T                      ? "the old calibration"
                                                   : "the new calibration");
    t = a;
    t.mag.sensitivity_lsb_per_unit = b.mag.sensitivity_lsb_per_unit;
    t.mag.axes = b.mag.axes;
    t.mag.soft_iron = b.mag.soft_iron;
    const MatrixChange& m = d.T;
    add("T",
        fmt::format(
            "T changed by {:.3f} % (Frobenius); the old correction on the new compass turns the field "
            "by {:.4f} deg about ({:+.3f}, {:+.3f}, {:+.3f})_b and stretches it by {:.3f} % across "
            "directions (a common scale of {:+.3f} %, which heading does not see, removed)",
            m.relative_change_pct, m.rotation_deg, m.rotation_axis_b.x(), m.rotation_axis_b.y(),
            m.rotation_axis_b.z(), m.stretch_pct, m.common_scale_pct),
        m.relative_change_pct, t);
  }
  t = a;
  t.field = b.field;
  const double dD = wrap_deg_180(b.field.declination_deg - a.field.declination_deg);
  const double dI = b.field.inclination_deg - a.field.inclination_deg;
  add("field",
      fmt::format("declination changed by {:+.4f} deg, inclination by {:+.4f} deg (the heading itself does "
                  "not use D: only a platform reference does)",
                  dD, dI),
      std::max(std::abs(dD), std::abs(dI)), t);
  t = a;
  t.acc = b.acc;
  const double dA = (b.acc.matrix - a.acc.matrix).norm() / std::max(1e-300, a.acc.matrix.norm());
  const Vec3 dA0 = b.acc.offset_g - a.acc.offset_g;
  add("accelerometer",
      fmt::format("matrix changed by {:.4f} % (Frobenius), offset by {:.2f} mg", 100.0 * dA,
                  1000.0 * dA0.norm()),
      100.0 * dA, t);
  std::tie(d.heading_max_deg, d.heading_rms_deg) = heading_effect(a, b);
  double worst = -1.0;
  for (const auto& g : d.groups)
    if (g.heading_max_deg > worst) worst = g.heading_max_deg, d.largest = g.group;
  return d;
}

}  // namespace compasscal
