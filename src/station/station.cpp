#include "compasscal/station/station.hpp"

#include "compasscal/calibration/joint.hpp"
#include "compasscal/core/phases.hpp"
#include "compasscal/io/errors.hpp"
#include "compasscal/sim/simulator.hpp"
#include "stream_format.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <deque>
#include <map>
#include <set>

namespace compasscal::station {

bool StationOptions::validate(std::string* error) const {
  auto fail = [&](const char* m) {
    if (error) *error = m;
    return false;
  };
  auto pos = [](double x) { return std::isfinite(x) && x > 0.0; };
  if (repeats < 2) return fail("a position needs at least 2 readings (the noise is their spread)");
  if (!(std::isfinite(settle_s) && settle_s >= 0.0))
    return fail("the settling time must be a number of seconds >= 0");
  if (!pos(encoder_tol_deg)) return fail("the encoder tolerance must be a positive number of degrees");
  if (!pos(trend_sigma) || !pos(spread_ratio) || !pos(robust_sigma) || !pos(magnitude_tol) ||
      !pos(dip_tol_deg))
    return fail("the settling and disturbance thresholds must be positive numbers");
  if (refit_every < 1) return fail("the refit interval must be at least 1 position");
  if (max_retakes < 0) return fail("the re-takes per position must be 0 or more");
  if (!(std::isfinite(retake_pause_s) && retake_pause_s >= 0.0))
    return fail("the pause before a re-take must be a number of seconds >= 0");
  if (!pos(move_timeout_s) || !pos(mount_timeout_s) || !pos(settle_timeout_s) || !pos(stream_timeout_s))
    return fail("the timeouts must be positive numbers of seconds");
  return true;
}

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

/// The run stopped on purpose (options.stop).
struct Interrupted {};

/// Why a position is taken again, and by how much it exceeds its limit (its departure over the limit, > 1).
struct Flag {
  std::string why;
  double excess = 1.0;
};

/// Per-position statistics for the checks: the means and the spread of the repeats.
struct PositionStats {
  Vec3 enc_deg = Vec3::Zero();
  std::string mounting = "0";
  Vec3 mag_mean = Vec3::Zero(), acc_mean = Vec3::Zero();
  double mag_var = 0.0, acc_var = 0.0;  ///< mean over the three axes of the sample variance
  int n = 0;
};

PositionStats stats_of(const std::vector<Reading>& rows) {
  PositionStats s;
  s.n = int(rows.size());
  s.enc_deg = rows.front().enc_deg;
  s.mounting = rows.front().mounting;
  for (const Reading& r : rows) {
    s.mag_mean += r.mag;
    s.acc_mean += r.acc;
  }
  s.mag_mean /= double(s.n);
  s.acc_mean /= double(s.n);
  for (const Reading& r : rows) {
    s.mag_var += (r.mag - s.mag_mean).squaredNorm();
    s.acc_var += (r.acc - s.acc_mean).squaredNorm();
  }
  const double dof = 3.0 * std::max(1, s.n - 1);
  s.mag_var /= dof;
  s.acc_var /= dof;
  return s;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

/// The field magnitude and field-gravity angle of a position under a calibration: invariant under the
/// platform's own errors (the case's attitude turns both vectors alike).
std::pair<double, double> invariants(const Compass& cal, const PositionStats& s) {
  const Vec3 h = cal.mag.correct(s.mag_mean);
  const Vec3 f = cal.acc.correct(s.acc_mean);
  const double c = std::clamp(h.dot(f) / (h.norm() * f.norm()), -1.0, 1.0);
  return {h.norm(), rad2deg(std::acos(c))};
}

/// How far a position's calibrated field is from the one the fit predicts at its attitude (field units):
/// a disturbance in any direction, also one that keeps the magnitude and the field-gravity angle.
double misfit(const Compass& cal, const PositionStats& s) {
  const Mat3 R_l_b = true_R_l_b(cal, s.enc_deg, s.mounting);  // the fit's platform, mount and turn
  return (cal.mag.correct(s.mag_mean) - R_l_b.transpose() * cal.field.H_l()).norm();
}

class StationRun {
 public:
  StationRun(const Plan& plan, Channel& stream, Controller& controller, SessionWriter& writer,
             const StationOptions& o, StationObserver* obs)
      : plan_(plan), stream_(stream), ctl_(controller), writer_(writer), o_(o), obs_(obs) {}

  StationResult run();

 private:
  // ---- the stream ----
  void pump(Clock::time_point deadline, const char* waiting_for);
  void take_line(Channel& ch, std::size_t& line_no, const std::string& line, bool is_stream);
  // ---- the steps ----
  void turn_case(const std::string& mounting);
  void wait_stream(double from_t, double seconds);
  void reach(const PlanPosition& p, PositionTiming& t);
  std::vector<Reading> settle_and_read(const PlanPosition& p, PositionTiming& t);
  std::optional<Flag> check(int position, const PositionStats& s) const;
  void refit(bool final);
  bool recheck_all();
  void accept(const PlanPosition& p, std::vector<Reading> rows);
  void log(const std::string& line);
  void show(const char* state, bool force = false);
  /// The stream's time of the next reading to be used (the last one received when none is waiting).
  double stream_now() const { return pending_.empty() ? last_t_ : pending_.front().t_s; }

  const Plan& plan_;
  Channel& stream_;
  Controller& ctl_;
  SessionWriter& writer_;
  const StationOptions& o_;
  StationObserver* obs_;
  StreamFormat format_;
  std::size_t stream_line_ = 0, ctl_line_ = 0;
  int bad_rows_in_a_row_ = 0;
  Clock::time_point start_ = Clock::now(), last_line_ = Clock::now(), last_show_{};
  std::deque<StreamReading> pending_;  // readings since the last call of the step that uses them
  double last_t_ = 0.0;                // t_s of the last reading (wall seconds since the start without t_s)
  double last_taken_t_ = 0.0;          // t_s of the last reading taken for a position
  std::map<int, std::vector<Reading>> rows_;  // accepted positions' readings
  bool reply_done_ = false;
  std::string mounting_ = "0";
  StationStatus status_;
  StationResult result_;
  std::map<int, PositionStats> stats_;  // accepted positions
  std::map<int, int> retakes_;
  std::optional<Compass> fit_;
  int since_fit_ = 0;
  std::deque<const PlanPosition*> queue_;
};

void StationRun::log(const std::string& line) {
  if (obs_) obs_->log(line);
}

void StationRun::show(const char* state, bool force) {
  status_.state = state;
  status_.elapsed_s = seconds_since(start_);
  status_.done = int(writer_.complete().size());
  if (!result_.timings.empty() && status_.done < status_.total) {
    double sum = 0.0;
    for (const PositionTiming& t : result_.timings) sum += t.travel_s + t.settle_s + t.reading_s;
    status_.remaining_s = sum / double(result_.timings.size()) * double(status_.total - status_.done);
  }
  const auto now = Clock::now();
  if (!force && now - last_show_ < std::chrono::milliseconds(100)) return;
  last_show_ = now;
  if (obs_) obs_->status(status_);
}

void StationRun::take_line(Channel& ch, std::size_t& line_no, const std::string& line, bool is_stream) {
  ++line_no;
  const std::string where = fmt::format("{}:{}", ch.name(), line_no);
  switch (classify_line(line)) {
    case LineKind::kBlank:
    case LineKind::kComment:
      return;
    case LineKind::kReply:
      if (ctl_.on_reply(line, where)) {
        reply_done_ = true;
        pending_.clear();  // the readings of the move; those after the reply are the position's
      }
      return;
    case LineKind::kOther:
      if (!is_stream)
        throw io::InputError(
            fmt::format("{}: the controller answered '{}', which is not a reply of the line "
                        "protocol (AT x y z, MOUNTED m, ERROR text)",
                        where, io::excerpt(line)));
      if (!format_.valid()) {
        format_ = StreamFormat(line, o_.read, ch.name(), line_no);
        ctl_.stream_has_encoders(format_.has_enc());
        log(fmt::format("{}: the stream's columns: {}", where, format_.header_text()));
        return;
      }
      if (std::string_view(line).find(format_.header_text()) != std::string_view::npos) return;  // repeated
      throw io::InputError(
          fmt::format("{}: '{}' is neither a reading, the header again, nor a reply of the "
                      "line protocol (AT x y z, MOUNTED m, ERROR text)",
                      where, io::excerpt(line)));
    case LineKind::kData:
      if (!is_stream)
        throw io::InputError(fmt::format("{}: the controller sent '{}', not a reply (AT, MOUNTED, ERROR)",
                                         where, io::excerpt(line)));
      if (!format_.valid()) return;  // joined in the middle of the stream: wait for its header
      try {
        pending_.push_back(format_.parse(line, line_no));
        bad_rows_in_a_row_ = 0;
        StreamReading& r = pending_.back();
        if (!format_.has_time()) r.t_s = seconds_since(start_);
        last_t_ = r.t_s;
        if (r.has_enc) {
          status_.has_enc = true;
          status_.enc_deg = r.enc_deg;
        }
      } catch (const io::InputError& e) {
        // A line garbled on the wire is skipped; a stream of them is not a stream of readings.
        log(fmt::format("skipped a bad reading: {}", e.what()));
        if (++bad_rows_in_a_row_ >= 10)
          throw io::InputError(fmt::format("10 bad readings in a row, the last: {}", e.what()));
      }
      return;
  }
}

void StationRun::pump(Clock::time_point deadline, const char* waiting_for) {
  std::vector<Channel*> chans{&stream_};
  if (Channel* c = ctl_.channel()) chans.push_back(c);
  const auto step = std::chrono::milliseconds(50);
  const auto now = Clock::now();
  if (o_.stop && o_.stop->load()) throw Interrupted{};
  if (now >= deadline) throw StationError(fmt::format("no end of {} within the time allowed", waiting_for));
  const auto wait = std::min<Clock::duration>(step, deadline - now);
  Channel::wait(chans,
                std::chrono::duration_cast<std::chrono::milliseconds>(wait) + std::chrono::milliseconds(1));
  std::string line;
  bool got = false;
  while (stream_.next_line(line)) {
    got = true;
    take_line(stream_, stream_line_, line, true);
  }
  if (chans.size() > 1)
    while (chans[1]->next_line(line)) take_line(*chans[1], ctl_line_, line, false);
  if (got) last_line_ = Clock::now();
  if (stream_.closed())
    throw StationError(fmt::format("{}: the stream ended (after line {}) while waiting for {}",
                                   stream_.name(), stream_line_, waiting_for));
  if (chans.size() > 1 && chans[1]->closed())
    throw StationError(fmt::format("{}: the controller's connection ended", chans[1]->name()));
  if (seconds_since(last_line_) > o_.stream_timeout_s)
    throw StationError(fmt::format("{}: no line for {} s while waiting for {} (the stream is lost)",
                                   stream_.name(), o_.stream_timeout_s, waiting_for));
  if (o_.stop && o_.stop->load()) throw Interrupted{};
}

void StationRun::wait_stream(double from_t, double seconds) {
  // A disturbance walked past lasts seconds: the stream's time (t_s) is let pass before the re-take, from
  // the last reading taken; the readings from then on are the re-take's (however many came in one block).
  const double until = from_t + seconds;
  const auto deadline = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                           std::chrono::duration<double>(seconds + o_.settle_timeout_s));
  show("waiting", true);
  while (true) {
    while (!pending_.empty() && pending_.front().t_s < until) pending_.pop_front();
    if (!pending_.empty()) return;
    pump(deadline, "the pause before a re-take");
  }
}

auto deadline_in(double s) {
  return Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
}

void StationRun::turn_case(const std::string& mounting) {
  status_.instruction = mount_instruction(mounting);
  status_.mounting = mounting;
  reply_done_ = false;
  ctl_.mount(mounting);  // first: an operator's console drops what was typed before the question, then asked
  log(fmt::format("mounting {}: {}", mounting, status_.instruction));
  const auto deadline = deadline_in(o_.mount_timeout_s);
  show("mounting", true);
  while (!(ctl_.done())) {
    pending_.clear();  // the readings while the case is turned
    pump(deadline, fmt::format("the turn of the case into mounting {}", mounting).c_str());
    show("mounting");
  }
  mounting_ = mounting;
}

void StationRun::reach(const PlanPosition& p, PositionTiming& t) {
  const auto t0 = Clock::now();
  status_.instruction = set_instruction(p.enc_deg);
  status_.target_deg = p.enc_deg;
  status_.position = p.position;
  status_.phase = p.phase;
  status_.readings = 0;
  ctl_.move(p.enc_deg);
  if (!ctl_.commanded()) log(fmt::format("position {} ({}): {}", p.position, p.phase, status_.instruction));
  const auto deadline = deadline_in(o_.move_timeout_s);
  show("moving", true);
  const double ts0 = last_t_;
  while (!ctl_.done()) {
    pending_.clear();  // the readings while the table moves (a reply that ends the move clears them too)
    pump(deadline, fmt::format("the move to position {} ({})", p.position, goto_command(p.enc_deg)).c_str());
    show("moving");
  }
  t.travel_s = seconds_since(t0);
  if (format_.valid() && format_.has_time()) t.stream_travel_s = stream_now() - ts0;
}

/// Whether the readings of `window` are at rest: they span settle_s, and per axis of either sensor the means
/// of the window's halves agree within trend_sigma standard errors and, with the noise known (`mag_var`,
/// `acc_var`: the positions' mean variance per axis), neither half spreads beyond spread_ratio times it.
bool window_at_rest(const std::deque<StreamReading>& window, const StationOptions& o, double mag_var,
                    double acc_var, bool noise_known) {
  if (window.size() < 4 || window.back().t_s - window.front().t_s < o.settle_s * (1.0 - 1e-9)) return false;
  const std::size_t n1 = window.size() / 2, n2 = window.size() - n1;
  for (int sensor = 0; sensor < 2; ++sensor) {
    for (int i = 0; i < 3; ++i) {
      double m1 = 0, m2 = 0, v1 = 0, v2 = 0;
      for (std::size_t k = 0; k < window.size(); ++k) {
        const double x = sensor == 0 ? window[k].mag[i] : window[k].acc[i];
        (k < n1 ? m1 : m2) += x;
      }
      m1 /= double(n1);
      m2 /= double(n2);
      for (std::size_t k = 0; k < window.size(); ++k) {
        const double x = sensor == 0 ? window[k].mag[i] : window[k].acc[i];
        (k < n1 ? v1 : v2) += (k < n1 ? (x - m1) * (x - m1) : (x - m2) * (x - m2));
      }
      v1 /= double(std::max<std::size_t>(1, n1 - 1));
      v2 /= double(std::max<std::size_t>(1, n2 - 1));
      const double known = sensor == 0 ? mag_var : acc_var;
      const double var = std::max({v1, v2, known});
      const double se = std::sqrt(var / double(n1) + var / double(n2));
      if (std::abs(m1 - m2) > o.trend_sigma * se + 1e-9 * (1.0 + std::abs(m1))) return false;
      if (noise_known && std::max(v1, v2) > o.spread_ratio * o.spread_ratio * known * 1.0000001 + 1e-300)
        return false;
    }
  }
  return true;
}

/// The session's rows of a position from its readings taken: the encoders their mean (the command's where
/// the stream has none).
std::vector<Reading> position_rows(const PlanPosition& p, const std::vector<StreamReading>& taken) {
  Vec3 enc = p.enc_deg;
  if (taken.front().has_enc) {
    enc.setZero();
    for (const StreamReading& r : taken) enc += r.enc_deg;
    enc /= double(taken.size());
  }
  std::vector<Reading> rows;
  for (const StreamReading& r : taken) {
    Reading x;
    x.position = p.position;
    x.phase = p.phase;
    x.mounting = is_first_mounting(p.mounting) ? "0" : p.mounting;
    x.enc_deg = enc;
    x.mag = r.mag;
    x.acc = r.acc;
    rows.push_back(std::move(x));
  }
  return rows;
}

std::vector<Reading> StationRun::settle_and_read(const PlanPosition& p, PositionTiming& t) {
  const auto t0 = Clock::now();
  const double ts0 = stream_now();
  // Commanded: the encoders at the command within their tolerance. Announced: an operator sets the table
  // by hand to a fraction of a degree; the encoders read are what the session records.
  const double at_tol = ctl_.commanded() ? o_.encoder_tol_deg : std::max(o_.encoder_tol_deg, 0.5);
  std::deque<StreamReading> window;
  std::vector<StreamReading> taken;
  bool reading = false;
  const auto deadline = deadline_in(o_.settle_timeout_s);
  auto at_target = [&](const StreamReading& r) {
    return !r.has_enc || (r.enc_deg - p.enc_deg).cwiseAbs().maxCoeff() <= at_tol;
  };
  // The pooled noise of the positions so far (mean variance per axis), once there are some.
  double mag_var = 0.0, acc_var = 0.0;
  for (const auto& [pos, st] : stats_) {
    mag_var += st.mag_var;
    acc_var += st.acc_var;
  }
  const bool noise_known = stats_.size() >= 3;
  if (noise_known) {
    mag_var /= double(stats_.size());
    acc_var /= double(stats_.size());
  }
  auto at_rest = [&] { return window_at_rest(window, o_, mag_var, acc_var, noise_known); };
  show("settling", true);
  while (true) {
    pump(deadline,
         fmt::format("the case to come to rest at position {} ({})", p.position, set_instruction(p.enc_deg))
             .c_str());
    while (!pending_.empty()) {
      StreamReading r = pending_.front();
      pending_.pop_front();
      if (!reading) {
        if (!at_target(r) ||
            (r.has_enc && !window.empty() &&
             (r.enc_deg - window.front().enc_deg).cwiseAbs().maxCoeff() > o_.encoder_tol_deg)) {
          window.clear();
          if (!at_target(r)) continue;
        }
        window.push_back(r);
        while (window.size() > 4 && window.back().t_s - window[1].t_s >= o_.settle_s) window.pop_front();
        if (at_rest()) {
          reading = true;
          t.settle_s = seconds_since(t0);
          if (format_.has_time()) t.stream_settle_s = r.t_s - ts0;
          show("reading", true);
        }
        continue;
      }
      const bool moved =
          !at_target(r) ||
          (r.has_enc && (r.enc_deg - window.back().enc_deg).cwiseAbs().maxCoeff() > o_.encoder_tol_deg);
      if (moved) {
        log(fmt::format(
            "position {}: the table moved while being read (encoders {:.4f} {:.4f} {:.4f}); settling "
            "again",
            p.position, r.enc_deg.x(), r.enc_deg.y(), r.enc_deg.z()));
        reading = false;
        window.clear();
        taken.clear();
        continue;
      }
      taken.push_back(r);
      status_.readings = int(taken.size());
      if (format_.has_time()) t.stream_reading_s = r.t_s - ts0 - t.stream_settle_s;
      if (int(taken.size()) == o_.repeats) break;
    }
    if (int(taken.size()) == o_.repeats) break;
    show(reading ? "reading" : "settling");
  }
  t.reading_s = seconds_since(t0) - t.settle_s;
  last_taken_t_ = taken.back().t_s;
  return position_rows(p, taken);
}

std::optional<Flag> StationRun::check(int position, const PositionStats& s) const {
  if (stats_.size() >= 3) {
    double mag_var = 0.0, acc_var = 0.0;
    int n = 0;
    for (const auto& [pos, st] : stats_) {
      if (pos == position) continue;
      mag_var += st.mag_var;
      acc_var += st.acc_var;
      ++n;
    }
    const double pm = std::sqrt(mag_var / n), pa = std::sqrt(acc_var / n);
    if (std::sqrt(s.mag_var) > o_.spread_ratio * pm && std::sqrt(s.mag_var) > 0.0)
      return Flag{fmt::format("the magnetometer's spread over the readings is {:.1f} times the noise of the "
                              "positions so far ({:.3g} LSB; limit {} times)",
                              std::sqrt(s.mag_var) / pm, pm, o_.spread_ratio),
                  std::sqrt(s.mag_var) / pm / o_.spread_ratio};
    if (std::sqrt(s.acc_var) > o_.spread_ratio * pa && std::sqrt(s.acc_var) > 0.0)
      return Flag{fmt::format("the accelerometer's spread over the readings is {:.1f} times the noise of "
                              "the positions so far ({:.3g} LSB; limit {} times)",
                              std::sqrt(s.acc_var) / pa, pa, o_.spread_ratio),
                  std::sqrt(s.acc_var) / pa / o_.spread_ratio};
  }
  if (!fit_ || stats_.size() < 6) return std::nullopt;
  std::vector<double> mags, angs, fits;
  for (const auto& [pos, st] : stats_) {
    if (pos == position) continue;
    const auto [m, a] = invariants(*fit_, st);
    mags.push_back(m);
    angs.push_back(a);
    fits.push_back(misfit(*fit_, st));
  }
  const double mm = median(mags), ma = median(angs);
  std::vector<double> dm, da;
  for (std::size_t i = 0; i < mags.size(); ++i) {
    dm.push_back(std::abs(mags[i] - mm));
    da.push_back(std::abs(angs[i] - ma));
  }
  const double sm = 1.4826 * median(dm), sa = 1.4826 * median(da);
  const auto [m, a] = invariants(*fit_, s);
  const double lim_m = std::max(o_.magnitude_tol, o_.robust_sigma * sm / mm);
  const double lim_a = std::max(o_.dip_tol_deg, o_.robust_sigma * sa);
  if (std::abs(m - mm) / mm > lim_m)
    return Flag{fmt::format("its field magnitude {:.4f} departs from the other positions' {:.4f} by {:.2f} % "
                            "(limit {:.2f} %): a disturbance of the field?",
                            m, mm, 100.0 * std::abs(m - mm) / mm, 100.0 * lim_m),
                std::abs(m - mm) / mm / lim_m};
  {
    const double mf = median(fits);
    std::vector<double> df;
    for (double x : fits) df.push_back(std::abs(x - mf));
    const double lim_f = std::max(o_.magnitude_tol, mf + o_.robust_sigma * 1.4826 * median(df));
    if (const double f = misfit(*fit_, s); f > lim_f)
      return Flag{fmt::format("its field is {:.2f} % of the field away from the one the fit so far predicts "
                              "at its attitude (limit {:.2f} %): a disturbance of the field?",
                              100.0 * f, 100.0 * lim_f),
                  f / lim_f};
  }
  if (std::abs(a - ma) > lim_a)
    return Flag{fmt::format("its field-gravity angle {:.3f}° departs from the other positions' {:.3f}° by "
                            "{:.3f}° (limit {:.3f}°): a disturbance of the field?",
                            a, ma, std::abs(a - ma), lim_a),
                std::abs(a - ma) / lim_a};
  return std::nullopt;
}

void StationRun::refit(bool final) {
  since_fit_ = 0;
  // A disturbed position pulls the fit towards itself, and so makes others look off: the worst position
  // flagged is taken out, the fit redone without it, and the positions checked again, at most
  // kMaxRemovals times (a disturbance walked past spoils one position or two).
  constexpr int kMaxRemovals = 5;
  for (int removed = 0;; ++removed) {
    Session s;
    s.has_platform = s.has_acc = true;
    s.metadata["repeats"] = std::to_string(o_.repeats);
    for (const PlanPosition& p : plan_.positions)
      if (auto it = rows_.find(p.position); it != rows_.end())
        s.readings.insert(s.readings.end(), it->second.begin(), it->second.end());
    if (s.readings.empty()) return;
    show("fitting", true);
    const auto t0 = Clock::now();
    const CalibrationResult r = JointCalibrator().calibrate(s);
    if (!r.ok()) {
      if (removed > 0) {
        // A fit that included a position now taken out is not one to check the others by.
        fit_.reset();
        log(
            fmt::format("the joint fit without the positions taken out is refused ({}): the next fit "
                        "checks the positions",
                        r.message));
      } else if (final) {
        log(fmt::format("the joint fit of the whole session is refused: {}", r.message));
      }
      return;
    }
    fit_ = r.compass;
    log(fmt::format("joint fit on {} positions ({:.2f} s){}", rows_.size(), seconds_since(t0),
                    final ? ", the whole session" : ""));
    if (removed == kMaxRemovals || !recheck_all()) return;
  }
}

bool StationRun::recheck_all() {
  int worst = 0;
  std::optional<Flag> flag;
  for (const auto& [pos, st] : stats_) {
    if (retakes_[pos] >= o_.max_retakes) continue;
    if (auto f = check(pos, st); f && (!flag || f->excess > flag->excess)) {
      worst = pos;
      flag = std::move(f);
    }
  }
  if (!flag) return false;
  const PlanPosition* p = nullptr;
  for (const PlanPosition& q : plan_.positions)
    if (q.position == worst) p = &q;
  ++retakes_[worst];
  ++result_.retakes;
  status_.retakes = result_.retakes;
  const std::string reason = fmt::format("position {} ({}): {}", worst, p->phase, flag->why);
  result_.retake_reasons.push_back(reason);
  log("re-take " + reason);
  // Taken again with the positions of its mounting still to come, else at the end.
  auto at = queue_.end();
  for (auto it = queue_.begin(); it != queue_.end(); ++it)
    if ((*it)->mounting == p->mounting) at = std::next(it);
  queue_.insert(at, p);
  writer_.remove_positions({worst});
  stats_.erase(worst);
  rows_.erase(worst);
  return true;
}

void StationRun::accept(const PlanPosition& p, std::vector<Reading> rows) {
  writer_.append(rows);
  stats_[p.position] = stats_of(rows);
  rows_[p.position] = std::move(rows);
  show("reading", true);
  if (++since_fit_ >= o_.refit_every) refit(false);
}

StationResult StationRun::run() {
  status_.total = int(plan_.positions.size());
  status_.repeats = o_.repeats;
  status_.controller = ctl_.describe();
  bool resumed = false;
  if (!writer_.complete().empty()) {
    const Session s = io::read_session(writer_.path());
    for (const Reading& r : s.readings) rows_[r.position].push_back(r);
    for (const auto& [pos, rows] : rows_) stats_[pos] = stats_of(rows);
    mounting_ = s.readings.back().mounting;
    resumed = true;
    log(fmt::format("resumed {}: {} of {} positions complete", writer_.path(), rows_.size(),
                    plan_.positions.size()));
  }
  // The case is turned by hand: the positions of one mounting are taken together (the mountings in the order
  // the plan first has them, the positions of each in the plan's order), the calibration positions before
  // the eval positions, so that the joint fit so far can check positions early.
  std::vector<std::string> order;
  for (const PlanPosition& p : plan_.positions) {
    const std::string m = is_first_mounting(p.mounting) ? "0" : p.mounting;
    if (std::find(order.begin(), order.end(), m) == order.end()) order.push_back(m);
  }
  for (const bool eval : {false, true})
    for (const std::string& m : order)
      for (const PlanPosition& p : plan_.positions)
        if ((p.phase == kPhaseEval) == eval && (is_first_mounting(p.mounting) ? "0" : p.mounting) == m &&
            !writer_.complete().contains(p.position))
          queue_.push_back(&p);
  // After an interruption the case may have been turned (or be half-way): its mounting is set again.
  if (resumed) mounting_.clear();
  try {
    // An operator's positions are confirmed by the stream's encoders when it has them: its header first.
    if (!ctl_.commanded()) {
      const auto deadline = deadline_in(o_.settle_timeout_s);
      show("waiting", true);
      while (!format_.valid()) pump(deadline, "the stream's header (its column names)");
      pending_.clear();
      status_.controller = ctl_.describe();
    }
    log(fmt::format("positions set by {}", ctl_.describe()));
    if (rows_.size() >= std::size_t(o_.refit_every)) refit(false);
    while (true) {
      while (!queue_.empty()) {
        const PlanPosition& p = *queue_.front();
        queue_.pop_front();
        if (writer_.complete().contains(p.position)) continue;
        const std::string m = is_first_mounting(p.mounting) ? "0" : p.mounting;
        if (m != mounting_) turn_case(m);
        status_.mounting = m;
        PositionTiming t;
        t.position = p.position;
        reach(p, t);
        while (true) {
          std::vector<Reading> rows = settle_and_read(p, t);
          const PositionStats st = stats_of(rows);
          if (auto flag = check(p.position, st)) {
            int& n = retakes_[p.position];
            const std::string reason = fmt::format("position {} ({}): {}", p.position, p.phase, flag->why);
            if (n < o_.max_retakes) {
              ++n;
              ++result_.retakes;
              status_.retakes = result_.retakes;
              result_.retake_reasons.push_back(reason);
              const double pause = o_.retake_pause_s * std::pow(2.0, n - 1);
              log(fmt::format("re-take {} (again after {:g} s)", reason, pause));
              wait_stream(last_taken_t_, pause);
              continue;
            }
            log(fmt::format("kept after {} re-takes: {}", n, reason));
          }
          accept(p, std::move(rows));
          break;
        }
        result_.timings.push_back(t);
      }
      refit(true);
      if (queue_.empty()) break;
    }
    result_.complete = true;
    show("done", true);
  } catch (const Interrupted&) {
    result_.stopped = "interrupted";
    show("stopped", true);
  } catch (const StationError& e) {
    result_.stopped = e.what();
    show("stopped", true);
  }
  result_.seconds = seconds_since(start_);
  return result_;
}

}  // namespace

StationResult run_station(const Plan& plan, Channel& stream, Controller& controller, SessionWriter& writer,
                          const StationOptions& options, StationObserver* observer) {
  return StationRun(plan, stream, controller, writer, options, observer).run();
}

}  // namespace compasscal::station
