#pragma once
// The virtual compass on the virtual platform (docs/model.md, S1-S3). The trajectory is a Plan (positions an
// operator sets); the measurement generator draws noisy, quantised, clipped readings from a Compass's truth.

#include "compasscal/core/model.hpp"
#include "compasscal/core/session.hpp"

#include <cstdint>
#include <string>

namespace compasscal {

struct SimulationOptions {
  int repeats = 5;         ///< readings per position (the paper reads each position 3-5 times)
  std::uint64_t seed = 1;  ///< the random stream; the same seed gives the same session

  bool validate(std::string* error) const;
};

/// Simulates a session: at each planned position the platform is set (true angles = planned + setting
/// error), the encoders read the true angles quantised to their resolution, and each repeat reads the
/// magnetometer (M3) and accelerometer (M4) at the true attitude: the platform's chain with the fixture's
/// mount, the case turned in the fixture by the position's mounting (mounting_turn()) and, in mountings other
/// than 0, re-seated with the error remount_error_deg(). Readings carry the position's mounting. Throws
/// std::invalid_argument for a mounting name mounting_turn() refuses.
Session simulate(const Compass& truth, const Plan& plan, const SimulationOptions& options);

/// The re-seating error of the case in `mounting` (x, y, z, deg; R_reseat = Rz(z) Ry(y) Rx(x) in the
/// fixture's frame, between R_mount and the turn): zero in mounting 0 and when
/// truth.platform.remount_std_deg is 0; otherwise normal with that standard deviation per angle, drawn from
/// a stream of its own seeded by `seed` and the mounting's name (so the session's main stream, and so every
/// session of one mounting, is unchanged by it).
Vec3 remount_error_deg(const Compass& truth, const std::string& mounting, std::uint64_t seed);

/// The true attitude of the case for a row's recorded encoder angles and mounting (the platform model of
/// `truth`, and the re-seating error of remount_error_deg() for the session's `seed`).
Mat3 true_R_l_b(const Compass& truth, const Vec3& enc_deg, const std::string& mounting = "0",
                std::uint64_t seed = SimulationOptions{}.seed);

}  // namespace compasscal
