#pragma once
// The virtual compass on the virtual platform (docs/model.md, S1-S3). The trajectory is a Plan (positions an
// operator sets); the measurement generator draws noisy, quantised, clipped readings from a Compass's truth.

#include "compasscal/core/model.hpp"
#include "compasscal/core/session.hpp"

#include <cstdint>

namespace compasscal {

struct SimulationOptions {
  int repeats = 5;         ///< readings per position (the paper reads each position 3-5 times)
  std::uint64_t seed = 1;  ///< the random stream; the same seed gives the same session

  bool validate(std::string* error) const;
};

/// Simulates a session: at each planned position the platform is set (true angles = planned + setting
/// error), the encoders read the true angles quantised to their resolution, and each repeat reads the
/// magnetometer (M3) and accelerometer (M4) at the true attitude.
Session simulate(const Compass& truth, const Plan& plan, const SimulationOptions& options);

/// The true attitude of the case for a row's recorded encoder angles (the platform model of `truth`).
Mat3 true_R_l_b(const Compass& truth, const Vec3& enc_deg);

}  // namespace compasscal
