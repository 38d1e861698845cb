#include "commands.hpp"

#include "compasscal/io/compass_json.hpp"
#include "compasscal/io/csv.hpp"
#include "compasscal/io/errors.hpp"
#include "compasscal/io/files.hpp"
#include "compasscal/sim/handheld.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"

#include <fmt/format.h>

#include <charconv>
#include <memory>

namespace compasscal::cli {

namespace {

/// The readings per position a plan asks for ("# repeats: N"), or the simulator's default without the line.
int plan_repeats(const Plan& plan, const std::string& path) {
  const auto it = plan.metadata.find("repeats");
  if (it == plan.metadata.end()) return SimulationOptions{}.repeats;
  int n = 0;
  const std::string& v = it->second;
  auto [p, ec] = std::from_chars(v.data(), v.data() + v.size(), n);
  if (ec != std::errc() || p != v.data() + v.size() || v.empty() || n < 1)
    throw io::InputError(fmt::format("{}: '# repeats: {}': not a number of readings per position (1 or more)",
                                     io::display_name(path), v));
  return n;
}

}  // namespace

std::vector<CLI::Option*> add_handheld_options(CLI::App* sub, HandheldOptions& h) {
  const std::string hh = "Hand-held";
  return {
      sub->add_option("--samples", h.samples, hh + ": free orientations, one reading each")
          ->capture_default_str()
          ->check(kNonNegativeInteger),
      sub->add_option("--pose-readings", h.pose_readings, hh + ": readings per static pose (0 = no poses)")
          ->capture_default_str()
          ->check(kNonNegativeInteger),
      sub->add_flag("--pose-twice", h.pose_twice,
                    hh + ": place each pose a second time, turned 180 deg about the vertical"),
      sub->add_option("--surface-tilt", h.surface_tilt_deg,
                      hh + ": the resting surface's tilt from level (deg)")
          ->capture_default_str()
          ->check(kFiniteNonNegative),
      sub->add_option("--pose-placement", h.pose_placement_deg,
                      hh + ": std. dev. of each pose's placement error (deg)")
          ->capture_default_str()
          ->check(kFiniteNonNegative),
      sub->add_option("--coverage", h.coverage_deg,
                      hh + ": the body z axis within this angle of down (deg, 180 = all orientations)")
          ->capture_default_str()
          ->check(kFiniteNonNegative),
      sub->add_option("--disturbed-fraction", h.disturbed_fraction,
                      hh + ": fraction of free samples with a field disturbance")
          ->capture_default_str()
          ->check(kFiniteNonNegative),
      sub->add_option("--disturbance", h.disturbance,
                      hh + ": the disturbance's size as a fraction of the field")
          ->capture_default_str()
          ->check(kFiniteNonNegative),
      sub->add_option("--motion", h.motion_g,
                      hh + ": std. dev. of dynamic acceleration on readings in motion (g): the free "
                           "samples when --rest-readings is 1, and the turns")
          ->capture_default_str()
          ->check(kFiniteNonNegative),
      sub->add_option("--rest-readings", h.rest_readings,
                      hh + ": readings per free orientation (more than 1: the case rests there, a static "
                           "segment)")
          ->capture_default_str()
          ->check(kNonNegativeInteger),
      sub->add_option("--turn-readings", h.turn_readings,
                      hh + ": readings while the case turns from one free orientation to the next")
          ->capture_default_str()
          ->check(kNonNegativeInteger),
      sub->add_option("--rate", h.rate_hz, hh + ": readings per second (the t_s column)")
          ->capture_default_str()
          ->check(kFiniteNonNegative)};
}

void add_simulate(CLI::App& app) {
  struct Opts {
    std::string compass;
    std::string plan;
    std::string out = "-";
    SimulationOptions sim;
    bool noise_free = false;
    bool handheld = false;
    HandheldOptions hand;
    bool station = false;
  };
  auto o = std::make_shared<Opts>();
  CLI::App* sub =
      app.add_subcommand("simulate", "Simulate the compass on the rotation platform, writing a session");
  sub->add_option("--compass", o->compass, "Compass file (JSON), or 'paper' for the built-in compass")
      ->required();
  sub->add_option("--plan", o->plan, "Plan file (CSV); default: the protocol of 'compasscal plan'");
  CLI::Option* repeats =
      sub->add_option("--repeats", o->sim.repeats,
                      "Readings per position; default: the plan's '# repeats: N' line, else 5")
          ->check(kNonNegativeInteger);
  sub->add_option("--seed", o->sim.seed, "Seed of the random stream")
      ->capture_default_str()
      ->check(kNonNegativeInteger);
  sub->add_option("--out", o->out, "Output session file, or - for standard output")->capture_default_str();
  sub->add_flag("--noise-free", o->noise_free, "Turn off noise, quantisation and setting errors");
  // The hand-held session (sim/handheld.hpp): free orientations and the six static poses, no platform.
  CLI::Option* handheld = sub->add_flag(
      "--handheld", o->handheld,
      "Simulate a hand-held session (free orientations and the six static poses) instead of the platform");
  const std::vector<CLI::Option*> hand_options = add_handheld_options(sub, o->hand);
  for (CLI::Option* h : hand_options) h->needs(handheld);
  // The simulated station (docs/station.md): the device a station drives, not a session file.
  CLI::Option* station =
      sub->add_flag("--station", o->station,
                    "Serve a simulated calibration station (line protocol) on a pty or a TCP port");
  station->excludes(handheld);
  const auto station_flags = add_simulated_station_options(sub, station);
  sub->callback([o, repeats, station_flags] {
    if (o->station) return run_simulated_station(*station_flags, load_compass(o->compass), o->sim.seed);
    if (o->handheld) {
      if (!o->plan.empty() || repeats->count() > 0)
        throw io::InputError("simulate: --handheld has no plan: --plan and --repeats do not apply");
      o->hand.seed = o->sim.seed;
      std::string error;
      if (!o->hand.validate(&error)) throw io::InputError(fmt::format("simulate --handheld: {}", error));
      Compass truth = load_compass(o->compass);
      if (o->noise_free) {
        truth.mag.noise_lsb = truth.mag.resolution_lsb = 0.0;
        truth.acc.noise_lsb = truth.acc.resolution_lsb = 0.0;
      }
      Session s = simulate_handheld(truth, o->hand).session;
      s.metadata["compass"] = o->compass;
      if (o->noise_free) s.metadata["noise_free"] = "true";
      io::write_text_atomically(o->out, io::session_to_csv(s));
      if (o->out != "-") note("wrote {}: {} hand-held readings\n", o->out, s.readings.size());
      return;
    }
    const Plan plan = o->plan.empty() ? default_plan() : io::read_plan(o->plan);
    if (repeats->count() == 0)
      o->sim.repeats = plan_repeats(plan, o->plan.empty() ? "the default plan" : o->plan);
    std::string error;
    if (!o->sim.validate(&error)) throw io::InputError(fmt::format("simulate: {}", error));
    Compass truth = load_compass(o->compass);
    if (o->noise_free) {
      truth.mag.noise_lsb = truth.mag.resolution_lsb = 0.0;
      truth.acc.noise_lsb = truth.acc.resolution_lsb = 0.0;
      truth.platform.encoder_resolution_deg = truth.platform.setting_error_deg = 0.0;
    }
    Session s = simulate(truth, plan, o->sim);
    s.metadata["compass"] = o->compass;
    if (!o->plan.empty()) s.metadata["plan"] = o->plan;
    if (o->noise_free) s.metadata["noise_free"] = "true";
    io::write_text_atomically(o->out, io::session_to_csv(s));
    if (o->out != "-")
      note("wrote {}: {} readings at {} positions\n", o->out, s.readings.size(), plan.positions.size());
  });
}

}  // namespace compasscal::cli
