#pragma once
// The magnetometer's lag compensated (docs/method-handheld.md HH14): each reading's magnetometer output
// replaced by the output interpolated linearly in time at t + lag, so that it describes the attitude the
// other columns of its row were read at. A positive lag: the magnetometer's readings are late.

#include "compasscal/core/rotation.hpp"
#include "compasscal/core/session.hpp"

#include <cstddef>
#include <deque>

namespace compasscal {

/// The shift in a stream, in memory bounded by the readings within the lag: readings go in in time order
/// (push), and come out (pop) as soon as a later reading brackets t + lag. Readings whose t + lag lies before
/// the first reading or after the last (finish) take the nearest reading's output, and are counted.
class MagLagShift {
 public:
  explicit MagLagShift(double lag_s) : lag_s_(lag_s) {}
  /// Adds the next reading; false (nothing added) when its time is before the last one's or not finite.
  bool push(double t_s, const Vec3& mag);
  /// The next reading in push order whose shifted output is known, with that output.
  bool pop(Vec3* mag);
  /// No reading follows: every remaining one can be popped.
  void finish() { finished_ = true; }
  /// Readings whose t + lag lay outside the readings' times (the nearest output taken).
  std::size_t outside() const { return outside_; }
  double lag_s() const { return lag_s_; }

 private:
  struct Sample {
    double t;
    Vec3 m;
  };
  double lag_s_;
  bool finished_ = false;
  std::deque<Sample> history_;  ///< readings that may still bracket a pending reading's t + lag
  std::deque<double> pending_;  ///< the times of the readings not yet popped
  std::size_t outside_ = 0;
};

/// Every reading of a session with times shifted as MagLagShift does; the session unchanged without times.
/// `outside`, when given, receives the count of readings that took the nearest output.
Session shift_magnetometer_by_lag(const Session& session, double lag_s, std::size_t* outside = nullptr);

}  // namespace compasscal
