// compasscal station against compasscal simulate --station, as a production line runs them: over TCP and a
// pty, interrupted (SIGINT, SIGKILL, the pty closed) and resumed, with a disturbance, with a command
// template, and with controllers that never answer or answer garbage. Small plans, the simulated table far
// faster than real time (--speed): each run takes a second or two.

#include "compasscal/core/model.hpp"
#include "compasscal/io/compass_json.hpp"
#include "compasscal/io/csv.hpp"
#include "compasscal/sim/station_sim.hpp"
#include "compasscal/station/verdict.hpp"
#include "support/background.hpp"
#include "support/cli.hpp"
#include "support/html.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <map>
#include <random>
#include <set>
#include <sstream>
#include <thread>

extern char** environ;

namespace compasscal {
namespace {

using test::Background;
using test::CliResult;
using test::run_cli;
using test::ScratchDir;
using test::slurp;
using Clock = std::chrono::steady_clock;

/// Positions complete in a session file (rows / repeats), read as it grows.
int positions_in(const std::string& path, int repeats) {
  std::ifstream in(path);
  std::string l;
  int rows = 0;
  while (std::getline(in, l))
    if (!l.empty() && l[0] >= '0' && l[0] <= '9') ++rows;
  return rows / repeats;
}

/// Waits (at most 30 s) until the session holds `n` positions.
bool wait_for_positions(const std::string& path, int repeats, int n) {
  const auto deadline = Clock::now() + std::chrono::seconds(30);
  while (Clock::now() < deadline) {
    if (positions_in(path, repeats) >= n) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));  // polling a file: there is no event
  }
  return false;
}

/// The paper's compass without quantisation, as write_plan's unit.json.
Compass unquantised_paper() {
  Compass c = paper_compass();
  c.mag.resolution_lsb = c.acc.resolution_lsb = 0.0;
  return c;
}

/// A small plan: 12 designed positions in three mountings and an eval set of 36 (48 positions, 5 readings);
/// and the compass, the paper's without quantisation (on so few readings, quantised repeats at an axis's
/// largest value would look clipped to the calibration's check).
void write_plan(const ScratchDir& dir) {
  const CliResult r = run_cli("plan --positions 12 --eval-step 90 --repeats 5 --out plan.csv", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  dir.write("unit.json", io::compass_to_json(unquantised_paper()));
}

nlohmann::json calibration(const ScratchDir& dir, const std::string& path) {
  return nlohmann::json::parse(slurp(dir.file(path)));
}

constexpr const char* kFast = "--speed 400";
/// Faster still, for runs that are not interrupted: the simulated station's readings do not depend on the
/// wall clock (its commands take effect at its next reading; each reading's noise is keyed by its count), so
/// the speed changes only how long the test takes.
constexpr const char* kFaster = "--speed 1500";

/// A reading of a table this test plays, as a stream line: with the encoders (the header
/// t_s,enc_x_deg,enc_y_deg,enc_z_deg,mag_x,...,acc_z) or without them (t_s,mag_x,...,acc_z).
std::string stream_line(const StationSample& r, bool enc) {
  std::ostringstream o;
  o.precision(10);
  o << r.t_s;
  if (enc) o << ',' << r.enc_deg.x() << ',' << r.enc_deg.y() << ',' << r.enc_deg.z();
  o << ',' << r.mag.x() << ',' << r.mag.y() << ',' << r.mag.z() << ',' << r.acc.x() << ',' << r.acc.y() << ','
    << r.acc.z() << '\n';
  return o.str();
}
constexpr const char* kEncHeader = "t_s,enc_x_deg,enc_y_deg,enc_z_deg,mag_x,mag_y,mag_z,acc_x,acc_y,acc_z\n";
constexpr const char* kNoEncHeader = "t_s,mag_x,mag_y,mag_z,acc_x,acc_y,acc_z\n";

TEST(StationCli, CommandsTheSimulatedStationOverTcpAndCalibratesAsCalibrateDoes) {
  ScratchDir dir;
  write_plan(dir);
  Background sim(
      std::string("simulate --station --compass unit.json --seed 3 --listen tcp:127.0.0.1:0 ") + kFaster, dir,
      "sim.err");
  const std::string port = sim.line();
  ASSERT_TRUE(port.starts_with("tcp:127.0.0.1:")) << port << slurp(dir.file("sim.err"));
  const CliResult r = run_cli(
      "station --plan plan.csv --from " + port + " --platform line --out unit1 --unit SN1 --batch batch.csv",
      dir);
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("48 of 48 positions"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("PASS unit SN1"), std::string::npos) << r.out;
  for (const char* f : {"session.csv", "calibration.json", "evaluation.txt", "report.html",
                        "certificate.json", "station.log"})
    EXPECT_TRUE(std::filesystem::exists(dir.path() / "unit1" / f)) << f;
  // The calibration is calibrate --method joint's on the same file, to the last digit.
  const CliResult c = run_cli("calibrate --method joint unit1/session.csv --out joint.json", dir);
  ASSERT_EQ(c.code, 0) << c.err;
  nlohmann::json a = calibration(dir, "unit1/calibration.json"), b = calibration(dir, "joint.json");
  for (auto* j : {&a, &b}) (*j)["quality"]["joint"].erase("solve_seconds");
  EXPECT_EQ(a["magnetometer"], b["magnetometer"]);
  EXPECT_EQ(a["accelerometer"], b["accelerometer"]);
  EXPECT_EQ(a["platform"], b["platform"]);
  EXPECT_EQ(a["quality"], b["quality"]);
  // One line per unit in the batch log, with the platform errors the joint fit estimated.
  const io::CsvTable log = io::parse_csv(slurp(dir.file("batch.csv")), "batch.csv");
  ASSERT_EQ(log.rows.size(), 1u);
  EXPECT_EQ(log.rows[0][0], "SN1");
  EXPECT_GT(std::stod(log.rows[0][std::size_t(log.column("platform_base_tilt_x_std_deg"))]), 0.0);
}

TEST(StationCli, ResumesAfterSigkillSigintAndAClosedPty) {
  ScratchDir dir;
  write_plan(dir);
  // The simulated station on a pty; a first station run killed outright after a few positions.
  auto sim = std::make_unique<Background>(
      std::string("simulate --station --compass unit.json --seed 5 --pty ") + kFast, dir, "sim.err");
  std::string dev = sim->line();
  ASSERT_TRUE(dev.starts_with("/dev/pts/")) << dev;
  const std::string session = dir.file("u/session.csv");
  const std::string station = " --platform line --out u --stream-timeout 5 --move-timeout 5";
  {
    Background st("station --plan plan.csv --from " + dev + station, dir, "st1.err");
    ASSERT_TRUE(wait_for_positions(session, 5, 3));
    st.signal(SIGKILL);
    EXPECT_EQ(st.wait(), 128 + SIGKILL);
  }
  const int after_kill = positions_in(session, 5);
  EXPECT_NO_THROW(io::read_session(session));  // valid as the kill left it
  // Resumed, then interrupted with SIGINT (Ctrl-C): exit 130, the positions so far kept.
  {
    Background st("station --resume --plan plan.csv --from " + dev + station, dir, "st2.err");
    ASSERT_TRUE(wait_for_positions(session, 5, after_kill + 3));
    st.signal(SIGINT);
    EXPECT_EQ(st.wait(), 130) << slurp(dir.file("st2.err"));
    EXPECT_NE(slurp(dir.file("st2.err")).find("continue with --resume"), std::string::npos);
  }
  EXPECT_NO_THROW(io::read_session(session));
  const int after_int = positions_in(session, 5);
  EXPECT_GE(after_int, after_kill + 3);
  // Resumed again, and the pty closed under it (the device gone): exit 1, the stream named.
  {
    Background st("station --resume --plan plan.csv --from " + dev + station, dir, "st3.err");
    ASSERT_TRUE(wait_for_positions(session, 5, after_int + 2));
    sim.reset();  // SIGKILL: its side of the pty closes
    EXPECT_EQ(st.wait(), 1);
    // Read (the stream ended) or written (the next command could not be sent), the device is named.
    const std::string err = slurp(dir.file("st3.err"));
    EXPECT_TRUE(err.find(dev + ": the stream ended") != std::string::npos ||
                err.find(dev + ": cannot send") != std::string::npos)
        << err;
  }
  EXPECT_NO_THROW(io::read_session(session));
  // A new simulated station (a new pty), and the last resume completes the plan.
  sim = std::make_unique<Background>(
      std::string("simulate --station --compass unit.json --seed 6 --pty ") + kFast, dir, "sim2.err");
  dev = sim->line();
  const CliResult r =
      run_cli("station --resume --plan plan.csv --from serial:" + dev + ":115200" + station, dir);
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  EXPECT_EQ(positions_in(session, 5), 48);
  const Session s = io::read_session(session);
  EXPECT_EQ(s.readings.size(), 48u * 5u);
  // The final calibration agrees with an uninterrupted run within its standard errors.
  Background sim3(
      std::string("simulate --station --compass unit.json --seed 7 --listen tcp:127.0.0.1:0 ") + kFaster, dir,
      "sim3.err");
  const std::string port = sim3.line();
  ASSERT_EQ(run_cli("station --plan plan.csv --from " + port + " --platform line --out whole", dir).code, 0);
  const nlohmann::json a = calibration(dir, "u/calibration.json"),
                       b = calibration(dir, "whole/calibration.json");
  for (int i = 0; i < 3; ++i) {
    const double sa = a["quality"]["magnetometer"]["axes"][i]["bias_std"];
    const double sb = b["quality"]["magnetometer"]["axes"][i]["bias_std"];
    const double da = a["magnetometer"]["bias_lsb"][i], db = b["magnetometer"]["bias_lsb"][i];
    EXPECT_LT(std::abs(da - db), 4.0 * std::hypot(sa, sb)) << "bias " << i;
  }
}

/// Runs the simulated station (seed 8, kFaster, `sim_extra`) and a station on it into `out`; the station's
/// exit code.
int run_on_simulated_station(const ScratchDir& dir, const std::string& sim_extra, const std::string& out) {
  Background sim(std::string("simulate --station --compass unit.json --seed 8 --listen tcp:127.0.0.1:0 ") +
                     kFaster + " " + sim_extra,
                 dir, out + ".sim.err");
  const CliResult r =
      run_cli("station --plan plan.csv --from " + sim.line() + " --platform line --out " + out, dir);
  EXPECT_EQ(r.code, 0) << r.out << r.err;
  return r.code;
}

/// The heading error's RMS over the eval positions of a station's session against the truth.
double heading_rms(const ScratchDir& dir, const std::string& d) {
  const CliResult e = run_cli(
      "evaluate --cal " + d + "/calibration.json " + d + "/session.csv --truth unit.json --json", dir);
  EXPECT_EQ(e.code, 0) << e.err;
  return nlohmann::json::parse(e.out)["overall"]["heading_error_deg"]["all"]["rms"].get<double>();
}

/// A session's readings by position.
std::map<int, std::vector<Reading>> by_position(const std::string& path) {
  std::map<int, std::vector<Reading>> m;
  for (const Reading& r : io::read_session(path).readings) m[r.position].push_back(r);
  return m;
}

TEST(StationCli, RetakesADisturbedPosition) {
  ScratchDir dir;
  write_plan(dir);
  // The same seed and speed for the clean run and the disturbed ones: the simulated station's readings are
  // those of its commands (the k-th reading after the n-th command), whatever the wall clock, so the
  // sessions differ only in the disturbed position's readings and the calibrations only by its re-take.
  ASSERT_EQ(run_on_simulated_station(dir, "", "clean"), 0);
  // A 5 % disturbance for 8 s, from 0.5 s after the table's arrival, over the readings of the 8th move: a
  // calibration position, read before the first fit, so flagged by the fit at 12 positions, taken out of the
  // file and taken again at the end.
  ASSERT_EQ(run_on_simulated_station(dir, "--disturb-move 8 --disturb-size 0.05 --disturb-seconds 8", "d"),
            0);
  const std::string log = slurp(dir.file("d/station.log"));
  EXPECT_NE(log.find("re-take position"), std::string::npos) << log;
  EXPECT_NE(log.find("a disturbance of the field?"), std::string::npos) << log;
  const auto clean = by_position(dir.file("clean/session.csv")), d = by_position(dir.file("d/session.csv"));
  ASSERT_EQ(d.size(), clean.size());
  int differ = 0;
  for (const auto& [pos, rows] : d) {
    ASSERT_EQ(rows.size(), 5u) << pos;
    differ += (rows[0].mag - clean.at(pos)[0].mag).norm() > 0.01;
  }
  EXPECT_EQ(differ, 1);  // the re-taken position, nothing else
  // Against the truth, the heading error is that of the undisturbed run (within 1.2 x; measured 0.94-1.07
  // over seeds 1-8; 2-10 x with the disturbed readings kept, --max-retakes 0).
  const double rms_clean = heading_rms(dir, "clean");
  EXPECT_LT(heading_rms(dir, "d"), 1.2 * rms_clean);
  // At the 30th move (an eval position, after the first fit): flagged as it is read, and taken again after
  // a pause of the stream's time.
  ASSERT_EQ(run_on_simulated_station(dir, "--disturb-move 30 --disturb-size 0.05 --disturb-seconds 8", "e"),
            0);
  EXPECT_NE(slurp(dir.file("e/station.log")).find("(again after 2 s)"), std::string::npos);
  EXPECT_LT(heading_rms(dir, "e"), 1.2 * rms_clean);
}

TEST(StationCli, ControllersThatNeverAnswerOrAnswerGarbageEndClearly) {
  ScratchDir dir;
  write_plan(dir);
  {
    Background sim(
        std::string("simulate --station --compass unit.json --listen tcp:127.0.0.1:0 --fault silent ") +
            kFast,
        dir, "sim.err");
    const CliResult r = run_cli(
        "station --plan plan.csv --from " + sim.line() + " --platform line --out s --move-timeout 0.5", dir);
    EXPECT_EQ(r.code, 1);
    EXPECT_NE(r.err.find("stopped: no end of the move to position"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("holds 0 of 48 positions"), std::string::npos) << r.err;
  }
  {
    Background sim(
        std::string("simulate --station --compass unit.json --listen tcp:127.0.0.1:0 --fault garbage ") +
            kFast,
        dir, "sim.err");
    const CliResult r =
        run_cli("station --plan plan.csv --from " + sim.line() + " --platform line --out g", dir);
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find("is neither a reading, the header again, nor a reply"), std::string::npos) << r.err;
  }
  EXPECT_NO_THROW(io::read_plan(dir.file("plan.csv")));
  EXPECT_TRUE(std::filesystem::exists(dir.file("g/session.csv")));
}

TEST(StationCli, CommandTemplateWithAFifoStream) {
  // The stream from a FIFO, the table turned by a program per position: here the program writes the
  // command to a file, and this test plays the table, reading it.
  std::signal(SIGPIPE, SIG_IGN);  // the table's writes end with a failed write when the station is done
  ScratchDir dir;
  ASSERT_EQ(run_cli("plan --positions 12 --no-eval --mountings 0 --repeats 5 --out plan.csv", dir).code, 0);
  const std::string fifo = dir.file("stream.fifo"), target = dir.file("target.txt");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  Background st(
      "station --plan plan.csv --from stream.fifo --platform 'cmd:echo {x} {y} {z} > target.txt.tmp && "
      "mv target.txt.tmp target.txt' --out c --stream-timeout 5",
      dir, "st.err");
  std::thread table([&] {
    std::ofstream out(fifo);  // opens when the station opens its end
    StationSimulator sim(unquantised_paper(), StationSimOptions{});
    out << kEncHeader;
    std::string last;
    for (int k = 0; k < 200000 && out; ++k) {
      const double t = k / 20.0;
      if (k % 10 == 0) {
        std::ifstream in(target);
        std::string cmd;
        std::getline(in, cmd);
        if (!cmd.empty() && cmd != last) {
          std::istringstream s(cmd);
          Vec3 e;
          s >> e.x() >> e.y() >> e.z();
          sim.move_to(t, e);
          last = cmd;
        }
      }
      out << stream_line(sim.sample(t), true);
      out.flush();  // a pipe: the station reads as it comes; a full pipe holds the table back
    }
  });
  const int code = st.wait();
  table.join();  // ends when the station closes its end (the write fails)
  EXPECT_EQ(code, 0) << slurp(dir.file("st.err"));
  EXPECT_EQ(positions_in(dir.file("c/session.csv"), 5), 12);
  EXPECT_NE(slurp(dir.file("c/station.log")).find("the command 'echo {x} {y} {z}"), std::string::npos);
}

TEST(StationCli, AUnitThatMissesItsSpecificationGetsAFailCertificate) {
  ScratchDir dir;
  write_plan(dir);
  // A level heading error of 0.0001 deg no unit meets on 5 readings a position; a noise limit it meets.
  dir.write("spec.json",
            R"({"format": "compasscal-spec/1", "heading_max_level_deg": 0.0001, "mag_noise_max_lsb": 50})");
  Background sim(
      std::string("simulate --station --compass unit.json --seed 3 --listen tcp:127.0.0.1:0 ") + kFaster, dir,
      "sim.err");
  const CliResult r = run_cli("station --plan plan.csv --from " + sim.line() +
                                  " --platform line --out u --unit SN7 --spec spec.json --batch batch.csv",
                              dir);
  ASSERT_EQ(r.code, 3) << r.out << r.err;  // docs/station.md: exit 3 when the unit fails
  EXPECT_NE(r.err.find("unit SN7 fails its specification"), std::string::npos) << r.err;
  EXPECT_NE(r.out.find("FAIL unit SN7"), std::string::npos) << r.out;
  // The certificate: the failure named with its figure, limit and uncertainty.
  const nlohmann::json cert = nlohmann::json::parse(slurp(dir.file("u/certificate.json")));
  EXPECT_EQ(cert["verdict"], "fail");
  ASSERT_EQ(cert["failures"].size(), 1u);
  EXPECT_TRUE(cert["failures"][0].get<std::string>().starts_with("heading_max_level_deg "))
      << cert["failures"];
  const nlohmann::json& level = cert["figures"]["heading_max_level_deg"];
  const double value = level["value"], uncertainty = level["uncertainty"];
  EXPECT_GT(value, 0.0001);
  EXPECT_GT(uncertainty, 0.0);
  EXPECT_EQ(level["limit"], 0.0001);
  EXPECT_EQ(level["pass"], false);
  EXPECT_EQ(cert["figures"]["mag_noise_lsb"]["pass"], true);
  EXPECT_TRUE(cert["figures"]["heading_max_tilted60_deg"]["limit"].is_null());
  // The batch log's line: the verdict, the failing figure, its value and uncertainty.
  const io::CsvTable log = io::parse_csv(slurp(dir.file("batch.csv")), "batch.csv");
  ASSERT_EQ(log.rows.size(), 1u);
  auto field = [&](const char* c) { return log.rows[0][std::size_t(log.column(c))]; };
  EXPECT_EQ(field("unit"), "SN7");
  EXPECT_EQ(field("verdict"), "fail");
  EXPECT_EQ(field("failures"), "heading_max_level_deg");
  EXPECT_DOUBLE_EQ(std::stod(field("heading_max_level_deg")), value);
  EXPECT_DOUBLE_EQ(std::stod(field("heading_max_level_deg_std")), uncertainty);
  // The report carries the certificate first: the verdict, the failure, each figure with its uncertainty.
  namespace html = test::html;
  const auto page = html::parse(slurp(dir.file("u/report.html")));
  std::vector<std::string> sections;
  for (const html::Element* e : html::by_tag(*page, "section")) sections.push_back(e->attribute("id"));
  const auto certificate_at = std::find(sections.begin(), sections.end(), "certificate");
  ASSERT_NE(certificate_at, sections.end());
  EXPECT_LT(certificate_at, std::find(sections.begin(), sections.end(), "summary"));
  const html::Element* section = html::by_id(*page, "certificate");
  bool fail_shown = false;
  for (const html::Element* b : html::by_tag(*section, "strong")) fail_shown |= html::text(*b) == "FAIL";
  EXPECT_TRUE(fail_shown) << html::text(*section);
  bool failure_listed = false;
  for (const html::Element* li : html::by_tag(*section, "li"))
    failure_listed |= html::text(*li).starts_with("heading_max_level_deg ");
  EXPECT_TRUE(failure_listed) << html::text(*section);
  const auto tables = html::tables(*section);
  ASSERT_EQ(tables.size(), 1u);
  const html::Table& t = tables[0];
  const auto number = [&](const char* column) {
    const std::vector<double> n = html::numbers(t.cell("heading_max_level_deg", column));
    return n.empty() ? std::nan("") : n[0];
  };
  // The value to its 4 significant digits, the uncertainty to its 2.
  constexpr double kFourDigits = 1e-3, kTwoDigits = 1e-2;
  EXPECT_NEAR(number("value"), value, kFourDigits * value);
  EXPECT_NEAR(number("uncertainty"), uncertainty, kTwoDigits * uncertainty);
  EXPECT_DOUBLE_EQ(number("limit"), 0.0001);
  EXPECT_EQ(t.cell("heading_max_level_deg", "verdict"), "fail");
}

TEST(StationCli, AMalformedSpecificationIsRefusedBeforeAnythingRuns) {
  ScratchDir dir;
  write_plan(dir);
  const std::pair<const char*, const char*> bad[] = {
      {R"({"format": "compasscal-spec/1", "heading_max_levle_deg": 0.1})",
       "heading_max_levle_deg: unknown key"},
      {R"({"format": "compasscal-spec/1", "heading_max_level_deg": -0.1})",
       "heading_max_level_deg: expected a positive number"},
      {R"({"format": "compasscal-spec/1", "mag_noise_max_lsb": NaN})", "not valid JSON"},
      {R"({"format": "compasscal-spec/1", "mag_noise_max_lsb": 1e999})",
       "not valid JSON: [json.exception.out_of_range.406] number overflow parsing '1e999'"},
      {R"({"format": "compasscal-spec/1"})", "no limits"}};
  for (const auto& [text, message] : bad) {
    dir.write("spec.json", text);
    // Nothing listens on the source: a run that got as far as opening it would say so.
    const CliResult r = run_cli(
        "station --plan plan.csv --from tcp:127.0.0.1:1 --platform line --out u --unit SN1 --spec spec.json",
        dir);
    EXPECT_EQ(r.code, 2) << text << r.err;
    EXPECT_NE(r.err.find("spec.json: "), std::string::npos) << text << r.err;
    EXPECT_NE(r.err.find(message), std::string::npos) << text << r.err;
    EXPECT_FALSE(std::filesystem::exists(dir.file("u"))) << text;  // no session folder made
    EXPECT_FALSE(std::filesystem::exists(dir.file("batch.csv"))) << text;
  }
}

/// A batch log as stations write it (station::append_batch_line), of `units` units: the base tilt x drifting
/// by 0.01 deg a unit (20 standard errors of one unit's), the other platform errors steady; the units in
/// `fail_level` fail the level heading limit, unit 5 the noise limit too.
std::vector<station::Certificate> write_batch(const std::string& path, int units,
                                              const std::set<int>& fail_level) {
  std::vector<station::Certificate> out;
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n(0.0, 1.0);
  station::Specification spec;
  spec.heading_max_level_deg = 0.05;
  spec.mag_noise_max_lsb = 2.5;
  for (int k = 0; k < units; ++k) {
    station::UnitFigures f;
    const double level = fail_level.contains(k) ? 0.06 + 0.001 * k : 0.02 + 0.001 * k;
    f.figures = {{"heading_max_level_deg", level, 0.01, {}, true},
                 {"heading_max_tilted60_deg", 0.05 + 0.002 * k, 0.02, {}, true},
                 {"calibration_own_max_deg", 0.015, 0.001, {}, true},
                 {"mag_noise_lsb", k == 5 ? 3.0 : 2.0, 0.02, {}, true},
                 {"acc_noise_lsb", 1.0, 0.01, {}, true}};
    for (const char* name : kPlatformErrorNames) {
      const std::string e = name;
      const double sd = e.starts_with("mount") ? 0.0 : 0.0005;  // a held error: std 0, not watched
      const double v = e == "base_tilt_x" ? 0.005 + 0.01 * k : 0.002 + sd * n(rng);
      f.platform.push_back({e, v, sd, sd > 0.0});
    }
    out.push_back(station::judge("SN" + std::to_string(k), "2024-01-01T00:00:00Z", spec, f));
    station::append_batch_line(path, out.back());
  }
  return out;
}

TEST(BatchCli, SummarisesABatchAndPlotsItsTrends) {
  ScratchDir dir;
  const auto units = write_batch(dir.file("batch.csv"), 12, {2, 9});
  const CliResult r = run_cli("batch batch.csv --html batch.html", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  // The verdicts and the failures by cause.
  EXPECT_NE(r.out.find("batch: 12 units, 9 pass, 3 fail"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("failed on heading_max_level_deg: 2 units"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("failed on mag_noise_lsb: 1 units"), std::string::npos) << r.out;
  // Each figure's distribution, read back from its row: n, min, median, max, mean, std.
  auto row = [&](const std::string& name) {
    std::istringstream in(r.out.substr(r.out.find("\n" + name + " ") + 1));
    std::string n;
    std::vector<double> v(6);
    in >> n;
    for (double& x : v) in >> x;
    return v;
  };
  std::vector<double> level;
  for (const auto& c : units) level.push_back(c.figures.figures[0].value);
  std::sort(level.begin(), level.end());
  const std::vector<double> lv = row("heading_max_level_deg");
  EXPECT_EQ(lv[0], 12);
  EXPECT_NEAR(lv[1], level.front(), 1e-4);
  EXPECT_NEAR(lv[2], 0.5 * (level[5] + level[6]), 1e-4);
  EXPECT_NEAR(lv[3], level.back(), 1e-4);
  const std::vector<double> noise = row("mag_noise_lsb");
  EXPECT_NEAR(noise[1], 2.0, 1e-9);
  EXPECT_NEAR(noise[3], 3.0, 1e-9);
  EXPECT_NEAR(noise[4], (11 * 2.0 + 3.0) / 12, 1e-3);
  // The drifting base tilt is seen, the steady errors are not; the mount (held, std 0) is not watched.
  const std::size_t tilt = r.out.find("  base_tilt_x ");
  ASSERT_NE(tilt, std::string::npos) << r.out;
  EXPECT_NE(r.out.substr(tilt, r.out.find('\n', tilt) - tilt).find("DRIFT (seen after 5 units)"),
            std::string::npos)
      << r.out;
  for (const char* e : {"base_tilt_y", "nonperp_yz", "nonperp_xz", "nonperp_xy"}) {
    const std::size_t at = r.out.find(std::string("  ") + e + " ");
    ASSERT_NE(at, std::string::npos) << e << r.out;
    EXPECT_NE(r.out.substr(at, r.out.find('\n', at) - at).find(": steady"), std::string::npos) << e << r.out;
  }
  EXPECT_EQ(r.out.find("mount_x"), std::string::npos) << r.out;
  // The page: the summary, and per watched error a heading with its verdict, the slope, and a plot with a
  // marker and a 1-sigma bar per unit and the fitted line.
  const std::string html = slurp(dir.file("batch.html"));
  EXPECT_TRUE(html.starts_with("<!DOCTYPE html>"));
  EXPECT_NE(html.find("<pre>batch: 12 units, 9 pass, 3 fail"), std::string::npos);
  auto count = [](const std::string& s, const std::string& what) {
    std::size_t n = 0;
    for (std::size_t p = s.find(what); p != std::string::npos; p = s.find(what, p + 1)) ++n;
    return n;
  };
  EXPECT_EQ(count(html, "<svg"), 5u);
  EXPECT_EQ(count(html, "<circle"), 5u * 12u);
  const std::size_t h2 = html.find("<h2>base_tilt_x: drift</h2>");
  ASSERT_NE(h2, std::string::npos) << html;
  const std::size_t slope = html.find("<p>slope ", h2);
  ASSERT_NE(slope, std::string::npos);
  EXPECT_NEAR(std::stod(html.substr(slope + 9)), 0.01, 1e-4);  // deg per unit, as drawn
  const std::string plot = html.substr(h2, html.find("</svg>", h2) - h2);
  EXPECT_EQ(count(plot, "<circle"), 12u);
  EXPECT_EQ(count(plot, "<line"), 13u);  // 12 error bars and the trend line
  EXPECT_EQ(count(html, ": steady</h2>"), 4u);
  // --json: the same figures, machine-read.
  const CliResult j = run_cli("batch batch.csv --json", dir);
  ASSERT_EQ(j.code, 0) << j.err;
  const nlohmann::json b = nlohmann::json::parse(j.out);
  EXPECT_EQ(b["failed"], 3);
  EXPECT_EQ(b["failures_by_figure"]["heading_max_level_deg"], 2);
  EXPECT_EQ(b["trends"][0]["error"], "base_tilt_x");
  EXPECT_EQ(b["trends"][0]["alarm"], true);
  EXPECT_NEAR(b["trends"][0]["slope_deg_per_unit"].get<double>(), 0.01, 1e-4);
}

TEST(BatchCli, RefusesABadBatchLogNamingItsFileAndLine) {
  ScratchDir dir;
  write_batch(dir.file("good.csv"), 3, {});
  const std::string good = slurp(dir.file("good.csv"));
  const std::string header = good.substr(0, good.find('\n') + 1);
  const std::string rows = good.substr(header.size());
  auto refused = [&](const std::string& name, const std::string& text, const std::string& message) {
    dir.write(name, text);
    const CliResult r = run_cli("batch " + name + " --html out.html", dir);
    EXPECT_EQ(r.code, 2) << name << r.out;
    EXPECT_NE(r.err.find(message), std::string::npos) << name << ": " << r.err;
    EXPECT_TRUE(r.out.empty()) << r.out;
    EXPECT_FALSE(std::filesystem::exists(dir.file("out.html"))) << name;
  };
  std::string no_verdict = header;
  no_verdict.replace(no_verdict.find(",verdict,"), 9, ",result,");
  refused("missing.csv", no_verdict + rows, "missing.csv:1: missing column 'verdict'");
  std::string nan = rows;
  const std::size_t third = nan.find('\n', nan.find('\n') + 1) + 1;  // the third unit, on line 4
  const std::size_t fig = nan.find(",pass,,", third) + 7;
  nan.replace(fig, nan.find(',', fig) - fig, "nan");
  refused("nan.csv", header + nan, "nan.csv:4: column 'heading_max_level_deg': 'nan' is not a finite number");
  refused("empty.csv", "", "empty.csv: no header row");
  refused("short.csv", header + "SN9,2024-01-01T00:00:00Z,pass\n", "short.csv:2: 3 fields");
  std::string verdict = rows;
  verdict.replace(verdict.find(",pass,"), 6, ",maybe,");
  refused("verdict.csv", header + verdict, "verdict.csv:2: verdict 'maybe': expected pass or fail");
}

TEST(StationCli, AStreamLostMidRunEndsClearlyAndResumes) {
  ScratchDir dir;
  write_plan(dir);
  Background sim(
      std::string("simulate --station --compass unit.json --seed 4 --listen tcp:127.0.0.1:0 ") + kFaster, dir,
      "sim.err");
  const std::string port = sim.line();
  const std::string session = dir.file("u/session.csv");
  {
    Background st("station --plan plan.csv --from " + port + " --platform line --out u --stream-timeout 0.5",
                  dir, "st1.err");
    ASSERT_TRUE(wait_for_positions(session, 5, 4));
    sim.signal(SIGSTOP);  // the device hangs: its connection stays open, no line comes
    EXPECT_EQ(st.wait(), 1);
    sim.signal(SIGCONT);
  }
  const std::string err = slurp(dir.file("st1.err"));
  EXPECT_NE(err.find(port + ": no line for 0.5 s while waiting for"), std::string::npos) << err;
  EXPECT_NE(err.find("(the stream is lost)"), std::string::npos) << err;
  const int kept = positions_in(session, 5);
  EXPECT_GE(kept, 4);
  EXPECT_NE(err.find(fmt::format("holds {} of 48 positions (continue with --resume)", kept)),
            std::string::npos)
      << err;
  EXPECT_NO_THROW(io::read_session(session));
  // The device goes on and takes the next connection: the resumed run completes the plan.
  const CliResult r =
      run_cli("station --resume --plan plan.csv --from " + port + " --platform line --out u", dir);
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  EXPECT_EQ(io::read_session(session).readings.size(), 48u * 5u);
  EXPECT_NE(slurp(dir.file("u/station.log")).find(fmt::format("{} of 48 positions complete", kept)),
            std::string::npos);
}

/// Whether a station's output line announces a position ("position 3 (design): set x 90.0°, y ..."), and
/// its angles.
bool announced(const std::string& line, Vec3* e) {
  const std::size_t at = line.find("): set x ");
  return line.starts_with("position ") && at != std::string::npos &&
         std::sscanf(line.c_str() + at, "): set x %lf\u00b0, y %lf\u00b0, z %lf\u00b0", &e->x(), &e->y(),
                     &e->z()) == 3;
}

/// Plays an operator at a simulated table: writes its readings to `stream` (with the encoders or without),
/// reads the station's announcements from its standard output, sets each position by hand (the table moved
/// to the announced angles plus `hand`), turns the case when asked, and confirms on `confirm` (a line) a turn
/// when it is done and, without encoders, a position when the table is at rest there. Returns what it set,
/// by announcement, and checks that the station never announces a step before the last was confirmed.
std::vector<Vec3> play_operator(Background& station, const std::string& stream, int confirm, bool enc,
                                const Vec3& hand) {
  std::vector<Vec3> set;
  std::ofstream out(stream);  // opens when the station opens its end
  StationSimulator sim(unquantised_paper(), StationSimOptions{});
  out << (enc ? kEncHeader : kNoEncHeader);
  double confirm_at = -1.0;  // a confirmation due at this stream time
  std::string line;
  for (int k = 0; k < 400000 && out; ++k) {
    const double t = k / 20.0;
    while (station.poll_line(line, 0)) {
      Vec3 e;
      const bool position = announced(line, &e), mounting = line.starts_with("mounting ");
      if (position || mounting) {
        EXPECT_LT(confirm_at, 0.0) << "announced before the last step was confirmed: " << line;
      }
      if (position) {
        set.push_back(e + hand);
        const double arrival = sim.move_to(t, set.back());
        if (!enc) confirm_at = arrival + 2.0;  // at rest (ring time 0.3 s)
      } else if (mounting) {
        const std::string m = line.substr(9, line.find(':') - 9);
        confirm_at = sim.mount(t, m) + 0.5;
      }
    }
    if (confirm_at >= 0.0 && t >= confirm_at) {
      EXPECT_EQ(::write(confirm, "\n", 1), 1);
      confirm_at = -1.0;
    }
    out << stream_line(sim.sample(t), enc);
    out.flush();  // a pipe: the station reads as it comes; a full pipe holds the table back
  }
  return set;
}

/// A station run on plan.csv in `dir` with positions announced (no --platform), the stream on a FIFO, the
/// confirmations on another (--confirm-from), and play_operator as the operator; its exit code, and what
/// the operator set.
std::pair<int, std::vector<Vec3>> run_with_an_operator(const ScratchDir& dir, bool enc, const Vec3& hand) {
  std::signal(SIGPIPE, SIG_IGN);  // the table's writes end with a failed write when the station is done
  EXPECT_EQ(::mkfifo(dir.file("stream.fifo").c_str(), 0600), 0);
  EXPECT_EQ(::mkfifo(dir.file("confirm.fifo").c_str(), 0600), 0);
  // The confirmations' writer open before the station opens its end (which then never reads an end of file).
  const int confirm = ::open(dir.file("confirm.fifo").c_str(), O_RDWR | O_CLOEXEC);
  EXPECT_GE(confirm, 0);
  Background st(
      "station --plan plan.csv --from stream.fifo --confirm-from confirm.fifo --out op --stream-timeout 5",
      dir, "st.err");
  std::vector<Vec3> set = play_operator(st, dir.file("stream.fifo"), confirm, enc, hand);
  const int code = st.wait();
  ::close(confirm);
  EXPECT_EQ(code, 0) << slurp(dir.file("st.err"));
  return {code, std::move(set)};
}

TEST(StationCli, AnnouncesPositionsToAnOperatorAndReadsTheEncoders) {
  ScratchDir dir;
  ASSERT_EQ(run_cli("plan --positions 12 --no-eval --repeats 5 --out plan.csv", dir).code, 0);
  const Plan plan = io::read_plan(dir.file("plan.csv"));
  // The operator's hand sets each stage a little off the announced angle (within the 0.5 deg allowed).
  const Vec3 hand(0.2, -0.15, 0.1);
  const auto [code, set] = run_with_an_operator(dir, true, hand);
  ASSERT_EQ(code, 0);
  const std::string log = slurp(dir.file("op/station.log"));
  EXPECT_NE(log.find("the stream's encoders confirm them, the turns of the case a line on confirm.fifo"),
            std::string::npos)
      << log;
  EXPECT_NE(log.find("mounting z180: turn the case 180° about z in its fixture"), std::string::npos) << log;
  // Every position announced once, in the plan's mountings; the session records what the encoders read.
  ASSERT_EQ(set.size(), 12u);
  const auto rows = by_position(dir.file("op/session.csv"));
  ASSERT_EQ(rows.size(), 12u);
  std::set<std::string> mountings;
  for (const PlanPosition& p : plan.positions) {
    const Reading& r = rows.at(p.position).front();
    mountings.insert(r.mounting);
    EXPECT_EQ(r.mounting, is_first_mounting(p.mounting) ? "0" : p.mounting);
    EXPECT_LT((r.enc_deg - (p.enc_deg + hand)).cwiseAbs().maxCoeff(), 1e-3) << p.position;
  }
  EXPECT_EQ(mountings.size(), 3u);
  EXPECT_TRUE(std::filesystem::exists(dir.file("op/calibration.json")));
}

TEST(StationCli, AnOperatorConfirmsEachPositionWithoutEncoders) {
  ScratchDir dir;
  ASSERT_EQ(run_cli("plan --positions 12 --no-eval --mountings 0 --repeats 5 --out plan.csv", dir).code, 0);
  const Plan plan = io::read_plan(dir.file("plan.csv"));
  const auto [code, set] = run_with_an_operator(dir, false, Vec3::Zero());
  ASSERT_EQ(code, 0);
  EXPECT_NE(
      slurp(dir.file("op/station.log")).find("positions announced and confirmed by a line on confirm.fifo"),
      std::string::npos);
  ASSERT_EQ(set.size(), 12u);
  // Without encoders the session records the plan's angles, and the readings are those at the position
  // (read after the confirmation): the calibration fits them.
  const auto rows = by_position(dir.file("op/session.csv"));
  ASSERT_EQ(rows.size(), 12u);
  for (const PlanPosition& p : plan.positions)
    EXPECT_EQ(rows.at(p.position).front().enc_deg, p.enc_deg) << p.position;
  const nlohmann::json cal = calibration(dir, "op/calibration.json");
  EXPECT_LT(cal["quality"]["joint"]["chi2_per_dof"].get<double>(), 2.0) << cal["quality"]["joint"];
}

}  // namespace
}  // namespace compasscal
