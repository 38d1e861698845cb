#pragma once
// A long hand-held log held in bounded memory (docs/method-handheld.md, HH15): the readings a hand-held
// calibration needs, taken from the log one at a time, so that what is held grows far slower than the log.

#include "compasscal/core/session.hpp"

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace compasscal {

struct LogThinningOptions {
  /// The most readings held; a log of no more is held whole, unchanged. 0: no limit.
  std::size_t max_readings = std::size_t(1) << 17;
  /// Readings in motion are kept or dropped in blocks of this many consecutive readings, so that what the
  /// method reads of successive readings (the noise from their differences, the magnetometer's lag) is kept.
  std::size_t motion_block = 16;
  /// Of a static segment, the first this many readings are kept, then one per `rest_spacing_s` (a log with
  /// times) or one in `rest_stride` (without).
  std::size_t rest_head = 64;
  double rest_spacing_s = 0.5;
  std::size_t rest_stride = 16;
};

/// What thinning did, for the calibration's notes and source.
struct LogThinningSummary {
  std::uint64_t log_readings = 0;   ///< readings in the log
  std::size_t held_readings = 0;    ///< readings held (the calibration's)
  std::uint64_t motion_stride = 1;  ///< 1 in this many blocks of readings in motion kept
  std::uint64_t rest_stride = 1;    ///< 1 in this many static segments kept
  std::size_t rest_readings = 0;    ///< of the held, those in static segments
  bool times = false;               ///< the log has times (rest_spacing_s applies, else rest_stride)
  bool thinned() const { return held_readings < log_readings; }
  /// "the log's 10000000 readings are held as 120431: ..." (empty when not thinned).
  std::string describe(const LogThinningOptions& options) const;
};

/// Takes a hand-held log's readings in order and holds at most about `max_readings` of them (HH15):
///   - while the log is no longer than max_readings, every reading;
///   - beyond it, the readings are classified as in a static segment (K6's rule on the accelerometer, its
///     band widened by 1.5 so that no rest is lost, its noise from the log's first readings) or in motion;
///     each static segment keeps its first readings and then one per rest_spacing_s, so that it stays a
///     static segment for the method; each time the limit is reached, the blocks of readings in motion or
///     the static segments, whichever hold more, are thinned by a stride that doubles (every other block or
///     segment dropped) until a quarter of the limit is free;
///   - always kept: readings of the six poses, and every reading at the largest |raw| seen so far on some
///     axis (the first 256 at each such value), so that a saturated or clipped sensor is seen by the
///     methods' checks.
class LogThinner {
 public:
  /// `head`: the session's flags (has_acc, has_time); its readings are ignored.
  LogThinner(const Session& head, LogThinningOptions options = {});
  void add(Reading reading);
  /// The session held: `head`'s metadata and flags with the readings kept, in log order.
  Session finish(Session head);
  const LogThinningSummary& summary() const { return summary_; }

 private:
  enum class Kind : std::uint8_t { kUnclassified, kMotion, kRest, kDropped, kKeep };
  struct Held {
    Reading reading;
    std::uint64_t index = 0;    ///< in the log
    std::uint64_t segment = 0;  ///< the static segment's number in the log (kRest)
    Kind kind = Kind::kUnclassified;
  };
  void classify(std::size_t end);
  void compact();

  LogThinningOptions o_;
  bool has_acc_ = false, has_time_ = false;
  std::vector<Held> held_;
  std::size_t classified_ = 0;  ///< held_[0, classified_) are classified
  double acc_band_ = -1.0;      ///< the static rule's band, raw units; < 0 until estimated
  std::uint64_t segments_ = 0;  ///< static segments found so far
  struct Extreme {
    double value = -1.0;   ///< the largest |raw| so far
    std::size_t ties = 0;  ///< readings held at it
  };
  Extreme mag_max_[3], acc_max_[3];
  LogThinningSummary summary_;
};

}  // namespace compasscal
