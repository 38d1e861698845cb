#pragma once
// Internal to the calibration layer: a robust loss (compasscal/calibration/robust_loss.hpp) as the fits use
// it. make_ceres_loss gives Ceres's own loss for a residual block; RobustLoss evaluates the same loss without
// a virtual call (docs/method-handheld.md HH10), and its weight rho'(s) is the loss's IRLS weight.

#include "compasscal/calibration/robust_loss.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace ceres {
class LossFunction;
}

namespace compasscal {

/// Ceres's HuberLoss or CauchyLoss at the scale a; nullptr for Loss::kNone (Ceres's plain square). The
/// caller, or the problem it is given to, owns it.
ceres::LossFunction* make_ceres_loss(Loss loss, double scale);

/// Ceres's CauchyLoss and HuberLoss (rho(s), rho'(s), rho''(s) of the squared residual s, with Ceres's
/// formulas), evaluated without a virtual call and, when value is false, without rho itself (no log).
struct RobustLoss {
  using Kind = Loss;
  Kind kind = Kind::kNone;
  double a = 1.0;       ///< the scale
  double inv_a2 = 1.0;  ///< 1 / a^2 (as Ceres's CauchyLoss keeps it)

  static RobustLoss named(Loss loss, double scale) {
    RobustLoss l;
    l.kind = loss;
    l.a = scale;
    l.inv_a2 = 1.0 / (scale * scale);
    return l;
  }

  void evaluate(double s, double rho[3], bool value = true) const {
    constexpr double kMin = std::numeric_limits<double>::min();
    if (kind == Kind::kCauchy) {
      // rho = a^2 log(1 + s / a^2), rho' = 1 / (1 + s / a^2), rho'' = -rho'^2 / a^2
      const double c = inv_a2, sum = 1.0 + s * c, inv = 1.0 / sum;
      rho[0] = value ? a * a * std::log(sum) : 0.0;
      rho[1] = std::max(kMin, inv);
      rho[2] = -c * (inv * inv);
    } else if (kind == Kind::kHuber && s > a * a) {
      // rho = 2 a sqrt(s) - a^2, rho' = a / sqrt(s), rho'' = -rho' / (2 s)
      const double r = std::sqrt(s);
      rho[0] = 2.0 * a * r - a * a;
      rho[1] = std::max(kMin, a / r);
      rho[2] = -rho[1] / (2.0 * s);
    } else {
      rho[0] = s, rho[1] = 1.0, rho[2] = 0.0;  // no loss, or Huber's inliers
    }
  }

  /// The IRLS weight of a residual whose square is s: rho'(s), 1 where the loss is quadratic; Cauchy's
  /// 1 / (1 + s / a^2), Huber's sqrt(a^2 / s) beyond the knee (evaluate's rho[1] to rounding).
  double weight(double s) const {
    const double a2 = a * a;
    if (kind == Kind::kCauchy) return 1.0 / (1.0 + s / a2);
    if (kind == Kind::kHuber && s > a2) return std::sqrt(a2 / s);
    return 1.0;
  }
};

}  // namespace compasscal
