// compasscal apply as a stream (docs/formats.md, "Apply output CSV"): a pipe gives what a file gives, the
// non-sensor columns pass through, a bad row stops it naming its line (the --out file untouched) or with
// --skip-bad is skipped and counted, --columns renames, --precision rounds, nothing on a non-terminal stderr.

#include "support/cli.hpp"
#include "support/text.hpp"

#include "compasscal/core/heading.hpp"
#include "compasscal/io/compass_json.hpp"
#include "compasscal/io/csv.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <filesystem>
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

}  // namespace
}  // namespace compasscal
