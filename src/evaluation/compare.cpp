#include "compasscal/evaluation/compare.hpp"

#include "compasscal/core/heading.hpp"

#include <fmt/format.h>

#include <cmath>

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

CalibrationDiff compare_calibrations(const Compass& a, const Compass& b) {
  CalibrationDiff d;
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
  t = a;
  const Vec3 dk =
      100.0 * (b.mag.sensitivity_lsb_per_unit.cwiseQuotient(a.mag.sensitivity_lsb_per_unit) - Vec3::Ones());
  t.mag.sensitivity_lsb_per_unit = b.mag.sensitivity_lsb_per_unit;
  add("scale", fmt::format("sensitivities changed by ({:+.3f}, {:+.3f}, {:+.3f}) %", dk.x(), dk.y(), dk.z()),
      dk.cwiseAbs().maxCoeff(), t);
  t = a;
  Vec3 da;
  for (int i = 0; i < 3; ++i) da[i] = angle_deg(a.mag.axes.row(i).transpose(), b.mag.axes.row(i).transpose());
  t.mag.axes = b.mag.axes;
  t.mag.soft_iron = b.mag.soft_iron;
  add("axes",
      fmt::format("sensor axes turned by ({:.4f}, {:.4f}, {:.4f}) deg{}", da.x(), da.y(), da.z(),
                  (a.mag.soft_iron - b.mag.soft_iron).norm() > 1e-12 ? ", soft iron changed" : ""),
      da.maxCoeff(), t);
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
