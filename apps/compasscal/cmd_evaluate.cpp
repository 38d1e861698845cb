#include "commands.hpp"

#include "compasscal/evaluation/error_budget.hpp"
#include "compasscal/evaluation/evaluation.hpp"
#include "compasscal/io/calibration_json.hpp"
#include "compasscal/io/compass_json.hpp"
#include "compasscal/io/csv.hpp"
#include "compasscal/io/errors.hpp"
#include "compasscal/io/evaluation_json.hpp"
#include "compasscal/io/files.hpp"

#include <fmt/format.h>

#include <memory>
#include <optional>

namespace compasscal::cli {

void require_platform_session(const Session& s, const std::string& path) {
  if (!s.has_platform)
    throw io::InputError(
        fmt::format("{}: no platform columns (position, enc_x_deg, enc_y_deg, enc_z_deg): the "
                    "evaluation needs the platform's attitude as its reference",
                    io::display_name(path)));
  if (!s.has_acc)
    throw io::InputError(
        fmt::format("{}: no accelerometer columns (acc_x, acc_y, acc_z): the evaluation compensates "
                    "tilt with the calibrated accelerometer",
                    io::display_name(path)));
}

EvaluatedSession load_and_evaluate(const std::string& cal_path, const std::string& session_path,
                                   const std::string& truth_path, bool eval_phase_only,
                                   double platform_std_deg) {
  EvaluatedSession e;
  if (auto builtin = builtin_compass(cal_path)) {
    e.cal = *builtin;
  } else {
    e.cal_text = io::read_text(cal_path);  // once: it may be standard input
    e.cal = load_compass_text(e.cal_text, cal_path);
  }
  if (!truth_path.empty()) e.truth = load_compass(truth_path);
  e.session = io::read_session(session_path);
  require_platform_session(e.session, session_path);
  EvaluationOptions eo;
  eo.truth = e.truth ? &*e.truth : nullptr;
  eo.eval_phase_only = eval_phase_only;
  e.ev = evaluate(e.cal, e.session, eo);
  if (e.ev.positions.empty())
    throw CommandFailure(fmt::format("{}: no positions to evaluate", io::display_name(session_path)));
  if (auto u =
          e.cal_text.empty() ? std::nullopt : io::uncertainty_from_calibration_json(e.cal_text, cal_path)) {
    u->platform_std_deg = platform_std_deg;
    e.budget = predict_error_budget(e.cal, *u, e.ev, !e.truth);
  }
  return e;
}

void add_evaluate(CLI::App& app) {
  struct Opts {
    std::string cal, session, truth;
    bool json = false, all_positions = false;
    double platform_std_deg = 0.03;
  };
  auto o = std::make_shared<Opts>();
  CLI::App* sub = app.add_subcommand(
      "evaluate", "Heading error at each stage of correction (raw, bias, bias_scale, all), by attitude");
  sub->add_option("--cal", o->cal, "Calibration (compass file, JSON)")->required();
  sub->add_option("session", o->session, "Platform session (CSV), or - for standard input")->required();
  sub->add_option("--truth", o->truth,
                  "The simulated truth (compass file) as the reference instead of the platform");
  sub->add_flag("--json", o->json, "Print JSON instead of the table");
  sub->add_flag("--all-positions", o->all_positions, "Evaluate on every position, not only the eval phase");
  sub->add_option(
         "--platform-std", o->platform_std_deg,
         "1-sigma of each platform error the calibration did not estimate, for the error budget, deg (the "
         "paper's platform: about 0.03); a joint calibration's estimated errors come from its covariance")
      ->capture_default_str()
      ->check(kFiniteNonNegative);
  sub->callback([o] {
    const EvaluatedSession e =
        load_and_evaluate(o->cal, o->session, o->truth, !o->all_positions, o->platform_std_deg);
    const ErrorBudget* b = e.budget ? &*e.budget : nullptr;
    const Evaluation& ev = e.ev;
    fmt::print("{}", o->json ? io::evaluation_to_json(ev, b) : io::evaluation_table(ev, b));
  });
}

}  // namespace compasscal::cli
