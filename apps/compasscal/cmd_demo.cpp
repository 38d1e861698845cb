#include "commands.hpp"

#include "compasscal/heading.hpp"
#include "compasscal/plan.hpp"
#include "compasscal/simulator.hpp"

#include <fmt/format.h>

#include <cmath>
#include <memory>

namespace compasscal::cli {

void add_demo(CLI::App& app) {
  struct Opts {
    std::uint64_t seed = 1;
  };
  auto o = std::make_shared<Opts>();
  CLI::App* sub = app.add_subcommand("demo", "The main job on the built-in paper compass");
  sub->add_option("--seed", o->seed, "Seed of the simulation")->capture_default_str();
  sub->callback([o] {
    const Compass truth = paper_compass();
    const Plan plan = default_plan();
    SimulationOptions so;
    so.seed = o->seed;
    const Session s = simulate(truth, plan, so);
    fmt::print("compasscal demo: the paper's compass simulated on the default protocol ({} readings)\n",
               s.readings.size());
    fmt::print("heading error on the level evaluation positions, corrected with the TRUE parameters:\n");
    for (MagStage st : kAllMagStages) {
      double max_err = 0.0, sq = 0.0;
      int n = 0;
      for (const Reading& r : s.readings) {
        if (r.phase != kPhaseEval || r.enc_deg.x() != 0.0 || r.enc_deg.y() != 0.0) continue;
        const HeadingSolution h = solve_heading(truth, r.mag, r.acc, st);
        const double e = wrap_deg_180(h.heading_deg - (r.enc_deg.z() - truth.field.declination_deg));
        max_err = std::max(max_err, std::abs(e));
        sq += e * e;
        ++n;
      }
      fmt::print("  {:<11} max {:7.3f} deg   rms {:7.3f} deg   ({} readings)\n", to_string(st), max_err,
                 std::sqrt(sq / n), n);
    }
  });
}

}  // namespace compasscal::cli
