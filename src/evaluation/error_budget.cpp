#include "compasscal/evaluation/error_budget.hpp"

#include "compasscal/core/heading.hpp"

#include <algorithm>
#include <cmath>

namespace compasscal {

const char* to_string(BudgetGroup g) {
  switch (g) {
    case BudgetGroup::kBias:
      return "bias";
    case BudgetGroup::kScale:
      return "scale";
    case BudgetGroup::kAxes:
      return "axes";
    case BudgetGroup::kDeclination:
      return "declination";
    case BudgetGroup::kAccelerometer:
      return "accelerometer";
    case BudgetGroup::kMagNoise:
      return "mag_noise";
    case BudgetGroup::kAccNoise:
      return "acc_noise";
    case BudgetGroup::kPlatform:
      return "platform";
  }
  return "?";
}

namespace {

double normal_quantile(double p) {
  // Bisection on the normal CDF; p in (0, 1).
  double lo = -10.0, hi = 10.0;
  for (int i = 0; i < 200; ++i) {
    const double mid = 0.5 * (lo + hi);
    (0.5 * std::erfc(-mid / std::sqrt(2.0)) < p ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

/// Expected largest |error| among n independent errors of this RMS (Blom's plotting position, B3).
double expected_max_factor(int n) {
  if (n <= 1) return std::sqrt(2.0 / kPi);
  const double q = (n - 0.375) / (n + 0.25);
  return normal_quantile(0.5 * (1.0 + q));
}

/// Variance of the heading at one attitude by group (B1-B2): numerical derivative of the heading with respect
/// to each uncertain quantity, times its standard deviation, squared and summed within the group.
std::array<double, kBudgetGroupCount> heading_variance(const Compass& cal, const CalibrationUncertainty& u,
                                                       const Mat3& R_l_b, int readings,
                                                       bool against_platform) {
  const Vec3 mag = cal.mag.distort(R_l_b.transpose() * cal.field.H_l());
  const Vec3 acc = cal.acc.raw_from_specific_force(R_l_b.transpose() * Vec3(0, 0, -1));
  const double psi0 = solve_heading(cal, mag, acc).heading_deg;
  std::array<double, kBudgetGroupCount> var{};
  auto add = [&](BudgetGroup g, const Compass& c, const Vec3& m, const Vec3& a, double step, double sigma) {
    if (sigma <= 0.0) return;
    const double d = wrap_deg_180(solve_heading(c, m, a).heading_deg - psi0) / step;
    var[int(g)] += d * d * sigma * sigma;
  };
  const double n_rep = std::max(1, readings);
  for (int i = 0; i < 3; ++i) {
    Compass c = cal;
    const double hb = 1e-3;
    c.mag.bias_lsb[i] += hb;
    add(BudgetGroup::kBias, c, mag, acc, hb, u.bias_std_lsb[i]);
    c = cal;
    const double hk = 1e-6 * cal.mag.sensitivity_lsb_per_unit[i];
    c.mag.sensitivity_lsb_per_unit[i] += hk;
    add(BudgetGroup::kScale, c, mag, acc, hk, u.sensitivity_std[i]);
    // The axis error is isotropic in the plane perpendicular to the axis: sigma / sqrt 2 in each direction.
    const Vec3 ui = cal.mag.axes.row(i).transpose();
    const Vec3 e1 = ui.unitOrthogonal(), e2 = ui.cross(e1);
    for (const Vec3& e : {e1, e2}) {
      c = cal;
      const double ha = 1e-6;
      c.mag.axes.row(i) = (ui + ha * e).normalized().transpose();
      add(BudgetGroup::kAxes, c, mag, acc, rad2deg(ha), u.axis_std_deg[i] / std::sqrt(2.0));
    }
    Vec3 m = mag;
    m[i] += 1e-3;
    add(BudgetGroup::kMagNoise, cal, m, acc, 1e-3, u.mag_noise_lsb / std::sqrt(n_rep));
    Vec3 a = acc;
    a[i] += 1e-3;
    add(BudgetGroup::kAccNoise, cal, mag, a, 1e-3, u.acc_noise_lsb / std::sqrt(n_rep));
    for (int j = 0; j < 3; ++j) {
      c = cal;
      const double hA = 1e-6 * std::max(1e-12, cal.acc.matrix.cwiseAbs().maxCoeff());
      c.acc.matrix(i, j) += hA;
      add(BudgetGroup::kAccelerometer, c, mag, acc, hA, u.acc_matrix_std(i, j));
    }
    c = cal;
    c.acc.offset_g[i] += 1e-6;
    add(BudgetGroup::kAccelerometer, c, mag, acc, 1e-6, u.acc_offset_std_g[i]);
  }
  // The platform: the case's true attitude off the reference by a small turn about each body axis.
  for (int k = 0; k < 3 && u.platform_std_deg > 0.0; ++k) {
    const double h = 1e-6;
    const Mat3 R2 = R_l_b * Eigen::AngleAxisd(h, Vec3::Unit(k)).toRotationMatrix();
    const Vec3 m = cal.mag.distort(R2.transpose() * cal.field.H_l());
    const Vec3 a = cal.acc.raw_from_specific_force(R2.transpose() * Vec3(0, 0, -1));
    add(BudgetGroup::kPlatform, cal, m, a, rad2deg(h), u.platform_std_deg);
  }
  if (against_platform) var[int(BudgetGroup::kDeclination)] = u.declination_std_deg * u.declination_std_deg;
  return var;
}

}  // namespace

CalibrationUncertainty uncertainty_of(const CalibrationResult& r) {
  const CalibrationQuality& q = r.quality;
  CalibrationUncertainty u;
  for (int i = 0; i < 3; ++i) {
    u.bias_std_lsb[i] = q.response[i].intercept_std;
    u.sensitivity_std[i] = q.response[i].slope_std;
  }
  u.axis_std_deg = q.axis_std_deg;
  u.declination_std_deg = q.declination_std_deg;
  if (q.acc) {
    u.acc_matrix_std = q.acc->matrix_std;
    u.acc_offset_std_g = q.acc->offset_std_g;
  }
  u.mag_noise_lsb = q.mag_noise_lsb;
  u.acc_noise_lsb = q.acc_noise_lsb;
  return u;
}

ErrorBudget predict_error_budget(const Compass& cal, const CalibrationUncertainty& u, const Evaluation& ev,
                                 bool against_platform) {
  ErrorBudget b;
  b.platform_std_deg = u.platform_std_deg;
  for (const AttitudeGroup& a : ev.attitudes) {
    BudgetRow r;
    r.pitch_deg = a.pitch_deg;
    r.roll_deg = a.roll_deg;
    r.measured_rms_deg = a.heading[int(MagStage::kAll)].rms;
    r.measured_max_deg = a.heading[int(MagStage::kAll)].max;
    b.rows.push_back(r);
  }
  std::vector<std::array<double, kBudgetGroupCount>> sums(b.rows.size());
  std::array<double, kBudgetGroupCount> total_sum{};
  int total_n = 0;
  for (const EvaluatedPosition& p : ev.positions) {
    // The attitude at which the compass is used: the reference one (heading_ref is magnetic, yaw = heading +
    // D).
    const Mat3 R = R_l_b_from_euler(deg2rad(p.heading_ref_deg + cal.field.declination_deg),
                                    deg2rad(p.pitch_ref_deg), deg2rad(p.roll_ref_deg));
    const auto var = heading_variance(cal, u, R, p.readings, against_platform);
    for (int g = 0; g < kBudgetGroupCount; ++g) sums[p.attitude][g] += var[g], total_sum[g] += var[g];
    ++b.rows[p.attitude].n;
    ++total_n;
  }
  auto finish = [](const std::array<double, kBudgetGroupCount>& s, int n,
                   std::array<double, kBudgetGroupCount>* rms, double* total, BudgetGroup* dominant) {
    double t = 0.0, best = -1.0;
    for (int g = 0; g < kBudgetGroupCount; ++g) {
      (*rms)[g] = std::sqrt(s[g] / std::max(1, n));
      t += s[g];
      if ((*rms)[g] > best) best = (*rms)[g], *dominant = BudgetGroup(g);
    }
    *total = std::sqrt(t / std::max(1, n));
  };
  for (std::size_t k = 0; k < b.rows.size(); ++k) {
    BudgetRow& r = b.rows[k];
    finish(sums[k], r.n, &r.group_rms_deg, &r.predicted_rms_deg, &r.dominant);
    r.predicted_max_deg = r.predicted_rms_deg * expected_max_factor(r.n);
  }
  std::array<double, kBudgetGroupCount> rms{};
  finish(total_sum, total_n, &rms, &b.predicted_rms_deg, &b.dominant);
  b.measured_rms_deg = ev.heading[int(MagStage::kAll)].rms;
  return b;
}

}  // namespace compasscal
