#pragma once
// The simulator's measurement generator, shared by the platform simulator (simulator.cpp) and the hand-held
// one (handheld.cpp): one random stream and one way of reading a sensor (docs/model.md M3, M4: noise, then
// quantisation, then clipping). Internal to the sim layer.

#include "compasscal/core/model.hpp"
#include "compasscal/core/session.hpp"
#include "compasscal/version.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <string>

namespace compasscal::sim_detail {

inline double quantise(double x, double step) {
  return step > 0.0 ? step * std::round(x / step) : x;
}

/// Standard normal deviates by the Box–Muller transform of std::mt19937_64's output, which the C++ standard
/// fixes bit for bit (unlike std::normal_distribution, whose algorithm each standard library chooses): the
/// same seed gives the same session with libstdc++, libc++ and MSVC, up to the last bit of std::log, std::cos
/// and std::sin, which the quantisation of the readings hides. Each pair of uniforms u1 in (0, 1], u2 in
/// [0, 1) (53 bits each) gives z = sqrt(-2 ln u1) cos(2 pi u2), then sqrt(-2 ln u1) sin(2 pi u2).
class StandardNormal {
 public:
  explicit StandardNormal(std::uint64_t seed) : rng_(seed) {}
  double operator()() {
    if (have_spare_) {
      have_spare_ = false;
      return spare_;
    }
    const double u1 = 1.0 - uniform();  // (0, 1]: log(u1) is finite
    const double u2 = uniform();
    const double r = std::sqrt(-2.0 * std::log(u1));
    spare_ = r * std::sin(2.0 * kPi * u2);
    have_spare_ = true;
    return r * std::cos(2.0 * kPi * u2);
  }
  /// A uniform deviate in [0, 1) (53 bits) from the same stream.
  double uniform() { return double(rng_() >> 11) * 0x1.0p-53; }

 private:
  std::mt19937_64 rng_;
  double spare_ = 0.0;
  bool have_spare_ = false;
};

/// One reading of a three-axis sensor: the ideal output plus white noise of `noise` per axis, quantised to
/// `resolution` and clipped at +-`saturation` (0 = none for each).
inline Vec3 read_sensor(const Vec3& ideal, double noise, double resolution, double saturation,
                        StandardNormal& n) {
  Vec3 out;
  for (int i = 0; i < 3; ++i) {
    double v = ideal[i] + (noise > 0.0 ? noise * n() : 0.0);
    v = quantise(v, resolution);
    if (saturation > 0.0) v = std::clamp(v, -saturation, saturation);
    out[i] = v;
  }
  return out;
}

/// The metadata every simulated session carries: format, generator, compass, seed and the sensors' saturation
/// levels (which the methods read to refuse clipped readings).
inline void add_session_metadata(Session& s, const Compass& truth, std::uint64_t seed,
                                 const std::string& command) {
  s.metadata["format"] = "compasscal-session/1";
  s.metadata["generator"] = std::string("compasscal ") + kVersion + " " + command;
  s.metadata["compass"] = truth.name;
  s.metadata["seed"] = std::to_string(seed);
  if (truth.mag.saturation_lsb > 0)
    s.metadata["mag_saturation_lsb"] = fmt::format("{}", truth.mag.saturation_lsb);
  if (truth.acc.saturation_lsb > 0)
    s.metadata["acc_saturation_lsb"] = fmt::format("{}", truth.acc.saturation_lsb);
}

}  // namespace compasscal::sim_detail
