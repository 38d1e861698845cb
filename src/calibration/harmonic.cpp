#include "compasscal/calibration/harmonic.hpp"

#include "compasscal/core/ensure.hpp"

#include "compasscal/core/model.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>

namespace compasscal {

double HarmonicFit::amplitude() const {
  return std::hypot(c1, s1);
}

double HarmonicFit::max_angle_deg() const {
  return wrap_deg_360(rad2deg(std::atan2(s1, c1)));
}

HarmonicFit fit_harmonic(std::span<const double> angle_rad, std::span<const double> out) {
  COMPASSCAL_ENSURE(angle_rad.size() == out.size() && angle_rad.size() >= 3, "%zu angles, %zu outputs",
                    angle_rad.size(), out.size());
  const Eigen::Index n = Eigen::Index(out.size());
  Eigen::MatrixX3d X(n, 3);
  Eigen::VectorXd y(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    X(i, 0) = 1.0;
    X(i, 1) = std::cos(angle_rad[i]);
    X(i, 2) = std::sin(angle_rad[i]);
    y[i] = out[i];
  }
  const Eigen::ColPivHouseholderQR<Eigen::MatrixX3d> qr(X);
  const Vec3 beta = qr.solve(y);
  HarmonicFit f;
  f.c0 = beta[0];
  f.c1 = beta[1];
  f.s1 = beta[2];
  f.n = int(n);
  const double ssr = (X * beta - y).squaredNorm();
  f.residual_std = n > 3 ? std::sqrt(ssr / double(n - 3)) : 0.0;
  f.covariance = f.residual_std * f.residual_std * (X.transpose() * X).inverse();
  return f;
}

bool SweepSearchOptions::validate(std::string* error) const {
  if (min_positions < 4) {
    if (error) *error = "a sweep needs at least 4 positions for a harmonic fit with residuals";
    return false;
  }
  if (!(max_gap_deg > 0.0 && max_gap_deg < 180.0) ||
      !(same_angle_tol_deg > 0.0 && same_angle_tol_deg < 5.0)) {
    if (error) *error = "max_gap_deg must lie in (0, 180) and same_angle_tol_deg in (0, 5)";
    return false;
  }
  return true;
}

const char* platform_axis_name(int axis) {
  static const char* names[] = {"x_p", "y_p", "z_p"};
  return names[std::clamp(axis, 0, 2)];
}

std::vector<Sweep> find_sweeps(const std::vector<Vec3>& enc_deg, const PlatformModel& platform,
                               const SweepSearchOptions& o) {
  std::vector<Sweep> sweeps;
  auto close = [&](double a, double b) { return std::abs(wrap_deg_180(a - b)) <= o.same_angle_tol_deg; };
  for (int t = 2; t >= 0; --t) {
    const int u = (t + 1) % 3, v = (t + 2) % 3;
    // Cluster the positions by their two fixed encoders, compared on the circle.
    std::vector<std::vector<std::size_t>> clusters;
    for (std::size_t i = 0; i < enc_deg.size(); ++i) {
      auto it = std::find_if(clusters.begin(), clusters.end(), [&](const std::vector<std::size_t>& c) {
        return close(enc_deg[c.front()][u], enc_deg[i][u]) && close(enc_deg[c.front()][v], enc_deg[i][v]);
      });
      if (it == clusters.end())
        clusters.push_back({i});
      else
        it->push_back(i);
    }
    for (auto& members : clusters) {
      std::vector<double> angles;
      for (std::size_t i : members) angles.push_back(wrap_deg_360(enc_deg[i][t]));
      std::sort(angles.begin(), angles.end());
      angles.erase(std::unique(angles.begin(), angles.end(),
                               [&](double a, double b) { return std::abs(a - b) < o.same_angle_tol_deg; }),
                   angles.end());
      if (angles.size() > 1 && angles.back() - angles.front() > 360.0 - o.same_angle_tol_deg)
        angles.pop_back();
      if (int(angles.size()) < o.min_positions) continue;
      double gap = angles.front() + 360.0 - angles.back();
      for (std::size_t j = 1; j < angles.size(); ++j) gap = std::max(gap, angles[j] - angles[j - 1]);
      if (gap > o.max_gap_deg) continue;
      Sweep s;
      s.turning_axis = t;
      // The mean setting of the fixed encoders, taken relative to the first member (they differ by <= tol).
      const Vec3 ref = enc_deg[members.front()];
      Vec3 mean = Vec3::Zero();
      for (std::size_t i : members) {
        mean[u] += wrap_deg_180(enc_deg[i][u] - ref[u]);
        mean[v] += wrap_deg_180(enc_deg[i][v] - ref[v]);
      }
      s.fixed_enc_deg[u] = ref[u] + mean[u] / double(members.size());
      s.fixed_enc_deg[v] = ref[v] + mean[v] / double(members.size());
      s.fixed_enc_deg[t] = 0.0;
      s.chain = platform.split(t, s.fixed_enc_deg);
      s.members = std::move(members);
      sweeps.push_back(std::move(s));
    }
  }
  return sweeps;
}

}  // namespace compasscal
