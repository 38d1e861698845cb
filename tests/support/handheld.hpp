#pragma once
// Helpers of the hand-held tests: a compass without noise.

#include "compasscal/core/model.hpp"

namespace compasscal::test {

/// The compass with its sensors' noise, quantisation and saturation turned off.
inline Compass noise_free(Compass c) {
  c.mag.noise_lsb = c.mag.resolution_lsb = c.mag.saturation_lsb = 0.0;
  c.acc.noise_lsb = c.acc.resolution_lsb = c.acc.saturation_lsb = 0.0;
  return c;
}

}  // namespace compasscal::test
