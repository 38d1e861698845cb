// compasscal compare: a Monte Carlo study of the calibration methods on the same simulated sessions
// (evaluation/method_study.hpp, run_study), as a table or JSON (docs/formats.md, "Compare output").

#include "commands.hpp"

#include "compasscal/calibration/methods.hpp"
#include "compasscal/evaluation/method_study.hpp"
#include "compasscal/io/errors.hpp"
#include "compasscal/io/files.hpp"
#include "compasscal/sim/handheld.hpp"
#include "compasscal/sim/plan.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <nlohmann/json.hpp>

#include <memory>
#include <stdexcept>

namespace compasscal::cli {

namespace {

nlohmann::json pooled_json(const PooledError& p) {
  return {{"max", p.max}, {"mean_max", p.mean_max}, {"rms", p.rms}, {"n", p.n}};
}

double ratio(double a, double b) {
  return b > 0 ? a / b : 0.0;
}

std::string study_to_json(const Study& s, const nlohmann::json& setup) {
  nlohmann::json methods = nlohmann::json::array();
  for (const MethodStudy& m : s.methods)
    methods.push_back(
        {{"method", m.method},
         {"session", m.session},
         {"trials_ok", m.trials_ok},
         {"trials_failed", m.trials_failed},
         {"first_failure", m.first_failure},
         {"heading_error_deg",
          {{"level", pooled_json(m.level)},
           {"tilted60", pooled_json(m.tilted60)},
           {"all", pooled_json(m.all)}}},
         {"noise_floor_deg",
          {{"level", pooled_json(m.floor_level)},
           {"tilted60", pooled_json(m.floor_tilted60)},
           {"all", pooled_json(m.floor_all)}}},
         {"rms_over_floor",
          {{"level", ratio(m.level.rms, m.floor_level.rms)},
           {"tilted60", ratio(m.tilted60.rms, m.floor_tilted60.rms)},
           {"all", ratio(m.all.rms, m.floor_all.rms)}}},
         {"parameter_errors",
          {{"mag_bias_field_units", m.mag_bias_error},
           {"mag_matrix_relative", m.mag_matrix_error},
           {"inclination_deg", m.inclination_error_deg},
           {"acc_offset_g", m.acc_offset_error_g},
           {"acc_matrix_relative", m.acc_matrix_error}}},
         {"seconds_per_calibration", {{"mean", m.seconds_mean}, {"median", m.seconds_median}}}});
  nlohmann::json doc = {{"format", "compasscal-compare/1"},
                        {"compass", s.compass},
                        {"trials", s.trials},
                        {"seed", s.seed},
                        {"threads", s.threads},
                        {"eval_positions_per_trial", s.eval_positions},
                        {"setup", setup},
                        {"methods", methods}};
  return doc.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
}

std::string study_table(const Study& s) {
  std::string t = fmt::format(
      "Monte Carlo study of compass '{}': {} trials (seed {}, {} threads), {} eval positions per trial.\n"
      "Heading error (deg) against the truth on the protocol's eval positions, max over all trials / rms of "
      "all;\nfloor: the true calibration on the same eval readings (noise alone); x floor: rms over the "
      "floor's rms.\n\n",
      s.compass, s.trials, s.seed, s.threads, s.eval_positions);
  t += fmt::format("{:<18} {:<8} {:>7}  {:>15} {:>15} {:>15}  {:>7} {:>7}  {:>9} {:>8} {:>7} {:>9}\n",
                   "method", "session", "ok", "level max/rms", "+-60 max/rms", "all max/rms", "x floor",
                   "x floor", "bias", "T rel", "I err", "ms/cal");
  t += fmt::format("{:<18} {:<8} {:>7}  {:>15} {:>15} {:>15}  {:>7} {:>7}  {:>9} {:>8} {:>7} {:>9}\n", "", "",
                   "", "", "", "", "level", "+-60", "unit", "", "deg", "median");
  auto pair = [](const PooledError& p) { return fmt::format("{:.3f}/{:.3f}", p.max, p.rms); };
  for (const MethodStudy& m : s.methods) {
    if (m.trials_ok == 0) {
      t += fmt::format("{:<18} {:<8} {:>3}/{:<3}  refused: {}\n", m.method, m.session, m.trials_ok,
                       m.trials_ok + m.trials_failed, m.first_failure);
      continue;
    }
    t += fmt::format(
        "{:<18} {:<8} {:>3}/{:<3}  {:>15} {:>15} {:>15}  {:>7.2f} {:>7.2f}  {:>9.2e} {:>8.2e} {:>7.3f} "
        "{:>9.3f}\n",
        m.method, m.session, m.trials_ok, m.trials_ok + m.trials_failed, pair(m.level), pair(m.tilted60),
        pair(m.all), ratio(m.level.rms, m.floor_level.rms), ratio(m.tilted60.rms, m.floor_tilted60.rms),
        m.mag_bias_error, m.mag_matrix_error, m.inclination_error_deg, 1e3 * m.seconds_median);
  }
  // The floor is the same eval readings for every method: print it once, from the first method that ran.
  for (const MethodStudy& m : s.methods)
    if (m.trials_ok > 0) {
      t += fmt::format("{:<18} {:<8} {:>7}  {:>15} {:>15} {:>15}\n", "noise floor", "", "",
                       pair(m.floor_level), pair(m.floor_tilted60), pair(m.floor_all));
      break;
    }
  for (const MethodStudy& m : s.methods)
    if (m.trials_failed > 0 && m.trials_ok > 0)
      t += fmt::format("\n{}: {} of {} trials refused; the first: {}\n", m.method, m.trials_failed,
                       m.trials_ok + m.trials_failed, m.first_failure);
  return t;
}

}  // namespace

void add_compare(CLI::App& app) {
  struct Opts {
    std::vector<std::string> methods;
    std::string compass = "paper";
    std::vector<std::string> mountings = PlanOptions{}.mountings;  // the default protocol's
    int trials = 20;
    int threads = 0;
    int repeats = PlanOptions{}.repeats;
    std::uint64_t seed = 1;
    bool json = false;
    HandheldOptions handheld;
    bool no_poses = false;
    bool perturb = false;
  };
  auto o = std::make_shared<Opts>();
  CLI::App* sub = app.add_subcommand(
      "compare",
      "A Monte Carlo study: every method on the same simulated sessions, evaluated against the truth");
  sub->add_option("--methods", o->methods,
                  fmt::format("Comma list of methods (default: every one, {})",
                              fmt::join(calibration_methods(), ", ")))
      ->delimiter(',');
  sub->add_option("--compass", o->compass, "The true compass: a compass file, or paper, high-dip, rough")
      ->capture_default_str();
  sub->add_option("--trials", o->trials, "Simulated trials")
      ->capture_default_str()
      ->check(CLI::Range(1, 100000));
  sub->add_option("--seed", o->seed, "Seed of the study (each trial's seed is derived from it)")
      ->capture_default_str()
      ->check(kNonNegativeInteger);
  sub->add_option("--threads", o->threads, "Worker threads (0: all cores); the figures do not depend on it")
      ->capture_default_str()
      ->check(CLI::Range(0, 1024));
  sub->add_option("--repeats", o->repeats, "Platform protocol: readings per position")
      ->capture_default_str()
      ->check(CLI::Range(1, kMaxRepeats));
  sub->add_option(
         "--mountings", o->mountings,
         "Platform protocol: the case's mountings in its fixture, e.g. 0,z180,x180 (plan --mountings)")
      ->delimiter(',')
      ->capture_default_str();
  add_handheld_options(sub, o->handheld);
  sub->add_flag("--no-poses", o->no_poses, "Hand-held: no static poses (--pose-readings 0)");
  sub->add_flag("--perturb", o->perturb,
                "Each trial on a compass of its own drawn around --compass (biases, scales, axes, the "
                "accelerometer, the field's inclination and declination): compasses no method has seen");
  sub->add_flag("--json", o->json, "Print JSON instead of the table");
  sub->callback([o] {
    StudyOptions so;
    so.trials = o->trials;
    so.seed = o->seed;
    so.threads = o->threads;
    so.repeats = o->repeats;
    so.perturb = o->perturb;
    PlanOptions po;
    po.mountings = o->mountings;
    po.repeats = o->repeats;
    if (std::string e; !po.validate(&e)) throw io::InputError("compare: --mountings: " + e);
    so.plan = default_plan(po);
    HandheldOptions hh = o->handheld;
    if (o->no_poses) hh.pose_readings = 0;
    if (std::string e; !hh.validate(&e)) throw io::InputError("compare: hand-held session: " + e);
    so.handheld_session = [hh](const Compass& truth, std::uint64_t seed) {
      HandheldOptions t = hh;
      t.seed = seed;
      return simulate_handheld(truth, t).session;
    };
    so.methods = o->methods;
    if (so.methods.empty())
      for (const auto& m : calibration_methods())
        if (is_platform_method(m) || so.handheld_session) so.methods.push_back(m);
    if (std::string e; !so.validate(&e)) throw io::InputError("compare: " + e);
    const Compass truth = load_compass(o->compass);
    ProgressBar bar(std::uint64_t(o->trials), true, [](std::uint64_t done, std::uint64_t total) {
      return fmt::format("trial {} of {}", done, total);
    });
    so.progress = [&bar](int done, int) { bar.update(std::uint64_t(done)); };
    Study study = run_study(truth, so);
    bar.finish();
    study.compass =
        o->compass + (o->perturb ? " (perturbed)" : "");  // the name given, as "# compass:" has it
    const nlohmann::json setup = {{"repeats", o->repeats},
                                  {"perturb", o->perturb},
                                  {"mountings", po.mountings},
                                  {"handheld",
                                   {{"samples", hh.samples},
                                    {"pose_readings", hh.pose_readings},
                                    {"pose_twice", hh.pose_twice},
                                    {"surface_tilt_deg", hh.surface_tilt_deg},
                                    {"pose_placement_deg", hh.pose_placement_deg},
                                    {"coverage_deg", hh.coverage_deg},
                                    {"disturbed_fraction", hh.disturbed_fraction},
                                    {"disturbance", hh.disturbance},
                                    {"motion_g", hh.motion_g}}}};
    io::write_standard_output(o->json ? study_to_json(study, setup) : study_table(study));
  });
}

}  // namespace compasscal::cli
