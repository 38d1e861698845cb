#pragma once
// The subcommands of the compasscal tool, one file each (cmd_<name>.cpp). Each registers itself on the app;
// its callback throws io::InputError for bad input (exit 2) and CommandFailure when a computation fails (exit
// 1).

#include "compasscal/calibration/log_thinning.hpp"
#include "compasscal/core/session.hpp"
#include "compasscal/evaluation/calibration_diff.hpp"
#include "compasscal/evaluation/error_budget.hpp"
#include "compasscal/evaluation/evaluation.hpp"
#include "compasscal/io/calibration_record.hpp"
#include "compasscal/io/csv.hpp"
#include "compasscal/report/html_report.hpp"
#include "compasscal/sim/handheld.hpp"

#include <fmt/format.h>
#include <CLI/CLI.hpp>

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace compasscal::cli {

/// Registers every subcommand (and --version) on `app`.
void add_commands(CLI::App& app);
/// Runs the command line; the exit code (0; 1 computation refused or standard output failed; 2 bad input).
int run(int argc, char** argv);

/// A computation that could not be done (a refusal with its reason): exit code 1, nothing written.
class CommandFailure : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A run that ends with an exit code of its own (docs/station.md: 3 for a unit that fails its specification,
/// 130 for a station interrupted), its message on standard error.
class ExitCode : public std::runtime_error {
 public:
  ExitCode(int code, const std::string& what) : std::runtime_error(what), code_(code) {}
  int code() const { return code_; }

 private:
  int code_;
};

/// A CLI11 check: a finite number >= 0.
inline const CLI::Validator kFiniteNonNegative(
    [](std::string& v) {
      try {
        std::size_t n = 0;
        const double x = std::stod(v, &n);
        if (n == v.size() && std::isfinite(x) && x >= 0.0) return std::string();
      } catch (...) {
      }
      return std::string("must be a finite number >= 0, not '") + v.substr(0, 64) + "'";
    },
    "FLOAT >= 0");

/// A CLI11 check: a finite number > 0 (the value quoted short, never a range of 309 digits).
inline const CLI::Validator kFinitePositive(
    [](std::string& v) {
      try {
        std::size_t n = 0;
        const double x = std::stod(v, &n);
        if (n == v.size() && std::isfinite(x) && x > 0.0) return std::string();
      } catch (...) {
      }
      return std::string("must be a finite number > 0, not '") + v.substr(0, 64) + "'";
    },
    "FLOAT > 0");

/// A CLI11 check: a whole number >= 0 written in decimal digits ("-1" is not wrapped to 2^64 - 1).
inline const CLI::Validator kNonNegativeInteger(
    [](std::string& v) {
      const bool digits =
          !v.empty() && v.size() <= 20 && v.find_first_not_of("0123456789") == std::string::npos;
      return digits ? std::string()
                    : std::string("must be a whole number >= 0, not '") + v.substr(0, 64) + "'";
    },
    "INT >= 0");

/// Writes a diagnostic (a warning, a "wrote FILE" line, an error) to standard error. A diagnostic that cannot
/// be written (standard error full or closed) is dropped: it must never change the outcome of a run.
void diagnose(const std::string& text) noexcept;
template <typename... T>
void note(fmt::format_string<T...> format, T&&... args) {
  diagnose(fmt::format(format, std::forward<T>(args)...));
}

/// A bar of progress (`done` of `total`, with a caption such as "3.1 of 12.0 MB") on standard error, when
/// standard error is a terminal, the output does not go to that terminal too, and the total is known;
/// nothing otherwise. It appears once a run has taken a fifth of a second, is redrawn at most ten times a
/// second and is erased by finish().
class ProgressBar {
 public:
  using Caption = std::function<std::string(std::uint64_t done, std::uint64_t total)>;
  ProgressBar(std::uint64_t total, bool to_stdout, Caption caption)
      : enabled_(total > 0 && ::isatty(STDERR_FILENO) == 1 && !(to_stdout && ::isatty(STDOUT_FILENO) == 1)),
        total_(total),
        caption_(std::move(caption)),
        last_(Clock::now() + std::chrono::milliseconds(100)) {}

  void update(std::uint64_t done) {
    if (!enabled_) return;
    const auto now = Clock::now();
    if (now - last_ < std::chrono::milliseconds(100)) return;
    last_ = now;
    const double f = std::min(1.0, double(done) / double(total_));
    constexpr int kWidth = 32;
    fmt::print(stderr, "\r[{:<{}}] {:3.0f} %  {}", std::string(std::size_t(f * kWidth), '#'), kWidth,
               100.0 * f, caption_(done, total_));
    std::fflush(stderr);
    shown_ = true;
  }
  void finish() {
    if (shown_) fmt::print(stderr, "\r{:72}\r", "");
  }

 private:
  using Clock = std::chrono::steady_clock;
  bool enabled_;
  bool shown_ = false;
  std::uint64_t total_;
  Caption caption_;
  Clock::time_point last_;
};

/// Reads a compass file (or a built-in name) as the CLI does: unknown keys are named on standard error.
Compass load_compass(const std::string& path_or_name);
/// The same for a compass file's text already read (e.g. from standard input).
Compass load_compass_text(const std::string& text, const std::string& path);
/// The calibration file's record from its text (its warnings printed as load_compass's).
io::CalibrationRecord load_record_text(const std::string& text, const std::string& path);

void add_plan(CLI::App& app);
void add_simulate(CLI::App& app);
void add_apply(CLI::App& app);
void add_export(CLI::App& app);
void add_demo(CLI::App& app);
void add_calibrate(CLI::App& app);
void add_evaluate(CLI::App& app);
void add_diff(CLI::App& app);
void add_compare(CLI::App& app);

/// How a session file is read, as every command that reads one takes it: --columns, --acc-unit,
/// --acc-convention, --mag-unit (docs/formats.md, "Session files from other tools").
struct SessionInput {
  std::string columns;
  std::string acc_unit = "g";
  std::string acc_convention = "specific-force";
  std::string mag_unit;
  std::string gyr_unit;  ///< of gyr_* columns: rad/s or deg/s; empty: the file's "# gyr_unit:" line
  /// The reading options these give; throws io::InputError naming the flag for a malformed --columns.
  io::SessionReadOptions read_options() const;
  /// The session at `path` read with them; a missing mag_x column whose header has another tool's names
  /// gets the --columns to pass.
  Session read(const std::string& path) const;
  /// The same, read reading by reading: a hand-held log (no platform or reference columns) held in bounded
  /// memory by a LogThinner (HH15), what it did in *summary; other sessions whole.
  Session read_thinned(const std::string& path, const LogThinningOptions& thinning,
                       LogThinningSummary* summary) const;
  /// The session's source keys (session_columns, session_acc_unit, ...) for a calibration file, when not
  /// the defaults.
  void describe(std::map<std::string, std::string>& source) const;
  /// Throws io::InputError when the calibration file at cal_path records a session read with other units or
  /// another accelerometer convention than these (its `source.session_*` keys; absent keys: the defaults).
  void check_against_calibration(const std::string& cal_path) const;

 private:
  template <class Read>
  Session with_mapping_hint(Read&& read) const;
};
/// Adds the hand-held simulator's options (--samples, --pose-readings, --pose-twice, --surface-tilt,
/// --pose-placement, --coverage, --disturbed-fraction, --disturbance, --motion, --rate) to a subcommand.
std::vector<CLI::Option*> add_handheld_options(CLI::App* sub, HandheldOptions& h);

/// Adds the four options to a subcommand.
void add_session_input_options(CLI::App* sub, SessionInput& in);
/// Adds --platform-std (the error budget's 1-sigma of each platform error not estimated, deg) to `evaluate`
/// and `report`.
void add_platform_std_option(CLI::App* sub, double& platform_std_deg);

/// Throws io::InputError unless the session has platform and accelerometer columns.
void require_platform_session(const Session& s, const std::string& path);

/// What `evaluate` and `report` both read and compute: the calibration (and its file's text, empty for a
/// built-in compass), the optional truth, the session, the evaluation and, when the calibration file reports
/// its uncertainties, the error budget.
struct EvaluatedSession {
  Compass cal;
  std::optional<io::CalibrationRecord> record;  ///< the calibration file (none for a built-in compass)
  std::optional<Compass> truth;
  Session session;
  Evaluation ev;
  std::optional<ErrorBudget> budget;
};
/// `session`: the session already read from session_path (standard input can be read once), else read here.
EvaluatedSession load_and_evaluate(const std::string& cal_path, const std::string& session_path,
                                   const std::string& truth_path, bool eval_phase_only,
                                   double platform_std_deg, const SessionInput& input = {},
                                   const Session* session = nullptr);
/// The calibration file's "source" object for a session read from `path` (what `calibrate` writes).
std::map<std::string, std::string> calibration_source(const Session& s, const std::string& path,
                                                      const SessionInput& input);
/// Writes the HTML report of an evaluated session to `out_path` with its figures' CSV files beside it (what
/// `report` writes; with a unit's verdict, the station's certificate first); returns the number of CSV
/// files.
std::size_t write_report(const EvaluatedSession& e, const std::string& cal_path,
                         const std::string& session_path, const std::string& truth_path,
                         const std::string& out_path, const report::ReportVerdict* verdict = nullptr);
std::string diff_to_json(const CalibrationDiff& d);
std::string diff_table(const CalibrationDiff& d);
void add_response(CLI::App& app);
void add_report(CLI::App& app);
/// `station` and `batch` (cmd_station.cpp).
void add_station(CLI::App& app);
void add_batch(CLI::App& app);
/// The options of `simulate --station` (cmd_station.cpp): added to `sub`, each needing `station`; run()
/// serves the simulated station.
struct SimulatedStationFlags;
std::shared_ptr<SimulatedStationFlags> add_simulated_station_options(CLI::App* sub, CLI::Option* station);
void run_simulated_station(const SimulatedStationFlags& flags, const Compass& truth, std::uint64_t seed);

}  // namespace compasscal::cli
