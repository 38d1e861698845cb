#include "compasscal/io/evaluation_json.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>

namespace compasscal::io {

using json = nlohmann::ordered_json;

namespace {

json stats(const ErrorStats& s) {
  return {{"max", s.max}, {"rms", s.rms}};
}

json stage_stats(const std::array<ErrorStats, kStageCount>& a) {
  json j = json::object();
  for (MagStage s : kAllMagStages) j[to_string(s)] = stats(a[int(s)]);
  return j;
}

/// Only the terms the headings determined (DeviationCard::terms): the others were not estimated.
json deviation_card_json(const DeviationCard& c) {
  json j = json::object();
  const std::pair<const char*, double> coef[5] = {{"A", c.A}, {"B", c.B}, {"C", c.C}, {"D", c.D}, {"E", c.E}};
  for (int k = 0; k < c.terms; ++k) j[coef[k].first] = coef[k].second;
  j["terms"] = c.terms;
  j["residual_rms_deg"] = c.residual_rms_deg;
  j["n"] = c.n;
  return j;
}

std::string deviation_card_row(const std::string& label, const DeviationCard& c) {
  std::string s = fmt::format("  {:<10}", label);
  const double coef[5] = {c.A, c.B, c.C, c.D, c.E};
  for (int k = 0; k < 5; ++k)
    s += k < c.terms ? fmt::format(" {:8.3f}", coef[k]) : fmt::format(" {:>8}", "-");
  return s + fmt::format("   {:8.3f}\n", c.residual_rms_deg);
}

std::string deviation_card_note(const DeviationCard& c) {
  if (c.terms == 5) return "";
  return fmt::format("  (the headings determine only {}: the other terms are not fitted)\n",
                     c.terms == 3 ? "A, B and C" : "A");
}

std::string attitude_label(double pitch, double roll) {
  return fmt::format("{:+5.0f} {:+5.0f}", pitch, roll);
}

}  // namespace

std::string evaluation_to_json(const Evaluation& ev, const ErrorBudget* budget) {
  json doc;
  doc["stages"] = json::array();
  for (MagStage s : kAllMagStages) doc["stages"].push_back(to_string(s));
  doc["reference"] = ev.against_truth ? "truth" : "platform";
  doc["positions"] = ev.used_eval_phase ? "eval" : "all";
  doc["skipped_near_vertical"] = ev.skipped_near_vertical;
  if (ev.skipped_other_mountings > 0) doc["skipped_other_mountings"] = ev.skipped_other_mountings;
  json att = json::array();
  for (const AttitudeGroup& a : ev.attitudes)
    att.push_back({{"pitch_deg", a.pitch_deg},
                   {"roll_deg", a.roll_deg},
                   {"n", a.n},
                   {"heading_error_deg", stage_stats(a.heading)},
                   {"pitch_error_deg", stats(a.pitch)},
                   {"roll_error_deg", stats(a.roll)}});
  doc["attitudes"] = att;
  json& o = doc["overall"];
  o["n"] = ev.positions.size();
  o["heading_error_deg"] = stage_stats(ev.heading);
  o["pitch_error_deg"] = stats(ev.pitch);
  o["roll_error_deg"] = stats(ev.roll);
  if (ev.noise_floor) o["noise_floor_deg"] = stats(*ev.noise_floor);
  if (ev.calibration_error) o["calibration_error_deg"] = stats(*ev.calibration_error);
  if (ev.calibration_pitch_error) o["calibration_pitch_error_deg"] = stats(*ev.calibration_pitch_error);
  if (ev.calibration_roll_error) o["calibration_roll_error_deg"] = stats(*ev.calibration_roll_error);
  if (ev.deviation) {
    json d = json::object();
    for (MagStage s : kAllMagStages) {
      d[to_string(s)] = deviation_card_json((*ev.deviation)[int(s)]);
    }
    doc["deviation_card"] = d;
  }
  if (budget) {
    json rows = json::array();
    for (const BudgetRow& r : budget->rows) {
      json groups = json::object();
      for (int g = 0; g < kBudgetGroupCount; ++g) groups[to_string(BudgetGroup(g))] = r.group_rms_deg[g];
      rows.push_back({{"pitch_deg", r.pitch_deg},
                      {"roll_deg", r.roll_deg},
                      {"n", r.n},
                      {"predicted", {{"rms", r.predicted_rms_deg}, {"max", r.predicted_max_deg}}},
                      {"measured", {{"rms", r.measured_rms_deg}, {"max", r.measured_max_deg}}},
                      {"group_rms_deg", groups},
                      {"dominant", to_string(r.dominant)}});
    }
    doc["error_budget"] = {{"attitudes", rows},
                           {"predicted_rms_deg", budget->predicted_rms_deg},
                           {"measured_rms_deg", budget->measured_rms_deg},
                           {"dominant", to_string(budget->dominant)},
                           {"platform_std_deg", budget->platform_std_deg}};
    if (budget->platform_in_covariance) {
      doc["error_budget"]["platform_estimated"] = budget->platform_estimated;
      doc["error_budget"]["platform_held"] = budget->platform_held;
    }
  }
  return doc.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
}

std::string evaluation_table(const Evaluation& ev, const ErrorBudget* budget) {
  std::string s;
  s += fmt::format(
      "Heading error by stage of magnetometer correction, max / rms in deg over the headings of each "
      "attitude\n(reference: {}; positions: {}; readings averaged per position)\n\n",
      ev.against_truth ? "the simulated truth" : "the platform's attitude, enc_z - D for |enc_y| <= 90",
      ev.used_eval_phase ? "the eval phase" : "all");
  s += " pitch  roll    n        raw            bias         bias_scale         all\n";
  auto row = [&](const std::string& label, int n, const std::array<ErrorStats, kStageCount>& h) {
    s += fmt::format("{:>11} {:>4}", label, n);
    for (const auto& e : h) s += fmt::format("   {:6.3f} / {:5.3f}", e.max, e.rms);
    s += "\n";
  };
  for (const AttitudeGroup& a : ev.attitudes) row(attitude_label(a.pitch_deg, a.roll_deg), a.n, a.heading);
  row("all", int(ev.positions.size()), ev.heading);
  if (ev.skipped_near_vertical > 0)
    s += fmt::format("({} positions within 1 deg of pitch +-90 left out: heading is undefined there)\n",
                     ev.skipped_near_vertical);
  if (ev.skipped_other_mountings > 0)
    s += fmt::format("({} positions in mountings other than 0 left out: the case is judged as first fixed)\n",
                     ev.skipped_other_mountings);
  s += fmt::format("\npitch error: max {:.3f} / rms {:.3f} deg; roll error: max {:.3f} / rms {:.3f} deg\n",
                   ev.pitch.max, ev.pitch.rms, ev.roll.max, ev.roll.rms);
  if (ev.noise_floor)
    s += fmt::format(
        "noise floor (the true calibration on the same readings): max {:.3f} / rms {:.3f} deg\n"
        "calibration's own heading error (estimated vs true calibration): max {:.3f} / rms {:.3f} deg\n",
        ev.noise_floor->max, ev.noise_floor->rms, ev.calibration_error->max, ev.calibration_error->rms);
  if (ev.deviation) {
    s += "\nDeviation card at level, d_psi = A + B sin psi + C cos psi + D sin 2psi + E cos 2psi (deg):\n";
    s += "  stage           A        B        C        D        E   resid rms\n";
    for (MagStage st : kAllMagStages) s += deviation_card_row(to_string(st), (*ev.deviation)[int(st)]);
    s += deviation_card_note((*ev.deviation)[int(MagStage::kAll)]);
  }
  if (budget) {
    if (!budget->platform_in_covariance)
      s += fmt::format(
          "\nError budget (stage all): predicted from the calibration's standard errors, the noise and a "
          "platform attitude\nuncertainty of {:.3f} deg (--platform-std), beside the measured\n",
          budget->platform_std_deg);
    else if (budget->platform_held.empty())
      s += "\nError budget (stage all): predicted from the calibration's standard errors (the platform's "
           "errors\nestimated, with their covariance) and the noise, beside the measured\n";
    else
      s += fmt::format(
          "\nError budget (stage all): predicted from the calibration's standard errors (with those of the "
          "platform\nerrors it estimated), the noise and an uncertainty of {:.3f} deg (--platform-std) of "
          "each\nplatform error it held ({}), beside the measured\n",
          budget->platform_std_deg, fmt::join(budget->platform_held, ", "));
    s += " pitch  roll   predicted rms/max    measured rms/max   dominant\n";
    for (const BudgetRow& r : budget->rows)
      s += fmt::format("{:>11}   {:6.3f} / {:6.3f}     {:6.3f} / {:6.3f}   {}\n",
                       attitude_label(r.pitch_deg, r.roll_deg), r.predicted_rms_deg, r.predicted_max_deg,
                       r.measured_rms_deg, r.measured_max_deg, to_string(r.dominant));
    s += fmt::format(
        "        all   {:6.3f} rms            {:6.3f} rms        {} (ratio predicted/measured {:.2f})\n",
        budget->predicted_rms_deg, budget->measured_rms_deg, to_string(budget->dominant),
        budget->measured_rms_deg > 0 ? budget->predicted_rms_deg / budget->measured_rms_deg : 0.0);
  }
  return s;
}

std::string reference_evaluation_to_json(const ReferenceEvaluation& ev) {
  json doc;
  doc["reference"] = "attitudes";
  doc["stages"] = json::array();
  for (MagStage s : kAllMagStages) doc["stages"].push_back(to_string(s));
  doc["tilt"] = to_string(ev.tilt);
  json off = {{"estimated", ev.offset_estimated}, {"deg", ev.offset_deg}};
  if (ev.offset_estimated) off["std_deg"] = ev.offset_std_deg;
  json per = json::object();
  for (MagStage s : kAllMagStages) per[to_string(s)] = ev.stage_offset_deg[int(s)];
  off["per_stage_deg"] = per;
  doc["offset"] = off;
  doc["skipped"] = {{"no_reference", ev.skipped_no_reference},
                    {"other_phase", ev.skipped_other_phase},
                    {"near_vertical", ev.skipped_near_vertical}};
  json att = json::array();
  for (const TiltBand& a : ev.attitudes)
    att.push_back({{"tilt_min_deg", a.tilt_min_deg},
                   {"tilt_max_deg", std::min(a.tilt_max_deg, 180.0)},
                   {"n", a.n},
                   {"heading_error_deg", stage_stats(a.heading)}});
  doc["attitudes"] = att;
  json& o = doc["overall"];
  o["n"] = ev.n;
  o["heading_error_deg"] = stage_stats(ev.heading);
  if (ev.tilt == ReferenceTilt::kAccelerometer) {
    o["pitch_error_deg"] = stats(ev.pitch);
    o["roll_error_deg"] = stats(ev.roll);
  }
  if (ev.deviation) {
    json d = json::object();
    for (MagStage s : kAllMagStages) d[to_string(s)] = deviation_card_json((*ev.deviation)[int(s)]);
    doc["deviation_card"] = d;
  }
  json pts = json::array();
  for (const ReferencePoint& p : ev.points) {
    json e = json::object();
    for (MagStage s : kAllMagStages) e[to_string(s)] = p.heading_error_deg[int(s)];
    json j = {{"line", p.line},
              {"ref_heading_deg", p.ref_heading_deg},
              {"ref_pitch_deg", p.ref_pitch_deg},
              {"ref_roll_deg", p.ref_roll_deg},
              {"heading_deg", p.heading_deg[int(MagStage::kAll)]},
              {"heading_error_deg", e}};
    if (std::isfinite(p.t_s)) j["t_s"] = p.t_s;
    pts.push_back(j);
  }
  doc["points"] = pts;
  return doc.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
}

std::string reference_evaluation_table(const ReferenceEvaluation& ev) {
  std::string s;
  s += fmt::format(
      "Heading error by stage of magnetometer correction against the reference attitudes, max / rms in deg\n"
      "(tilt from {}; {} points)\n",
      ev.tilt == ReferenceTilt::kReference ? "the reference's pitch and roll"
                                           : "the calibrated accelerometer",
      ev.n);
  if (ev.offset_estimated)
    s += fmt::format(
        "offset from the reference's north to magnetic north (estimated per stage, clockwise): raw {:+.3f}, "
        "bias {:+.3f}, bias_scale {:+.3f}, all {:+.3f} +- {:.3f} deg\n\n",
        ev.stage_offset_deg[0], ev.stage_offset_deg[1], ev.stage_offset_deg[2], ev.stage_offset_deg[3],
        ev.offset_std_deg);
  else
    s += fmt::format("offset from the reference's north to magnetic north: {:+.3f} deg (given)\n\n",
                     ev.offset_deg);
  s += "  tilt (deg)    n        raw            bias         bias_scale         all\n";
  auto row = [&](const std::string& label, int n, const std::array<ErrorStats, kStageCount>& h) {
    s += fmt::format("{:>12} {:>4}", label, n);
    for (const auto& e : h) s += fmt::format("   {:6.3f} / {:5.3f}", e.max, e.rms);
    s += "\n";
  };
  for (const TiltBand& a : ev.attitudes)
    row(fmt::format("{:.0f}-{:.0f}", a.tilt_min_deg, std::min(a.tilt_max_deg, 180.0)), a.n, a.heading);
  row("all", ev.n, ev.heading);
  if (ev.skipped_near_vertical > 0)
    s += fmt::format("({} points within 1 deg of pitch +-90 left out: heading is undefined there)\n",
                     ev.skipped_near_vertical);
  if (ev.skipped_no_reference > 0)
    s += fmt::format("({} positions without a reference attitude left out)\n", ev.skipped_no_reference);
  if (ev.skipped_other_phase > 0)
    s += fmt::format("({} positions of other phases left out)\n", ev.skipped_other_phase);
  if (ev.tilt == ReferenceTilt::kAccelerometer)
    s += fmt::format(
        "\naccelerometer against the reference: pitch error max {:.3f} / rms {:.3f} deg; roll error max "
        "{:.3f} / rms {:.3f} deg\n",
        ev.pitch.max, ev.pitch.rms, ev.roll.max, ev.roll.rms);
  if (ev.deviation) {
    s += fmt::format(
        "\nDeviation card near level (tilt <= {:g} deg), d_psi = A + B sin psi + C cos psi + D sin 2psi + E "
        "cos 2psi (deg),\npsi the reference's magnetic heading:\n",
        ev.level_tilt_deg);
    s += "  stage           A        B        C        D        E   resid rms\n";
    for (MagStage st : kAllMagStages) s += deviation_card_row(to_string(st), (*ev.deviation)[int(st)]);
    s += deviation_card_note((*ev.deviation)[int(MagStage::kAll)]);
  }
  return s;
}

}  // namespace compasscal::io
