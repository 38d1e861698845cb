#include "commands.hpp"

#include "compasscal/io/csv.hpp"
#include "compasscal/io/errors.hpp"
#include "compasscal/io/files.hpp"
#include "compasscal/sim/plan.hpp"

#include <fmt/format.h>

#include <memory>

namespace compasscal::cli {

void add_plan(CLI::App& app) {
  struct Opts {
    std::string out = "-";
    PlanOptions plan;
    bool no_eval = false;
  };
  auto o = std::make_shared<Opts>();
  CLI::App* sub =
      app.add_subcommand("plan", "Write the platform positions of the calibration protocol (CSV)");
  sub->add_option("--out", o->out, "Output file, or - for standard output")->capture_default_str();
  sub->add_option("--step", o->plan.sweep_step_deg, "Step of the three calibration sweeps, deg")
      ->capture_default_str()
      ->check(kFiniteNonNegative);
  sub->add_option("--eval-step", o->plan.eval_step_deg, "Heading step of the evaluation set, deg")
      ->capture_default_str()
      ->check(kFiniteNonNegative);
  sub->add_flag("--no-eval", o->no_eval, "Leave out the evaluation positions");
  sub->add_flag("--full-grid", o->plan.eval_full_grid,
                "Evaluate at all 25 (pitch, roll) pairs in {0, +-30, +-60} deg, not only the paper's 9");
  sub->add_option("--repeats", o->plan.repeats,
                  "Readings per position, written as '# repeats: N' (simulate follows it)")
      ->capture_default_str();
  sub->add_option("--mountings", o->plan.mountings,
                  "Mountings of the case in its fixture, 0 first (e.g. 0,z180,x180): each after 0 adds a "
                  "pitch and a roll sweep, for the joint method")
      ->delimiter(',')
      ->capture_default_str();
  sub->add_option("--mounting-step", o->plan.mounting_sweep_step_deg,
                  "Step of the sweeps in the mountings after 0, deg")
      ->capture_default_str();
  sub->callback([o] {
    o->plan.evaluation = !o->no_eval;
    std::string error;
    if (!o->plan.validate(&error)) throw io::InputError(fmt::format("plan: {}", error));
    const Plan plan = default_plan(o->plan);
    io::write_text_atomically(o->out, io::plan_to_csv(plan));
    if (o->out != "-")
      note("wrote {}: {} positions ({} for calibration, at most {}; {} mounting{}), {} readings each\n", o->out,
           plan.positions.size(), calibration_position_count(plan), kMaxCalibrationPositions,
           o->plan.mountings.size(), o->plan.mountings.size() == 1 ? "" : "s", o->plan.repeats);
  });
}

}  // namespace compasscal::cli
