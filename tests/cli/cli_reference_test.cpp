// The command line against reference attitudes (docs/reference-attitudes.md): `evaluate` of a session with
// reference columns, `calibrate --method joint` on it, and the joint method's refusals without a raw Ceres
// log line (issue 16, defects 10, 11, 13).

#include "compasscal/io/csv.hpp"
#include "compasscal/sim/handheld.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"
#include "support/cli.hpp"
#include "support/reference.hpp"

#include <gtest/gtest.h>

namespace compasscal {
namespace {

using test::run_cli;
using test::ScratchDir;

/// A hand-held session of the paper compass with reference attitudes, the reference's north 10 deg off the
/// level x (delta = 2.7 - 10 deg), 0.1 deg of reference noise.
std::string reference_session(std::uint64_t seed) {
  Compass c = paper_compass();
  HandheldOptions o;
  o.samples = 600;
  o.pose_readings = 0;
  o.seed = seed;
  return io::session_to_csv(test::with_reference(simulate_handheld(c, o), 10.0, 0.1, seed));
}

TEST(CliReference, CalibrateJointThenEvaluateAgainstTheReference) {
  ScratchDir d;
  d.write("cal.csv", reference_session(1));
  d.write("test.csv", reference_session(2));
  const auto c = run_cli("calibrate cal.csv --method joint --reference-std 0.1 --out j.json", d);
  ASSERT_EQ(c.code, 0) << c.err;
  EXPECT_NE(c.out.find("relative to the reference's north"), std::string::npos) << c.out;
  EXPECT_EQ(c.err, "");
  const auto e = run_cli("evaluate --cal j.json test.csv --tilt reference", d);
  ASSERT_EQ(e.code, 0) << e.err;
  EXPECT_NE(e.out.find("against the reference attitudes"), std::string::npos) << e.out;
  EXPECT_NE(e.out.find("tilt from the reference's pitch and roll"), std::string::npos);
  const auto j = run_cli("evaluate --cal j.json test.csv --tilt reference --json --declination -7.3", d);
  ASSERT_EQ(j.code, 0) << j.err;
  EXPECT_NE(j.out.find("\"estimated\": false"), std::string::npos);
  EXPECT_NE(j.out.find("\"points\""), std::string::npos);
  // The options that belong to a reference evaluation are refused on a platform one, and the reverse.
  d.write("p.csv", io::session_to_csv(simulate(paper_compass(), default_plan(), {1, 1})));
  EXPECT_EQ(run_cli("evaluate --cal paper p.csv --tilt reference", d).code, 2);
  const auto no_ref = run_cli("evaluate --cal paper p.csv --against reference", d);
  EXPECT_EQ(no_ref.code, 2);
  EXPECT_NE(no_ref.err.find("no reference attitude columns"), std::string::npos) << no_ref.err;
}

TEST(CliReference, AnInvalidReferenceColumnIsABadInputWithItsLine) {
  ScratchDir d;
  d.write("bad.csv", "mag_x,mag_y,mag_z,ref_qw,ref_qx,ref_qy,ref_qz\n1,2,3,1,0,0,0\n1,2,3,0.5,0,0,0\n");
  const auto r = run_cli("evaluate --cal paper bad.csv --tilt reference", d);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("bad.csv:3: the reference quaternion"), std::string::npos) << r.err;
}

TEST(CliReference, TheIssuesSixteenPositionsGiveNoRawCeresLogLine) {
  ScratchDir d;
  d.write("plan.csv",
          "# repeats: 20\nposition,phase,enc_x_deg,enc_y_deg,enc_z_deg\n"
          "1,calibration,-179.9986,29.9961,180.0020\n2,calibration,-0.0001,-0.0015,359.9979\n"
          "3,calibration,-0.0002,-0.0008,179.9998\n4,calibration,-0.0007,0.0022,0.0007\n"
          "5,calibration,135.0004,0.0012,0.0022\n6,calibration,-135.0005,0.0005,0.0002\n"
          "7,calibration,-0.0013,0.0027,269.9986\n8,calibration,-0.0030,0.0003,269.9996\n"
          "9,calibration,-179.9983,29.9956,180.0025\n10,calibration,-0.0003,-0.0022,359.9985\n"
          "11,calibration,-0.0013,-0.0002,179.9987\n12,calibration,-0.0004,0.0003,0.0013\n"
          "13,calibration,134.9994,0.0006,0.0025\n14,calibration,-135.0009,0.0008,359.9997\n"
          "15,calibration,-0.0007,0.0019,359.9979\n16,calibration,-0.0025,-0.0000,269.9994\n");
  ASSERT_EQ(run_cli("simulate --compass paper --plan plan.csv --seed 3 --out s.csv", d).code, 0);
  const auto a = run_cli("calibrate s.csv --method joint --out a.json", d);
  EXPECT_EQ(a.err.find("WARNING"), std::string::npos) << a.err;
  EXPECT_EQ(a.err.find("InitGoogleLogging"), std::string::npos) << a.err;
  EXPECT_EQ(a.err.find("some parameter"), std::string::npos) << a.err;
  const auto n = run_cli("calibrate s.csv --method joint --platform-errors none --out n.json", d);
  ASSERT_EQ(n.code, 0) << n.err;
  EXPECT_NE(n.out.find("D = 2."), std::string::npos) << n.out;  // 2.7, not -177.3
  // Its evaluation's deviation card has the three terms three distinct headings determine.
  const auto e = run_cli("evaluate --cal n.json s.csv --all-positions --json", d);
  ASSERT_EQ(e.code, 0) << e.err;
  EXPECT_NE(e.out.find("\"terms\": 3"), std::string::npos) << e.out.substr(0, 3000);
  EXPECT_EQ(e.out.find("\"D\":"), std::string::npos);
}

}  // namespace
}  // namespace compasscal
