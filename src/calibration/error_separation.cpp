#include "compasscal/calibration/error_separation.hpp"

#include "checks.hpp"
#include "compasscal/core/phases.hpp"

#include <ceres/ceres.h>
#include <fmt/format.h>

#include <Eigen/Dense>
#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <map>
#include <optional>
#include <set>
#include <string>

namespace compasscal {

namespace {

const char* kAxisName[] = {"x_m", "y_m", "z_m"};
const char* kMagCol[] = {"mag_x", "mag_y", "mag_z"};
const char* kAccCol[] = {"acc_x", "acc_y", "acc_z"};
constexpr const char* kHorizontalSweepHint =
    "add a turn about a horizontal platform axis (phase sweep_y or sweep_x of `compasscal plan`)";

/// The two design vectors of a sweep (E3): c1 = g . p, s1 = g . q.
template <typename T>
void sweep_design(const Mat3& P, const Vec3& a, const Mat3& Q, const T& D, const T& I,
                  Eigen::Matrix<T, 3, 1>* p, Eigen::Matrix<T, 3, 1>* q) {
  const Eigen::Matrix<T, 3, 1> w = P.transpose().cast<T>() * field_direction(D, I);
  const Eigen::Matrix<T, 3, 1> aT = a.cast<T>();
  const Eigen::Matrix<T, 3, 1> w_perp = w - aT * aT.dot(w);
  *p = Q.transpose().cast<T>() * w_perp;
  *q = -(Q.transpose().cast<T>() * aT.cross(w));
}

/// One sweep, one sensor axis: the measured (c1, s1) against the model, weighted by their standard errors.
struct HarmonicResidual {
  Mat3 P, Q;
  Vec3 a;
  double c1, s1, sigma_c, sigma_s;

  template <typename T>
  bool operator()(const T* g, const T* di, T* r) const {
    Eigen::Matrix<T, 3, 1> p, q;
    sweep_design(P, a, Q, di[0], di[1], &p, &q);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> gv(g);
    r[0] = (gv.dot(p) - T(c1)) / T(sigma_c);
    r[1] = (gv.dot(q) - T(s1)) / T(sigma_s);
    return true;
  }
};

struct Observation {
  const SweepReport* sweep;
  int axis;
  double sigma_c, sigma_s;
};

std::vector<Observation> observations(const std::vector<SweepReport>& sweeps) {
  double scale = 1.0;
  for (const auto& s : sweeps)
    for (const auto& h : s.axes) scale = std::max(scale, h.amplitude());
  std::vector<Observation> obs;
  for (const auto& s : sweeps)
    for (int i = 0; i < 3; ++i) {
      const HarmonicFit& h = s.axes[i];
      // A floor keeps noise-free data finite; it only matters when the true spread is below it.
      const double floor = 1e-9 * scale;
      obs.push_back({&s, i, std::max(std::sqrt(h.covariance(1, 1)), floor),
                     std::max(std::sqrt(h.covariance(2, 2)), floor)});
    }
  return obs;
}

/// Rows [p; q] / sigma of every sweep for one axis, and the measured coefficients likewise.
void axis_system(const std::vector<Observation>& obs, int axis, double D, double I, Eigen::MatrixX3d* A,
                 Eigen::VectorXd* y) {
  int n = 0;
  for (const auto& o : obs) n += o.axis == axis;
  A->resize(2 * n, 3);
  y->resize(2 * n);
  int r = 0;
  for (const auto& o : obs) {
    if (o.axis != axis) continue;
    const Sweep& s = o.sweep->sweep;
    Vec3 p, q;
    sweep_design(s.P(), s.a(), s.Q(), D, I, &p, &q);
    A->row(r) = p.transpose() / o.sigma_c;
    (*y)[r++] = o.sweep->axes[axis].c1 / o.sigma_c;
    A->row(r) = q.transpose() / o.sigma_s;
    (*y)[r++] = o.sweep->axes[axis].s1 / o.sigma_s;
  }
}

/// Variable projection: for a field direction, the best gains and the remaining misfit. With `gains` the
/// gains by SVD (rank-revealing); without, only the misfit for the global search, from the 3 x 3 normal
/// equations (A^T A g = A^T y, cost = y^T y - g^T A^T y): the search only ranks the cells, and the SVD of
/// every cell's three systems was most of the method's time.
double projected_cost(const std::vector<Observation>& obs, double D, double I, Mat3* gains) {
  double cost = 0.0;
  for (int i = 0; i < 3; ++i) {
    Eigen::MatrixX3d A;
    Eigen::VectorXd y;
    axis_system(obs, i, D, I, &A, &y);
    if (!gains) {
      const Mat3 AtA = A.transpose() * A;
      const Vec3 Aty = A.transpose() * y;
      const Eigen::LDLT<Mat3> ldlt(AtA);
      if (ldlt.info() == Eigen::Success && ldlt.isPositive() && ldlt.rcond() > 1e-12) {
        cost += std::max(0.0, y.squaredNorm() - Aty.dot(ldlt.solve(Aty)));
        continue;
      }
    }
    const Eigen::JacobiSVD<Eigen::MatrixXd> svd(Eigen::MatrixXd(A),
                                                Eigen::ComputeThinU | Eigen::ComputeThinV);
    const Vec3 g = svd.solve(y);
    if (gains) gains->row(i) = g.transpose();
    cost += (A * g - y).squaredNorm();
  }
  return cost;
}

double sample_std(const std::vector<double>& v) {
  if (v.size() < 2) return 0.0;
  double m = 0.0;
  for (double x : v) m += x;
  m /= double(v.size());
  double s = 0.0;
  for (double x : v) s += (x - m) * (x - m);
  return std::sqrt(s / double(v.size() - 1));
}

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

/// "FILE:LINE: " (or "line LINE: " without a file name), or nothing for a reading not read from a file.
std::string where(const std::string& source, std::size_t line) {
  if (line == 0) return "";
  return source.empty() ? fmt::format("line {}: ", line) : fmt::format("{}:{}: ", source, line);
}

/// "FILE lines A-B" of a position's readings (empty when they were not read from a file).
std::string lines_of(const std::string& source, const PositionGroup& g) {
  if (g.readings.empty() || g.readings.front()->line == 0) return "";
  const std::size_t a = g.readings.front()->line, b = g.readings.back()->line;
  const std::string file = source.empty() ? "" : source + " ";
  return a == b ? fmt::format("{}line {}", file, a) : fmt::format("{}lines {}-{}", file, a, b);
}

}  // namespace

ParameterVector error_separation_parameters(const Compass& c, const ErrorSeparationReport& es) {
  ParameterVector p = core_parameters(c.mag, c.acc, c.field);
  Eigen::MatrixXd& C = p.covariance;
  for (int i = 0; i < 3; ++i) {
    const Vec3 u = c.mag.axes.row(i).transpose();
    const double k = c.mag.sensitivity_lsb_per_unit[i];
    const double s_k = es.response[std::size_t(i)].slope_std;
    const double s_t = k * deg2rad(es.axis_std_deg[i]) / std::sqrt(2.0);
    const Mat3 uu = u * u.transpose();
    C.block<3, 3>(kParamMagT + 3 * i, kParamMagT + 3 * i) =
        s_k * s_k * uu + s_t * s_t * (Mat3::Identity() - uu);
    const double s_b = es.response[std::size_t(i)].intercept_std;
    C(kParamMagB + i, kParamMagB + i) = s_b * s_b;
  }
  if (es.acc)
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j)
        C(kParamAccA + 3 * i + j, kParamAccA + 3 * i + j) = std::pow(es.acc->matrix_std(i, j), 2);
      C(kParamAccA0 + i, kParamAccA0 + i) = std::pow(es.acc->offset_std_g[i], 2);
    }
  C(kParamD, kParamD) = es.declination_std_deg * es.declination_std_deg;
  C(kParamI, kParamI) = es.inclination_std_deg * es.inclination_std_deg;
  return p;
}

bool ErrorSeparationOptions::validate(std::string* error) const {
  auto fail = [&](const char* m) {
    if (error) *error = m;
    return false;
  };
  if (mag_saturation_lsb < 0 || acc_saturation_lsb < 0) return fail("saturation levels must not be negative");
  if (!(max_repeat_ratio > 1.0)) return fail("max_repeat_ratio must exceed 1");
  if (!(min_repeat_spread_fraction >= 0.0)) return fail("min_repeat_spread_fraction must not be negative");
  if (!(min_field_range > 0.0 && min_field_range < 2.0)) return fail("min_field_range must lie in (0, 2)");
  if (!sweeps.validate(error)) return false;
  return true;
}

namespace {

/// The turning axes of the sweeps in a message, e.g. "y_p, x_p".
std::string sweep_axes_text(const std::vector<SweepReport>& sweeps) {
  std::set<std::string> names;
  for (const auto& s : sweeps) names.insert(platform_axis_name(s.sweep.turning_axis));
  std::string out;
  for (auto it = names.rbegin(); it != names.rend(); ++it) out += (out.empty() ? "" : ", ") + *it;
  return out;
}

/// What the sweeps lack, for a refusal: the vertical turn or a horizontal one.
std::string missing_sweep_hint(const std::vector<SweepReport>& sweeps) {
  bool about_z = false;
  for (const auto& s : sweeps) about_z = about_z || s.sweep.turning_axis == 2;
  return about_z ? kHorizontalSweepHint
                 : "add the turn about the vertical platform axis (phase sweep_z of `compasscal plan`)";
}

}  // namespace

namespace {

/// Why the sweeps cannot separate the axes and the field whatever the field: every sweep about one body axis,
/// or a sensor axis that follows no sweep; nullopt when they can.
std::optional<std::string> excitation_problem(const std::vector<SweepReport>& sweeps) {
  // Every sensor axis must be seen in more than one plane: a sweep about body axis b_s shows only the part of
  // g_i perpendicular to b_s. Field-independent check on the sweeps' body-frame axes.
  std::vector<Vec3> body_axes;
  for (const auto& s : sweeps) body_axes.push_back(s.sweep.Q().transpose() * s.sweep.a());
  double max_sin = 0.0;
  for (std::size_t i = 0; i < body_axes.size(); ++i)
    for (std::size_t j = i + 1; j < body_axes.size(); ++j)
      max_sin = std::max(max_sin, body_axes[i].cross(body_axes[j]).norm());
  if (max_sin < std::sin(deg2rad(20.0))) {
    const Vec3 b = body_axes.front();
    int k = 0;
    b.cwiseAbs().maxCoeff(&k);
    const Vec3 b_l = sweeps.front().sweep.P() * sweeps.front().sweep.a();
    const bool vertical = std::abs(b_l.z()) > std::cos(deg2rad(20.0));
    return fmt::format(
        "every sweep turns the compass about its {}_b axis{}: sensor axis {} is not excited (it sees an "
        "almost "
        "constant field, so only the parts of the sensor axes across {}_b are seen), and {} cannot be "
        "separated "
        "from a common turn of the sensor triad about that axis; {}",
        "xyz"[k], vertical ? " (a turn about the vertical)" : "", kAxisName[k], "xyz"[k],
        vertical ? "the declination D" : "the field direction", kHorizontalSweepHint);
  }
  // A sensor axis whose output follows no sweep is dead (or disconnected), whatever the protocol.
  double largest = 0.0;
  for (const auto& s : sweeps)
    for (const auto& h : s.axes) largest = std::max(largest, h.amplitude());
  if (!(largest > 0.0))
    return "the magnetometer's output does not change in any sweep (all three axes constant, e.g. all zero): "
           "it sees no field; is the sensor connected and the session's mag columns the right ones?";
  for (int i = 0; i < 3; ++i) {
    double amp = 0.0, noise = 0.0;
    for (const auto& s : sweeps)
      amp = std::max(amp, s.axes[i].amplitude()), noise = std::max(noise, s.axes[i].residual_std);
    if (amp < 20.0 * noise || amp < 1e-3 * largest) {
      return fmt::format(
          "sensor axis {} does not respond to the field: its output swings by at most {:.2f} LSB "
          "in every sweep against {:.2f} LSB of noise and {:.0f} LSB on the other axes; a dead or "
          "disconnected sensor?",
          kAxisName[i], amp, noise, largest);
    }
  }
  return std::nullopt;
}

/// What the sweeps leave undetermined, from the null direction of the scaled Jacobian of (g_x, g_y, g_z, D,
/// I).
std::string undetermined_message(const Eigen::VectorXd& null, const std::vector<SweepReport>& sweeps) {
  if (std::abs(null[9]) > 0.1)
    return fmt::format(
        "the declination D cannot be separated from a common turn of the sensor triad about the vertical "
        "by these sweeps (about {}); {}",
        sweep_axes_text(sweeps), missing_sweep_hint(sweeps));
  int worst = 0;
  for (int i = 1; i < 3; ++i)
    if (null.segment<3>(3 * i).norm() > null.segment<3>(3 * worst).norm()) worst = i;
  return fmt::format(
      "sensor axis {} is not determined by the sweeps (it is not excited in every "
      "direction); {}",
      kAxisName[worst], kHorizontalSweepHint);
}

/// The axes and the field from the solution (g, di) and its covariance over (g_x, g_y, g_z, D, I).
void set_axes_and_field(const double (&g)[3][3], const double (&di)[2], const Eigen::MatrixXd& cov,
                        AxesAndField* out) {
  AxesAndField& r = *out;
  for (int i = 0; i < 3; ++i) r.gains.row(i) = Vec3(g[i][0], g[i][1], g[i][2]).transpose();
  double D = di[0], I = di[1];
  // The harmonics cannot tell (g, H) from (-g, -H): take the sensor axes near the body axes of the same name.
  if (r.gains.diagonal().sum() < 0.0) {
    r.gains = -r.gains;
    D += kPi;
    I = -I;
  }
  // Bring I into [-90, 90] (D + 180, 180 - I describes the same direction).
  const Vec3 H = field_direction(D, I);
  D = std::atan2(H.y(), H.x());
  I = std::asin(std::clamp(H.z(), -1.0, 1.0));
  r.declination_deg = rad2deg(D);
  r.inclination_deg = rad2deg(I);
  r.declination_std_deg = rad2deg(std::sqrt(std::max(0.0, cov(9, 9))));
  r.inclination_std_deg = rad2deg(std::sqrt(std::max(0.0, cov(10, 10))));
  for (int i = 0; i < 3; ++i) {
    const Vec3 gi = r.gains.row(i).transpose();
    const Vec3 u = gi.normalized();
    r.axes.row(i) = u.transpose();
    const Mat3 Pu = (Mat3::Identity() - u * u.transpose()) / gi.norm();
    const Mat3 cu = Pu * cov.block<3, 3>(3 * i, 3 * i) * Pu.transpose();
    r.axis_std_deg[i] = rad2deg(std::sqrt(std::max(0.0, cu.trace())));
  }
}

}  // namespace

AxesAndField separate_axes_and_field(const std::vector<SweepReport>& sweeps,
                                     const ErrorSeparationOptions& options) {
  AxesAndField r;
  if (sweeps.empty()) {
    r.message = "no sweep: the method needs turns about the platform axes (phases sweep_z, sweep_y, sweep_x)";
    return r;
  }
  const std::vector<Observation> obs = observations(sweeps);

  if (auto problem = excitation_problem(sweeps)) {
    r.message = *problem;
    return r;
  }

  // Global search over the field direction by variable projection, then a joint refinement.
  double best = std::numeric_limits<double>::infinity(), D0 = 0.0, I0 = 0.0;
  for (int d = -180; d < 180; d += 10)
    for (int i = -85; i <= 85; i += 5) {
      const double c = projected_cost(obs, deg2rad(double(d)), deg2rad(double(i)), nullptr);
      if (c < best) best = c, D0 = deg2rad(double(d)), I0 = deg2rad(double(i));
    }
  Mat3 G;
  projected_cost(obs, D0, I0, &G);
  double g[3][3], di[2] = {D0, I0};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) g[i][j] = G(i, j);

  ceres::Problem problem;
  for (const auto& o : obs) {
    const Sweep& s = o.sweep->sweep;
    auto* cost = new ceres::AutoDiffCostFunction<HarmonicResidual, 2, 3, 2>(new HarmonicResidual{
        s.P(), s.Q(), s.a(), o.sweep->axes[o.axis].c1, o.sweep->axes[o.axis].s1, o.sigma_c, o.sigma_s});
    problem.AddResidualBlock(cost, nullptr, g[o.axis], di);
  }
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = 200;
  so.function_tolerance = 1e-14;
  so.parameter_tolerance = 1e-14;
  so.gradient_tolerance = 1e-16;
  so.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  if (!summary.IsSolutionUsable()) {
    r.message = "step (b) did not converge: " + summary.message;
    return r;
  }

  // Identifiability: the Jacobian, columns scaled to unit norm, must have full rank.
  ceres::Problem::EvaluateOptions eo;
  eo.parameter_blocks = {g[0], g[1], g[2], di};
  ceres::CRSMatrix crs;
  std::vector<double> residuals;
  double cost = 0.0;
  problem.Evaluate(eo, &cost, &residuals, nullptr, &crs);
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(crs.num_rows, crs.num_cols);
  for (int row = 0; row < crs.num_rows; ++row)
    for (int k = crs.rows[row]; k < crs.rows[row + 1]; ++k) J(row, crs.cols[k]) = crs.values[k];
  Eigen::VectorXd scale = J.colwise().norm().transpose();
  for (int c = 0; c < scale.size(); ++c)
    if (scale[c] == 0.0) scale[c] = 1.0;
  const Eigen::MatrixXd Js = J * scale.cwiseInverse().asDiagonal();
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(Js, Eigen::ComputeThinV);
  const Eigen::VectorXd sv = svd.singularValues();
  if (sv[sv.size() - 1] < options.min_identifiability * sv[0]) {
    r.message = undetermined_message(svd.matrixV().col(sv.size() - 1), sweeps);
    return r;
  }

  // Covariance (JtJ)^-1 in the scaled coordinates, inflated by the misfit when it exceeds the noise.
  const int dof = int(residuals.size()) - 11;
  r.chi2_dof = dof > 0 ? 2.0 * cost / dof : 0.0;
  const Eigen::MatrixXd V = svd.matrixV();
  Eigen::MatrixXd cov = V * sv.cwiseInverse().cwiseAbs2().asDiagonal() * V.transpose();
  cov = scale.cwiseInverse().asDiagonal() * cov * scale.cwiseInverse().asDiagonal();
  cov *= std::max(1.0, r.chi2_dof);

  set_axes_and_field(g, di, cov, &r);
  r.ok = true;
  return r;
}

namespace {

/// A refusal: the status, the message (without the method's prefix) and where the data fell short.
struct Refusal {
  CalibrationStatus status;
  std::string message;
  StatusHint hint{};
};
using Refused = std::optional<Refusal>;

/// One calibration by error separation, one member function per step of the method
/// (docs/method-error-separation.md): the checks on the data, steps (a)-(c), the field, the accelerometer
/// and the result. Each step either fills its part of the result or returns why the data cannot give it.
class ErrorSeparationRun {
 public:
  ErrorSeparationRun(const ErrorSeparationOptions& options, const Session& session, std::string method)
      : options_(options), session_(session) {
    res_.method = std::move(method);
  }

  /// The steps in order; the first refusal ends the calibration.
  CalibrationResult run() {
    res_.assumptions = assumptions();
    using Step = Refused (ErrorSeparationRun::*)();
    for (Step step : {&ErrorSeparationRun::check_data, &ErrorSeparationRun::select_positions,
                      &ErrorSeparationRun::check_saturation, &ErrorSeparationRun::measure_noise,
                      &ErrorSeparationRun::step_a_sweeps, &ErrorSeparationRun::step_b_axes_and_field,
                      &ErrorSeparationRun::step_c_response, &ErrorSeparationRun::accelerometer})
      if (Refused r = (this->*step)()) {
        res_.status = r->status;
        res_.hint = std::move(r->hint);
        res_.message = "error-separation: " + r->message;
        return std::move(res_);
      }
    finish();
    return std::move(res_);
  }

 private:
  std::vector<std::string> assumptions() const {
    return {"no soft iron (S = I): the error model is raw = Mk Mo h_b + b (paper eq. 4)",
            "static positions; the field and the sensor errors constant over the session",
            options_.platform.is_perfect() ? "a perfect platform: R_l_b = Rz(enc_z) Ry(enc_y) Rx(enc_x)"
                                           : "the platform's kinematic chain as given (imperfections known)",
            "each sensor axis within 90 deg of the body axis of the same name",
            "the field unit is the field's own magnitude (|H| = 1)",
            "the evaluation phase is never used for fitting"};
  }

  /// Checks: valid options and a session with the platform's columns.
  Refused check_data() {
    std::string error;
    if (!options_.validate(&error)) return Refusal{CalibrationStatus::kBadOptions, "bad options: " + error};
    if (!session_.has_platform) return Refusal{CalibrationStatus::kInsufficientData, kNeedsPlatformColumns};
    return std::nullopt;
  }

  /// Checks: the static positions the method uses (mounting 0, outside the eval phase), enough of them.
  Refused select_positions() {
    std::vector<PositionGroup> all = group_by_position(session_);
    int other_mountings = 0;
    for (auto& g : all) {
      if (g.phase == kPhaseEval) continue;
      // The method knows one kinematic chain: the case as first fixed. Positions in other mountings are for
      // the joint method.
      if (!is_first_mounting(g.mounting)) {
        ++other_mountings;
        continue;
      }
      groups_.push_back(std::move(g));
    }
    if (other_mountings > 0)
      res_.notes.push_back(
          fmt::format("{} positions in other mountings than 0 left out (the method uses one "
                      "mounting; the joint method uses them all)",
                      other_mountings));
    if (groups_.size() < 12)
      return Refusal{CalibrationStatus::kInsufficientData,
                     fmt::format("only {} calibration positions (outside the eval phase); the protocol of "
                                 "`compasscal plan` has 42: three sweeps and the six accelerometer positions",
                                 groups_.size())};
    return std::nullopt;
  }

  /// Checks: a clipped reading says nothing of the field.
  Refused check_saturation() {
    const SaturationLevels levels =
        saturation_levels(session_, options_.mag_saturation_lsb, options_.acc_saturation_lsb);
    mag_sat_ = levels.mag;
    acc_sat_ = levels.acc;
    for (const auto& g : groups_)
      for (const Reading* rd : g.readings)
        for (int i = 0; i < 3; ++i) {
          if (mag_sat_ > 0 && std::abs(rd->mag[i]) >= mag_sat_)
            return Refusal{
                CalibrationStatus::kSaturated,
                fmt::format("{}{} = {} LSB reaches the saturation level ({} LSB) at position {} (phase {}): "
                            "the magnetometer is saturated there and its output says nothing of the field; "
                            "remove the magnetic source or lower the sensor's gain",
                            where(session_.source, rd->line), kMagCol[i], rd->mag[i], mag_sat_, g.position,
                            g.phase),
                {g.phase, g.position, rd->line, kMagCol[i]}};
          if (session_.has_acc && acc_sat_ > 0 && std::abs(rd->acc[i]) >= acc_sat_)
            return Refusal{
                CalibrationStatus::kSaturated,
                fmt::format("{}{} = {} LSB reaches the saturation level ({} LSB) at position {} (phase {}): "
                            "the accelerometer is saturated there",
                            where(session_.source, rd->line), kAccCol[i], rd->acc[i], acc_sat_, g.position,
                            g.phase),
                {g.phase, g.position, rd->line, kAccCol[i]}};
        }
    return std::nullopt;
  }

  /// Checks: the repeats' spread measures the noise; a position whose repeats disagree far beyond it was
  /// disturbed. Then the noise of one reading, and clipped readings found from the data.
  Refused measure_noise() {
    CalibrationQuality& q = res_.quality;
    res_.report->emplace<ErrorSeparationReport>();
    q.positions_used = int(groups_.size());
    q.repeats_min = std::numeric_limits<int>::max();
    std::array<std::vector<double>, 3> mag_std, acc_std;
    for (const auto& g : groups_) {
      RepeatSpread rs;
      rs.position = g.position;
      rs.phase = g.phase;
      rs.repeats = int(g.readings.size());
      q.readings_used += rs.repeats;
      q.repeats_min = std::min(q.repeats_min, rs.repeats);
      q.repeats_max = std::max(q.repeats_max, rs.repeats);
      for (int i = 0; i < 3; ++i) {
        std::vector<double> m, a;
        for (const Reading* rd : g.readings) m.push_back(rd->mag[i]), a.push_back(rd->acc[i]);
        rs.mag_std_lsb[i] = sample_std(m);
        rs.acc_std_lsb[i] = sample_std(a);
        if (rs.repeats > 1) mag_std[i].push_back(rs.mag_std_lsb[i]), acc_std[i].push_back(rs.acc_std_lsb[i]);
      }
      q.repeats.push_back(rs);
    }
    have_repeats_ = !mag_std[0].empty();
    Vec3 mag_noise, acc_noise;
    for (int i = 0; i < 3; ++i) mag_noise[i] = median(mag_std[i]), acc_noise[i] = median(acc_std[i]);
    if (Refused r = find_disturbed(mag_noise, acc_noise)) return r;

    // No position was disturbed: the noise of one reading is the pooled standard deviation of the repeats
    // (pooled_noise's estimator), here from the per-axis spreads s_p it reports,
    // sqrt(sum (n_p - 1) s_p^2 / sum (n_p - 1)) over the axes (the median above only screens for
    // disturbances).
    double mag_ss = 0.0, acc_ss = 0.0, dof = 0.0;
    for (const RepeatSpread& rs : q.repeats) {
      if (rs.repeats < 2) continue;
      mag_ss += (rs.repeats - 1) * rs.mag_std_lsb.squaredNorm() / 3.0;
      acc_ss += (rs.repeats - 1) * rs.acc_std_lsb.squaredNorm() / 3.0;
      dof += rs.repeats - 1;
    }
    q.mag_noise_lsb = dof > 0 ? std::sqrt(mag_ss / dof) : 0.0;
    q.acc_noise_lsb = dof > 0 && session_.has_acc ? std::sqrt(acc_ss / dof) : 0.0;
    if (auto note = few_repeats_note(dof)) res_.notes.push_back(*note);
    if (auto clipped = find_clipped_readings(session_, mag_sat_, acc_sat_))
      return Refusal{CalibrationStatus::kSaturated, *clipped};
    return std::nullopt;
  }

  /// A position whose repeats spread more than max_repeat_ratio x the typical noise (and more than the
  /// smallest spread worth calling a disturbance, relative to each output's swing over the positions).
  Refused find_disturbed(const Vec3& mag_noise, const Vec3& acc_noise) {
    CalibrationQuality& q = res_.quality;
    Vec3 mag_floor, acc_floor;
    for (int i = 0; i < 3; ++i) {
      double mlo = std::numeric_limits<double>::infinity(), mhi = -mlo, alo = mlo, ahi = -mlo;
      for (const auto& g : groups_) {
        const Vec3 m = g.mean_mag(), a = g.mean_acc();
        mlo = std::min(mlo, m[i]), mhi = std::max(mhi, m[i]), alo = std::min(alo, a[i]),
        ahi = std::max(ahi, a[i]);
      }
      mag_floor[i] = options_.min_repeat_spread_fraction * 0.5 * (mhi - mlo);
      acc_floor[i] = options_.min_repeat_spread_fraction * 0.5 * (ahi - alo);
    }
    for (std::size_t k = 0; k < q.repeats.size(); ++k) {
      const RepeatSpread& rs = q.repeats[k];
      if (rs.repeats < 2) continue;
      const PositionGroup& g = groups_[k];
      // The refusal when one output's repeats spread beyond max(ratio x typical, floor).
      auto disturbed = [&](const Vec3& spread, const Vec3& noise, const Vec3& floor, int i,
                           const char* column, const char* cause) -> Refused {
        if (!(spread[i] > std::max(options_.max_repeat_ratio * noise[i], floor[i]))) return std::nullopt;
        return Refusal{
            CalibrationStatus::kDisturbed,
            fmt::format("position {} (phase {}, {}): the {} repeated readings of {} disagree far "
                        "beyond the noise (std {:.1f} LSB against {:.1f} LSB typical): {} Read that "
                        "position again",
                        rs.position, rs.phase, lines_of(session_.source, g), rs.repeats, column, spread[i],
                        noise[i], cause),
            {rs.phase, rs.position, g.readings.front()->line, column}};
      };
      for (int i = 0; i < 3; ++i) {
        const double ratio = rs.mag_std_lsb[i] / std::max(mag_noise[i], 1e-12);
        if (ratio > q.worst_repeat_ratio) q.worst_repeat_ratio = ratio, q.worst_repeat_position = rs.position;
        if (Refused r = disturbed(rs.mag_std_lsb, mag_noise, mag_floor, i, kMagCol[i],
                                  "a magnetic disturbance during the reading?"))
          return r;
        if (!session_.has_acc) continue;
        if (Refused r = disturbed(rs.acc_std_lsb, acc_noise, acc_floor, i, kAccCol[i],
                                  "the compass moved during the reading?"))
          return r;
      }
    }
    return std::nullopt;
  }

  /// Step (a): the sweeps among the positions and the harmonic fit of each sensor axis's output.
  Refused step_a_sweeps() {
    for (const auto& g : groups_) enc_.push_back(g.enc_deg), mean_mag_.push_back(g.mean_mag());
    const std::vector<Sweep> sweeps = find_sweeps(enc_, options_.platform, options_.sweeps);
    if (sweeps.empty())
      return Refusal{
          CalibrationStatus::kInsufficientData,
          fmt::format("no sweep among the {} calibration positions (a sweep is at least {} positions that "
                      "differ only in one encoder, round the full circle); add the phases sweep_z, sweep_y "
                      "and sweep_x of `compasscal plan`",
                      groups_.size(), options_.sweeps.min_positions)};
    ErrorSeparationReport& es = std::get<ErrorSeparationReport>(*res_.report);
    for (const Sweep& s : sweeps) {
      SweepReport sr;
      sr.sweep = s;
      std::vector<double> angle;
      for (std::size_t m : s.members) {
        angle.push_back(deg2rad(enc_[m][s.turning_axis]));
        if (std::find(sr.sweep.phases.begin(), sr.sweep.phases.end(), groups_[m].phase) ==
            sr.sweep.phases.end())
          sr.sweep.phases.push_back(groups_[m].phase);
      }
      for (int i = 0; i < 3; ++i) {
        std::vector<double> out;
        for (std::size_t m : s.members) out.push_back(mean_mag_[m][i]);
        sr.axes[i] = fit_harmonic(angle, out);
      }
      es.sweep_summaries.push_back(summarise(sr));
      es.sweeps.push_back(std::move(sr));
    }
    return std::nullopt;
  }

  /// Step (b): the sensor axes and the field direction from the harmonics; then the field (|H| = 1).
  Refused step_b_axes_and_field() {
    ErrorSeparationReport& es = std::get<ErrorSeparationReport>(*res_.report);
    af_ = separate_axes_and_field(es.sweeps, options_);
    if (!af_.ok) return Refusal{CalibrationStatus::kNotIdentifiable, af_.message};
    if (auto why =
            undetermined_declination(af_.declination_deg, af_.declination_std_deg, af_.inclination_deg))
      return Refusal{CalibrationStatus::kNotIdentifiable, *why, {kPhaseSweepZ, 0, 0, "D"}};
    es.axis_std_deg = af_.axis_std_deg;
    es.declination_std_deg = af_.declination_std_deg;
    es.inclination_std_deg = af_.inclination_std_deg;
    es.harmonic_chi2_dof = af_.chi2_dof;
    for (int i = 0; i < 3; ++i) es.harmonic_gain_lsb[i] = af_.gains.row(i).norm();
    field_.declination_deg = af_.declination_deg;
    field_.inclination_deg = af_.inclination_deg;
    field_.magnitude = 1.0;
    field_.unit = "He";
    return std::nullopt;
  }

  /// Step (c): the true components from the whole kinematic chain and each axis's response line (eq. 8);
  /// step (d): the magnetometer and the field in the compass file.
  Refused step_c_response() {
    for (const Vec3& e : enc_) R_.push_back(options_.platform.R_l_b(e));
    const Eigen::MatrixX3d Htrue = field_on_sensor_axes(af_.axes, field_.H_l(), R_);
    Eigen::MatrixX3d out(Eigen::Index(groups_.size()), 3);
    for (std::size_t p = 0; p < groups_.size(); ++p) out.row(Eigen::Index(p)) = mean_mag_[p].transpose();
    for (int i = 0; i < 3; ++i) {
      const double range = Htrue.col(i).maxCoeff() - Htrue.col(i).minCoeff();
      if (range < options_.min_field_range)
        return Refusal{
            CalibrationStatus::kNotIdentifiable,
            fmt::format("sensor axis {} saw a true field range of only {:.3f} of the field over the "
                        "calibration positions (at least {} is needed to fit its sensitivity and bias); {}",
                        kAxisName[i], range, options_.min_field_range, kHorizontalSweepHint),
            {kPhaseSweepY, 0, 0, std::string("mag_k_") + "xyz"[i]}};
    }
    const ResponseFitResult fit = fit_response(out, Htrue);
    if (!fit.ok) return Refusal{CalibrationStatus::kNotIdentifiable, "step (c): " + fit.message};
    std::get<ErrorSeparationReport>(*res_.report).response = fit.axes;
    CalibrationQuality& q = res_.quality;
    if (!have_repeats_) {
      // No repeats to measure the noise by: the response lines' residuals stand in (they also hold model
      // errors).
      q.mag_noise_lsb = std::sqrt(double(q.repeats_min)) *
                        (fit.axes[0].residual_std + fit.axes[1].residual_std + fit.axes[2].residual_std) /
                        3.0;
      res_.notes.push_back(
          fmt::format("no repeated readings: the magnetometer noise ({:.2f} LSB) is taken from the "
                      "response fit's residuals, which also hold any model error; read each position "
                      "3-5 times to measure it and to detect disturbances",
                      q.mag_noise_lsb));
    }
    Compass& c = res_.compass;
    c.name = "error-separation calibration";
    for (int i = 0; i < 3; ++i) {
      c.mag.sensitivity_lsb_per_unit[i] = fit.axes[i].slope;
      c.mag.bias_lsb[i] = fit.axes[i].intercept;
    }
    c.mag.axes = af_.axes;
    c.mag.soft_iron = Mat3::Identity();
    c.mag.noise_lsb = q.mag_noise_lsb;
    c.field = field_;
    c.platform = options_.platform;
    return std::nullopt;
  }

  /// The accelerometer on every static position with a known attitude (six-position least squares).
  Refused accelerometer() {
    if (!session_.has_acc) {
      res_.notes.push_back(
          "no accelerometer columns: the accelerometer is not calibrated (identity, no offset)");
      return std::nullopt;
    }
    std::vector<StaticPosition> sp;
    for (std::size_t p = 0; p < groups_.size(); ++p)
      sp.push_back({groups_[p].mean_acc(), R_[p], groups_[p].phase, int(groups_[p].readings.size()),
                    groups_[p].position});
    AccelCalibrationResult acc = calibrate_accelerometer(sp);
    if (!acc.ok)
      return Refusal{CalibrationStatus::kInsufficientData,
                     "accelerometer: " + acc.message,
                     {kPhaseAccel, 0, 0, "acc_A"}};
    Compass& c = res_.compass;
    CalibrationQuality& q = res_.quality;
    c.acc = acc.model;
    if (!have_repeats_)
      q.acc_noise_lsb = std::sqrt(double(q.repeats_min)) * acc.residual_rms_g /
                        acc.model.matrix.diagonal().cwiseAbs().mean();
    c.acc.noise_lsb = q.acc_noise_lsb;
    res_.notes.push_back(fmt::format(
        "accelerometer: six-position least squares (paper eq. 12) on all {} static positions with a known "
        "attitude, {} of them in the accel phase",
        acc.positions_used, acc.accel_phase_positions));
    std::get<ErrorSeparationReport>(*res_.report).acc = std::move(acc);
    return std::nullopt;
  }

  /// The result: the notes on the fits, the parameter vector and the status.
  void finish() {
    const ErrorSeparationReport& es = std::get<ErrorSeparationReport>(*res_.report);
    const Compass& c = res_.compass;
    res_.notes.push_back(fmt::format("step (a): {} sweeps fitted by the harmonic model", es.sweeps.size()));
    if (es.harmonic_chi2_dof > 4.0)
      res_.notes.push_back(fmt::format(
          "step (b): the sweeps' harmonics misfit the model beyond their noise (chi2 per degree of "
          "freedom {:.3g}, about 1 when only noise is left): the platform's own errors (give them with "
          "--platform), soft iron or a disturbed sweep? The uncertainties of the axes and of D and I are "
          "inflated by it",
          es.harmonic_chi2_dof));
    for (int i = 0; i < 3; ++i) {
      const double rel = es.harmonic_gain_lsb[i] / c.mag.sensitivity_lsb_per_unit[i] - 1.0;
      if (std::abs(rel) > 0.01)
        res_.notes.push_back(
            fmt::format("axis {}: the harmonic amplitude implies k = {:.1f} LSB/He, {:+.2f} % from the "
                        "response fit; soft iron or a non-linear response?",
                        kAxisName[i], es.harmonic_gain_lsb[i], 100.0 * rel));
    }
    res_.parameters = error_separation_parameters(c, es);
    res_.status = CalibrationStatus::kOk;
    res_.message = fmt::format("calibrated from {} positions ({} readings)", res_.quality.positions_used,
                               res_.quality.readings_used);
  }

  const ErrorSeparationOptions& options_;
  const Session& session_;
  CalibrationResult res_;
  std::vector<PositionGroup> groups_;  ///< the positions used, in the session's order
  double mag_sat_ = 0.0, acc_sat_ = 0.0;
  bool have_repeats_ = false;
  std::vector<Vec3> enc_, mean_mag_;  ///< per position: encoders, averaged magnetometer output
  std::vector<Mat3> R_;               ///< per position: R_l_b from the platform model
  AxesAndField af_;
  Field field_;
};

}  // namespace

CalibrationResult ErrorSeparationCalibrator::calibrate(const Session& session) const {
  return ErrorSeparationRun(options_, session, name()).run();
}

}  // namespace compasscal
