#include "compasscal/io/evaluation_json.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <nlohmann/json.hpp>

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
      const DeviationCard& c = (*ev.deviation)[int(s)];
      d[to_string(s)] = {{"A", c.A}, {"B", c.B}, {"C", c.C},
                         {"D", c.D}, {"E", c.E}, {"residual_rms_deg", c.residual_rms_deg},
                         {"n", c.n}};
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
    for (MagStage st : kAllMagStages) {
      const DeviationCard& c = (*ev.deviation)[int(st)];
      s += fmt::format("  {:<10} {:8.3f} {:8.3f} {:8.3f} {:8.3f} {:8.3f}   {:8.3f}\n", to_string(st), c.A,
                       c.B, c.C, c.D, c.E, c.residual_rms_deg);
    }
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

}  // namespace compasscal::io
