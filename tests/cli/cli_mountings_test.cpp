// The protocol's mountings and readings per position through the tool: `plan --mountings` and
// `--repeats`, and `simulate` following the plan's "# repeats: N" unless told otherwise.

#include "support/cli.hpp"

#include "compasscal/io/csv.hpp"
#include "compasscal/sim/plan.hpp"

#include <gtest/gtest.h>

#include "support/text.hpp"

#include <string>

namespace compasscal {
namespace {

using test::CliResult;
using test::contains;
using test::run_cli;
using test::ScratchDir;
using test::slurp;

TEST(CliMountings, PlanWritesItsMountingsAndRepeatsAndSimulateFollowsThem) {
  ScratchDir dir;
  CliResult r = run_cli("plan --mountings 0,z180,x180 --repeats 7 --out p.csv", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  PlanOptions o;
  o.mountings = {"0", "z180", "x180"};
  o.repeats = 7;
  const Plan plan = default_plan(o);
  EXPECT_EQ(slurp(dir.file("p.csv")), io::plan_to_csv(plan));
  EXPECT_TRUE(contains(slurp(dir.file("p.csv")), "# repeats: 7\n"));
  EXPECT_TRUE(contains(r.err, "90 for calibration")) << r.err;  // 42 in mounting 0, 48 designed

  r = run_cli("simulate --compass paper --plan p.csv --seed 3 --out s.csv", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  Session s = io::read_session(dir.file("s.csv"));
  EXPECT_EQ(s.metadata.at("repeats"), "7");
  EXPECT_EQ(s.readings.size(), 7 * plan.positions.size());
  int turned = 0;
  for (const Reading& rd : s.readings) turned += rd.mounting != "0";
  EXPECT_EQ(turned, 7 * 48);

  // --mounting-sweeps: a pitch and a roll sweep in each further mounting instead (74 positions).
  r = run_cli("plan --mounting-sweeps --out sweeps.csv", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(contains(r.err, "74 for calibration")) << r.err;
  EXPECT_TRUE(contains(slurp(dir.file("sweeps.csv")), "mounting_sweep_y")) << r.err;

  // An explicit --repeats overrides the plan's.
  r = run_cli("simulate --compass paper --plan p.csv --repeats 2 --seed 3 --out s2.csv", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  s = io::read_session(dir.file("s2.csv"));
  EXPECT_EQ(s.metadata.at("repeats"), "2");
  EXPECT_EQ(s.readings.size(), 2 * plan.positions.size());
}

TEST(CliMountings, TheDefaultPlanHasTwentyRepeatsAndOldPlansFive) {
  ScratchDir dir;
  CliResult r = run_cli("simulate --compass paper --seed 3 --out s.csv", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(io::read_session(dir.file("s.csv")).readings.size(), 20 * default_plan().positions.size());
  // The one-mounting protocol as before: 42 + 108 positions, 5 readings each, no mounting column.
  r = run_cli("plan --mountings 0 --repeats 5 --out one.csv", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(slurp(dir.file("one.csv")), io::plan_to_csv(default_plan(one_mounting_protocol())));
  r = run_cli("simulate --compass paper --plan one.csv --seed 3 --out s1.csv", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(io::read_session(dir.file("s1.csv")).readings.size(), 5u * 150u);
  EXPECT_FALSE(contains(slurp(dir.file("s1.csv")), "mounting"));
  // A plan written before the repeats line existed.
  dir.write("old.csv", "position,phase,enc_x_deg,enc_y_deg,enc_z_deg\n1,a,0,0,0\n2,a,0,0,90\n");
  r = run_cli("simulate --compass paper --plan old.csv --seed 3 --out s.csv", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const Session s = io::read_session(dir.file("s.csv"));
  EXPECT_EQ(s.readings.size(), 10u);
  EXPECT_FALSE(contains(slurp(dir.file("s.csv")), "mounting"));
}

TEST(CliMountingsBadInput, BadMountingsRepeatsAndPlanLinesAreRefused) {
  ScratchDir dir;
  CliResult r = run_cli("plan --mountings 0,z45 --out p.csv", dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_TRUE(contains(r.err, "'z45' is not a mounting")) << r.err;
  r = run_cli("plan --mountings z180,0 --out p.csv", dir);
  EXPECT_EQ(r.code, 2);
  r = run_cli("plan --repeats 0 --out p.csv", dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_FALSE(std::filesystem::exists(dir.file("p.csv")));

  dir.write("bad.csv", "# repeats: many\nposition,phase,enc_x_deg,enc_y_deg,enc_z_deg\n1,a,0,0,0\n");
  r = run_cli("simulate --compass paper --plan bad.csv --out s.csv", dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_TRUE(contains(r.err, "bad.csv: '# repeats: many'")) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.file("s.csv")));
  // ... unless --repeats says it.
  r = run_cli("simulate --compass paper --plan bad.csv --repeats 1 --out s.csv", dir);
  EXPECT_EQ(r.code, 0) << r.err;

  dir.write("bad.csv", "position,phase,mounting,enc_x_deg,enc_y_deg,enc_z_deg\n1,a,0,0,0,0\n2,a,z18,0,0,0\n");
  r = run_cli("simulate --compass paper --plan bad.csv --out s2.csv", dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_TRUE(contains(r.err, "bad.csv:3: column 'mounting': 'z18' is not a mounting")) << r.err;
}

TEST(CliDesign, PlanPositionsWritesADesignThatTheJointMethodCalibrates) {
  ScratchDir dir;
  CliResult r = run_cli("plan --positions 12 --repeats 10 --out p.csv", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(contains(r.err, "designed 12 positions (D-optimal, mountings 0,z180,x180")) << r.err;
  const std::string text = slurp(dir.file("p.csv"));
  EXPECT_TRUE(contains(text, "# protocol: design\n")) << text;
  EXPECT_TRUE(contains(text, "# predicted_heading_max_deg: ")) << text;
  const Plan plan = io::read_plan(dir.file("p.csv"));
  int design = 0;
  for (const PlanPosition& p : plan.positions) design += p.phase == kPhaseDesign;
  EXPECT_EQ(design, 12);
  r = run_cli("simulate --compass paper --plan p.csv --seed 4 --out s.csv", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  r = run_cli("calibrate s.csv --method joint --out c.json", dir);
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(contains(r.out + r.err, "closed-form linear solution")) << r.out << r.err;
  // Error separation cannot use a designed plan, and says why.
  r = run_cli("calibrate s.csv --out es.json", dir);
  EXPECT_EQ(r.code, 1);
  // Out of range, an unreachable target.
  r = run_cli("plan --positions 5 --out q.csv", dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_TRUE(contains(r.err, "--positions must be 12 to 90")) << r.err;
  r = run_cli("plan --target-deg 0.0001 --repeats 1 --out q.csv", dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_TRUE(contains(r.err, "no design of at most 90 positions")) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.file("q.csv")));
}

TEST(CliDesign, DiffOfSoftIronCalibrationsSaysWhatIsNotSeparable) {
  ScratchDir dir;
  ASSERT_EQ(run_cli("plan --mountings 0,z180,x180 --out p.csv", dir).code, 0);
  for (const char* seed : {"1", "2"}) {
    ASSERT_EQ(run_cli(std::string("simulate --compass soft-iron --plan p.csv --seed ") + seed + " --out s" +
                          seed + ".csv",
                      dir)
                  .code,
              0);
    ASSERT_EQ(run_cli(std::string("calibrate s") + seed + ".csv --method joint --soft-iron --out c" + seed +
                          ".json",
                      dir)
                  .code,
              0);
  }
  CliResult r = run_cli("diff c1.json c2.json", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(contains(r.out, "Not separable: both calibrations fitted T as a general matrix")) << r.out;
  EXPECT_FALSE(contains(r.out, "  scale ")) << r.out;
  r = run_cli("diff c1.json c2.json --json", dir);
  EXPECT_TRUE(contains(r.out, "\"separable\": false")) << r.out;
  // Without --soft-iron the split is the method's claim, compared group by group.
  ASSERT_EQ(run_cli("calibrate s1.csv --method joint --out j1.json", dir).code, 0);
  r = run_cli("diff j1.json j1.json", dir);
  EXPECT_TRUE(contains(r.out, "  scale ")) << r.out;
}

}  // namespace
}  // namespace compasscal
