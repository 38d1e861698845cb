// compasscal apply as a stream (docs/formats.md, "Apply output CSV"): a pipe gives what a file gives, the
// non-sensor columns pass through, a bad row stops it naming its line (the --out file untouched) or with
// --skip-bad is skipped and counted, --columns renames, --precision rounds, nothing on a non-terminal stderr;
// the magnetometer's lag (the calibration's, or --mag-lag) compensated on a session with times, --no-lag not.

#include "support/cli.hpp"
#include "support/text.hpp"

#include "compasscal/core/heading.hpp"
#include "compasscal/io/compass_json.hpp"
#include "compasscal/io/csv.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <regex>
#include <string>
#include <vector>

namespace compasscal {
namespace {

using test::CliResult;
using test::contains;
using test::lines_of;
using test::run_cli;
using test::ScratchDir;
using test::slurp;

/// A session with an extra text column, time first, written by hand around the simulator's readings.
std::string session_with_time(std::size_t* rows = nullptr) {
  const Session s = simulate(paper_compass(), default_plan(), {1, 9});
  std::string t =
      "# format: compasscal-session/1\ntime_s,position,phase,mag_x,mag_y,mag_z,acc_x,acc_y,acc_z,note\n";
  for (std::size_t i = 0; i < s.readings.size(); ++i) {
    const Reading& r = s.readings[i];
    t += fmt::format("{}.5,{},{},", i, r.position, r.phase);
    for (int k = 0; k < 3; ++k) t += io::format_number(r.mag[k]) + ",";
    for (int k = 0; k < 3; ++k) t += io::format_number(r.acc[k]) + ",";
    t += fmt::format("n{}\n", i % 3);
  }
  if (rows) *rows = s.readings.size();
  return t;
}

void setup(const ScratchDir& dir) {
  dir.write("truth.json", io::compass_to_json(paper_compass()));
  dir.write("s.csv", session_with_time());
}

TEST(CliApply, PassesTheOtherColumnsThroughInOrder) {
  ScratchDir dir;
  setup(dir);
  const CliResult r = run_cli("apply --cal truth.json s.csv", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(r.err.empty()) << r.err;  // no progress bar: standard error is not a terminal
  const std::vector<std::string> out = lines_of(r.out);
  const Session s = simulate(paper_compass(), default_plan(), {1, 9});
  ASSERT_EQ(out.size(), s.readings.size() + 1);
  EXPECT_EQ(out[0], "time_s,position,phase,note,heading_deg,pitch_deg,roll_deg");
  const HeadingSolution h = solve_heading(paper_compass(), s.readings[7].mag, s.readings[7].acc);
  EXPECT_EQ(out[8], "7.5," + std::to_string(s.readings[7].position) + "," + s.readings[7].phase + ",n1," +
                        io::format_number(h.heading_deg) + "," + io::format_number(h.pitch_deg) + "," +
                        io::format_number(h.roll_deg));
}

TEST(CliApply, APipeGivesWhatTheFileGives) {
  ScratchDir dir;
  setup(dir);
  const CliResult file = run_cli("apply --cal truth.json s.csv --out h.csv", dir);
  ASSERT_EQ(file.code, 0) << file.err;
  const std::string cmd = "cat '" + dir.file("s.csv") + "' | '" + std::string(COMPASSCAL_CLI) +
                          "' apply --cal '" + dir.file("truth.json") + "' - > '" + dir.file("p.csv") + "'";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  EXPECT_EQ(slurp(dir.file("p.csv")), slurp(dir.file("h.csv")));
  EXPECT_FALSE(slurp(dir.file("h.csv")).empty());
}

TEST(CliApply, ABadRowInTheMiddleIsNamedAndTheOutputFileIsUntouched) {
  ScratchDir dir;
  setup(dir);
  std::vector<std::string> lines = lines_of(session_with_time());
  lines[40] = "38.5,14,sweep_z,2778,oops,2503,12,-19,-1055,n0";  // line 41 of the file
  std::string text;
  for (const auto& l : lines) text += l + "\n";
  dir.write("bad.csv", text);
  dir.write("h.csv", "precious\n");
  CliResult r = run_cli("apply --cal truth.json bad.csv --out h.csv", dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err, "compasscal: error: bad.csv:41: column 'mag_y': 'oops' is not a number\n");
  EXPECT_EQ(slurp(dir.file("h.csv")), "precious\n");
  EXPECT_EQ(dir.count(), 4u);  // no temporary left behind

  r = run_cli("apply --cal truth.json bad.csv --skip-bad --out h.csv", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.err, "compasscal: apply: skipped 1 bad row of " + std::to_string(lines.size() - 2) +
                       " (the first: bad.csv:41: column 'mag_y': 'oops' is not a number)\n");
  const std::vector<std::string> out = lines_of(slurp(dir.file("h.csv")));
  EXPECT_EQ(out.size(), lines.size() - 2);               // the metadata line and the bad row are not there
  EXPECT_TRUE(out[38].starts_with("37.5,")) << out[38];  // out[k] is row k - 1; row 38 was the bad one
  EXPECT_TRUE(out[39].starts_with("39.5,")) << out[39];
}

TEST(CliApply, InputEndingMidRow) {
  ScratchDir dir;
  setup(dir);
  std::string text = session_with_time();
  text.resize(text.size() - 30);  // the last row cut short, no newline
  const std::size_t last_line = lines_of(text).size();
  dir.write("cut.csv", text);
  CliResult r = run_cli("apply --cal truth.json cut.csv --out h.csv", dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_TRUE(contains(r.err, "cut.csv:" + std::to_string(last_line) + ": ")) << r.err;
  EXPECT_TRUE(contains(r.err, "fields, but the header has 10 columns")) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.file("h.csv")));
  r = run_cli("apply --cal truth.json --skip-bad -", dir, dir.file("cut.csv"));
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(contains(r.err, "skipped 1 bad row")) << r.err;
  EXPECT_EQ(lines_of(r.out).size(), last_line - 2);  // the header and every complete row (last_line - 3)
}

TEST(CliApply, ColumnsMappingAndPrecision) {
  ScratchDir dir;
  setup(dir);
  dir.write("m.csv", "t,mx,my,mz\n1,2778,-410,2503\n2,2510,-1552,2508\n");
  dir.write("std.csv", "t,mag_x,mag_y,mag_z\n1,2778,-410,2503\n2,2510,-1552,2508\n");
  const CliResult mapped =
      run_cli("apply --cal truth.json m.csv --assume-level --columns mag_x=mx,mag_y=my,mag_z=mz", dir);
  ASSERT_EQ(mapped.code, 0) << mapped.err;
  EXPECT_EQ(mapped.out, run_cli("apply --cal truth.json std.csv --assume-level", dir).out);
  const CliResult unknown = run_cli("apply --cal truth.json m.csv --assume-level --columns mag_x=nope", dir);
  EXPECT_EQ(unknown.code, 2);
  EXPECT_TRUE(contains(unknown.err, "m.csv:1: no column 'nope' (mapped to 'mag_x')")) << unknown.err;

  const CliResult bad_spec = run_cli("apply --cal truth.json m.csv --assume-level --columns magx=mx", dir);
  EXPECT_EQ(bad_spec.code, 2);
  EXPECT_TRUE(contains(bad_spec.err, "compasscal: error: --columns: 'magx' is not a column compasscal reads"))
      << bad_spec.err;

  const CliResult p = run_cli("apply --cal truth.json std.csv --assume-level --precision 3", dir);
  ASSERT_EQ(p.code, 0) << p.err;
  const std::vector<std::string> out = lines_of(p.out);
  const HeadingSolution h = solve_heading_level(paper_compass(), Vec3(2778, -410, 2503));
  EXPECT_EQ(out[1], fmt::format("1,{:.3f},0.000,0.000", h.heading_deg));
  EXPECT_EQ(run_cli("apply --cal truth.json std.csv --assume-level --precision 40", dir).code, 2);
}

TEST(CliApply, AColumnApplyWritesIsRefused) {
  ScratchDir dir;
  setup(dir);
  dir.write("h.csv", "mag_x,mag_y,mag_z,heading_deg\n1,2,3,4\n");
  const CliResult r = run_cli("apply --cal truth.json h.csv --assume-level", dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_TRUE(contains(r.err, "h.csv:1: column 'heading_deg' is one apply writes")) << r.err;
}

/// A level compass turning at 90 deg/s, read every 10 ms, its magnetometer lag_s late: row i's magnetometer
/// is the field at t_i - lag_s. `headings` receives the true heading of every row (the readings at t_i).
std::string turning_session(double lag_s, std::vector<double>* headings) {
  Compass c = paper_compass();
  c.mag.noise_lsb = c.mag.resolution_lsb = c.acc.noise_lsb = c.acc.resolution_lsb = 0.0;
  auto mag_at = [&](double t) {
    return Vec3(c.mag.distort(Rz(deg2rad(90.0 * t)).transpose() * c.field.H_l()) + c.mag.bias_lsb);
  };
  std::string text = "t_s,mag_x,mag_y,mag_z,acc_x,acc_y,acc_z\n";
  const Vec3 acc = c.acc.raw_from_specific_force(Vec3(0, 0, -1));
  for (int i = 0; i < 200; ++i) {
    const double t = 0.01 * i;
    const Vec3 m = mag_at(t - lag_s);
    text += fmt::format("{},{},{},{},{},{},{}\n", io::format_number(t), io::format_number(m.x()),
                        io::format_number(m.y()), io::format_number(m.z()), io::format_number(acc.x()),
                        io::format_number(acc.y()), io::format_number(acc.z()));
    headings->push_back(solve_heading(c, mag_at(t), acc).heading_deg);
  }
  return text;
}

/// The largest heading error of apply's output against the true headings, deg, the last `ends` rows left out.
double worst_heading_error(const std::string& out, const std::vector<double>& truth, std::size_t ends = 0) {
  const std::vector<std::string> rows = lines_of(out);
  double worst = 0.0;
  for (std::size_t i = 1; i + ends < rows.size(); ++i) {
    const double h = std::stod(rows[i].substr(rows[i].find(',') + 1));
    worst = std::max(worst, std::abs(std::remainder(h - truth[i - 1], 360.0)));
  }
  return rows.size() == truth.size() + 1 ? worst : 1e9;
}

TEST(CliApply, TheMagnetometersLagIsCompensatedByDefaultAndSaidSo) {
  ScratchDir dir;
  constexpr double kLag = 0.025;  // s: 2.25 deg of turn, 2.5 readings
  std::vector<double> truth;
  dir.write("turn.csv", turning_session(kLag, &truth));
  dir.write("plain.json", io::compass_to_json(paper_compass()));
  dir.write("lagged.json",
            io::compass_to_json(paper_compass(), R"({"quality": {"handheld": {"mag_lag_s": 0.025}}})"));
  // Interpolating between readings under a degree apart: the turn's heading to well under what the lag
  // costs (1.8-2.3 deg: the compass's heading does not turn uniformly with the case); the last three rows,
  // with no reading at t + lag, take the last one's.
  constexpr double kInterpolated = 0.01, kLagCost = 1.7;
  const CliResult own = run_cli("apply --cal lagged.json turn.csv", dir);
  ASSERT_EQ(own.code, 0) << own.err;
  EXPECT_TRUE(contains(own.err, "taken at t + 0.0250 s (the calibration's lag")) << own.err;
  EXPECT_TRUE(contains(own.err, "3 rows near the ends")) << own.err;
  EXPECT_LT(worst_heading_error(own.out, truth, 3), kInterpolated);
  const CliResult off = run_cli("apply --cal lagged.json turn.csv --no-lag", dir);
  ASSERT_EQ(off.code, 0) << off.err;
  EXPECT_TRUE(off.err.empty()) << off.err;
  EXPECT_GT(worst_heading_error(off.out, truth), kLagCost);
  // --mag-lag for a calibration that does not record one; none without times, said.
  const CliResult given = run_cli("apply --cal plain.json turn.csv --mag-lag 0.025", dir);
  EXPECT_EQ(given.out, own.out);
  EXPECT_TRUE(run_cli("apply --cal plain.json turn.csv", dir).err.empty());
  const std::string no_time = slurp(dir.file("turn.csv"));
  dir.write("no_time.csv", std::regex_replace(no_time, std::regex("(^|\n)[^,\n]*,"), "$1"));
  const CliResult untimed = run_cli("apply --cal lagged.json no_time.csv", dir);
  ASSERT_EQ(untimed.code, 0) << untimed.err;
  EXPECT_TRUE(contains(untimed.err, "not compensated: the session has no times")) << untimed.err;
}

}  // namespace
}  // namespace compasscal
