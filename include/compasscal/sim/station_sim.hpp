#pragma once
// The simulated calibration station (docs/station.md): a three-axis table driven to commanded encoder
// angles, with the travel time and overshoot of a real servo, and the compass of a Compass's truth read on
// it at a fixed rate. The attitude is the platform simulator's (simulator.hpp true_R_l_b: the platform's own
// errors, the fixture's mount, the case's turn and re-seating in each mounting), the readings its
// measurement generator's (noise, quantisation, clipping; docs/model.md M3, M4). Time is the simulation's
// own (seconds from the start); the device that serves it over a pty or TCP (station/sim_device.hpp) maps
// it to the wall clock with --speed.
//
// Motion of each stage from angle a0 to the commanded a1 (all three arrive together):
//   travel  d = max_i |a1_i - a0_i| / slew                     (at least min_travel_s)
//   t <= d  a(t) = a0 + (a1 - a0) (3u^2 - 2u^3),  u = t / d   (a smooth start and stop)
//   t >  d  a(t) = a1 + O e^(-(t-d)/ring_time) sin(2 pi (t-d) / ring_period),  O = min(overshoot |a1 - a0|,
//           overshoot_max_deg) in the direction of the move
// The controller reports the table in position ("AT") at t = d, while it still rings: settling is the
// station's to detect. The encoders read a(t) quantised to the platform's encoder resolution.
//
// The random draws are a function of the seed and of counts, not of times: the k-th reading after the n-th
// command (move or turn of the case) draws from a stream of its own, keyed by (seed, n, k), and a command's
// own draws (the setting error, the disturbance's direction) from one keyed by (seed, n). So the same
// commands give the same readings however long the station takes between them (a busy machine, another
// --speed), and two runs of one seed differ only where their commands differ.

#include "compasscal/core/model.hpp"
#include "compasscal/core/session.hpp"

#include <cstdint>
#include <memory>
#include <optional>
#include <string>

namespace compasscal {

struct StationSimOptions {
  double rate_hz = 20.0;           ///< readings per second
  double slew_deg_per_s = 30.0;    ///< speed of each stage
  double min_travel_s = 0.5;       ///< the shortest move (a command takes this long even to stay)
  double overshoot = 0.02;         ///< fraction of the move overshot at arrival
  double overshoot_max_deg = 0.5;  ///< the largest overshoot
  double ring_time_s = 0.3;        ///< decay time of the ringing after arrival
  double ring_period_s = 0.5;      ///< period of the ringing
  double mount_seconds = 5.0;      ///< an operator turning the case in its fixture
  double vibration_g = 0.002;      ///< accelerometer disturbance while moving, g at full overshoot
  std::uint64_t seed = 1;          ///< the random draws (noise, re-seating, disturbance direction)
  /// A field disturbance (a steel object walked past the table): at the n-th move command (1 is the first;
  /// 0 none), `disturb_delay_s` after the table arrives, the field changes by `disturb_size` of its
  /// magnitude in a random direction for `disturb_seconds`.
  int disturb_move = 0;
  double disturb_size = 0.05;
  double disturb_delay_s = 0.5;
  double disturb_seconds = 3.0;

  bool validate(std::string* error) const;
};

/// One reading of the stream: the encoders and the raw sensors at time t_s.
struct StationSample {
  double t_s = 0.0;
  Vec3 enc_deg = Vec3::Zero();
  Vec3 mag = Vec3::Zero();
  Vec3 acc = Vec3::Zero();
};

class StationSimulator {
 public:
  /// The table starts at rest at encoders (0, 0, 0) in mounting 0. Precondition: options.validate().
  StationSimulator(const Compass& truth, const StationSimOptions& options);
  ~StationSimulator();
  StationSimulator(const StationSimulator&) = delete;
  StationSimulator& operator=(const StationSimulator&) = delete;

  /// A move command at time t_s to encoder angles `target_deg`; returns the time the controller reports
  /// the table there (the end of travel).
  double move_to(double t_s, const Vec3& target_deg);
  /// The case turned in its fixture to `mounting` (a mounting_turn() name) by the operator from time t_s;
  /// returns the time it is done. Throws std::invalid_argument for a name that is not a mounting.
  double mount(double t_s, const std::string& mounting);
  /// The reading at time t_s (non-decreasing from call to call); its noise is that of the reading's count
  /// since the last command.
  StationSample sample(double t_s);
  /// The mounting the case is in (or is being turned to).
  const std::string& mounting() const;
  /// How many move commands have been given.
  int moves() const;

 private:
  struct State;
  std::unique_ptr<State> s_;
};

}  // namespace compasscal
