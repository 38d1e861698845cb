// compasscal station, compasscal batch, and the simulated station of compasscal simulate --station
// (docs/station.md).

#include "commands.hpp"

#include "compasscal/calibration/methods.hpp"
#include "compasscal/io/calibration_json.hpp"
#include "compasscal/io/errors.hpp"
#include "compasscal/io/evaluation_json.hpp"
#include "compasscal/io/files.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/station_sim.hpp"
#include "compasscal/station/batch.hpp"
#include "compasscal/station/channel.hpp"
#include "compasscal/station/controller.hpp"
#include "compasscal/station/sim_device.hpp"
#include "compasscal/station/station.hpp"
#include "compasscal/station/verdict.hpp"
#include "compasscal/station/view.hpp"
#include "compasscal/version.hpp"

#include <fmt/chrono.h>
#include <fmt/format.h>

#include <atomic>
#include <charconv>
#include <csignal>
#include <ctime>
#include <filesystem>
#include <fstream>

namespace compasscal::cli {

namespace fs = std::filesystem;

namespace {

std::atomic<bool> g_stop{false};
extern "C" void request_stop(int) {
  g_stop.store(true);
}

/// SIGINT, SIGTERM and SIGHUP end the run at its next step (the session complete up to its last finished
/// position); SIGPIPE is ignored (a closed connection is an error of the write, not the end of the program).
class StopOnSignals {
 public:
  StopOnSignals() {
    struct sigaction sa {};
    sa.sa_handler = request_stop;
    sigemptyset(&sa.sa_mask);
    for (int i = 0; i < 3; ++i) ::sigaction(kSignals[i], &sa, &old_[i]);
    std::signal(SIGPIPE, SIG_IGN);
  }
  ~StopOnSignals() { restore(); }
  void restore() {
    if (restored_) return;
    for (int i = 0; i < 3; ++i) ::sigaction(kSignals[i], &old_[i], nullptr);
    restored_ = true;
  }

 private:
  static constexpr int kSignals[3] = {SIGINT, SIGTERM, SIGHUP};
  struct sigaction old_[3]{};
  bool restored_ = false;
};

std::string utc_now() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  ::gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

/// The station's log file: every log line with its time, appended (a resumed run adds to it).
class FileLog final : public station::StationObserver {
 public:
  explicit FileLog(const std::string& path) : out_(path, std::ios::app) {}
  void status(const station::StationStatus&) override {}
  void log(const std::string& line) override {
    out_ << utc_now() << ' ' << line << '\n';
    out_.flush();
  }

 private:
  std::ofstream out_;
};

int plan_repeats_or(const Plan& plan, int fallback) {
  const auto it = plan.metadata.find("repeats");
  if (it == plan.metadata.end()) return fallback;
  int n = 0;
  const std::string& v = it->second;
  auto [p, ec] = std::from_chars(v.data(), v.data() + v.size(), n);
  return ec == std::errc() && p == v.data() + v.size() && n >= 2 ? n : fallback;
}

struct Timing {
  double sum = 0.0;
  int n = 0;
  void add(double x) {
    if (x >= 0.0) {
      sum += x;
      ++n;
    }
  }
  double mean() const { return n ? sum / n : -1.0; }
};

/// The options of compasscal station.
struct StationOpts {
  std::string plan, from, platform, out = "station", unit, spec, batch, confirm_from = station::kTerminal;
  bool resume = false, view = false;
  int repeats = 0;
  station::StationOptions st;
  SessionInput input;
};

/// The options of compasscal station, bound to o's fields.
void add_station_options(CLI::App* sub, StationOpts* o) {
  sub->add_option("--plan", o->plan, "Plan file (CSV, compasscal plan)")->required();
  sub->add_option(
         "--from", o->from,
         "Where the readings come from: - (standard input), a file or FIFO, a terminal device (a pty), "
         "serial:DEVICE:BAUD, tcp:HOST:PORT")
      ->required();
  sub->add_option("--platform", o->platform,
                  "How positions are reached: line (the line protocol GOTO/AT on the --from device), "
                  "serial:DEVICE:BAUD or tcp:HOST:PORT (the line protocol on a controller of its own), "
                  "'cmd:PROGRAM {x} {y} {z}' (a command per position, its exit status awaited; {mounting} "
                  "if it turns the case too); default: announced to the operator");
  sub->add_option("--confirm-from", o->confirm_from,
                  "Where the operator confirms a position or a turn of the case with a line (Enter): a "
                  "terminal device or a FIFO")
      ->capture_default_str();
  sub->add_option("--out", o->out, "Folder of the session and its results (created when missing)")
      ->capture_default_str();
  sub->add_flag("--resume", o->resume, "Continue the session in --out from the positions it lacks");
  sub->add_flag("--view", o->view, "Serve a live page on 127.0.0.1 (its address printed first)");
  sub->add_option("--unit", o->unit, "The unit's serial number (the certificate and the batch log)");
  sub->add_option("--spec", o->spec, "Specification (JSON, compasscal-spec/1) the unit is judged against");
  sub->add_option("--batch", o->batch,
                  "Batch log the unit's line is appended to (default with --unit: batch.csv)");
  sub->add_option("--repeats", o->repeats, "Readings per position (default: the plan's '# repeats', else 20)")
      ->check(CLI::Range(2, kMaxRepeats));
  sub->add_option("--settle", o->st.settle_s, "Seconds at rest before a position is read (stream time)")
      ->capture_default_str()
      ->check(kFiniteNonNegative);
  sub->add_option("--encoder-tol", o->st.encoder_tol_deg, "Encoders within this of the command (deg)")
      ->capture_default_str()
      ->check(kFiniteNonNegative);
  sub->add_option("--move-timeout", o->st.move_timeout_s, "Wall seconds for a move to be reported done")
      ->capture_default_str()
      ->check(kFiniteNonNegative);
  sub->add_option("--settle-timeout", o->st.settle_timeout_s, "Wall seconds for the case to come to rest")
      ->capture_default_str()
      ->check(kFiniteNonNegative);
  sub->add_option("--stream-timeout", o->st.stream_timeout_s,
                  "Wall seconds without a line: the stream is lost")
      ->capture_default_str()
      ->check(kFiniteNonNegative);
  sub->add_option("--max-retakes", o->st.max_retakes, "Re-takes of a disturbed position before it is kept")
      ->capture_default_str()
      ->check(CLI::Range(0, 100));
  add_session_input_options(sub, o->input);
}

/// The session file's writer: the session in --out continued with --resume, else a new one.
station::SessionWriter open_session(const StationOpts& o, const Plan& plan, const std::string& session_path) {
  std::map<std::string, std::string> meta{{"format", "compasscal-session/1"},
                                          {"generator", fmt::format("compasscal {} station", kVersion)},
                                          {"plan", o.plan},
                                          {"repeats", std::to_string(o.st.repeats)}};
  if (!o.unit.empty()) meta["unit"] = o.unit;
  bool mountings = false;
  for (const PlanPosition& p : plan.positions) mountings |= !is_first_mounting(p.mounting);
  if (o.resume && fs::exists(session_path))
    return station::SessionWriter::resume(session_path, plan, o.st.repeats,
                                          {{"plan", o.plan},
                                           {"repeats", std::to_string(o.st.repeats)},
                                           {"unit", o.unit.empty() ? "(none)" : o.unit}});
  return station::SessionWriter::create(session_path, meta, mountings);
}

/// How positions are reached (--platform).
std::unique_ptr<station::Controller> make_controller(const StationOpts& o, station::Channel* stream) {
  if (o.platform.empty()) return station::make_operator_controller(o.confirm_from);
  if (o.platform == "line") return station::make_line_controller(stream);
  if (o.platform.starts_with("cmd:"))
    return station::make_command_controller(o.platform.substr(4), o.confirm_from);
  if (o.platform.starts_with("tcp:") || o.platform.starts_with("serial:"))
    return station::make_line_controller(nullptr, station::Channel::open(o.platform));
  throw io::InputError(
      fmt::format("--platform '{}': expected line, serial:DEVICE:BAUD, tcp:HOST:PORT or "
                  "'cmd:PROGRAM {{x}} {{y}} {{z}}'",
                  o.platform));
}

/// The time per position, logged.
void log_timings(const station::StationResult& res, station::ViewFanout* views) {
  Timing travel, settle, reading, wall;
  bool stream_time = false;
  for (const station::PositionTiming& t : res.timings) {
    stream_time |= t.stream_travel_s >= 0.0;
    travel.add(t.stream_travel_s >= 0.0 ? t.stream_travel_s : t.travel_s);
    settle.add(t.stream_settle_s >= 0.0 ? t.stream_settle_s : t.settle_s);
    reading.add(t.stream_reading_s >= 0.0 ? t.stream_reading_s : t.reading_s);
    wall.add(t.travel_s + t.settle_s + t.reading_s);
  }
  if (!res.timings.empty())
    views->log(
        fmt::format("{} positions in {:.1f} s; per position ({}): travel {:.2f} s, settling {:.2f} s, "
                    "readings {:.2f} s; {:.3f} s of wall time; {} re-takes",
                    res.timings.size(), res.seconds, stream_time ? "the stream's time" : "wall time",
                    travel.mean(), settle.mean(), reading.mean(), wall.mean(), res.retakes));
}

/// The finished session, exactly as calibrate --method joint, evaluate and report do it from the file; with
/// --unit, the unit judged and its certificate written.
void calibrate_and_judge(const StationOpts& o, const std::string& session_path,
                         const station::SessionWriter& writer,
                         const std::optional<station::Specification>& spec, station::WebView* web) {
  std::string error;
  const std::string cal_path = (fs::path(o.out) / "calibration.json").string();
  const SessionInput own;  // the session file is compasscal's own: no mapping
  const Session s = own.read(session_path);
  const std::unique_ptr<Calibrator> calibrator = make_calibrator("joint", MethodOptions{}, &error);
  const CalibrationResult r = calibrator->calibrate(s);
  if (!r.ok()) throw CommandFailure(fmt::format("station: the joint calibration is refused: {}", r.message));
  io::write_text_atomically(cal_path, io::calibration_to_json(r, calibration_source(s, session_path, own)));
  const EvaluatedSession e = load_and_evaluate(cal_path, session_path, "", true, 0.03, own);
  const std::string table = io::evaluation_table(e.ev, e.budget ? &*e.budget : nullptr);
  io::write_text_atomically((fs::path(o.out) / "evaluation.txt").string(), table);
  const std::string report_path = (fs::path(o.out) / "report.html").string();
  if (o.unit.empty()) {
    write_report(e, cal_path, session_path, "", report_path);
    io::write_standard_output(io::calibration_summary(r) + table);
    return;
  }
  const auto u = e.record ? io::uncertainty_of(*e.record) : std::nullopt;
  if (!u || !e.budget) throw CommandFailure("station: the calibration file has no uncertainties to judge by");
  const station::UnitFigures figs = station::unit_figures(e.cal, *u, e.ev, *e.budget, int(s.readings.size()),
                                                          int(writer.complete().size()));
  const station::Certificate cert =
      station::judge(o.unit, utc_now(), spec.value_or(station::Specification{}), figs);
  report::ReportVerdict verdict{cert.unit, cert.time, cert.pass, cert.failures, {}};
  for (const station::Figure& f : cert.figures.figures)
    verdict.rows.push_back({f.name, f.value, f.uncertainty, f.limit, f.pass});
  write_report(e, cal_path, session_path, "", report_path, &verdict);
  io::write_standard_output(io::calibration_summary(r) + table);
  io::write_text_atomically((fs::path(o.out) / "certificate.json").string(), station::certificate_json(cert));
  station::append_batch_line(o.batch, cert);
  io::write_standard_output(station::certificate_text(cert));
  if (web) web->set_verdict(cert.pass ? "PASS" : "FAIL: " + cert.failures.front());
  if (spec && !cert.pass) throw ExitCode(3, fmt::format("station: unit {} fails its specification", o.unit));
}

}  // namespace

void add_station(CLI::App& app) {
  auto o = std::make_shared<StationOpts>();
  CLI::App* sub = app.add_subcommand(
      "station",
      "Run the calibration station: each position of a plan reached, read at rest, recorded "
      "crash-safe; then the joint calibration, its evaluation, the report and the unit's verdict");
  add_station_options(sub, o.get());
  sub->callback([o] {
    std::string error;
    const Plan plan = io::read_plan(o->plan);
    o->st.repeats = o->repeats > 0 ? o->repeats : plan_repeats_or(plan, 20);
    o->st.read = o->input.read_options();
    if (!o->st.validate(&error)) throw io::InputError("station: " + error);
    std::optional<station::Specification> spec;
    if (!o->spec.empty()) spec = station::read_specification(o->spec);
    if (spec && o->unit.empty()) throw io::InputError("station: --spec judges a unit: give its --unit");
    if (!o->unit.empty() && o->batch.empty()) o->batch = "batch.csv";
    std::error_code ec;
    fs::create_directories(o->out, ec);
    if (!fs::is_directory(o->out))
      throw io::InputError(fmt::format("--out {}: cannot create the folder: {}", o->out, ec.message()));
    const std::string session_path = (fs::path(o->out) / "session.csv").string();

    station::SessionWriter writer = open_session(*o, plan, session_path);

    StopOnSignals signals;
    o->st.stop = &g_stop;
    std::unique_ptr<station::Channel> stream = station::Channel::open(o->from);
    std::unique_ptr<station::Controller> controller = make_controller(*o, stream.get());
    station::ViewFanout views;
    station::TextView text(stdout, ::isatty(STDOUT_FILENO) == 1);
    FileLog file_log((fs::path(o->out) / "station.log").string());
    views.add(&text);
    views.add(&file_log);
    std::unique_ptr<station::WebView> web;
    if (o->view) {
      web = std::make_unique<station::WebView>();
      fmt::print("view: {}\n", web->url());
      std::fflush(stdout);
      views.add(web.get());
    }
    for (const std::string& r : writer.repairs()) views.log("resume: " + r);

    const station::StationResult res =
        station::run_station(plan, *stream, *controller, writer, o->st, &views);
    text.finish();
    log_timings(res, &views);
    if (!res.complete) {
      note("compasscal: station: stopped: {}; {} holds {} of {} positions (continue with --resume)\n",
           res.stopped, session_path, writer.complete().size(), plan.positions.size());
      if (res.stopped == "interrupted") throw ExitCode(130, "station: interrupted");
      throw CommandFailure("station: the session is incomplete");
    }
    signals.restore();

    calibrate_and_judge(*o, session_path, writer, spec, web.get());
  });
}

// ---- the simulated station ------------------------------------------------------------------------------

struct SimulatedStationFlags {
  StationSimOptions sim;
  station::SimDeviceOptions device;
  bool pty = false;
};

std::shared_ptr<SimulatedStationFlags> add_simulated_station_options(CLI::App* sub, CLI::Option* station) {
  auto f = std::make_shared<SimulatedStationFlags>();
  const std::string st = "Station: ";
  sub->add_option("--speed", f->device.speed, st + "simulated seconds per wall second")
      ->capture_default_str()
      ->check(kFiniteNonNegative)
      ->needs(station);
  CLI::Option* pty = sub->add_flag("--pty", f->pty, st + "serve on a pty (the default)")->needs(station);
  sub->add_option("--listen", f->device.listen, st + "serve on tcp:127.0.0.1:PORT (0: any free port)")
      ->needs(station)
      ->excludes(pty);
  sub->add_option("--reading-rate", f->sim.rate_hz, st + "readings per second")
      ->capture_default_str()
      ->needs(station);
  sub->add_option("--slew", f->sim.slew_deg_per_s, st + "speed of the table's stages (deg/s)")
      ->capture_default_str()
      ->needs(station);
  sub->add_option("--disturb-move", f->sim.disturb_move,
                  st + "a field disturbance at the n-th move (1 the first; 0 none)")
      ->needs(station);
  sub->add_option("--disturb-size", f->sim.disturb_size, st + "the disturbance, a fraction of the field")
      ->capture_default_str()
      ->needs(station);
  sub->add_option("--disturb-seconds", f->sim.disturb_seconds, st + "how long the disturbance lasts")
      ->capture_default_str()
      ->needs(station);
  sub->add_option("--fault", f->device.fault, st + "a faulty controller: silent or garbage")->needs(station);
  return f;
}

void run_simulated_station(const SimulatedStationFlags& flags, const Compass& truth, std::uint64_t seed) {
  SimulatedStationFlags f = flags;
  f.sim.seed = seed;
  f.device.pty = f.device.listen.empty();
  std::string error;
  if (!f.sim.validate(&error) || !f.device.validate(&error))
    throw io::InputError("simulate --station: " + error);
  StopOnSignals signals;
  f.device.stop = &g_stop;
  station::serve_simulated_station(truth, f.sim, f.device,
                                   [](const std::string& where) { io::write_standard_output(where + "\n"); });
}

// ---- batch ---------------------------------------------------------------------------------------------

void add_batch(CLI::App& app) {
  struct Opts {
    std::string log, html;
    double z = station::BatchOptions{}.z_alarm;
    bool json = false;
  };
  auto o = std::make_shared<Opts>();
  CLI::App* sub = app.add_subcommand(
      "batch",
      "Summarise a batch log (batch.csv): each figure's distribution, the failures, and the trend of "
      "the platform's own errors across the units");
  sub->add_option("log", o->log, "Batch log (CSV) the station appends to")->required();
  sub->add_option("--html", o->html, "Write the trend plots to this HTML page");
  sub->add_option("--z", o->z, "Alarm when a trend's slope exceeds this many standard errors")
      ->capture_default_str()
      ->check(kFiniteNonNegative);
  sub->add_flag("--json", o->json, "Print JSON instead of the text summary");
  sub->callback([o] {
    station::BatchOptions bo;
    bo.z_alarm = o->z;
    const station::BatchLog log = station::read_batch_log(o->log);
    const station::BatchSummary s = station::summarise_batch(log, bo);
    io::write_standard_output(o->json ? station::batch_json(s) : station::batch_text(s));
    if (!o->html.empty()) io::write_text_atomically(o->html, station::batch_html(log, s));
  });
}

}  // namespace compasscal::cli
