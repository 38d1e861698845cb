#include "compasscal/sim/station_sim.hpp"

#include "compasscal/sim/simulator.hpp"
#include "sensor_noise.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace compasscal {

bool StationSimOptions::validate(std::string* error) const {
  auto fail = [&](const char* m) {
    if (error) *error = m;
    return false;
  };
  auto positive = [](double x) { return std::isfinite(x) && x > 0.0; };
  auto non_negative = [](double x) { return std::isfinite(x) && x >= 0.0; };
  if (!positive(rate_hz) || rate_hz > 10000.0) return fail("the reading rate must be in (0, 10000] Hz");
  if (!positive(slew_deg_per_s)) return fail("the slew rate must be a positive number of deg/s");
  if (!non_negative(min_travel_s) || !non_negative(overshoot) || !non_negative(overshoot_max_deg) ||
      !positive(ring_time_s) || !positive(ring_period_s) || !non_negative(mount_seconds) ||
      !non_negative(vibration_g))
    return fail("the table's travel, overshoot, ringing and mounting times must be finite and >= 0");
  if (disturb_move < 0) return fail("the disturbed move must be 0 (none) or a move's number from 1");
  if (!non_negative(disturb_size) || !non_negative(disturb_delay_s) || !non_negative(disturb_seconds))
    return fail("the disturbance's size, delay and duration must be finite and >= 0");
  return true;
}

namespace {

/// SplitMix64's finaliser: a bijective mix of 64 bits (Steele, Lea and Flood 2014).
std::uint64_t mix64(std::uint64_t z) {
  z += 0x9E3779B97F4A7C15ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

/// The random stream of the `k`-th draw set after command `command` (0 before the first): a function of the
/// seed and the two counts only, so that the same commands give the same readings whatever the time between
/// them. k = ~0 is the command's own (the setting error, the disturbance's direction).
sim_detail::StandardNormal stream_of(std::uint64_t seed, std::uint64_t command, std::uint64_t k) {
  return sim_detail::StandardNormal(mix64(mix64(mix64(seed) ^ command) ^ k));
}

}  // namespace

struct StationSimulator::State {
  Compass truth;
  StationSimOptions o;
  std::uint64_t commands = 0;                   // moves and turns of the case so far
  std::uint64_t since_command = 0;              // readings since the last of them
  Vec3 from = Vec3::Zero(), to = Vec3::Zero();  // true angles of the current move
  double t_start = 0.0, travel = 0.0;
  Vec3 over = Vec3::Zero();  // signed overshoot per stage
  std::string mounting = "0", next_mounting = "0";
  double mount_done = 0.0;
  int moves = 0;
  double disturb_from = -1.0, disturb_to = -1.0;
  Vec3 disturb_dir = Vec3::UnitX();

  State(const Compass& c, const StationSimOptions& opt) : truth(c), o(opt) {}
  /// A command's own random stream, and the reading counter reset.
  sim_detail::StandardNormal next_command() {
    ++commands;
    since_command = 0;
    return stream_of(o.seed, commands, ~std::uint64_t(0));
  }

  Vec3 angles(double t) const {
    const double dt = t - t_start;
    if (dt <= travel) {
      const double u = travel > 0.0 ? std::clamp(dt / travel, 0.0, 1.0) : 1.0;
      return from + (to - from) * (u * u * (3.0 - 2.0 * u));
    }
    const double r = dt - travel;
    return to + over * (std::exp(-r / o.ring_time_s) * std::sin(2.0 * kPi * r / o.ring_period_s));
  }
  /// The size of the motion at t, as a fraction of the largest overshoot (1 while travelling).
  double motion(double t) const {
    const double dt = t - t_start;
    if (dt <= travel) return 1.0;
    const double o_max = over.cwiseAbs().maxCoeff();
    if (!(o.overshoot_max_deg > 0.0)) return 0.0;
    return o_max / o.overshoot_max_deg * std::exp(-(dt - travel) / o.ring_time_s);
  }
};

StationSimulator::StationSimulator(const Compass& truth, const StationSimOptions& options)
    : s_(std::make_unique<State>(truth, options)) {}
StationSimulator::~StationSimulator() = default;

double StationSimulator::move_to(double t_s, const Vec3& target_deg) {
  State& s = *s_;
  const Vec3 now = s.angles(t_s);
  sim_detail::StandardNormal n = s.next_command();
  // A servo holds the commanded encoder count: the true angle is the command within the platform's
  // setting error (0 for a table closed on its encoders).
  Vec3 to = target_deg;
  if (s.truth.platform.setting_error_deg > 0.0)
    for (int i = 0; i < 3; ++i) to[i] += s.truth.platform.setting_error_deg * n();
  const double largest = (to - now).cwiseAbs().maxCoeff();
  s.from = now;
  s.to = to;
  s.t_start = t_s;
  s.travel = std::max(s.o.min_travel_s, largest / s.o.slew_deg_per_s);
  for (int i = 0; i < 3; ++i) {
    const double d = to[i] - now[i];
    s.over[i] = std::copysign(std::min(s.o.overshoot * std::abs(d), s.o.overshoot_max_deg), d);
  }
  ++s.moves;
  if (s.moves == s.o.disturb_move && s.o.disturb_seconds > 0.0 && s.o.disturb_size > 0.0) {
    s.disturb_from = t_s + s.travel + s.o.disturb_delay_s;
    s.disturb_to = s.disturb_from + s.o.disturb_seconds;
    Vec3 d(n(), n(), n());
    s.disturb_dir = d.norm() > 0.0 ? Vec3(d.normalized()) : Vec3::UnitX();
  }
  return t_s + s.travel;
}

double StationSimulator::mount(double t_s, const std::string& mounting) {
  if (!mounting_turn(mounting)) throw std::invalid_argument("'" + mounting + "' is not a mounting");
  s_->next_command();
  s_->next_mounting = is_first_mounting(mounting) ? "0" : mounting;
  s_->mount_done = t_s + s_->o.mount_seconds;
  return s_->mount_done;
}

const std::string& StationSimulator::mounting() const {
  return s_->next_mounting;
}

int StationSimulator::moves() const {
  return s_->moves;
}

StationSample StationSimulator::sample(double t_s) {
  State& s = *s_;
  if (s.mounting != s.next_mounting && t_s >= s.mount_done) s.mounting = s.next_mounting;
  sim_detail::StandardNormal n = stream_of(s.o.seed, s.commands, s.since_command++);
  StationSample out;
  out.t_s = t_s;
  const Vec3 a = s.angles(t_s);
  for (int i = 0; i < 3; ++i)
    out.enc_deg[i] = sim_detail::quantise(a[i], s.truth.platform.encoder_resolution_deg);
  const Mat3 R_l_b = true_R_l_b(s.truth, a, s.mounting, s.o.seed);
  Vec3 H_l = s.truth.field.H_l();
  if (t_s >= s.disturb_from && t_s < s.disturb_to) H_l += s.o.disturb_size * H_l.norm() * s.disturb_dir;
  Vec3 f_b = R_l_b.transpose() * Vec3(0.0, 0.0, -1.0);
  const double m = s.motion(t_s);
  const bool handling = s.mounting != s.next_mounting;  // the operator's hands on the case
  const double vib = s.o.vibration_g * (handling ? 20.0 : m);
  const Vec3 shake(n(), n(), n());  // drawn always: each reading takes the same draws from its stream
  if (vib > 0.0) f_b += vib * shake;
  const Compass& c = s.truth;
  out.mag = sim_detail::read_sensor(c.mag.distort(R_l_b.transpose() * H_l), c.mag.noise_lsb,
                                    c.mag.resolution_lsb, c.mag.saturation_lsb, n);
  out.acc = sim_detail::read_sensor(c.acc.raw_from_specific_force(f_b), c.acc.noise_lsb, c.acc.resolution_lsb,
                                    c.acc.saturation_lsb, n);
  return out;
}

}  // namespace compasscal
