#include "compasscal/calibration/log_thinning.hpp"

#include "handheld_checks.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

namespace compasscal {

namespace {
/// The log's first readings, from which the accelerometer's noise is estimated once.
constexpr std::size_t kNoiseReadings = 20000;
/// The static rule's band is widened by this much for thinning, so that a rest the method would find is not
/// cut away (readings wrongly kept as at rest cost memory only).
constexpr double kBandMargin = 1.5;
/// The last readings held are classified only at the next compaction, so that a static segment is not split
/// where one compaction ends.
constexpr std::size_t kUnclassifiedTail = 256;
/// Readings held for reaching the largest |raw| on an axis, per value: a clipping sensor repeats its limit on
/// many readings, and the checks need a few hundred of them, not all.
constexpr std::size_t kMaxTies = 256;
}  // namespace

std::string LogThinningSummary::describe(const LogThinningOptions& o) const {
  if (!thinned()) return {};
  return fmt::format(
      "the log's {} readings are held as {} (at most about {}, --max-readings): of the readings in motion, "
      "1 block of {} consecutive readings in {}; of the static segments, 1 in {}, each its first {} readings "
      "and then one per {}; the poses and the largest readings on each axis whole ({} readings at rest "
      "held); the calibration and its standard errors are those of the readings held",
      log_readings, held_readings, o.max_readings, o.motion_block, motion_stride, rest_stride, o.rest_head,
      times ? fmt::format("{:g} s", o.rest_spacing_s) : fmt::format("{} readings", o.rest_stride),
      rest_readings);
}

LogThinner::LogThinner(const Session& head, LogThinningOptions options)
    : o_(options), has_acc_(head.has_acc), has_time_(head.has_time) {
  o_.motion_block = std::max<std::size_t>(1, o_.motion_block);
  o_.rest_stride = std::max<std::size_t>(1, o_.rest_stride);
  summary_.times = has_time_;
}

void LogThinner::add(Reading reading) {
  Held h;
  h.index = summary_.log_readings++;
  // A reading at the largest |raw| so far on some axis (the first kMaxTies at that value), and a pose's, are
  // never thinned away.
  auto extreme = [&](double v, Extreme& e) {
    if (v > e.value) e.value = v, e.ties = 0;
    return v == e.value && e.ties++ < kMaxTies;
  };
  for (int i = 0; i < 3; ++i) {
    if (extreme(std::abs(reading.mag[i]), mag_max_[i])) h.kind = Kind::kKeep;
    if (has_acc_ && extreme(std::abs(reading.acc[i]), acc_max_[i])) h.kind = Kind::kKeep;
  }
  if (!reading.pose.empty()) h.kind = Kind::kKeep;
  h.reading = std::move(reading);
  held_.push_back(std::move(h));
  if (o_.max_readings > 0 && held_.size() > o_.max_readings) compact();
}

void LogThinner::classify(std::size_t end) {
  if (end <= classified_) return;
  if (acc_band_ < 0.0) {
    acc_band_ = 0.0;
    if (has_acc_) {
      Session first;
      first.has_acc = true;
      for (std::size_t k = 0; k < held_.size() && k < kNoiseReadings; ++k)
        first.readings.push_back(held_[k].reading);
      acc_band_ = kBandMargin * estimate_noise(first, true);
    }
  }
  // K6's rule on the readings [classified_, end), on a copy of them (static_segments reads a Session).
  std::vector<char> at_rest(end - classified_, 0), rest_kept(end - classified_, 0);
  std::vector<std::uint64_t> segment(end - classified_, 0);
  if (has_acc_) {
    Session chunk;
    chunk.has_acc = true;
    chunk.has_time = has_time_;
    chunk.readings.reserve(end - classified_);
    for (std::size_t k = classified_; k < end; ++k) chunk.readings.push_back(held_[k].reading);
    StaticOptions so;
    so.acc_noise = std::max(acc_band_, std::numeric_limits<double>::min());
    for (const StaticSegment& g : static_segments(chunk, so)) {
      double last_kept_t = -std::numeric_limits<double>::infinity();
      const std::uint64_t number = segments_++;
      for (std::size_t k = g.span.first; k <= g.span.last; ++k) {
        const std::size_t in_segment = k - g.span.first;
        at_rest[k] = 1;
        segment[k] = number;
        const double t = chunk.readings[k].t_s;
        const bool keep = in_segment < o_.rest_head || (has_time_ ? t - last_kept_t >= o_.rest_spacing_s
                                                                  : in_segment % o_.rest_stride == 0);
        if (keep) rest_kept[k] = 1, last_kept_t = t;
      }
    }
  }
  for (std::size_t k = classified_; k < end; ++k) {
    Held& h = held_[k];
    if (h.kind != Kind::kUnclassified) continue;
    const std::size_t c = k - classified_;
    h.kind = !at_rest[c] ? Kind::kMotion : rest_kept[c] ? Kind::kRest : Kind::kDropped;
    h.segment = segment[c];
  }
  classified_ = end;
}

void LogThinner::compact() {
  classify(held_.size() > kUnclassifiedTail ? held_.size() - kUnclassifiedTail : 0);
  auto keep = [&](const Held& h) {
    switch (h.kind) {
      case Kind::kDropped:
        return false;
      case Kind::kMotion:
        return (h.index / o_.motion_block) % summary_.motion_stride == 0;
      case Kind::kRest:
        return h.segment % summary_.rest_stride == 0;
      case Kind::kUnclassified:
      case Kind::kKeep:
        return true;
    }
    return true;
  };
  auto filter = [&] {
    std::size_t out = 0, classified = 0;
    for (std::size_t k = 0; k < held_.size(); ++k) {
      if (!keep(held_[k])) continue;
      if (k < classified_) ++classified;
      if (out != k) held_[out] = std::move(held_[k]);
      ++out;
    }
    held_.resize(out);
    classified_ = classified;
  };
  filter();
  // A stride doubles, of the readings in motion or of the static segments (whichever hold more), until a
  // quarter of the limit is free again or nothing is left to drop.
  constexpr std::uint64_t kMaxStride = std::uint64_t(1) << 62;
  while (held_.size() > o_.max_readings - o_.max_readings / 4) {
    std::size_t motion = 0, rest = 0;
    for (const Held& h : held_) motion += h.kind == Kind::kMotion, rest += h.kind == Kind::kRest;
    if (motion >= rest && motion > 1 && summary_.motion_stride < kMaxStride)
      summary_.motion_stride *= 2;
    else if (rest > 1 && summary_.rest_stride < kMaxStride)
      summary_.rest_stride *= 2;
    else
      break;
    filter();
  }
}

Session LogThinner::finish(Session head) {
  head.readings.clear();
  head.readings.reserve(held_.size());
  summary_.rest_readings = 0;
  for (Held& h : held_) {
    summary_.rest_readings += h.kind == Kind::kRest;
    head.readings.push_back(std::move(h.reading));
  }
  held_.clear();
  held_.shrink_to_fit();
  summary_.held_readings = head.readings.size();
  return head;
}

}  // namespace compasscal
