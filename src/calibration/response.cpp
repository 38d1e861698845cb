#include "compasscal/calibration/response.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace compasscal {

namespace {

/// x with sqrt(Sxx / n) at or below this fraction of max |x| has no spread: its values are equal to rounding.
constexpr double kMinRelativeSpread = 1e-10;

/// Mean with one correction pass (the mean of the deviations from the first estimate), exact to rounding.
double careful_mean(std::span<const double> v) {
  double sum = 0.0;
  for (double a : v) sum += a;
  const double m = sum / double(v.size());
  double corr = 0.0;
  for (double a : v) corr += a - m;
  return m + corr / double(v.size());
}

}  // namespace

LinearFitResult fit_line(std::span<const double> x, std::span<const double> y) {
  LinearFitResult r;
  if (x.size() != y.size()) {
    r.message = fmt::format("x has {} values but y has {}", x.size(), y.size());
    return r;
  }
  const std::size_t n = x.size();
  if (n < 3) {
    r.message =
        fmt::format("{} point{}: a line with a residual spread needs at least 3", n, n == 1 ? "" : "s");
    return r;
  }
  for (std::size_t i = 0; i < n; ++i)
    if (!std::isfinite(x[i]) || !std::isfinite(y[i])) {
      r.message = fmt::format("point {} is not finite (x = {}, y = {})", i + 1, x[i], y[i]);
      return r;
    }
  const double xbar = careful_mean(x);
  const double ybar = careful_mean(y);
  double sxx = 0.0, sxy = 0.0, xmax = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double dx = x[i] - xbar;
    sxx += dx * dx;
    sxy += dx * (y[i] - ybar);
    xmax = std::max(xmax, std::abs(x[i]));
  }
  if (!(sxx > 0.0) || std::sqrt(sxx / double(n)) <= kMinRelativeSpread * xmax) {
    r.message = fmt::format("x has no spread (all {} values equal {}): the slope is not determined", n, xbar);
    return r;
  }
  LinearFit& f = r.fit;
  f.n = int(n);
  f.slope = sxy / sxx;
  f.intercept = ybar - f.slope * xbar;
  double ssr = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double e = y[i] - (ybar + f.slope * (x[i] - xbar));
    ssr += e * e;
  }
  f.residual_std = std::sqrt(ssr / double(n - 2));
  f.slope_std = f.residual_std / std::sqrt(sxx);
  f.intercept_std = f.residual_std * std::sqrt(1.0 / double(n) + xbar * xbar / sxx);
  r.ok = true;
  return r;
}

ResponseFitResult fit_response(const Eigen::MatrixX3d& out_lsb, const Eigen::MatrixX3d& true_component) {
  ResponseFitResult r;
  if (out_lsb.rows() != true_component.rows()) {
    r.message = fmt::format("{} outputs but {} true components", out_lsb.rows(), true_component.rows());
    return r;
  }
  static constexpr const char* kAxis[] = {"x", "y", "z"};
  std::vector<double> x(std::size_t(out_lsb.rows())), y(x.size());
  for (int j = 0; j < 3; ++j) {
    for (Eigen::Index i = 0; i < out_lsb.rows(); ++i) {
      x[std::size_t(i)] = true_component(i, j);
      y[std::size_t(i)] = out_lsb(i, j);
    }
    const LinearFitResult f = fit_line(x, y);
    if (!f.ok) {
      r.message = fmt::format("axis {}: {}", kAxis[j], f.message);
      return r;
    }
    r.axes[std::size_t(j)] = f.fit;
  }
  r.ok = true;
  return r;
}

}  // namespace compasscal
