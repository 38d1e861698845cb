#include "commands.hpp"

#include "compasscal/core/lag.hpp"
#include "compasscal/evaluation/error_budget.hpp"
#include "compasscal/evaluation/evaluation.hpp"
#include "compasscal/evaluation/reference.hpp"
#include "compasscal/io/calibration_json.hpp"
#include "compasscal/io/columns.hpp"
#include "compasscal/io/compass_json.hpp"
#include "compasscal/io/csv.hpp"
#include "compasscal/io/csv_stream.hpp"
#include "compasscal/io/errors.hpp"
#include "compasscal/io/evaluation_json.hpp"
#include "compasscal/io/files.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <memory>
#include <optional>

namespace compasscal::cli {

io::SessionReadOptions SessionInput::read_options() const {
  io::SessionReadOptions r;
  try {
    r.columns = io::ColumnMapping::parse(columns);
  } catch (const io::InputError& e) {
    throw io::InputError(std::string("--columns: ") + e.what());
  }
  r.acc_scale = *io::acc_unit_scale(acc_unit);  // CLI11 checked the name
  r.acc_convention = *io::acc_convention_from_string(acc_convention);
  r.mag_unit = mag_unit;
  r.gyr_unit = gyr_unit;
  return r;
}

template <class Read>
Session SessionInput::with_mapping_hint(Read&& read) const {
  try {
    return read();
  } catch (const io::InputError& e) {
    const std::string what = e.what();
    if (columns.empty() && what.find("with the column mapping ") != std::string::npos)
      throw io::InputError(what + " (--columns " + what.substr(what.rfind(' ') + 1) + ")");
    throw;
  }
}

Session SessionInput::read(const std::string& path) const {
  const io::SessionReadOptions r = read_options();
  return with_mapping_hint([&] { return io::read_session(path, r); });
}

Session SessionInput::read_thinned(const std::string& path, const LogThinningOptions& thinning,
                                   LogThinningSummary* summary) const {
  const io::SessionReadOptions r = read_options();
  return with_mapping_hint([&] {
    io::SessionStreamReader reader(path, r);
    const Session& head = reader.head();
    Reading reading;
    if (head.has_platform || head.has_reference()) {
      // A platform's positions, or reference attitudes (the joint method's), are held whole.
      Session s = head;
      while (reader.next(reading)) s.readings.push_back(std::move(reading));
      io::check_repeats_agree(s);
      summary->log_readings = summary->held_readings = s.readings.size();
      return s;
    }
    LogThinner thinner(head, thinning);
    while (reader.next(reading)) thinner.add(std::move(reading));
    Session s = thinner.finish(head);
    *summary = thinner.summary();
    return s;
  });
}

void SessionInput::describe(std::map<std::string, std::string>& source) const {
  if (!columns.empty()) source["session_columns"] = columns;
  if (acc_unit != "g") source["session_acc_unit"] = acc_unit;
  if (acc_convention != "specific-force") source["session_acc_convention"] = acc_convention;
  if (!mag_unit.empty()) source["session_mag_unit"] = mag_unit;
}

void SessionInput::check_against_calibration(const std::string& cal_path) const {
  if (cal_path.empty() || cal_path == "-") return;
  std::string text;
  try {
    text = io::read_text(cal_path);
  } catch (const std::exception&) {
    return;  // a built-in compass's name, or a file the loader reports on
  }
  const nlohmann::json doc = nlohmann::json::parse(text, nullptr, false);
  if (!doc.is_object() || !doc.contains("source") || !doc["source"].is_object()) return;
  const nlohmann::json& src = doc["source"];
  auto recorded = [&](const char* key, const std::string& fallback) {
    const auto it = src.find(key);
    return it != src.end() && it->is_string() ? it->get<std::string>() : fallback;
  };
  auto normal = [](std::string u) { return u == "m/s^2" ? std::string("m/s2") : u; };
  const std::string cal_acc = normal(recorded("session_acc_unit", "g")), here_acc = normal(acc_unit);
  if (cal_acc != here_acc)
    throw io::InputError(
        fmt::format("{}: the calibration was made from a session whose accelerometer was in {} "
                    "(source.session_acc_unit), "
                    "and this session's is read as {}: give --acc-unit {} (or recalibrate)",
                    io::display_name(cal_path), cal_acc, here_acc, cal_acc));
  const std::string cal_conv = recorded("session_acc_convention", "specific-force");
  if (cal_conv != acc_convention)
    throw io::InputError(fmt::format(
        "{}: the calibration was made with the accelerometer read as {} (source.session_acc_convention), and "
        "this session's is read as {}: give --acc-convention {}",
        io::display_name(cal_path), cal_conv, acc_convention, cal_conv));
  const std::string cal_mag = recorded("session_mag_unit", "");
  if (!mag_unit.empty() && !cal_mag.empty() && cal_mag != mag_unit)
    throw io::InputError(
        fmt::format("{}: the calibration was made from a magnetometer in {} (source.session_mag_unit), and "
                    "this session's "
                    "is given as {}: the offsets would be applied in the wrong unit",
                    io::display_name(cal_path), cal_mag, mag_unit));
}

void add_platform_std_option(CLI::App* sub, double& platform_std_deg) {
  sub->add_option(
         "--platform-std", platform_std_deg,
         "1-sigma of each platform error the calibration did not estimate, for the error budget, deg (the "
         "paper's platform: about 0.03); a joint calibration's estimated errors come from its covariance")
      ->capture_default_str()
      ->check(kFiniteNonNegative);
}

void add_session_input_options(CLI::App* sub, SessionInput& in) {
  sub->add_option("--columns", in.columns,
                  "The file's names for compasscal's columns, e.g. mag_x=mx,mag_y=my,mag_z=mz,acc_x=ax,... "
                  "(also t_s, pose, position, phase, enc_*_deg, mounting)");
  sub->add_option("--acc-unit", in.acc_unit,
                  "Unit of the file's acc_* columns: g (or raw LSB) or m/s2 (scaled to g on reading)")
      ->capture_default_str()
      ->check(CLI::IsMember({"g", "m/s2", "m/s^2"}));
  sub->add_option("--acc-convention", in.acc_convention,
                  "What the accelerometer reports: specific-force (compasscal's: -1 g on z when level, z "
                  "down) or gravity (the gravity vector: +1 g on the axis pointing down; negated on reading)")
      ->capture_default_str()
      ->check(CLI::IsMember({"specific-force", "gravity"}));
  sub->add_option("--mag-unit", in.mag_unit,
                  "Unit of the file's mag_* columns (uT, gauss, counts, ...): a label carried into the "
                  "calibration file; no range is assumed of it");
  sub->add_option(
         "--gyr-unit", in.gyr_unit,
         "Unit of the file's optional gyr_* columns: rad/s or deg/s (default: its '# gyr_unit:' line; "
         "kept in rad/s)")
      ->check(CLI::IsMember({"rad/s", "deg/s"}));
}

void require_platform_session(const Session& s, const std::string& path) {
  if (!s.has_platform)
    throw io::InputError(
        fmt::format("{}: no platform columns (position, enc_x_deg, enc_y_deg, enc_z_deg): the "
                    "evaluation needs the platform's attitude as its reference",
                    io::display_name(path)));
  if (!s.has_acc)
    throw io::InputError(
        fmt::format("{}: no accelerometer columns (acc_x, acc_y, acc_z): the evaluation compensates "
                    "tilt with the calibrated accelerometer",
                    io::display_name(path)));
}

EvaluatedSession load_and_evaluate(const std::string& cal_path, const std::string& session_path,
                                   const std::string& truth_path, bool eval_phase_only,
                                   double platform_std_deg, const SessionInput& input,
                                   const Session* session) {
  EvaluatedSession e;
  if (auto builtin = builtin_compass(cal_path)) {
    e.cal = *builtin;
  } else {
    e.record = load_record_text(io::read_text(cal_path), cal_path);  // read once: it may be standard input
    e.cal = e.record->result.compass;
  }
  if (!truth_path.empty()) e.truth = load_compass(truth_path);
  e.session = session ? *session : input.read(session_path);
  require_platform_session(e.session, session_path);
  EvaluationOptions eo;
  eo.truth = e.truth ? &*e.truth : nullptr;
  eo.eval_phase_only = eval_phase_only;
  e.ev = evaluate(e.cal, e.session, eo);
  if (e.ev.positions.empty())
    throw CommandFailure(fmt::format("{}: no positions to evaluate", io::display_name(session_path)));
  if (auto u = e.record ? io::uncertainty_of(*e.record) : std::nullopt) {
    u->platform_std_deg = platform_std_deg;
    e.budget = predict_error_budget(e.cal, *u, e.ev, !e.truth);
  }
  return e;
}

namespace {

/// `evaluate` against the session's reference attitudes (docs/reference-attitudes.md).
void evaluate_against_reference_attitudes(const std::string& cal_path, const Session& session,
                                          const std::string& session_path,
                                          const ReferenceEvaluationOptions& ro, bool json) {
  Compass cal;
  if (auto builtin = builtin_compass(cal_path))
    cal = *builtin;
  else
    cal = load_compass_text(io::read_text(cal_path), cal_path);
  const ReferenceEvaluation ev = evaluate_against_reference(cal, session, ro);
  if (!ev.ok) throw CommandFailure(fmt::format("{}: {}", io::display_name(session_path), ev.message));
  fmt::print("{}", json ? io::reference_evaluation_to_json(ev) : io::reference_evaluation_table(ev));
}

}  // namespace

void add_evaluate(CLI::App& app) {
  struct Opts {
    std::string cal, session, truth;
    bool json = false, all_positions = false;
    double platform_std_deg = 0.03;
    SessionInput input;
    std::string against = "auto", tilt = "accelerometer", phase;
    double declination_deg = 0.0;
    bool declination_given = false;
    std::optional<double> mag_lag;
  };
  auto o = std::make_shared<Opts>();
  CLI::App* sub = app.add_subcommand(
      "evaluate", "Heading error at each stage of correction (raw, bias, bias_scale, all), by attitude");
  sub->add_option("--cal", o->cal, "Calibration (compass file, JSON)")->required();
  sub->add_option("session", o->session,
                  "Platform session, or a session with reference attitudes (CSV), or - for standard input")
      ->required();
  sub->add_option("--truth", o->truth,
                  "The simulated truth (compass file) as the reference instead of the platform");
  sub->add_flag("--json", o->json, "Print JSON instead of the table");
  sub->add_flag("--all-positions", o->all_positions, "Evaluate on every position, not only the eval phase");
  add_platform_std_option(sub, o->platform_std_deg);
  sub->add_option("--against", o->against,
                  "The reference: platform (the encoders), reference (the session's reference attitudes, "
                  "ref_heading_deg,... or ref_qw,...), or auto (the reference attitudes when the session has "
                  "them and no platform columns)")
      ->capture_default_str()
      ->check(CLI::IsMember({"auto", "platform", "reference"}));
  sub->add_option("--tilt", o->tilt,
                  "Against reference attitudes: the tilt from the calibrated accelerometer, or from the "
                  "reference's pitch and roll (only the magnetometer's calibration is judged)")
      ->capture_default_str()
      ->check(CLI::IsMember({"accelerometer", "reference"}));
  sub->add_option("--declination", o->declination_deg,
                  "Against reference attitudes: the angle from the reference's north to magnetic north, "
                  "clockwise, deg (default: estimated from the headings)")
      ->check(CLI::Range(-360.0, 360.0));
  sub->add_option("--phase", o->phase,
                  "Against reference attitudes: only the rows of this phase (e.g. moving)");
  sub->add_option("--mag-lag", o->mag_lag,
                  "Against reference attitudes: the magnetometer's readings taken at t + this lag, s, "
                  "interpolated in time as apply does (default: as recorded); needs a t_s column");
  add_session_input_options(sub, o->input);
  sub->callback([o, sub] {
    o->declination_given = sub->count("--declination") > 0;
    const bool reference_only =
        o->tilt != "accelerometer" || o->declination_given || !o->phase.empty() || o->mag_lag.has_value();
    std::optional<Session> read;
    if (o->against != "platform") {
      const Session& s = read.emplace(o->input.read(o->session));
      const bool use_reference = o->against == "reference" || (s.has_reference() && !s.has_platform);
      if (use_reference) {
        if (!o->truth.empty()) throw io::InputError("evaluate: --truth is for a platform reference");
        if (!s.has_reference())
          throw io::InputError(fmt::format(
              "{}: no reference attitude columns (ref_heading_deg, ref_pitch_deg, ref_roll_deg or ref_qw, "
              "ref_qx, ref_qy, ref_qz)",
              io::display_name(o->session)));
        ReferenceEvaluationOptions ro;
        ro.tilt = *reference_tilt_from_string(o->tilt);
        if (o->declination_given) ro.declination_deg = o->declination_deg;
        ro.phase = o->phase;
        if (o->mag_lag && !s.has_time)
          throw io::InputError(
              fmt::format("{}: --mag-lag needs times (a t_s column)", io::display_name(o->session)));
        evaluate_against_reference_attitudes(
            o->cal, o->mag_lag ? shift_magnetometer_by_lag(s, *o->mag_lag) : s, o->session, ro, o->json);
        return;
      }
    }
    if (reference_only)
      throw io::InputError(
          "evaluate: --tilt, --declination, --phase and --mag-lag are for a reference-attitude evaluation");
    const EvaluatedSession e = load_and_evaluate(o->cal, o->session, o->truth, !o->all_positions,
                                                 o->platform_std_deg, o->input, read ? &*read : nullptr);
    const ErrorBudget* b = e.budget ? &*e.budget : nullptr;
    const Evaluation& ev = e.ev;
    fmt::print("{}", o->json ? io::evaluation_to_json(ev, b) : io::evaluation_table(ev, b));
  });
}

}  // namespace compasscal::cli
