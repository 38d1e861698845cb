#pragma once
// The calibration station's run (docs/station.md): the plan's positions reached one by one (commanded or
// announced, controller.hpp), the stream read until the case is at rest at the commanded angles (settling),
// the plan's repeats taken, each position checked against the positions so far (its spread against the
// pooled noise; its field magnitude and field-gravity angle against the joint fit so far) and taken again
// when disturbed, and every finished position appended to the session file (session_writer.hpp), so that an
// interrupted run resumes from the positions it lacks.

#include "compasscal/core/model.hpp"
#include "compasscal/core/session.hpp"
#include "compasscal/io/csv.hpp"
#include "compasscal/station/channel.hpp"
#include "compasscal/station/controller.hpp"
#include "compasscal/station/session_writer.hpp"

#include <atomic>
#include <chrono>
#include <optional>
#include <string>
#include <vector>

namespace compasscal::station {

struct StationOptions {
  int repeats = 20;               ///< readings per position
  double settle_s = 1.0;          ///< the case at rest this long before readings are taken (stream time, t_s)
  double encoder_tol_deg = 0.01;  ///< encoders within this of the commanded angles (commanded positions)
  /// At rest: the means of the settling window's two halves agree within this many standard errors on
  /// every sensor axis (a case still moving shows a trend), and, once the noise is known from the positions
  /// so far, the window's spread is at most spread_ratio times it.
  double trend_sigma = 4.0;
  double spread_ratio = 3.0;  ///< a position's repeat spread over the pooled noise above which it is re-taken
  /// A position is re-taken when its calibrated field magnitude (or field-gravity angle) departs from the
  /// other positions' median by more than the larger of this floor and robust_sigma robust standard
  /// deviations of theirs.
  double magnitude_tol = 0.01;  ///< fraction of the field
  double dip_tol_deg = 0.3;
  double robust_sigma = 6.0;
  int refit_every = 12;         ///< the joint fit so far is redone after this many new positions
  int max_retakes = 3;          ///< a position still disturbed after this many re-takes is kept, with a note
  double retake_pause_s = 2.0;  ///< the n-th re-take of a position waits 2^(n-1) times this (stream time)
  double move_timeout_s = 120.0;            ///< wall seconds for a commanded move to be reported done
  double mount_timeout_s = 600.0;           ///< wall seconds for a turn of the case
  double settle_timeout_s = 60.0;           ///< wall seconds for the case to come to rest at a position
  double stream_timeout_s = 10.0;           ///< wall seconds without a line: the stream is lost
  io::SessionReadOptions read;              ///< the stream's columns and units
  const std::atomic<bool>* stop = nullptr;  ///< set (e.g. by SIGINT): the run ends after no more writes

  bool validate(std::string* error) const;
};

/// What a live view shows (view.hpp).
struct StationStatus {
  std::string state;        ///< waiting, mounting, moving, settling, reading, fitting, done, stopped
  std::string instruction;  ///< the operator's words for the position or turn in progress
  int done = 0, total = 0;  ///< positions complete in the session, and in the plan
  int position = 0;
  std::string phase, mounting;
  Vec3 target_deg = Vec3::Zero();
  bool has_enc = false;
  Vec3 enc_deg = Vec3::Zero();  ///< the last encoder reading
  int readings = 0, repeats = 0;
  int retakes = 0;          ///< re-takes so far in this run
  double elapsed_s = 0.0;   ///< wall seconds since the start
  double remaining_s = -1;  ///< estimate; -1 unknown
  std::string controller;
};

class StationObserver {
 public:
  virtual ~StationObserver() = default;
  virtual void status(const StationStatus& s) = 0;
  virtual void log(const std::string& line) = 0;
};

/// The times of one position (wall seconds, and the stream's own time when it has t_s).
struct PositionTiming {
  int position = 0;
  double travel_s = 0.0, settle_s = 0.0, reading_s = 0.0;                          ///< wall
  double stream_travel_s = -1.0, stream_settle_s = -1.0, stream_reading_s = -1.0;  ///< t_s; -1 without
};

struct StationResult {
  bool complete = false;  ///< every position of the plan is in the session
  std::string stopped;    ///< why the run ended early ("interrupted", a StationError's message)
  std::vector<PositionTiming> timings;
  int retakes = 0;
  std::vector<std::string> retake_reasons;  ///< "position 17 (sweep_y): field magnitude ..."
  double seconds = 0.0;
};

/// Runs the plan. `writer` holds the session (created or resumed); positions it already holds are not
/// taken again. Throws io::InputError for bad data in the stream (a malformed reading or reply); a lost
/// stream, a controller that does not answer in time, a failed command and `options.stop` end the run
/// with result.stopped set (the session complete up to its last finished position).
StationResult run_station(const Plan& plan, Channel& stream, Controller& controller, SessionWriter& writer,
                          const StationOptions& options, StationObserver* observer = nullptr);

}  // namespace compasscal::station
