#include "compasscal/evaluation/design.hpp"

#include "compasscal/core/forward_model.hpp"
#include "compasscal/core/phases.hpp"
#include "compasscal/core/rotation.hpp"

#include <ceres/jet.h>
#include <fmt/format.h>

#include <Eigen/Cholesky>
#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <limits>

namespace compasscal {

namespace {

// The design's parameters: the joint model's with T general (J2; the Mk Mo form has the same nine degrees of
// freedom), in the order of P1, D, I and the platform errors in radians.
constexpr int kDesignParams = kCoreParameterCount + kPlatformErrorCount;
using Jet = ceres::Jet<double, kDesignParams>;
using Info = Eigen::Matrix<double, kDesignParams, kDesignParams>;
using Rows = Eigen::Matrix<double, 6, kDesignParams>;

/// A candidate position: its setting and its six weighted output rows of the Jacobian.
struct Candidate {
  PlanPosition position;
  Rows J;
};

/// The noise-free outputs of one position (M1-M4) for the parameters `th`.
template <typename T>
void outputs(const T* th, const Vec3& enc_deg, const Mat3& turn, T* out) {
  const Matrix3T<T> T_mag = Eigen::Map<const Eigen::Matrix<T, 3, 3, Eigen::RowMajor>>(th + kParamMagT);
  const Matrix3T<T> A = Eigen::Map<const Eigen::Matrix<T, 3, 3, Eigen::RowMajor>>(th + kParamAccA);
  const Matrix3T<T> R = platform_attitude<T>(enc_deg, th + kCoreParameterCount, turn);
  const Vector3T<T> h_b = R.transpose() * field_direction(th[kParamD], th[kParamI]);
  const Vector3T<T> m = magnetometer_output<T>(T_mag, Eigen::Map<const Vector3T<T>>(th + kParamMagB), h_b);
  const Vector3T<T> a =
      accelerometer_output<T>(A, Eigen::Map<const Vector3T<T>>(th + kParamAccA0), specific_force_at_rest(R));
  for (int i = 0; i < 3; ++i) out[i] = m[i], out[3 + i] = a[i];
}

/// The design point's parameters (radians for D, I and the platform errors, which are 0).
Eigen::Matrix<double, kDesignParams, 1> design_parameters(const Compass& c) {
  Eigen::Matrix<double, kDesignParams, 1> th = Eigen::Matrix<double, kDesignParams, 1>::Zero();
  const Mat3 T = c.mag.matrix();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      th[kParamMagT + 3 * i + j] = T(i, j);
      th[kParamAccA + 3 * i + j] = c.acc.matrix(i, j);
    }
  th.segment<3>(kParamMagB) = c.mag.bias_lsb;
  th.segment<3>(kParamAccA0) = c.acc.offset_g;
  th[kParamD] = deg2rad(c.field.declination_deg);
  th[kParamI] = deg2rad(c.field.inclination_deg);
  return th;
}

/// Noise of one reading: the noise spec, else the quantisation's (resolution / sqrt 12), else 1 LSB.
double reading_noise(double noise_lsb, double resolution_lsb) {
  if (noise_lsb > 0) return noise_lsb;
  if (resolution_lsb > 0) return resolution_lsb / std::sqrt(12.0);
  return 1.0;
}

Rows weighted_jacobian(const Eigen::Matrix<double, kDesignParams, 1>& th, const PlanPosition& p, double w_mag,
                       double w_acc) {
  std::array<Jet, kDesignParams> x;
  for (int i = 0; i < kDesignParams; ++i) x[std::size_t(i)] = Jet(th[i], i);
  Jet out[6];
  outputs<Jet>(x.data(), p.enc_deg, mounting_turn(p.mounting).value_or(Mat3::Identity()), out);
  Rows J;
  for (int r = 0; r < 6; ++r) J.row(r) = out[r].v.transpose() * (r < 3 ? w_mag : w_acc);
  return J;
}

/// The prior's information: the platform errors at their assumed 1-sigma, the sensors' parameters weakly.
Info prior_information(const Compass& c, double platform_std_deg) {
  const double k = c.mag.sensitivity_lsb_per_unit.mean();
  const double a = c.acc.matrix.diagonal().cwiseAbs().mean();
  Eigen::Matrix<double, kDesignParams, 1> sd;
  constexpr double kWeak = 1e3;  // prior 1-sigma in multiples of each parameter's own size
  for (int i = 0; i < 9; ++i) sd[kParamMagT + i] = kWeak * k, sd[kParamAccA + i] = kWeak * a;
  for (int i = 0; i < 3; ++i) sd[kParamMagB + i] = kWeak * k, sd[kParamAccA0 + i] = kWeak;
  sd[kParamD] = sd[kParamI] = kWeak;
  for (int i = 0; i < kPlatformErrorCount; ++i) sd[kCoreParameterCount + i] = deg2rad(platform_std_deg);
  return sd.cwiseInverse().cwiseAbs2().asDiagonal();
}

/// log det (I_6 + J P J^T): the gain in log det of the information from adding the rows J.
double gain(const Rows& J, const Info& P) {
  const Eigen::Matrix<double, 6, 6> G = Eigen::Matrix<double, 6, 6>::Identity() + J * P * J.transpose();
  const Eigen::LLT<Eigen::Matrix<double, 6, 6>> llt(G);
  return 2.0 * llt.matrixL().toDenseMatrix().diagonal().array().log().sum();
}

double log_det(const Info& I) {
  const Eigen::LLT<Info> llt(I);
  return 2.0 * llt.matrixL().toDenseMatrix().diagonal().array().log().sum();
}

Info inverse(const Info& I) {
  return Eigen::LLT<Info>(I).solve(Info::Identity());
}

class Designer {
 public:
  Designer(const std::vector<PlanPosition>& eval, const DesignOptions& o) : eval_(eval), o_(o) {
    point_ = o.design_point;
    point_.platform = PlatformModel{};  // the design point: a perfect platform (errors 0)
    th_ = design_parameters(point_);
    const double n = double(std::max(1, o.repeats));
    w_mag_ = std::sqrt(n) / reading_noise(point_.mag.noise_lsb, point_.mag.resolution_lsb);
    w_acc_ = std::sqrt(n) / reading_noise(point_.acc.noise_lsb, point_.acc.resolution_lsb);
    for (const std::string& m : o.mountings)
      for (double z = 0.0; z < 360.0 - 1e-9; z += o.azimuth_step_deg)
        for (double y = -90.0; y <= 90.0 + 1e-9; y += o.pitch_step_deg)
          for (double x = -180.0 + o.roll_step_deg; x <= 180.0 + 1e-9; x += o.roll_step_deg) {
            PlanPosition p;
            p.phase = kPhaseDesign;
            p.enc_deg = Vec3(x, y, z);
            p.mounting = m;
            candidates_.push_back({p, weighted_jacobian(th_, p, w_mag_, w_acc_)});
          }
    taken_.assign(candidates_.size(), 0);
    prior_ = prior_information(point_, o.platform_prior_std_deg);
    I_ = prior_;
  }

  int chosen() const { return int(chosen_.size()); }

  /// Given positions in place of chosen ones (their information, not the candidates').
  void use(const std::vector<PlanPosition>& positions) {
    given_ = positions;
    for (const PlanPosition& p : positions) {
      const Rows J = weighted_jacobian(th_, p, w_mag_, w_acc_);
      I_ += J.transpose() * J;
    }
  }

  /// Greedy forward: the candidate that gains most.
  void add_best() {
    const Info P = inverse(I_);
    const int c = best(P, -1);
    chosen_.push_back(c);
    taken_[std::size_t(c)] = 1;
    I_ += candidates_[std::size_t(c)].J.transpose() * candidates_[std::size_t(c)].J;
  }

  /// Exchange passes: each chosen position out, the best candidate (it, or another) in.
  void exchange() {
    for (int pass = 0; pass < o_.max_exchange_passes; ++pass) {
      bool changed = false;
      for (std::size_t k = 0; k < chosen_.size(); ++k) {
        const int old = chosen_[k];
        const Rows& Jo = candidates_[std::size_t(old)].J;
        const Info I_minus = I_ - Jo.transpose() * Jo;
        const Info P = inverse(I_minus);
        taken_[std::size_t(old)] = 0;
        const int c = best(P, old);
        taken_[std::size_t(c)] = 1;
        if (c != old) {
          chosen_[k] = c;
          I_ = I_minus + candidates_[std::size_t(c)].J.transpose() * candidates_[std::size_t(c)].J;
          changed = true;
        }
      }
      if (!changed) break;
    }
  }

  Design design() const {
    Design d;
    d.positions = given_;
    int number = 0;  // the chosen positions numbered after the given ones
    for (const PlanPosition& p : given_) number = std::max(number, p.position);
    for (int c : chosen_) {
      PlanPosition p = candidates_[std::size_t(c)].position;
      p.position = ++number;
      d.positions.push_back(p);
    }
    d.log_det = log_det(I_);
    // The covariance in P1's units (D, I and the platform errors in degrees).
    Info C = inverse(I_);
    Eigen::Matrix<double, kDesignParams, 1> unit = Eigen::Matrix<double, kDesignParams, 1>::Ones();
    unit[kParamD] = unit[kParamI] = 180.0 / kPi;
    for (int i = 0; i < kPlatformErrorCount; ++i) unit[kCoreParameterCount + i] = 180.0 / kPi;
    C = unit.asDiagonal() * C * unit.asDiagonal();
    ParameterVector pv = core_parameters(point_.mag, point_.acc, point_.field);
    for (int i = 0; i < kPlatformErrorCount; ++i) {
      pv.names.push_back(std::string("platform_") + kPlatformErrorNames[i]);
      pv.units.push_back("deg");
    }
    pv.value.conservativeResize(kDesignParams);
    pv.value.tail<kPlatformErrorCount>().setZero();
    pv.covariance = C;
    d.parameters = pv;
    predict(&d);
    return d;
  }

 private:
  int best(const Info& P, int allowed) const {
    double best_gain = -std::numeric_limits<double>::infinity();
    int best_c = -1;
    for (std::size_t c = 0; c < candidates_.size(); ++c) {
      if (taken_[c] && int(c) != allowed) continue;
      const double g = gain(candidates_[c].J, P);
      if (g > best_gain + 1e-12) best_gain = g, best_c = int(c);
    }
    return best_c;
  }

  /// The budget on the design's covariance at the eval positions: the calibration's own heading error.
  void predict(Design* d) const {
    Evaluation ev;
    for (const PlanPosition& p : eval_) {
      const Euler e = euler_from_R_l_b(point_.platform.R_l_b(p.enc_deg));
      if (std::abs(rad2deg(e.pitch_rad)) > 89.0) continue;
      EvaluatedPosition ep;
      ep.position = p.position;
      ep.phase = p.phase;
      ep.enc_deg = p.enc_deg;
      ep.readings = o_.repeats;
      ep.pitch_ref_deg = rad2deg(e.pitch_rad);
      ep.roll_ref_deg = rad2deg(e.roll_rad);
      ep.heading_ref_deg = wrap_deg_360(rad2deg(e.yaw_rad) - point_.field.declination_deg);
      ep.attitude = attitude_group(ev, ep.pitch_ref_deg, ep.roll_ref_deg);
      ++ev.attitudes[ep.attitude].n;
      ev.positions.push_back(ep);
    }
    CalibrationUncertainty u;
    u.parameters = d->parameters;
    const ErrorBudget b = predict_error_budget(point_, u, ev, false);
    d->predicted_rms_deg = b.predicted_rms_deg;
    d->predicted_max_deg = 0.0;
    for (const BudgetRow& r : b.rows)
      d->predicted_max_deg = std::max(d->predicted_max_deg, r.predicted_max_deg);
  }

  const std::vector<PlanPosition>& eval_;
  const DesignOptions& o_;
  Compass point_;
  Eigen::Matrix<double, kDesignParams, 1> th_;
  double w_mag_ = 1.0, w_acc_ = 1.0;  ///< sqrt(repeats) / noise of one reading
  std::vector<Candidate> candidates_;
  std::vector<PlanPosition> given_;
  Info prior_, I_;
  std::vector<int> chosen_;
  std::vector<char> taken_;  ///< per candidate: chosen
};

}  // namespace

bool DesignOptions::validate(std::string* error) const {
  auto fail = [&](std::string m) {
    if (error) *error = std::move(m);
    return false;
  };
  if (repeats < 1) return fail("the readings per position must be at least 1");
  if (!(platform_prior_std_deg > 0.0) || !std::isfinite(platform_prior_std_deg))
    return fail("the platform errors' assumed 1-sigma must be a positive number");
  for (double s : {azimuth_step_deg, pitch_step_deg, roll_step_deg})
    if (!(s >= 5.0 && s <= 180.0)) return fail("the candidate grid's steps must lie in [5, 180] deg");
  if (mountings.empty()) return fail("at least one mounting is needed");
  for (const std::string& m : mountings)
    if (!mounting_turn(m)) return fail(fmt::format("'{}' is not a mounting", m));
  if (max_exchange_passes < 0) return fail("the exchange passes must not be negative");
  return true;
}

Design design_positions(int n, const std::vector<PlanPosition>& eval, const DesignOptions& options) {
  Designer d(eval, options);
  while (d.chosen() < n) d.add_best();
  d.exchange();
  return d.design();
}

Design assess_design(const std::vector<PlanPosition>& positions, const std::vector<PlanPosition>& eval,
                     const DesignOptions& options) {
  Designer d(eval, options);
  d.use(positions);
  return d.design();
}

Design augment_design(const std::vector<PlanPosition>& given, int n, const std::vector<PlanPosition>& eval,
                      const DesignOptions& options) {
  Designer d(eval, options);
  d.use(given);
  while (d.chosen() < n) d.add_best();
  d.exchange();
  return d.design();
}

DesignSearch design_for_target(double target_deg, int n_min, int n_max, const std::vector<PlanPosition>& eval,
                               const DesignOptions& options) {
  DesignSearch s;
  Designer d(eval, options);
  while (d.chosen() < n_min) d.add_best();
  for (int n = n_min; n <= n_max; ++n) {
    if (d.chosen() < n) d.add_best();
    s.designs.push_back(d.design());
    if (s.designs.back().predicted_max_deg <= target_deg) {
      // The first that reaches the target, improved by exchange where that keeps it there.
      d.exchange();
      const Design exchanged = d.design();
      if (exchanged.predicted_max_deg <= target_deg) s.designs.back() = exchanged;
      s.found = int(s.designs.size()) - 1;
      break;
    }
  }
  return s;
}

}  // namespace compasscal
