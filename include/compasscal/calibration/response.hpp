#pragma once
// The per-axis linear response of a sensor (paper eq. 8): the averaged output of one sensor axis against the
// true field component along that axis, out_lsb = k * true + b, fitted by ordinary least squares.
// k (slope) is the axis's sensitivity in LSB per field unit, b (intercept) its combined bias in LSB
// (paper section 3.3 (c), Tables 2 and 3).
//
// Assumptions: the true components are exact (errors only in the output), the output noise is white with one
// standard deviation per axis, and the response is linear over the range swept.

#include <Eigen/Core>

#include <array>
#include <span>
#include <string>

namespace compasscal {

/// An ordinary least-squares line y = slope * x + intercept with its standard errors.
struct LinearFit {
  double slope = 0;
  double intercept = 0;
  double residual_std = 0;   ///< s = sqrt(SSR / (n - 2)), in the unit of y
  double slope_std = 0;      ///< s / sqrt(Sxx)
  double intercept_std = 0;  ///< s * sqrt(1/n + xbar^2 / Sxx)
  int n = 0;                 ///< number of points
};

struct LinearFitResult {
  bool ok = false;
  std::string message;  ///< why the fit was refused; empty when ok
  LinearFit fit;
};

/// Fits y = slope * x + intercept by ordinary least squares, in the centred form
/// slope = Sxy / Sxx, intercept = ybar - slope * xbar with Sxx = sum (x - xbar)^2, Sxy = sum (x - xbar)(y -
/// ybar), and SSR summed from the residuals themselves (not Syy - slope * Sxy, which cancels). Refuses (ok =
/// false, message says why) when x and y differ in length, n < 3 (no residual degree of freedom), an input is
/// not finite, or x has no spread: sqrt(Sxx / n) <= 1e-10 * max |x| (all x equal to rounding).
LinearFitResult fit_line(std::span<const double> x, std::span<const double> y);

struct ResponseFitResult {
  bool ok = false;
  std::string message;            ///< names the failing axis (x, y or z) and why; empty when ok
  std::array<LinearFit, 3> axes;  ///< per sensor axis: slope = sensitivity (LSB/unit), intercept = bias (LSB)
};

/// Paper eq. 8 for the three sensor axes: row i of `out_lsb` and `true_component` is position i, column j
/// sensor axis j; axis j is fitted by fit_line(true_component.col(j), out_lsb.col(j)). Both matrices must
/// have the same number of rows (otherwise refused).
ResponseFitResult fit_response(const Eigen::MatrixX3d& out_lsb, const Eigen::MatrixX3d& true_component);

}  // namespace compasscal
