#include "compasscal/evaluation/evaluation.hpp"

#include "compasscal/core/heading.hpp"
#include "compasscal/core/phases.hpp"

#include <Eigen/Dense>
#include <Eigen/SVD>

#include <cmath>
#include <map>
#include <set>

namespace compasscal {

void ErrorStats::add(double e) {
  max = std::max(max, std::abs(e));
  sum_sq_ += e * e;
  ++n;
}

void ErrorStats::finish() {
  rms = n > 0 ? std::sqrt(sum_sq_ / n) : 0.0;
}

std::optional<DeviationCard> fit_deviation_card(const std::vector<double>& heading_ref_deg,
                                                const std::vector<double>& error_deg) {
  const Eigen::Index n = Eigen::Index(heading_ref_deg.size());
  if (n == 0) return std::nullopt;
  Eigen::MatrixXd X(n, 5);
  Eigen::VectorXd y(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const double p = deg2rad(heading_ref_deg[std::size_t(i)]);
    X.row(i) << 1.0, std::sin(p), std::cos(p), std::sin(2 * p), std::cos(2 * p);
    y[i] = error_deg[std::size_t(i)];
  }
  // The most terms whose column-scaled design is well conditioned: 5, else the one-cycle terms, else A.
  for (const int m : {5, 3, 1}) {
    if (m > n) continue;
    Eigen::MatrixXd Xs = X.leftCols(m);
    for (Eigen::Index c = 0; c < m; ++c) Xs.col(c) /= std::max(Xs.col(c).norm(), 1e-300);
    const Eigen::JacobiSVD<Eigen::MatrixXd> svd(Xs);
    const auto& sv = svd.singularValues();
    if (sv[m - 1] < kDeviationCardMinConditioning * sv[0]) continue;
    const Eigen::VectorXd c = X.leftCols(m).colPivHouseholderQr().solve(y);
    DeviationCard d;
    double* coef[5] = {&d.A, &d.B, &d.C, &d.D, &d.E};
    for (int k = 0; k < m; ++k) *coef[k] = c[k];
    d.residual_rms_deg = std::sqrt((X.leftCols(m) * c - y).squaredNorm() / double(n));
    d.n = int(n);
    d.terms = m;
    return d;
  }
  return std::nullopt;
}

std::size_t attitude_group(Evaluation& ev, double pitch_deg, double roll_deg) {
  const long long key_p = std::llround(pitch_deg * 10.0);
  long long key_r = std::llround(wrap_deg_180(roll_deg) * 10.0);
  if (key_r == 1800) key_r = -1800;  // roll +-180 deg is one attitude
  for (std::size_t k = 0; k < ev.attitudes.size(); ++k)
    if (std::llround(ev.attitudes[k].pitch_deg * 10.0) == key_p &&
        std::llround(ev.attitudes[k].roll_deg * 10.0) == key_r)
      return k;
  AttitudeGroup a;
  a.pitch_deg = double(key_p) / 10.0 + 0.0;
  a.roll_deg = double(key_r) / 10.0 + 0.0;
  ev.attitudes.push_back(a);
  return ev.attitudes.size() - 1;
}

namespace {

/// The heading of every stage at a position's mean outputs, its error against the reference, and the pitch
/// and roll of the whole calibration with their errors.
void solve_headings(const Compass& cal, const Vec3& mag, const Vec3& acc, EvaluatedPosition* e) {
  for (MagStage s : kAllMagStages) {
    const HeadingSolution h = solve_heading(cal, mag, acc, s);
    e->heading_deg[int(s)] = h.heading_deg;
    e->heading_error_deg[int(s)] = wrap_deg_180(h.heading_deg - e->heading_ref_deg);
    if (s == MagStage::kAll) {
      e->pitch_deg = h.pitch_deg;
      e->roll_deg = h.roll_deg;
      e->pitch_error_deg = h.pitch_deg - e->pitch_ref_deg;
      e->roll_error_deg = wrap_deg_180(h.roll_deg - e->roll_ref_deg);
    }
  }
}

/// The deviation card on the level positions.
void fit_level_deviation(Evaluation* ev) {
  std::array<std::vector<double>, kStageCount> err;
  std::vector<double> ref;
  for (const auto& e : ev->positions) {
    if (!ev->attitudes[e.attitude].is_level()) continue;
    ref.push_back(e.heading_ref_deg);
    for (int s = 0; s < kStageCount; ++s) err[s].push_back(e.heading_error_deg[s]);
  }
  std::array<DeviationCard, kStageCount> cards;
  bool ok = true;
  for (int s = 0; s < kStageCount && ok; ++s) {
    const auto c = fit_deviation_card(ref, err[s]);
    ok = c.has_value();
    if (ok) cards[s] = *c;
  }
  if (ok) ev->deviation = cards;
}

}  // namespace

Evaluation evaluate(const Compass& cal, const Session& session, const EvaluationOptions& options) {
  Evaluation ev;
  ev.against_truth = options.truth != nullptr;
  const std::vector<PositionGroup> groups = group_by_position(session);
  bool has_eval = false;
  for (const auto& g : groups) has_eval |= g.phase == kPhaseEval && is_first_mounting(g.mounting);
  ev.used_eval_phase = has_eval && options.eval_phase_only;
  if (ev.against_truth) {
    ev.noise_floor.emplace();
    ev.calibration_error.emplace();
    ev.calibration_pitch_error.emplace();
    ev.calibration_roll_error.emplace();
  }

  for (const auto& g : groups) {
    if (ev.used_eval_phase && g.phase != kPhaseEval) continue;
    // The calibration is judged on the case as first fixed: the references below are mounting 0's chain.
    if (!is_first_mounting(g.mounting)) {
      ++ev.skipped_other_mountings;
      continue;
    }
    EvaluatedPosition e;
    e.position = g.position;
    e.phase = g.phase;
    e.readings = int(g.readings.size());
    e.enc_deg = g.enc_deg;
    // The attitude group: pitch and roll of the perfect chain, to 0.1 deg (-0 folded into 0).
    const Euler nominal = euler_from_R_l_b(nominal_R_l_b(g.enc_deg));
    const long long key_p = std::llround(rad2deg(nominal.pitch_rad) * 10.0);
    long long key_r = std::llround(wrap_deg_180(rad2deg(nominal.roll_rad)) * 10.0);
    if (key_r == 1800) key_r = -1800;  // roll +-180 deg is one attitude
    e.nominal_pitch_deg = double(key_p) / 10.0 + 0.0;
    e.nominal_roll_deg = double(key_r) / 10.0 + 0.0;
    // The reference attitude: the truth's chain and field, or the calibration's platform model and D.
    const Compass& ref = options.truth ? *options.truth : cal;
    const Euler t = euler_from_R_l_b(ref.platform.R_l_b(g.enc_deg));
    if (std::abs(rad2deg(t.pitch_rad)) > 89.0) {
      ++ev.skipped_near_vertical;
      continue;
    }
    e.heading_ref_deg = wrap_deg_360(rad2deg(t.yaw_rad) - ref.field.declination_deg);
    e.pitch_ref_deg = rad2deg(t.pitch_rad);
    e.roll_ref_deg = rad2deg(t.roll_rad);
    const Vec3 mag = g.mean_mag(), acc = g.mean_acc();
    solve_headings(cal, mag, acc, &e);
    if (options.truth) {
      const HeadingSolution t = solve_heading(*options.truth, mag, acc, MagStage::kAll);
      e.true_cal_heading_error_deg = wrap_deg_180(t.heading_deg - e.heading_ref_deg);
      e.calibration_heading_error_deg = wrap_deg_180(e.heading_deg[int(MagStage::kAll)] - t.heading_deg);
      e.calibration_pitch_error_deg = e.pitch_deg - t.pitch_deg;
      e.calibration_roll_error_deg = wrap_deg_180(e.roll_deg - t.roll_deg);
      ev.calibration_pitch_error->add(e.calibration_pitch_error_deg);
      ev.calibration_roll_error->add(e.calibration_roll_error_deg);
      ev.noise_floor->add(e.true_cal_heading_error_deg);
      ev.calibration_error->add(e.calibration_heading_error_deg);
    }
    e.attitude = attitude_group(ev, e.nominal_pitch_deg, e.nominal_roll_deg);
    AttitudeGroup& a = ev.attitudes[e.attitude];
    ++a.n;
    for (int s = 0; s < kStageCount; ++s)
      a.heading[s].add(e.heading_error_deg[s]), ev.heading[s].add(e.heading_error_deg[s]);
    a.pitch.add(e.pitch_error_deg);
    a.roll.add(e.roll_error_deg);
    ev.pitch.add(e.pitch_error_deg);
    ev.roll.add(e.roll_error_deg);
    ev.positions.push_back(e);
  }
  for (auto& a : ev.attitudes) {
    for (auto& h : a.heading) h.finish();
    a.pitch.finish();
    a.roll.finish();
  }
  for (auto& h : ev.heading) h.finish();
  ev.pitch.finish();
  ev.roll.finish();
  for (auto* st :
       {&ev.noise_floor, &ev.calibration_error, &ev.calibration_pitch_error, &ev.calibration_roll_error})
    if (st->has_value()) (*st)->finish();

  fit_level_deviation(&ev);
  return ev;
}

}  // namespace compasscal
