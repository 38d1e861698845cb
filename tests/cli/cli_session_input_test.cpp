// Session files as they come, through the tool (docs/formats.md, "Session files from other tools"):
// --columns, --acc-unit, --acc-convention and --mag-unit on calibrate, evaluate, report and apply.

#include "support/cli.hpp"
#include "support/text.hpp"

#include "compasscal/io/calibration_json.hpp"
#include "compasscal/io/compass_json.hpp"
#include "compasscal/io/csv.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <string>

namespace compasscal {
namespace {

using test::contains;
using test::lines_of;
using test::run_cli;
using test::ScratchDir;

std::string ck_explorer_log() {
  return (std::filesystem::path(COMPASSCAL_SOURCE_DIR) / ".." / "shared" / "data" / "ck-explorer-acc-mag" /
          "acc_mag_log.csv")
      .string();
}

constexpr const char* kCkColumns = "mag_x=mx,mag_y=my,mag_z=mz,acc_x=ax,acc_y=ay,acc_z=az";

/// A compass whose corrections are the identity: apply then gives the attitude of the raw vectors.
std::string identity_compass() {
  Compass c;
  c.mag.bias_lsb = Vec3::Zero();
  c.mag.sensitivity_lsb_per_unit = Vec3::Ones();
  c.mag.axes = Mat3::Identity();
  c.acc.matrix = Mat3::Identity();
  c.acc.offset_g = Vec3::Zero();
  return io::compass_to_json(c);
}

/// A platform session whose sensor columns are renamed to another tool's names, and its accelerometer
/// given as the gravity vector in m/s^2.
std::string foreign_session(const Session& s) {
  std::string csv = io::session_to_csv(s);
  const std::size_t header = csv.find("position,");
  const std::size_t eol = csv.find('\n', header);
  std::string h = csv.substr(header, eol - header);
  for (const auto& [from, to] : {std::pair{"mag_x", "MagX"},
                                 {"mag_y", "MagY"},
                                 {"mag_z", "MagZ"},
                                 {"acc_x", "AccX"},
                                 {"acc_y", "AccY"},
                                 {"acc_z", "AccZ"}})
    h.replace(h.find(from), 5, to);
  std::string out = csv.substr(0, header) + h + "\n";
  Session g = s;
  for (Reading& r : g.readings) r.acc *= -9.80665;
  const std::string body = io::session_to_csv(g);
  out += body.substr(body.find('\n', body.find("position,")) + 1);
  return out;
}

TEST(CliSessionInput, EvaluateAndReportReadAForeignFileAsTheyReadTheirOwn) {
  ScratchDir dir;
  Compass truth = paper_compass();
  truth.acc.matrix = Mat3::Identity() * 0.001;  // raw in mg, so that a wrong unit or sign tells
  truth.acc.offset_g = Vec3::Zero();
  const Session s = simulate(truth, default_plan(), {2, 3});
  dir.write("own.csv", io::session_to_csv(s));
  dir.write("foreign.csv", foreign_session(s));
  dir.write("truth.json", io::compass_to_json(truth));
  const auto own = run_cli("evaluate --cal truth.json own.csv", dir);
  ASSERT_EQ(own.code, 0) << own.err;
  const auto bad = run_cli("evaluate --cal truth.json foreign.csv", dir);
  EXPECT_EQ(bad.code, 2);
  EXPECT_TRUE(
      contains(bad.err, "--columns mag_x=MagX,mag_y=MagY,mag_z=MagZ,acc_x=AccX,acc_y=AccY,acc_z=AccZ"))
      << bad.err;
  const std::string flags =
      "--columns mag_x=MagX,mag_y=MagY,mag_z=MagZ,acc_x=AccX,acc_y=AccY,acc_z=AccZ --acc-unit m/s2 "
      "--acc-convention gravity";
  const auto foreign = run_cli("evaluate --cal truth.json foreign.csv " + flags, dir);
  ASSERT_EQ(foreign.code, 0) << foreign.err;
  // m/s^2 to g and back is not exact to the last bit: the tables agree to their printed digits.
  EXPECT_EQ(foreign.out, own.out);
  // Without the convention, the accelerometer upside down gives another attitude and another table.
  const auto wrong = run_cli(
      "evaluate --cal truth.json foreign.csv --columns "
      "mag_x=MagX,mag_y=MagY,mag_z=MagZ,acc_x=AccX,acc_y=AccY,"
      "acc_z=AccZ --acc-unit m/s2",
      dir);
  ASSERT_EQ(wrong.code, 0) << wrong.err;
  EXPECT_NE(wrong.out, own.out);
  const auto report = run_cli("report --cal truth.json foreign.csv --out r.html " + flags, dir);
  EXPECT_EQ(report.code, 0) << report.err;
  EXPECT_TRUE(std::filesystem::exists(dir.file("r.html")));
}

TEST(CliSessionInput, BadOptionsAreRefusedNamingTheFlag) {
  ScratchDir dir;
  dir.write("s.csv", "mag_x,mag_y,mag_z,acc_x,acc_y,acc_z\n1,2,3,0,0,-1\n");
  const std::pair<const char*, const char*> cases[] = {
      {"--acc-unit mg", "--acc-unit"},
      {"--acc-convention up", "--acc-convention"},
      {"--columns heading=mx", "--columns: 'heading' is not a column compasscal reads"},
      {"--columns t_s=time", "s.csv:1: no column 'time' (mapped to 't_s')"}};
  for (const auto& [flags, message] : cases) {
    const auto r = run_cli(std::string("calibrate s.csv ") + flags, dir);
    EXPECT_NE(r.code, 0) << flags;
    EXPECT_TRUE(contains(r.err, message)) << flags << ": " << r.err;
  }
}

TEST(CliSessionInput, TheRealCkExplorerLogIsReadWithItsColumnsAndConvention) {
  const std::string path = ck_explorer_log();
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "no " << path << " (the shared data are not here)";
  ScratchDir dir;
  // As it comes: the tool names the mapping to give.
  const auto plain = run_cli("calibrate '" + path + "'", dir);
  EXPECT_EQ(plain.code, 2);
  EXPECT_TRUE(contains(plain.err, std::string("--columns ") + kCkColumns)) << plain.err;
  // With it, the file is read (12000 rows); apply with an identity calibration gives the attitude of the raw
  // vectors: the first rows lie still with az = -1.02 g, which as the gravity vector is the board resting
  // chip side up, i.e. upside down in compasscal's z-down body frame (roll 180 deg).
  dir.write("id.json", identity_compass());
  const auto grav = run_cli("apply --cal id.json '" + path + "' --columns " + kCkColumns +
                                " --acc-convention gravity --precision 3",
                            dir);
  ASSERT_EQ(grav.code, 0) << grav.err;
  const auto rows = lines_of(grav.out);
  ASSERT_EQ(rows.size(), 12001u);
  EXPECT_EQ(rows[0], "heading_deg,pitch_deg,roll_deg");
  const double roll = std::stod(rows[1].substr(rows[1].rfind(',') + 1));
  EXPECT_GT(std::abs(roll), 170.0) << rows[1];
  const auto sf =
      run_cli("apply --cal id.json '" + path + "' --columns " + kCkColumns + " --precision 3", dir);
  ASSERT_EQ(sf.code, 0) << sf.err;
  const auto sf_rows = lines_of(sf.out);
  EXPECT_LT(std::abs(std::stod(sf_rows[1].substr(sf_rows[1].rfind(',') + 1))), 10.0) << sf_rows[1];
  // calibrate reads it and, with no hand-held method in this build's default, refuses for the method's
  // reason, not the file's.
  const auto cal = run_cli("calibrate '" + path + "' --columns " + kCkColumns +
                               " --acc-convention gravity --mag-unit gauss --method error-separation",
                           dir);
  EXPECT_EQ(cal.code, 1) << cal.err;
  EXPECT_TRUE(contains(cal.err, "no platform columns")) << cal.err;
}

}  // namespace
}  // namespace compasscal
