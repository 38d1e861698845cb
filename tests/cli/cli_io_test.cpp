// The compasscal tool's file handling, run as a user would (tests/support/cli.hpp): exit codes, stdin/stdout,
// reproducible sessions, and bad input refused with a message naming the file and the line or JSON path, with
// no output file created or clobbered and no temporary file left behind.

#include "support/cli.hpp"

#include "compasscal/core/heading.hpp"
#include "compasscal/io/compass_json.hpp"
#include "compasscal/io/csv.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"
#include "compasscal/version.hpp"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include "support/text.hpp"

#include <filesystem>
#include <functional>
#include <set>
#include <string>
#include <vector>

namespace compasscal::test {
namespace {

std::string truth_json() {
  return io::compass_to_json(paper_compass());
}

/// A small valid platform session (the default plan, one reading per position).
std::string good_session_csv() {
  return io::session_to_csv(simulate(paper_compass(), default_plan(), {1, 7}));
}

// ---- usage
// -----------------------------------------------------------------------------------------------------

TEST(CliIo, VersionPrintsTheVersionAndExitsZero) {
  ScratchDir dir;
  const CliResult r = run_cli("--version", dir);
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.out, std::string("compasscal ") + kVersion + "\n");
}

TEST(CliIo, EveryHelpExitsZero) {
  ScratchDir dir;
  for (const char* args :
       {"--help", "-h", "plan --help", "simulate --help", "apply --help", "demo --help", "apply -h"}) {
    const CliResult r = run_cli(args, dir);
    EXPECT_EQ(r.code, 0) << args << "\n" << r.err;
    EXPECT_TRUE(contains(r.out, "--")) << args << ": " << r.out;
  }
  EXPECT_TRUE(contains(run_cli("simulate --help", dir).out, "--seed"));
  EXPECT_TRUE(contains(run_cli("apply --help", dir).out, "--cal"));
  EXPECT_EQ(dir.count(), 0u);
}

TEST(CliIo, BadUsageExitsTwo) {
  ScratchDir dir;
  dir.write("truth.json", truth_json());
  for (const char* args :
       {"", "frobnicate", "plan --bogus", "--bogus", "simulate", "simulate --compass",
        "simulate --compass paper --repeats abc", "simulate --compass paper --repeats 0",
        "simulate --compass paper --seed -1x", "apply", "apply --cal truth.json --stage wrong",
        "plan --step 0", "plan extra_positional"}) {
    const CliResult r = run_cli(args, dir);
    EXPECT_EQ(r.code, 2) << "'" << args << "'\n" << r.out << r.err;
    EXPECT_FALSE(r.err.empty()) << args;
  }
  EXPECT_EQ(dir.count(), 1u);
}

// ---- the plan -> simulate -> apply pipeline
// --------------------------------------------------------------------

TEST(CliIo, PlanSimulateApplyPipeline) {
  ScratchDir dir;
  dir.write("truth.json", truth_json());
  CliResult r = run_cli("plan --out p.csv", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(slurp(dir.file("p.csv")), io::plan_to_csv(default_plan()));
  r = run_cli("simulate --compass paper --plan p.csv --repeats 2 --seed 3 --out s.csv", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  r = run_cli("apply --cal truth.json s.csv --out h.csv", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(dir.count(), 4u);  // truth.json, p.csv, s.csv, h.csv: nothing else

  const Session s = io::read_session(dir.file("s.csv"));
  EXPECT_EQ(s.readings.size(), 2 * default_plan().positions.size());
  EXPECT_EQ(s.metadata.at("seed"), "3");
  EXPECT_EQ(s.metadata.at("repeats"), "2");
  EXPECT_EQ(s.metadata.at("compass"), "paper");
  EXPECT_EQ(s.metadata.at("plan"), "p.csv");
  EXPECT_EQ(s.metadata.at("format"), "compasscal-session/1");

  const std::vector<std::string> h = lines_of(slurp(dir.file("h.csv")));
  ASSERT_EQ(h.size(), s.readings.size() + 1);
  EXPECT_EQ(h[0], "position,phase,mounting,enc_x_deg,enc_y_deg,enc_z_deg,heading_deg,pitch_deg,roll_deg");
  // Each row is the library's answer for that session row, the non-sensor columns passed through.
  const Compass truth = paper_compass();
  for (std::size_t i = 0; i < s.readings.size(); ++i) {
    const Reading& rd = s.readings[i];
    const HeadingSolution sol = solve_heading(truth, rd.mag, rd.acc);
    ASSERT_EQ(h[i + 1], std::to_string(rd.position) + "," + rd.phase + "," + rd.mounting + "," +
                            io::format_number(rd.enc_deg.x()) + "," + io::format_number(rd.enc_deg.y()) +
                            "," + io::format_number(rd.enc_deg.z()) + "," +
                            io::format_number(sol.heading_deg) + "," + io::format_number(sol.pitch_deg) +
                            "," + io::format_number(sol.roll_deg))
        << "row " << i + 1;
  }
}

TEST(CliIo, StdinAndStdoutWithDash) {
  ScratchDir dir;
  dir.write("truth.json", truth_json());
  ASSERT_EQ(run_cli("simulate --compass paper --repeats 1 --seed 5 --out s.csv", dir).code, 0);
  const CliResult to_stdout = run_cli("simulate --compass paper --repeats 1 --seed 5 --out -", dir);
  ASSERT_EQ(to_stdout.code, 0) << to_stdout.err;
  EXPECT_EQ(to_stdout.out, slurp(dir.file("s.csv")));
  EXPECT_EQ(run_cli("simulate --compass paper --repeats 1 --seed 5", dir).out, to_stdout.out)
      << "stdout default";
  EXPECT_EQ(run_cli("plan", dir).out, io::plan_to_csv(default_plan()));

  ASSERT_EQ(run_cli("apply --cal truth.json s.csv --out h.csv", dir).code, 0);
  const std::string expected = slurp(dir.file("h.csv"));
  for (const char* args :
       {"apply --cal truth.json - --out -", "apply --cal truth.json -", "apply --cal truth.json"}) {
    const CliResult r = run_cli(args, dir, dir.file("s.csv"));
    EXPECT_EQ(r.code, 0) << args << "\n" << r.err;
    EXPECT_EQ(r.out, expected) << args;
  }
  const CliResult to_file = run_cli("apply --cal truth.json - --out h2.csv", dir, dir.file("s.csv"));
  ASSERT_EQ(to_file.code, 0) << to_file.err;
  EXPECT_EQ(slurp(dir.file("h2.csv")), expected);
  EXPECT_EQ(dir.count(), 4u);
}

TEST(CliIo, SameSeedGivesByteIdenticalSessionsDifferentSeedDifferent) {
  ScratchDir dir;
  for (const char* args : {"simulate --compass paper --repeats 2 --seed 3 --out a.csv",
                           "simulate --compass paper --repeats 2 --seed 3 --out b.csv",
                           "simulate --compass paper --repeats 2 --seed 4 --out c.csv"})
    ASSERT_EQ(run_cli(args, dir).code, 0) << args;
  const std::string a = slurp(dir.file("a.csv")), b = slurp(dir.file("b.csv")), c = slurp(dir.file("c.csv"));
  ASSERT_FALSE(a.empty());
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
  // Not only the "# seed:" line differs: the readings do.
  auto data = [](const std::string& text) { return text.substr(text.find("position,")); };
  EXPECT_NE(data(a), data(c));
}

TEST(CliIo, OutputOverwritesAnExistingFileOnSuccess) {
  ScratchDir dir;
  dir.write("p.csv", "old content\n");
  ASSERT_EQ(run_cli("plan --out p.csv", dir).code, 0);
  EXPECT_EQ(slurp(dir.file("p.csv")), io::plan_to_csv(default_plan()));
  EXPECT_EQ(dir.count(), 1u);
}

TEST(CliIo, PlatformFreeSessions) {
  ScratchDir dir;
  dir.write("truth.json", truth_json());
  dir.write(
      "ma.csv",
      "mag_x,mag_y,mag_z,acc_x,acc_y,acc_z\n2778,-410,2503,12,-19,-1055\n2510,-1552,2508,13,-19,-1056\n");
  dir.write("m.csv", "mag_x,mag_y,mag_z\n2778,-410,2503\n");
  CliResult r = run_cli("apply --cal truth.json ma.csv", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  std::vector<std::string> h = lines_of(r.out);
  ASSERT_EQ(h.size(), 3u);
  EXPECT_EQ(h[0], "heading_deg,pitch_deg,roll_deg");

  r = run_cli("apply --cal truth.json m.csv --out h.csv", dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_TRUE(contains(r.err, "m.csv: no accelerometer columns")) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.file("h.csv")));
  r = run_cli("apply --cal truth.json m.csv --assume-level", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  h = lines_of(r.out);
  ASSERT_EQ(h.size(), 2u);
  EXPECT_EQ(h[0], "heading_deg,pitch_deg,roll_deg");
  EXPECT_TRUE(h[1].ends_with(",0,0")) << h[1];
}

// ---- bad input
// -------------------------------------------------------------------------------------------------

struct BadCase {
  const char* name;
  std::string content;
  std::string expected;  ///< in stderr: the file, the line or JSON path, and the problem
};

/// Runs `args` (which read `bad_file` and write `--out out`) twice, without and with an existing output file.
void expect_refused(const std::string& args, const ScratchDir& dir, const std::string& out,
                    const std::string& expected, const std::string& stdin_file = "") {
  const std::size_t before = dir.count();
  CliResult r = run_cli(args, dir, stdin_file);
  EXPECT_EQ(r.code, 2) << args << "\n" << r.err;
  EXPECT_TRUE(contains(r.err, expected)) << args << "\nexpected: " << expected << "\nstderr:   " << r.err;
  EXPECT_TRUE(r.out.empty()) << r.out;
  EXPECT_FALSE(std::filesystem::exists(dir.file(out))) << out << " created by " << args;
  EXPECT_EQ(dir.count(), before) << "a file was left behind by " << args;

  const std::string precious = "precious,content\n1,2\n";
  dir.write(out, precious);
  r = run_cli(args, dir, stdin_file);
  EXPECT_EQ(r.code, 2) << args;
  EXPECT_EQ(slurp(dir.file(out)), precious) << out << " clobbered by " << args;
  EXPECT_EQ(dir.count(), before + 1) << "a file was left behind by " << args;
  std::filesystem::remove(dir.file(out));
}

std::vector<BadCase> bad_sessions() {
  const std::string H = "position,phase,enc_x_deg,enc_y_deg,enc_z_deg,mag_x,mag_y,mag_z,acc_x,acc_y,acc_z\n";
  const std::string row = "1,a,0,0,0,1,2,3,4,5,-1000\n";
  return {
      {"missing mag", "# k: v\nmag_x,mag_y,acc_x,acc_y,acc_z\n1,2,3,4,5\n",
       "bad.csv:2: missing column 'mag_z'"},
      {"missing encoder",
       "position,phase,enc_x_deg,enc_z_deg,mag_x,mag_y,mag_z,acc_x,acc_y,acc_z\n1,a,0,0,1,2,3,4,5,6\n",
       "bad.csv:1: missing column 'enc_y_deg'"},
      {"partial acc", "mag_x,mag_y,mag_z,acc_x,acc_y\n1,2,3,4,5\n", "bad.csv:1: missing column 'acc_z'"},
      {"non-number", H + row + "1,a,0,0,0,1,two,3,4,5,-1000\n",
       "bad.csv:3: column 'mag_y': 'two' is not a number"},
      {"nan", H + row + row + "1,a,0,0,0,1,2,3,nan,5,-1000\n",
       "bad.csv:4: column 'acc_x': 'nan' is not a finite number"},
      {"inf", H + "1,a,0,0,inf,1,2,3,4,5,-1000\n",
       "bad.csv:2: column 'enc_z_deg': 'inf' is not a finite number"},
      {"1e999", H + "1,a,0,0,0,1e999,2,3,4,5,-1000\n",
       "bad.csv:2: column 'mag_x': '1e999' is not a finite number"},
      {"field count", H + row + "1,a,0,0,0,1,2,3,4,5\n",
       "bad.csv:3: 10 fields, but the header has 11 columns"},
      {"duplicate column", "mag_x,mag_y,mag_z,mag_x\n1,2,3,4\n", "bad.csv:1: column 'mag_x' appears twice"},
      {"empty file", "", "bad.csv: no header row"},
      {"header only", "# seed: 1\n" + H, "bad.csv: no readings (only a header)"},
      {"position not an integer", H + "1.5,a,0,0,0,1,2,3,4,5,-1000\n",
       "bad.csv:2: column 'position': '1.5' is not an integer"},
      {"encoders differ", H + row + "1,a,0,0.5,0,1,2,3,4,5,-1000\n",
       "bad.csv:3: position 1 has encoder angles different from its first reading on line 2"},
  };
}

std::vector<BadCase> bad_compasses() {
  const nlohmann::json good = nlohmann::json::parse(truth_json());
  auto edited = [&](const std::function<void(nlohmann::json&)>& edit) {
    nlohmann::json d = good;
    edit(d);
    return d.dump(2);
  };
  std::string overflowed = truth_json();
  const std::string noise = "\"noise_lsb\": 2.0";
  overflowed.replace(overflowed.find(noise), noise.size(), "\"noise_lsb\": 1e999");
  return {
      {"not JSON", "{\"format\": \"compasscal/1\",\n  oops\n}", "bad.json: not valid JSON:"},
      {"overflow", overflowed, "bad.json: not valid JSON:"},
      {"unknown format", edited([](auto& d) { d["format"] = "compasscal/9"; }),
       "bad.json: format: unknown format \"compasscal/9\""},
      {"missing format", edited([](auto& d) { d.erase("format"); }), "bad.json: format: missing"},
      {"wrong-length bias", edited([](auto& d) { d["magnetometer"]["bias_lsb"].erase(0); }),
       "bad.json: magnetometer.bias_lsb: expected an array of 3 numbers, got 2 elements"},
      {"wrong-length axes row", edited([](auto& d) { d["magnetometer"]["axes"][1].push_back(0.0); }),
       "bad.json: magnetometer.axes[1]: expected an array of 3 numbers, got 4 elements"},
      {"non-unit axis", edited([](auto& d) {
         d["magnetometer"]["axes"][0] = {1.0, 1.0, 0.0};
       }),
       "bad.json: magnetometer.axes[0]: a sensor axis must be a unit vector"},
      {"string for number", edited([](auto& d) { d["accelerometer"]["offset_g"][2] = "0.0168812"; }),
       "bad.json: accelerometer.offset_g[2]: expected a number, got \"0.0168812\""},
  };
}

TEST(CliIoBadInput, BadSessionsThroughApply) {
  ScratchDir dir;
  dir.write("truth.json", truth_json());
  // apply reads only the sensor columns and passes the others through as text (docs/formats.md): the cases
  // of the platform columns are checked where a session is read whole.
  const std::set<std::string> platform_cases = {"missing encoder", "inf", "position not an integer",
                                                "encoders differ"};
  for (const BadCase& c : bad_sessions()) {
    SCOPED_TRACE(c.name);
    dir.write("bad.csv", c.content);
    expect_refused(platform_cases.count(c.name) ? "calibrate bad.csv --out h.csv"
                                                : "apply --cal truth.json bad.csv --out h.csv",
                   dir, "h.csv", "compasscal: error: " + c.expected);
  }
  EXPECT_EQ(dir.count(), 2u);
}

TEST(CliIoBadInput, BadSessionOnStdinIsNamedStdin) {
  ScratchDir dir;
  dir.write("truth.json", truth_json());
  dir.write("in.csv", "mag_x,mag_y,mag_z,acc_x,acc_y,acc_z\n1,2,3,4,5,6\n1,2,nan,4,5,6\n");
  expect_refused("apply --cal truth.json - --out h.csv", dir, "h.csv",
                 "<stdin>:3: column 'mag_z': 'nan' is not a finite number", dir.file("in.csv"));
}

TEST(CliIoBadInput, BadCompassFilesThroughApplyAndSimulate) {
  ScratchDir dir;
  dir.write("good.csv", good_session_csv());
  for (const BadCase& c : bad_compasses()) {
    SCOPED_TRACE(c.name);
    dir.write("bad.json", c.content);
    expect_refused("apply --cal bad.json good.csv --out h.csv", dir, "h.csv",
                   "compasscal: error: " + c.expected);
    expect_refused("simulate --compass bad.json --out s.csv", dir, "s.csv",
                   "compasscal: error: " + c.expected);
  }
  EXPECT_EQ(dir.count(), 2u);
}

TEST(CliIoBadInput, BadPlanThroughSimulate) {
  ScratchDir dir;
  const std::vector<BadCase> plans = {
      {"missing encoder", "position,phase,enc_x_deg,enc_y_deg\n1,a,0,0\n",
       "bad.csv:1: missing column 'enc_z_deg'"},
      {"duplicate position", "position,enc_x_deg,enc_y_deg,enc_z_deg\n1,0,0,0\n1,0,0,30\n",
       "bad.csv:3: position 1 appears twice"},
      {"inf", "position,enc_x_deg,enc_y_deg,enc_z_deg\n1,0,-inf,0\n",
       "bad.csv:2: column 'enc_y_deg': '-inf' is not a finite number"},
  };
  for (const BadCase& c : plans) {
    SCOPED_TRACE(c.name);
    dir.write("bad.csv", c.content);
    expect_refused("simulate --compass paper --plan bad.csv --out s.csv", dir, "s.csv", c.expected);
  }
}

TEST(CliIoBadInput, MissingInputFiles) {
  ScratchDir dir;
  dir.write("truth.json", truth_json());
  dir.write("good.csv", good_session_csv());
  expect_refused("apply --cal truth.json nope.csv --out h.csv", dir, "h.csv", "nope.csv: cannot open");
  expect_refused("apply --cal nope.json good.csv --out h.csv", dir, "h.csv", "nope.json: cannot open");
  expect_refused("simulate --compass paper --plan nope.csv --out s.csv", dir, "s.csv",
                 "nope.csv: cannot open");
  expect_refused("apply --cal truth.json . --out h.csv", dir, "h.csv", ".: is a directory");
}

TEST(CliIo, UnwritableOutputExitsTwoNamingTheFileAndLeavesNothing) {
  // An output the user named that cannot be used is bad input (exit 2), not a refused computation (1).
  ScratchDir dir;
  const CliResult r = run_cli("plan --out no_such_dir/p.csv", dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_TRUE(contains(r.err, "no_such_dir/p.csv: cannot write into its folder")) << r.err;
  EXPECT_EQ(dir.count(), 0u);
}

}  // namespace
}  // namespace compasscal::test
