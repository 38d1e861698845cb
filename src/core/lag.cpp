#include "compasscal/core/lag.hpp"

#include <cmath>

namespace compasscal {

bool MagLagShift::push(double t_s, const Vec3& mag) {
  if (!std::isfinite(t_s) || (!history_.empty() && t_s < history_.back().t)) return false;
  history_.push_back({t_s, mag});
  pending_.push_back(t_s);
  return true;
}

bool MagLagShift::pop(Vec3* mag) {
  if (pending_.empty()) return false;
  const double target = pending_.front() + lag_s_;
  if (!finished_ && history_.back().t < target) return false;  // a later reading may still bracket it
  // Readings that can no longer bracket this target or a later one (targets do not decrease).
  while (history_.size() >= 2 && history_[1].t <= target) history_.pop_front();
  const Sample& a = history_.front();
  if (target < a.t || history_.size() == 1) {
    *mag = a.m;
    outside_ += target != a.t;
  } else {
    const Sample& b = history_[1];
    const double f = b.t > a.t ? (target - a.t) / (b.t - a.t) : 0.0;
    *mag = (1.0 - f) * a.m + f * b.m;
  }
  pending_.pop_front();
  return true;
}

Session shift_magnetometer_by_lag(const Session& session, double lag_s, std::size_t* outside) {
  Session out = session;
  if (!session.has_time) return out;
  MagLagShift shift(lag_s);
  std::size_t next = 0;
  for (const Reading& r : session.readings) {
    shift.push(r.t_s, r.mag);
    while (shift.pop(&out.readings[next].mag)) ++next;
  }
  shift.finish();
  while (shift.pop(&out.readings[next].mag)) ++next;
  if (outside) *outside = shift.outside();
  return out;
}

}  // namespace compasscal
