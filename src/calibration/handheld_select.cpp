#include "handheld_select.hpp"

#include "handheld_residual.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <numeric>

namespace compasscal::handheld_detail {

namespace {

/// The cube-map cell of a non-zero direction: face (6) by a per_face x per_face grid on it.
int cube_cell(const Vec3& v, int per_face) {
  int axis = 0;
  for (int i = 1; i < 3; ++i)
    if (std::abs(v[i]) > std::abs(v[axis])) axis = i;
  const double a = std::abs(v[axis]);
  const int face = 2 * axis + (v[axis] > 0 ? 1 : 0);
  auto grid = [&](double x) { return std::clamp(int((x / a + 1.0) * 0.5 * per_face), 0, per_face - 1); };
  return (face * per_face + grid(v[(axis + 1) % 3])) * per_face + grid(v[(axis + 2) % 3]);
}

double median_of(std::vector<double> x) {
  if (x.empty()) return NAN;
  const auto mid = x.begin() + long(x.size() / 2);
  std::nth_element(x.begin(), mid, x.end());
  return *mid;
}

/// The standard normal quantile (Acklam's rational approximation, relative error below 1.2e-9).
double normal_quantile(double p) {
  static const double a[] = {-3.969683028665376e+01, 2.209460984245205e+02,  -2.759285104469687e+02,
                             1.383577518672690e+02,  -3.066479806614716e+01, 2.506628277459239e+00};
  static const double b[] = {-5.447609879822406e+01, 1.615858368580409e+02, -1.556989798598866e+02,
                             6.680131188771972e+01, -1.328068155288572e+01};
  static const double c[] = {-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e+00,
                             -2.549732539343734e+00, 4.374664141464968e+00,  2.938163982698783e+00};
  static const double d[] = {7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e+00,
                             3.754408661907416e+00};
  const double lo = 0.02425;
  if (p < lo) {
    const double q = std::sqrt(-2 * std::log(p));
    return (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
           ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1);
  }
  if (p > 1 - lo) return -normal_quantile(1 - p);
  const double q = p - 0.5, r = q * q;
  return (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q /
         (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1);
}

/// The field-gravity angle of a calibrated field h and a down direction, degrees.
double angle_deg(const Vec3& h, const Vec3& down) {
  return std::asin(std::clamp(h.normalized().dot(down), -1.0, 1.0)) * 180.0 / M_PI;
}

}  // namespace

std::vector<std::size_t> balance_by_direction(const std::vector<Vec3>& directions, int per_face) {
  // The readings of each cell, in file order: a counting sort by cell.
  const std::size_t cells = std::size_t(6 * per_face * per_face);
  std::vector<int> cell(directions.size(), -1);
  std::vector<std::size_t> start(cells + 1, 0);
  for (std::size_t i = 0; i < directions.size(); ++i)
    if (directions[i].squaredNorm() > 0.0)
      ++start[std::size_t(cell[i] = cube_cell(directions[i], per_face)) + 1];
  std::size_t occupied = 0;
  for (std::size_t c = 0; c < cells; ++c) occupied += start[c + 1] > 0, start[c + 1] += start[c];
  std::vector<std::size_t> kept;
  if (occupied == 0) return kept;
  const std::size_t total = start[cells], cap = (total + occupied - 1) / occupied;
  std::vector<std::size_t> members(total), fill(start.begin(), start.end() - 1);
  for (std::size_t i = 0; i < directions.size(); ++i)
    if (cell[i] >= 0) members[fill[std::size_t(cell[i])]++] = i;
  std::vector<char> keep(directions.size(), 0);
  for (std::size_t c = 0; c < cells; ++c) {
    const std::size_t first = start[c], count = start[c + 1] - first;
    if (count <= cap) {
      for (std::size_t k = 0; k < count; ++k) keep[members[first + k]] = 1;
      continue;
    }
    // cap readings evenly spaced over the cell's, first and last included
    for (std::size_t k = 0; k < cap; ++k)
      keep[members[first + (cap == 1 ? 0 : (k * (count - 1) + (cap - 1) / 2) / (cap - 1))]] = 1;
  }
  kept.reserve(total);
  for (std::size_t i = 0; i < directions.size(); ++i)
    if (keep[i]) kept.push_back(i);
  return kept;
}

CrossValidation cross_validate(const std::vector<FitSample>& samples, const CandidateFitter& fit,
                               int blocks) {
  CrossValidation cv;
  const std::size_t n = samples.size();
  if (blocks < 2 || n < std::size_t(blocks) * 4) return cv;
  cv.blocks = blocks;
  double sum = 0.0, dip_sum = 0.0;
  std::size_t count = 0;
  std::vector<FitSample> train;
  train.reserve(n);
  for (int j = 0; j < blocks; ++j) {
    const std::size_t first = n * std::size_t(j) / std::size_t(blocks);
    const std::size_t last = n * std::size_t(j + 1) / std::size_t(blocks);
    train.clear();
    for (std::size_t k = 0; k < n; ++k)
      if (k < first || k >= last) train.push_back(samples[k]);
    const std::optional<CandidateFit> f = fit(train);
    if (!f) return cv;
    // The training readings' mean magnitude and median angle: what the candidate predicts for the others.
    double mean = 0.0;
    std::vector<double> angles;
    std::size_t weighted = 0;
    for (const FitSample& x : train) {
      const Vec3 h = f->L * (x.m - f->b);
      if (x.mag_weight > 0.0) mean += h.norm(), ++weighted;
      if (x.has_down) angles.push_back(angle_deg(h, x.down));
    }
    mean /= double(std::max<std::size_t>(1, weighted));
    const double dip = median_of(angles);
    double block = 0.0;
    std::size_t scored = 0;
    for (std::size_t k = first; k < last; ++k) {
      const Vec3 h = f->L * (samples[k].m - f->b);
      if (samples[k].mag_weight > 0.0) {
        const double e = h.norm() / mean - 1.0;
        block += e * e;
        ++scored;
      }
      if (samples[k].has_down && std::isfinite(dip)) {
        const double a = angle_deg(h, samples[k].down) - dip;
        dip_sum += a * a;
        ++cv.dip_readings;
      }
    }
    sum += block;
    count += scored;
    cv.block_ms.push_back(block / double(std::max<std::size_t>(1, scored)));
  }
  cv.magnitude_rms = std::sqrt(sum / double(count));
  if (cv.dip_readings > 0) cv.dip_rms_deg = std::sqrt(dip_sum / cv.dip_readings);
  cv.ok = true;
  return cv;
}

double paired_standard_error(const CrossValidation& a, const CrossValidation& b) {
  const std::size_t k = std::min(a.block_ms.size(), b.block_ms.size());
  if (k < 2) return INFINITY;
  std::vector<double> d(k);
  for (std::size_t i = 0; i < k; ++i) d[i] = a.block_ms[i] - b.block_ms[i];
  const double mean = std::accumulate(d.begin(), d.end(), 0.0) / double(k);
  double ss = 0.0;
  for (const double x : d) ss += (x - mean) * (x - mean);
  return std::sqrt(ss / double(k - 1) / double(k));
}

Eigen::MatrixXd systematic_covariance(const MlProblem& problem, const std::vector<FitSample>& samples,
                                      const MlSolution& solution, double sigma_rel) {
  Eigen::MatrixXd C = Eigen::MatrixXd::Zero(13, 13);
  if (!(sigma_rel > 0.0) || samples.size() < 13) return C;
  constexpr int kHarmonics = 9;
  using Rows = Eigen::Matrix<double, Eigen::Dynamic, 13, 0, kRowBatch, 13>;
  using Phi = Eigen::Array<double, Eigen::Dynamic, kHarmonics, 0, kRowBatch, kHarmonics>;
  // The harmonics of the field's direction u at each geometric row (normalised to unit RMS over those rows at
  // the end), the problem's rows (geometric in units of its noise; dip rows, unchanged by a change of
  // magnitude), unweighted by the loss, and each harmonic's change of the geometric rows per unit relative
  // change of the magnitude: e_per_scale phi_j.
  Eigen::Array<double, 1, kHarmonics> ss = Eigen::Array<double, 1, kHarmonics>::Zero();
  double weighted = 0.0;
  const double inv_m = 1.0 / problem.mag_sigma_lsb, inv_d = 1.0 / problem.dip_sigma;
  Eigen::Matrix<double, 13, 13> H = Eigen::Matrix<double, 13, 13>::Zero();
  Eigen::Matrix<double, 13, kHarmonics> HR = Eigen::Matrix<double, 13, kHarmonics>::Zero();
  Rows Jg, Jd;
  Phi phi;
  for_each_row_batch(solution.L, solution.b, solution.I, samples, problem.dip, true,
                     [&](const RowBatch& x, const MlRow<RowArray>& row) {
                       const int nb = x.size;
                       const RowArray used = (x.mag_weight > 0.0).cast<double>();
                       const RowArray &ux = row.u[0], &uy = row.u[1], &uz = row.u[2];
                       phi.resize(nb, kHarmonics);
                       phi.col(0).setOnes();
                       phi.col(1) = ux, phi.col(2) = uy, phi.col(3) = uz;
                       phi.col(4) = ux * uy, phi.col(5) = uy * uz, phi.col(6) = ux * uz;
                       phi.col(7) = ux * ux - uy * uy, phi.col(8) = 3.0 * uz * uz - 1.0;
                       ss += (phi.square().colwise() * used).colwise().sum();
                       weighted += used.sum();
                       const RowArray wg = inv_m * used, wd = inv_d * x.has_down;
                       Jg.resize(nb, 13);
                       Jd.resize(nb, 13);
                       for (int c = 0; c < 9; ++c) Jg.col(c) = (wg * row.de_dL[c]).matrix();
                       for (int c = 0; c < 3; ++c) Jg.col(9 + c) = (wg * row.de_db[c]).matrix();
                       Jg.col(12).setZero();
                       H.selfadjointView<Eigen::Lower>().rankUpdate(Jg.transpose());
                       HR.noalias() += Jg.transpose() * (phi.colwise() * (inv_m * row.e_per_scale)).matrix();
                       if (!problem.dip) return;
                       for (int c = 0; c < 9; ++c) Jd.col(c) = (wd * row.dr_dL[c]).matrix();
                       for (int c = 0; c < 3; ++c) Jd.col(9 + c) = (wd * row.dr_db[c]).matrix();
                       Jd.col(12) = (-std::cos(solution.I) * wd).matrix();
                       H.selfadjointView<Eigen::Lower>().rankUpdate(Jd.transpose());
                     });
  const Eigen::Array<double, 1, kHarmonics> rms = (ss / std::max(1.0, weighted)).sqrt();
  HR = HR * (rms > 0.0).select(rms.inverse(), 0.0).matrix().asDiagonal();
  H = H.selfadjointView<Eigen::Lower>();
  const Eigen::Matrix<double, 13, Eigen::Dynamic> P = ml_parameter_map(problem);
  const Eigen::MatrixXd JtJ = P.transpose() * H * P, JtR = P.transpose() * HR;
  const Eigen::VectorXd D = JtJ.diagonal().cwiseSqrt().cwiseMax(1e-300).cwiseInverse();
  const Eigen::MatrixXd G =
      D.asDiagonal() *
      (D.asDiagonal() * JtJ * D.asDiagonal()).completeOrthogonalDecomposition().solve(D.asDiagonal() * JtR);
  const Eigen::MatrixXd full = P * G;  // 13 x 9: the estimate's change per unit of each harmonic
  C = (sigma_rel * sigma_rel / kHarmonics) * full * full.transpose();
  return C;
}

double correlation_inflation(const std::vector<double>& e) {
  const std::size_t n = e.size();
  if (n < 20) return 1.0;
  const double mean = std::accumulate(e.begin(), e.end(), 0.0) / double(n);
  double c0 = 0.0, c1 = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    c0 += (e[k] - mean) * (e[k] - mean);
    if (k) c1 += (e[k] - mean) * (e[k - 1] - mean);
  }
  if (!(c0 > 0.0)) return 1.0;
  const double rho = std::clamp(c1 / c0, 0.0, 0.999);
  return std::clamp((1 + rho) / (1 - rho), 1.0, std::max(1.0, double(n) / 10.0));
}

namespace {

/// HH14: the spread (1.4826 MAD, deg) of the field-gravity angle with the magnetometer's readings taken at
/// t + lag (interpolated linearly between readings at most 2.5 sampling intervals apart), over a fixed set
/// of scored readings: those with a down direction, every k-th where there are more than max_scored.
class LagSpread {
 public:
  LagSpread(const std::vector<double>& t, const std::vector<Vec3>& h, const std::vector<Vec3>& down,
            double step, std::size_t max_scored)
      : t_(t), h_(h), step_(step) {
    for (std::size_t k = 0; k < t.size(); ++k)
      if (down[k].squaredNorm() != 0.0) scored_.push_back(k);
    const std::size_t stride = std::max<std::size_t>(1, (scored_.size() + max_scored - 1) / max_scored);
    std::size_t kept = 0;
    for (std::size_t i = 0; i < scored_.size(); i += stride) scored_[kept++] = scored_[i];
    scored_.resize(kept);
    down_.reserve(kept);
    for (const std::size_t k : scored_) down_.push_back(down[k]);
    angles_.reserve(kept);
  }
  std::size_t size() const { return scored_.size(); }
  /// NaN where fewer than 50 readings have neighbours at t + lag.
  double at(double lag, int* used = nullptr) {
    const std::size_t n = t_.size();
    angles_.clear();
    if (scored_.empty()) return NAN;
    // The first reading at or before the first scored reading's t + lag.
    const double t0 = t_[scored_.front()] + lag;
    std::size_t j =
        std::size_t(std::max<std::ptrdiff_t>(0, std::upper_bound(t_.begin(), t_.end(), t0) - t_.begin() - 1));
    for (std::size_t i = 0; i < scored_.size(); ++i) {
      const double tk = t_[scored_[i]] + lag;
      while (j + 1 < n && t_[j + 1] <= tk) ++j;
      if (j + 1 >= n || t_[j] > tk || t_[j + 1] - t_[j] > 2.5 * step_) continue;
      const double f = (tk - t_[j]) / (t_[j + 1] - t_[j]);
      angles_.push_back(angle_deg((1 - f) * h_[j] + f * h_[j + 1], down_[i]));
    }
    if (used) *used = int(angles_.size());
    if (angles_.size() < 50) return NAN;
    const auto mid = angles_.begin() + long(angles_.size() / 2);
    std::nth_element(angles_.begin(), mid, angles_.end());
    const double med = *mid;
    for (double& x : angles_) x = std::abs(x - med);
    std::nth_element(angles_.begin(), mid, angles_.end());
    return 1.4826 * *mid;
  }

 private:
  const std::vector<double>& t_;
  const std::vector<Vec3>& h_;
  double step_;
  std::vector<std::size_t> scored_;
  std::vector<Vec3> down_;
  std::vector<double> angles_;
};

}  // namespace

std::optional<LagEstimate> estimate_lag(const std::vector<double>& t, const std::vector<Vec3>& h,
                                        const std::vector<Vec3>& down, double max_lag_s) {
  const std::size_t n = t.size();
  if (n < 50 || h.size() != n || down.size() != n) return std::nullopt;
  std::vector<double> dt;
  dt.reserve(n - 1);
  for (std::size_t k = 1; k < n; ++k) dt.push_back(t[k] - t[k - 1]);
  const double step = median_of(std::move(dt));
  if (!(step > 0.0)) return std::nullopt;
  LagSpread spread(t, h, down, step, n), screen(t, h, down, step, kLagScreenReadings);
  // (no screening where the screening readings would be half of all or more)
  const bool screening = 2 * screen.size() <= spread.size();
  LagEstimate best;
  best.angle_std_at_zero_deg = spread.at(0.0, &best.readings);
  if (!std::isfinite(best.angle_std_at_zero_deg)) return std::nullopt;
  best.angle_std_deg = best.angle_std_at_zero_deg;
  // The grid: multiples of an eighth of the sampling interval (at least 0.1 ms) within +-max_lag_s.
  const int per_step = step / 8.0 >= 1e-4 ? 8 : std::max(1, int(step / 1e-4));
  const double grid = step / per_step;
  const int last = int(std::floor(max_lag_s / grid + 1e-9));
  // A lag's spread over every reading, unless its spread over the screening readings exceeds the least
  // screened spread by more than kLagScreenMargin (then it cannot be the least: infinity).
  std::map<int, double> seen = {{0, best.angle_std_deg}};
  double least_screened = screening ? screen.at(0.0) : NAN;
  auto spread_at = [&](int m) {
    if (std::abs(m) > last) return double(INFINITY);
    if (const auto it = seen.find(m); it != seen.end()) return it->second;
    const double sc = screening ? screen.at(m * grid) : NAN;
    double s = INFINITY;
    if (!(sc > kLagScreenMargin * least_screened)) s = spread.at(m * grid);
    if (std::isfinite(sc)) least_screened = std::min(least_screened, sc);
    if (!std::isfinite(s)) s = INFINITY;
    if (s < best.angle_std_deg) best.angle_std_deg = s, best.lag_s = m * grid;
    return seen[m] = s;
  };
  // Coarse to fine: whole sampling intervals (no interpolation), then the half intervals either side of the
  // least, then the eighths around the lesser of those.
  int centre = 0;
  for (int m = per_step; m <= last; m += per_step)
    for (const int signed_m : {m, -m})
      if (spread_at(signed_m) < spread_at(centre)) centre = signed_m;
  if (const int half = per_step / 2; half > 0) {
    const int side = spread_at(centre - half) < spread_at(centre + half) ? centre - half : centre + half;
    for (int m = 1; m < half; ++m) spread_at(side - m), spread_at(side + m);
  }
  return best;
}

double chi2_quantile(int dof, double p) {
  const double k = double(std::max(1, dof)), z = normal_quantile(p);
  const double c = 1.0 - 2.0 / (9.0 * k) + z * std::sqrt(2.0 / (9.0 * k));
  return k * c * c * c;
}

}  // namespace compasscal::handheld_detail
