#include "compasscal/calibration/harmonic.hpp"

#include "compasscal/model.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cassert>
#include <cmath>
#include <map>

namespace compasscal {

double HarmonicFit::amplitude() const { return std::hypot(c1, s1); }

double HarmonicFit::max_angle_deg() const { return wrap_deg_360(rad2deg(std::atan2(s1, c1))); }

HarmonicFit fit_harmonic(std::span<const double> angle_rad, std::span<const double> out) {
  assert(angle_rad.size() == out.size() && angle_rad.size() >= 3);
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

Mat3 Sweep::P() const {
  const Vec3& e = fixed_enc_deg;
  switch (turning_axis) {
    case 0: return Rz(deg2rad(e.z())) * Ry(deg2rad(e.y()));
    case 1: return Rz(deg2rad(e.z()));
    default: return Mat3::Identity();
  }
}

Mat3 Sweep::Q() const {
  const Vec3& e = fixed_enc_deg;
  switch (turning_axis) {
    case 0: return Mat3::Identity();
    case 1: return Rx(deg2rad(e.x()));
    default: return Ry(deg2rad(e.y())) * Rx(deg2rad(e.x()));
  }
}

const char* platform_axis_name(int axis) {
  static const char* names[] = {"x_p", "y_p", "z_p"};
  return names[std::clamp(axis, 0, 2)];
}

std::vector<Sweep> find_sweeps(const std::vector<Vec3>& enc_deg, const SweepSearchOptions& o) {
  std::vector<Sweep> sweeps;
  auto key = [&](double v) { return std::llround(wrap_deg_360(v) / o.same_angle_tol_deg); };
  for (int t = 2; t >= 0; --t) {
    const int u = (t + 1) % 3, v = (t + 2) % 3;
    std::map<std::pair<long long, long long>, std::vector<std::size_t>> groups;
    for (std::size_t i = 0; i < enc_deg.size(); ++i) groups[{key(enc_deg[i][u]), key(enc_deg[i][v])}].push_back(i);
    for (auto& [k, members] : groups) {
      std::vector<double> angles;
      for (std::size_t i : members) angles.push_back(wrap_deg_360(enc_deg[i][t]));
      std::sort(angles.begin(), angles.end());
      angles.erase(std::unique(angles.begin(), angles.end(),
                               [&](double a, double b) { return std::abs(a - b) < o.same_angle_tol_deg; }),
                   angles.end());
      if (int(angles.size()) < o.min_positions) continue;
      double gap = angles.front() + 360.0 - angles.back();
      for (std::size_t j = 1; j < angles.size(); ++j) gap = std::max(gap, angles[j] - angles[j - 1]);
      if (gap > o.max_gap_deg) continue;
      Sweep s;
      s.turning_axis = t;
      s.fixed_enc_deg = enc_deg[members.front()];
      s.fixed_enc_deg[t] = 0.0;
      s.members = members;
      sweeps.push_back(std::move(s));
    }
  }
  return sweeps;
}

}  // namespace compasscal
