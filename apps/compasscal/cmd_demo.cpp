// compasscal demo: the main job. The paper's compass on the simulated platform: plan -> simulate -> calibrate
// (error separation) -> evaluate, printing the separation table (paper Figs. 5 and 6) and writing every
// intermediate file and a report. With --scenario integration: the paper's Fig. 7.

#include "commands.hpp"

#include "compasscal/calibration/error_separation.hpp"
#include "compasscal/calibration/joint.hpp"
#include "compasscal/calibration/methods.hpp"
#include "compasscal/evaluation/calibration_diff.hpp"
#include "compasscal/evaluation/error_budget.hpp"
#include "compasscal/evaluation/evaluation.hpp"
#include "compasscal/io/calibration_json.hpp"
#include "compasscal/io/calibration_record.hpp"
#include "compasscal/io/compass_json.hpp"
#include "compasscal/io/csv.hpp"
#include "compasscal/io/errors.hpp"
#include "compasscal/io/evaluation_json.hpp"
#include "compasscal/io/files.hpp"
#include "compasscal/report/html_report.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <memory>

namespace compasscal::cli {

namespace {

using Files = std::vector<std::pair<std::string, std::string>>;

struct Run {
  Session session;
  CalibrationResult cal;
  Evaluation ev;
  ErrorBudget budget;
};

Run calibrate_and_evaluate(const Compass& truth, const Plan& plan, std::uint64_t seed,
                           double platform_std_deg) {
  Run r;
  r.session = simulate(truth, plan, {5, seed});
  r.cal = ErrorSeparationCalibrator().calibrate(r.session);
  if (!r.cal.ok()) throw CommandFailure("demo: the calibration failed: " + r.cal.message);
  r.ev = evaluate(r.cal.compass, r.session, {&truth, true});
  CalibrationUncertainty u = uncertainty_of(r.cal);
  u.platform_std_deg = platform_std_deg;
  r.budget = predict_error_budget(r.cal.compass, u, r.ev, false);
  return r;
}

/// One row of the side-by-side comparison of methods and protocols.
struct MethodRow {
  std::string method, protocol;
  CalibrationResult cal;
  Evaluation ev;
};

MethodRow run_method(const std::string& method, const std::string& protocol, const Session& s,
                     const Compass& truth) {
  MethodRow m{method, protocol, {}, {}};
  std::string error;
  const std::unique_ptr<Calibrator> calibrator = make_calibrator(method, MethodOptions{}, &error);
  if (!calibrator) throw CommandFailure("demo: " + error);
  m.cal = calibrator->calibrate(s);
  if (!m.cal.ok()) throw CommandFailure("demo: the " + method + " calibration failed: " + m.cal.message);
  m.ev = evaluate(m.cal.compass, s, {&truth, true});
  return m;
}

std::string methods_table(const std::vector<MethodRow>& rows) {
  std::string s =
      "Methods side by side (against the simulated truth, the eval phase; heading error in deg):\n"
      "  method            protocol                        RMS/floor   own error max / rms   level max   "
      "+-60 max\n";
  for (const MethodRow& m : rows) {
    double level = 0.0, sixty = 0.0;
    for (const AttitudeGroup& a : m.ev.attitudes) {
      if (a.is_level()) level = std::max(level, a.heading[int(MagStage::kAll)].max);
      if (std::abs(a.pitch_deg) == 60.0 || std::abs(a.roll_deg) == 60.0)
        sixty = std::max(sixty, a.heading[int(MagStage::kAll)].max);
    }
    s += fmt::format("  {:<17} {:<31} {:9.3f}   {:8.3f} / {:<8.3f}   {:9.3f}   {:8.3f}\n", m.method,
                     m.protocol, m.ev.heading[int(MagStage::kAll)].rms / m.ev.noise_floor->rms,
                     m.ev.calibration_error->max, m.ev.calibration_error->rms, level, sixty);
  }
  s += "  recommended: joint on the default protocol (`compasscal plan`: three mountings, 20 readings per "
       "position)\n";
  return s;
}

double level_max(const Evaluation& ev, MagStage s) {
  for (const auto& a : ev.attitudes)
    if (a.is_level()) return a.heading[int(s)].max;
  return NAN;
}

std::string truth_comparison(const Compass& truth, const CalibrationResult& r) {
  const Compass& c = r.compass;
  const ParameterVector& pv = r.parameters;
  std::string s =
      "Estimated against the simulated truth:\n"
      "  axis   bias error (LSB)   sensitivity error (%)   axis error (deg)\n";
  const char* names[] = {"x_m", "y_m", "z_m"};
  for (int i = 0; i < 3; ++i) {
    const Vec3 a = c.mag.axes.row(i), b = truth.mag.axes.row(i);
    const AxisUncertainty u = axis_uncertainty(pv, c.mag.matrix(), i);
    s +=
        fmt::format("  {}   {:+8.3f} (+- {:.3f})   {:+8.4f} (+- {:.4f})    {:7.4f} (+- {:.4f})\n", names[i],
                    c.mag.bias_lsb[i] - truth.mag.bias_lsb[i], pv.std_dev(kParamMagB + i),
                    100.0 * (c.mag.sensitivity_lsb_per_unit[i] / truth.mag.sensitivity_lsb_per_unit[i] - 1.0),
                    100.0 * u.gain_std / truth.mag.sensitivity_lsb_per_unit[i],
                    rad2deg(std::atan2(a.cross(b).norm(), a.dot(b))), u.direction_std_deg);
  }
  s += fmt::format(
      "  D error {:+.4f} deg (+- {:.4f}), I error {:+.4f} deg (+- {:.4f})  [the platform's own axes are "
      "perpendicular only to ~0.05 deg]\n",
      c.field.declination_deg - truth.field.declination_deg, pv.std_dev(kParamD),
      c.field.inclination_deg - truth.field.inclination_deg, pv.std_dev(kParamI));
  return s;
}

void add_report(Files& files, const std::string& stem, const Compass& truth, const Run& r,
                const io::CalibrationRecord& record, const std::string& cal_name,
                const std::string& session_name) {
  report::ReportInput in;
  in.cal = &r.cal.compass;
  in.record = &record;
  in.cal_source = cal_name;
  in.session_source = session_name;
  in.truth_source = "truth.json";
  in.session = &r.session;
  in.evaluation = &r.ev;
  in.truth = &truth;
  in.budget = &r.budget;
  report::ReportFiles rf = report::make_report(in, stem);
  files.emplace_back(stem + ".html", std::move(rf.html));
  for (auto& c : rf.csv) files.push_back(std::move(c));
}

/// The joint method beside error separation, on the same session and on the default protocol (three
/// mountings): the table of the four, the recommended result, its files and its report (report.html).
void run_joint_beside(const Compass& truth, const Run& run, std::uint64_t seed, double platform_std_deg,
                      Files* files) {
  const PlanOptions mounted_options;
  const Plan mounted_plan = default_plan(mounted_options);
  const Session mounted_session = simulate(truth, mounted_plan, {mounted_options.repeats, seed});
  std::vector<MethodRow> rows;
  rows.push_back({"error-separation", "one mounting, 5 repeats", run.cal, run.ev});
  rows.push_back(run_method("joint", "one mounting, 5 repeats", run.session, truth));
  const std::string mounted_label = fmt::format("default: 3 mountings, {} rep.", mounted_options.repeats);
  rows.push_back(run_method("error-separation", mounted_label, mounted_session, truth));
  rows.push_back(run_method("joint", mounted_label, mounted_session, truth));
  fmt::print("\n{}", methods_table(rows));
  fmt::print(
      "\nThe joint calibration on the default protocol (plan_mountings.csv: {} calibration positions in "
      "mountings 0, z180, x180), the recommended result:\n{}",
      calibration_position_count(mounted_plan), io::calibration_summary(rows.back().cal));
  const io::CalibrationRecord joint_record{rows.back().cal,
                                           {{"session", "session_mountings.csv"},
                                            {"session_compass", "paper"},
                                            {"session_seed", std::to_string(seed)}},
                                           true};
  files->insert(files->end(), {{"plan_mountings.csv", io::plan_to_csv(mounted_plan)},
                               {"session_mountings.csv", io::session_to_csv(mounted_session)},
                               {"calibration_joint.json", io::to_json(joint_record)},
                               {"evaluation_joint.json", io::evaluation_to_json(rows.back().ev, nullptr)}});
  // The budget as `report --cal calibration_joint.json` makes it: the platform errors the file estimated
  // through its covariance, --platform-std on the held ones.
  Run joint{mounted_session, rows.back().cal, rows.back().ev, {}};
  if (auto u = io::uncertainty_of(joint_record)) {
    u->platform_std_deg = platform_std_deg;
    joint.budget = predict_error_budget(joint.cal.compass, *u, joint.ev, false);
  }
  add_report(*files, "report", truth, joint, joint_record, "calibration_joint.json", "session_mountings.csv");
}

/// Paper Fig. 7: the calibrated compass mounted on another device, whose magnetised parts add a hard-iron
/// field (in b, in units of the earth field): the bias changes, nothing else. Calibrated again; the heading
/// errors before and after, the difference of the calibrations, and their files.
void run_integration(const Compass& truth, const Plan& plan, const Run& run, std::uint64_t seed,
                     double platform_std_deg, Files* files) {
  Compass mounted = truth;
  mounted.name = "paper, mounted on a device";
  const Vec3 hard_iron_b(0.035, -0.030, 0.020);
  mounted.mag.bias_lsb +=
      mounted.mag.sensitivity_lsb_per_unit.asDiagonal() * (mounted.mag.axes * hard_iron_b);
  const Run again = calibrate_and_evaluate(mounted, plan, seed + 1000, platform_std_deg);
  const Evaluation old_on_mounted = evaluate(run.cal.compass, again.session, {&mounted, true});
  const CalibrationDiff diff = compare_calibrations(run.cal.compass, again.cal.compass);
  fmt::print("\nRe-calibration after integration (paper Fig. 7), maximum heading error at level:\n");
  fmt::print("  the compass alone, before calibration (raw)      {:7.3f} deg\n",
             level_max(run.ev, MagStage::kRaw));
  fmt::print("  the compass alone, after calibration             {:7.3f} deg\n",
             level_max(run.ev, MagStage::kAll));
  fmt::print("  mounted on the device, the old calibration       {:7.3f} deg\n",
             level_max(old_on_mounted, MagStage::kAll));
  fmt::print("  mounted on the device, calibrated again          {:7.3f} deg\n\n",
             level_max(again.ev, MagStage::kAll));
  fmt::print("{}", diff_table(diff));
  const std::string cal2 = io::calibration_to_json(again.cal, {{"session", "session_integrated.csv"}});
  files->insert(
      files->end(),
      {{"truth_integrated.json", io::compass_to_json(mounted)},
       {"session_integrated.csv", io::session_to_csv(again.session)},
       {"calibration_integrated.json", cal2},
       {"evaluation_integrated.json", io::evaluation_to_json(again.ev, &again.budget)},
       {"evaluation_old_calibration_integrated.json", io::evaluation_to_json(old_on_mounted, nullptr)},
       {"diff.json", diff_to_json(diff)}});
}

}  // namespace

void add_demo(CLI::App& app) {
  struct Opts {
    std::string out = "compasscal-demo";
    std::uint64_t seed = 1;
    std::string scenario = "calibration";
    double platform_std_deg = 0.03;
  };
  auto o = std::make_shared<Opts>();
  CLI::App* sub = app.add_subcommand("demo",
                                     "The main job: the paper's compass on the simulated platform, "
                                     "calibrated by error separation and by the joint method");
  sub->add_option("--out", o->out, "Directory for the files the demo writes")->capture_default_str();
  sub->add_option("--seed", o->seed, "Seed of the simulation")
      ->capture_default_str()
      ->check(kNonNegativeInteger);
  sub->add_option("--scenario", o->scenario,
                  "calibration: plan, simulate, calibrate, evaluate; integration: also the paper's Fig. 7, "
                  "the compass "
                  "mounted on a device that adds a hard-iron field, then calibrated again")
      ->capture_default_str()
      ->check(CLI::IsMember({"calibration", "integration"}));
  sub->add_option("--platform-std", o->platform_std_deg,
                  "Platform attitude 1-sigma for the error budget, deg")
      ->capture_default_str()
      ->check(kFiniteNonNegative);
  sub->callback([o] {
    const auto t0 = std::chrono::steady_clock::now();
    std::error_code ec;
    if (std::filesystem::exists(o->out, ec) && !std::filesystem::is_directory(o->out, ec))
      throw io::InputError(fmt::format("demo: --out {}: exists and is not a directory", o->out));
    const Compass truth = paper_compass();
    // The paper's method on the paper's protocol (one mounting, 5 readings); the default protocol (three
    // mountings, 20 readings: `plan`'s default) below, with the joint method, the recommended result.
    const PlanOptions one_mounting = one_mounting_protocol();
    const Plan plan = default_plan(one_mounting);
    fmt::print(
        "compasscal demo: the paper's compass (Tables 1, 3, 4; D = {} deg, I = {} deg) on a simulated "
        "three-axis platform\n",
        truth.field.declination_deg, truth.field.inclination_deg);
    fmt::print(
        "plan (the one-mounting protocol; `plan --mountings 0 --repeats 5`): {} positions, {} for the "
        "calibration (sweeps about z_p, y_p, x_p; six accelerometer positions) and {} for the evaluation\n",
        plan.positions.size(), calibration_position_count(plan),
        plan.positions.size() - std::size_t(calibration_position_count(plan)));
    fmt::print(
        "simulate: {} readings per position, seed {}; noise {} LSB (magnetometer), {} LSB (accelerometer); "
        "platform axes perpendicular to 0.05 deg\n\n",
        one_mounting.repeats, o->seed, truth.mag.noise_lsb, truth.acc.noise_lsb);
    const Run run = calibrate_and_evaluate(truth, plan, o->seed, o->platform_std_deg);
    const std::map<std::string, std::string> source{
        {"session", "session.csv"}, {"session_compass", "paper"}, {"session_seed", std::to_string(o->seed)}};
    const io::CalibrationRecord record{run.cal, source, true};
    const std::string cal_json = io::to_json(record);
    fmt::print("{}\n{}\n", io::calibration_summary(run.cal), truth_comparison(truth, run.cal));
    fmt::print("{}", io::evaluation_table(run.ev, &run.budget));

    Files files{{"plan.csv", io::plan_to_csv(plan)},
                {"truth.json", io::compass_to_json(truth)},
                {"session.csv", io::session_to_csv(run.session)},
                {"calibration.json", cal_json},
                {"evaluation.json", io::evaluation_to_json(run.ev, &run.budget)}};
    // The paper's method's report beside the recommended one (report.html, the joint method's).
    add_report(files, "report_error_separation", truth, run, record, "calibration.json", "session.csv");
    run_joint_beside(truth, run, o->seed, o->platform_std_deg, &files);
    if (o->scenario == "integration") run_integration(truth, plan, run, o->seed, o->platform_std_deg, &files);
    io::write_files_atomically(o->out, files, io::NewFolder::kCreate);
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    fmt::print(
        "\nwrote {} files into {}/ (report.html of the recommended calibration, report_error_separation.html "
        "of the paper's method, their figure data, plans, truth, sessions, calibrations, evaluations) in "
        "{:.2f} s\n",
        files.size(), o->out, secs);
  });
}

}  // namespace compasscal::cli
