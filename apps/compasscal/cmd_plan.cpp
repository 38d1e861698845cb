#include "commands.hpp"

#include "compasscal/evaluation/design.hpp"
#include "compasscal/io/csv.hpp"
#include "compasscal/io/errors.hpp"
#include "compasscal/io/files.hpp"
#include "compasscal/sim/plan.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <memory>

namespace compasscal::cli {

namespace {

/// The designed protocol (evaluation/design.hpp) with the default eval set, and its predicted figures.
template <typename Opts>
void write_design(const Opts& o, bool fixed_n) {
  if (fixed_n && (o.positions < kMinDesignPositions || o.positions > kMaxCalibrationPositions))
    throw io::InputError(
        fmt::format("plan: --positions must be {} to {} (the joint fit's 34 parameters need at "
                    "least {} positions)",
                    kMinDesignPositions, kMaxCalibrationPositions, kMinDesignPositions));
  DesignOptions d;
  d.design_point = load_compass(o.compass);
  d.repeats = o.plan.repeats;
  d.mountings = o.plan.mountings;
  if (std::string error; !d.validate(&error)) throw io::InputError(fmt::format("plan: {}", error));
  PlanOptions eval_only = o.plan;
  eval_only.mountings = {"0"};
  std::vector<PlanPosition> eval;
  for (const PlanPosition& p : default_plan(eval_only).positions)
    if (p.phase == kPhaseEval) eval.push_back(p);
  if (eval.empty()) {
    PlanOptions with_eval = eval_only;
    with_eval.evaluation = true;
    for (const PlanPosition& p : default_plan(with_eval).positions)
      if (p.phase == kPhaseEval) eval.push_back(p);
  }
  Design best;
  if (fixed_n) {
    best = design_positions(o.positions, eval, d);
  } else {
    const DesignSearch s =
        design_for_target(o.target_deg, kMinDesignPositions, kMaxCalibrationPositions, eval, d);
    if (s.found < 0)
      throw CommandFailure(fmt::format(
          "plan: no design of at most {} positions predicts a heading error of {:.3f} deg or less (the best: "
          "{:.3f} deg with {} positions); more readings per position (--repeats) or a larger target",
          kMaxCalibrationPositions, o.target_deg, s.designs.back().predicted_max_deg,
          kMaxCalibrationPositions));
    best = s.designs[std::size_t(s.found)];
  }
  Plan plan;
  plan.positions = best.positions;
  if (o.plan.evaluation) {
    int number = int(plan.positions.size());
    for (PlanPosition p : eval) {
      p.position = ++number;
      plan.positions.push_back(p);
    }
  }
  plan.metadata["format"] = "compasscal-plan/1";
  plan.metadata["protocol"] = "design";
  plan.metadata["repeats"] = std::to_string(o.plan.repeats);
  plan.metadata["design"] = fmt::format("D-optimal, {} positions in mountings {}, design point {}",
                                        best.positions.size(), fmt::join(d.mountings, ","), o.compass);
  plan.metadata["predicted_heading_max_deg"] = fmt::format("{:.4f}", best.predicted_max_deg);
  plan.metadata["predicted_heading_rms_deg"] = fmt::format("{:.4f}", best.predicted_rms_deg);
  io::write_text_atomically(o.out, io::plan_to_csv(plan));
  note(
      "designed {} positions (D-optimal, mountings {}, {} readings each): the calibration's own heading "
      "error "
      "predicted at the eval positions: max {:.3f} / rms {:.3f} deg (error budget on the design's "
      "covariance)\n",
      best.positions.size(), fmt::join(d.mountings, ","), o.plan.repeats, best.predicted_max_deg,
      best.predicted_rms_deg);
}

}  // namespace

void add_plan(CLI::App& app) {
  struct Opts {
    std::string out = "-";
    PlanOptions plan;
    bool no_eval = false;
    int positions = 0;
    double target_deg = 0.0;
    std::string compass = "paper";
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
                  "Mountings of the case in its fixture, 0 first; the further ones are for the joint method: "
                  "with 0,z180,x180 (the default) 48 designed positions in z180 and x180, otherwise a pitch "
                  "and a roll sweep in each; 0 alone with --repeats 5 is the one-mounting protocol")
      ->delimiter(',')
      ->capture_default_str();
  sub->add_flag("--mounting-sweeps", o->plan.mounting_sweeps,
                "In the mountings after 0, a pitch and a roll sweep each instead of the designed positions");
  sub->add_option(
         "--mounting-step", o->plan.mounting_sweep_step_deg,
         "Step of the sweeps in the mountings after 0 (with --mounting-sweeps or mountings other than "
         "0,z180,x180), deg")
      ->capture_default_str();
  CLI::Option* positions = sub->add_option(
      "--positions", o->positions,
      fmt::format("Design a protocol of N positions for the joint method (D-optimal over candidate "
                  "platform settings in the mountings, by default 0,z180,x180; {} to {})",
                  kMinDesignPositions, kMaxCalibrationPositions));
  CLI::Option* target =
      sub->add_option(
             "--target-deg", o->target_deg,
             "Design the protocol of the fewest positions whose predicted heading error of the calibration "
             "itself (the error budget's largest expected max over the eval attitudes) is at most this, "
             "deg")
          ->check(kFiniteNonNegative)
          ->excludes(positions);
  sub->add_option(
         "--compass", o->compass,
         "The design point: the compass (file or built-in name) whose sensors, field and noise spec the "
         "design assumes")
      ->capture_default_str();
  sub->callback([o, sub, positions, target] {
    o->plan.evaluation = !o->no_eval;
    const bool design = positions->count() > 0 || target->count() > 0;
    if (design && sub->count("--mountings") == 0) o->plan.mountings = {"0", "z180", "x180"};
    std::string error;
    if (!o->plan.validate(&error)) throw io::InputError(fmt::format("plan: {}", error));
    if (design) {
      write_design(*o, positions->count() > 0);
      return;
    }
    const Plan plan = default_plan(o->plan);
    io::write_text_atomically(o->out, io::plan_to_csv(plan));
    if (o->out != "-")
      note("wrote {}: {} positions ({} for calibration, at most {}; {} mounting{}), {} readings each\n",
           o->out, plan.positions.size(), calibration_position_count(plan), kMaxCalibrationPositions,
           o->plan.mountings.size(), o->plan.mountings.size() == 1 ? "" : "s", o->plan.repeats);
  });
}

}  // namespace compasscal::cli
