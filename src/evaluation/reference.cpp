#include "compasscal/evaluation/reference.hpp"

#include "compasscal/core/forward_model.hpp"
#include "compasscal/core/heading.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

namespace compasscal {

const char* to_string(ReferenceTilt tilt) {
  return tilt == ReferenceTilt::kReference ? "reference" : "accelerometer";
}

std::optional<ReferenceTilt> reference_tilt_from_string(const std::string& name) {
  if (name == "reference") return ReferenceTilt::kReference;
  if (name == "accelerometer" || name == "accel") return ReferenceTilt::kAccelerometer;
  return std::nullopt;
}

namespace {

/// R2: the delta minimising sum wrap(psi_i - psi_ref_i + delta)^2, from the circular mean of
/// psi_ref_i - psi_i, refined by the mean of the wrapped residuals (a few steps: each is exact once no
/// residual changes its wrap).
double estimate_offset_deg(const std::vector<double>& heading_deg, const std::vector<double>& ref_deg) {
  double s = 0.0, c = 0.0;
  for (std::size_t i = 0; i < heading_deg.size(); ++i) {
    const double d = deg2rad(ref_deg[i] - heading_deg[i]);
    s += std::sin(d), c += std::cos(d);
  }
  double delta = rad2deg(std::atan2(s, c));
  for (int it = 0; it < 5; ++it) {
    double mean = 0.0;
    for (std::size_t i = 0; i < heading_deg.size(); ++i)
      mean += wrap_deg_180(heading_deg[i] - ref_deg[i] + delta);
    mean /= double(heading_deg.size());
    delta -= mean;
    if (std::abs(mean) < 1e-12) break;
  }
  return wrap_deg_180(delta);
}

/// The headings of every stage at each point: the positions of the phase evaluated, with a reference, not
/// within 1 deg of pitch +-90.
void collect_points(const Compass& cal, const Session& session, const ReferenceEvaluationOptions& options,
                    ReferenceEvaluation* ev) {
  const bool from_reference = options.tilt == ReferenceTilt::kReference;
  for (const PositionGroup& g : group_by_position(session)) {
    if (!options.phase.empty() && g.phase != options.phase) {
      ++ev->skipped_other_phase;
      continue;
    }
    if (!g.has_reference()) {
      ++ev->skipped_no_reference;
      continue;
    }
    // Only the readings with a reference: their mean outputs against their mean reference.
    PositionGroup used = g;
    used.readings.clear();
    for (const Reading* r : g.readings)
      if (r->has_reference) used.readings.push_back(r);
    const Mat3 R = used.mean_reference();
    const Euler e = euler_from_R_l_b(R);
    if (std::abs(rad2deg(e.pitch_rad)) > 89.0) {
      ++ev->skipped_near_vertical;
      continue;
    }
    ReferencePoint p;
    p.position = g.position;
    p.phase = g.phase;
    p.line = used.readings.front()->line;
    p.t_s = used.readings.front()->t_s;
    p.readings = int(used.readings.size());
    p.ref_heading_deg = wrap_deg_360(rad2deg(e.yaw_rad));
    p.ref_pitch_deg = rad2deg(e.pitch_rad);
    p.ref_roll_deg = rad2deg(e.roll_rad);
    p.tilt_deg = rad2deg(std::acos(std::clamp(R(2, 2), -1.0, 1.0)));
    const Vec3 mag = used.mean_mag();
    Tilt tilt;
    if (from_reference) {
      tilt.pitch_rad = e.pitch_rad;
      tilt.roll_rad = e.roll_rad;
    } else {
      tilt = tilt_from_specific_force(cal.acc.correct(used.mean_acc()));
      p.pitch_error_deg = rad2deg(tilt.pitch_rad) - p.ref_pitch_deg;
      p.roll_error_deg = wrap_deg_180(rad2deg(tilt.roll_rad) - p.ref_roll_deg);
    }
    p.pitch_deg = rad2deg(tilt.pitch_rad);
    p.roll_deg = rad2deg(tilt.roll_rad);
    for (MagStage s : kAllMagStages)
      p.heading_deg[std::size_t(s)] =
          wrap_deg_360(rad2deg(magnetic_heading_rad(cal.mag.correct(mag, s), tilt)));
    ev->points.push_back(p);
  }
}

/// R1, R2: the offset per stage, then the errors.
void set_offsets_and_errors(const ReferenceEvaluationOptions& options, ReferenceEvaluation* ev) {
  std::vector<double> ref(ev->points.size()), psi(ev->points.size());
  for (std::size_t i = 0; i < ev->points.size(); ++i) ref[i] = ev->points[i].ref_heading_deg;
  for (MagStage s : kAllMagStages) {
    const auto k = std::size_t(s);
    for (std::size_t i = 0; i < ev->points.size(); ++i) psi[i] = ev->points[i].heading_deg[k];
    ev->stage_offset_deg[k] =
        options.declination_deg ? *options.declination_deg : estimate_offset_deg(psi, ref);
    for (ReferencePoint& p : ev->points)
      p.heading_error_deg[k] = wrap_deg_180(p.heading_deg[k] - p.ref_heading_deg + ev->stage_offset_deg[k]);
  }
}

/// The figures: overall, by band of tilt, the accelerometer's tilt.
void summarise(bool from_reference, ReferenceEvaluation* ev) {
  constexpr std::size_t kBands = std::size(kTiltBandEdgesDeg) - 1;
  std::array<TiltBand, kBands> bands;
  for (std::size_t b = 0; b < kBands; ++b)
    bands[b].tilt_min_deg = kTiltBandEdgesDeg[b], bands[b].tilt_max_deg = kTiltBandEdgesDeg[b + 1];
  for (ReferencePoint& p : ev->points) {
    std::size_t b = 0;
    while (b + 1 < kBands && p.tilt_deg >= kTiltBandEdgesDeg[b + 1]) ++b;
    p.attitude = b;
    ++bands[b].n;
    for (std::size_t k = 0; k < std::size_t(kStageCount); ++k) {
      bands[b].heading[k].add(p.heading_error_deg[k]);
      ev->heading[k].add(p.heading_error_deg[k]);
    }
    if (!from_reference) ev->pitch.add(p.pitch_error_deg), ev->roll.add(p.roll_error_deg);
    ev->errors_deg.push_back(p.heading_error_deg[std::size_t(MagStage::kAll)]);
  }
  // Keep the bands with points; the points' indices follow.
  std::array<std::size_t, kBands> index{};
  for (std::size_t b = 0; b < kBands; ++b) {
    index[b] = ev->attitudes.size();
    if (bands[b].n == 0) continue;
    for (auto& h : bands[b].heading) h.finish();
    ev->attitudes.push_back(bands[b]);
  }
  for (ReferencePoint& p : ev->points) p.attitude = index[p.attitude];
  for (auto& h : ev->heading) h.finish();
  ev->pitch.finish();
  ev->roll.finish();

  const ErrorStats& all = ev->heading[std::size_t(MagStage::kAll)];
  ev->rms_deg = all.rms;
  ev->max_deg = all.max;
  ev->n = all.n;
  ev->offset_deg = ev->stage_offset_deg[std::size_t(MagStage::kAll)];
  ev->offset_std_deg = ev->offset_estimated ? all.rms / std::sqrt(double(all.n)) : 0.0;
}

/// The deviation card over the points near level, against the reference's magnetic heading (R1).
void fit_deviation_cards(const ReferenceEvaluationOptions& options, ReferenceEvaluation* ev) {
  std::vector<double> level_ref;
  std::array<std::vector<double>, kStageCount> level_err;
  for (const ReferencePoint& p : ev->points) {
    if (p.tilt_deg > options.level_tilt_deg) continue;
    level_ref.push_back(wrap_deg_360(p.ref_heading_deg - ev->offset_deg));
    for (std::size_t k = 0; k < std::size_t(kStageCount); ++k) level_err[k].push_back(p.heading_error_deg[k]);
  }
  std::array<DeviationCard, kStageCount> cards;
  bool cards_ok = !level_ref.empty();
  for (std::size_t k = 0; k < std::size_t(kStageCount) && cards_ok; ++k) {
    const auto c = fit_deviation_card(level_ref, level_err[k]);
    cards_ok = c.has_value();
    if (cards_ok) cards[k] = *c;
  }
  if (cards_ok) ev->deviation = cards;
}

}  // namespace

ReferenceEvaluation evaluate_against_reference(const CalibrationResult& cal, const Session& session,
                                               const ReferenceEvaluationOptions& options) {
  if (!cal.ok()) {
    ReferenceEvaluation ev;
    ev.message = "the calibration failed: " + cal.message;
    return ev;
  }
  return evaluate_against_reference(cal.compass, session, options);
}

ReferenceEvaluation evaluate_against_reference(const Compass& cal, const Session& session,
                                               const ReferenceEvaluationOptions& options) {
  ReferenceEvaluation ev;
  ev.tilt = options.tilt;
  ev.offset_estimated = !options.declination_deg.has_value();
  ev.level_tilt_deg = options.level_tilt_deg;
  if (!session.has_reference()) {
    ev.message =
        "the session has no reference attitudes (ref_heading_deg, ref_pitch_deg, ref_roll_deg or "
        "ref_qw, ref_qx, ref_qy, ref_qz)";
    return ev;
  }
  if (options.tilt == ReferenceTilt::kAccelerometer && !session.has_acc) {
    ev.message =
        "the session has no accelerometer columns to compensate the tilt with: take the tilt from "
        "the reference";
    return ev;
  }
  const bool from_reference = options.tilt == ReferenceTilt::kReference;

  collect_points(cal, session, options, &ev);
  if (ev.points.empty()) {
    ev.message = fmt::format(
        "no point to evaluate: {} positions without a reference, {} of another phase than '{}', {} within 1 "
        "deg of pitch +-90",
        ev.skipped_no_reference, ev.skipped_other_phase, options.phase, ev.skipped_near_vertical);
    return ev;
  }

  set_offsets_and_errors(options, &ev);
  summarise(from_reference, &ev);
  fit_deviation_cards(options, &ev);

  ev.ok = true;
  ev.message =
      fmt::format("{} points, heading error rms {:.3f} deg, max {:.3f} deg, offset {:+.3f} deg ({})", ev.n,
                  ev.rms_deg, ev.max_deg, ev.offset_deg, ev.offset_estimated ? "estimated" : "given");
  return ev;
}

}  // namespace compasscal
