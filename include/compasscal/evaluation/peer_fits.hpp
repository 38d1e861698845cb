#pragma once
// The calibrators users would pick instead of compasscal, computed in-project from their published models
// (docs/peers.md, P1-P5): ArduPilot's CompassCalibrator, PX4's magnetometer calibration, MotionCal and
// Magneto. Each is fed the readings in file order as its live stream would be, keeps the samples it would
// keep and fits the model it fits; what differs from the original is said in docs/peers.md. They serve to
// judge compasscal's methods against them on the same readings (the BROAD tests, docs/validation.md).

#include "compasscal/core/rotation.hpp"

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace compasscal {

enum class Peer { kArduPilot, kPx4, kMotionCal, kMagneto };

/// Every peer, in the order of the tables.
const std::vector<Peer>& peers();
/// "ardupilot", "px4", "motioncal", "magneto".
std::string_view peer_name(Peer peer);

struct PeerOptions {
  /// The readings' unit per gauss (100 for uT). The peers' thresholds are in gauss or uT (P1); NaN takes
  /// the median |m - mean| of the readings as 0.5 G, a mid-latitude field.
  double units_per_gauss = NAN;
  std::uint32_t seed = 1;  ///< ArduPilot's shuffle and MotionCal's choice within the closest pair
};

/// A peer's calibration: corrected = M (m - offset), in the readings' unit up to a common scale (heading
/// does not see the scale).
struct PeerFit {
  bool ok = false;
  std::string message;  ///< why the peer would refuse, when !ok; its warnings otherwise
  Vec3 offset = Vec3::Zero();
  Mat3 M = Mat3::Identity();
  double radius = 0.0;        ///< the fitted field magnitude, the readings' unit
  int samples = 0;            ///< the samples the peer kept and fitted
  double rms_residual = 0.0;  ///< RMS of radius - |M (m - offset)| over them
  std::string model;          ///< e.g. "sphere + ellipsoid (9)", "10-element"

  Vec3 correct(const Vec3& m) const { return M * (m - offset); }
};

/// The peer's calibration from a hand-held log's magnetometer readings, in file order.
PeerFit fit_peer(Peer peer, const std::vector<Vec3>& mag, const PeerOptions& options = {});

}  // namespace compasscal
