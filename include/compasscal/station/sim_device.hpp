#pragma once
// The simulated station as a device (docs/station.md, "The simulated station"): the StationSimulator
// (sim/station_sim.hpp) served over a pty or a TCP port, speaking the line protocol — it takes "GOTO x y z"
// and "MOUNT m", answers "AT x y z" and "MOUNTED m", and streams the compass's readings with the encoder
// angles in the session CSV's columns (enc_x_deg, enc_y_deg, enc_z_deg, mag_x..z, acc_x..z, t_s), the
// header first and again every second of wall time (a station may join in the middle of the stream).

#include "compasscal/core/model.hpp"
#include "compasscal/sim/station_sim.hpp"

#include <atomic>
#include <functional>
#include <string>

namespace compasscal::station {

struct SimDeviceOptions {
  double speed = 1.0;  ///< simulated seconds per wall second
  bool pty = true;     ///< serve on a pty (else TCP)
  std::string listen;  ///< "tcp:127.0.0.1:PORT" (PORT 0: any free port); loopback addresses only
  /// A faulty controller, for testing the station: "" (none), "silent" (never answers a command),
  /// "garbage" (answers a command with a line that is no reply).
  std::string fault;
  const std::atomic<bool>* stop = nullptr;  ///< set (SIGINT, SIGTERM): the device closes and returns

  bool validate(std::string* error) const;
};

/// Serves the simulated station until `options.stop` is set. `ready` is called once with the device's
/// path ("/dev/pts/5") or its port ("tcp:127.0.0.1:40123"). A TCP device serves one station at a time and
/// waits for the next when one disconnects; the table stays where it was. Throws io::InputError when the
/// pty or the port cannot be opened.
void serve_simulated_station(const Compass& truth, const StationSimOptions& sim,
                             const SimDeviceOptions& options,
                             const std::function<void(const std::string&)>& ready);

}  // namespace compasscal::station
