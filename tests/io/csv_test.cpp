// The plan and session CSV files (docs/formats.md): round trips are bit-exact, and every bad input is refused
// with a message naming the file, the line and the problem.

#include "compasscal/io/csv.hpp"
#include "compasscal/io/errors.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"

#include <gtest/gtest.h>

#include <charconv>
#include <string>

namespace compasscal {
namespace {

constexpr const char* kFile = "bad.csv";
constexpr const char* kPlatformHeader =
    "position,phase,enc_x_deg,enc_y_deg,enc_z_deg,mag_x,mag_y,mag_z,acc_x,acc_y,acc_z\n";

Session read(const std::string& text, const std::string& source = kFile) {
  return io::session_from_csv(io::parse_csv(text, source));
}

/// The message of the InputError thrown by reading `text` as a session ("" when nothing is thrown).
std::string session_error(const std::string& text) {
  try {
    read(text);
  } catch (const io::InputError& e) {
    return e.what();
  }
  return "";
}

std::string plan_error(const std::string& text) {
  try {
    io::plan_from_csv(io::parse_csv(text, kFile));
  } catch (const io::InputError& e) {
    return e.what();
  }
  return "";
}

void expect_same_readings(const Session& expected, const Session& actual) {
  ASSERT_EQ(expected.readings.size(), actual.readings.size());
  for (std::size_t i = 0; i < expected.readings.size(); ++i) {
    const Reading& e = expected.readings[i];
    const Reading& a = actual.readings[i];
    ASSERT_EQ(e.position, a.position) << "reading " << i;
    ASSERT_EQ(e.phase, a.phase) << "reading " << i;
    for (int k = 0; k < 3; ++k) {
      // Bit-exact: == on every double, no tolerance.
      ASSERT_EQ(e.enc_deg[k], a.enc_deg[k]) << "reading " << i << " enc " << k;
      ASSERT_EQ(e.mag[k], a.mag[k]) << "reading " << i << " mag " << k;
      ASSERT_EQ(e.acc[k], a.acc[k]) << "reading " << i << " acc " << k;
    }
  }
}

// ---- round trips
// -----------------------------------------------------------------------------------------------

TEST(SessionCsv, SimulatedSessionRoundTripsBitExact) {
  for (std::uint64_t seed : {1u, 2u, 99u}) {
    const Session s = simulate(paper_compass(), default_plan(), {5, seed});
    const Session back = read(io::session_to_csv(s), "s.csv");
    EXPECT_TRUE(back.has_platform);
    EXPECT_TRUE(back.has_acc);
    EXPECT_EQ(back.metadata, s.metadata);
    EXPECT_EQ(back.source, "s.csv");
    expect_same_readings(s, back);
    // Writing what was read gives the same text again.
    EXPECT_EQ(io::session_to_csv(back), io::session_to_csv(s));
  }
}

TEST(SessionCsv, NumbersThatNeedAllSeventeenDigitsRoundTripBitExact) {
  Session s;
  s.has_platform = true;
  s.has_acc = true;
  const double hard[] = {0.1,
                         1.0 / 3.0,
                         -2.0 / 3.0,
                         1e-300,
                         5e-324 * 3,
                         1.7976931348623157e308,
                         -0.0,
                         123456789.123456789,
                         0.30000000000000004,
                         2.2250738585072014e-308};
  int pos = 0;
  for (double x : hard) {
    Reading r;
    r.position = ++pos;
    r.phase = "p";
    r.enc_deg = Vec3(x, -x, x / 7.0);
    r.mag = Vec3(x, x * 0.75, -x);
    r.acc = Vec3(-x, x / 3.0, x);
    s.readings.push_back(r);
  }
  expect_same_readings(s, read(io::session_to_csv(s)));
  for (double x : hard) {
    const std::string text = io::format_number(x);
    double y = 0.0;
    const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), y);
    EXPECT_TRUE(ec == std::errc() && end == text.data() + text.size()) << text;
    EXPECT_EQ(y, x) << text;
  }
}

TEST(SessionCsv, LineNumbersOfReadingsAreTheSourceLines) {
  const Session s = read("# a: 1\nmag_x,mag_y,mag_z\n1,2,3\n\n# note\n4,5,6\n");
  ASSERT_EQ(s.readings.size(), 2u);
  EXPECT_EQ(s.readings[0].line, 3u);
  EXPECT_EQ(s.readings[1].line, 6u);
}

TEST(PlanCsv, DefaultPlanRoundTripsBitExact) {
  PlanOptions o;
  o.sweep_step_deg = 7.3;  // steps that are not exact in binary
  o.eval_full_grid = true;
  const Plan p = default_plan(o);
  const Plan back = io::plan_from_csv(io::parse_csv(io::plan_to_csv(p), "p.csv"));
  EXPECT_EQ(back.metadata, p.metadata);
  ASSERT_EQ(back.positions.size(), p.positions.size());
  for (std::size_t i = 0; i < p.positions.size(); ++i) {
    EXPECT_EQ(back.positions[i].position, p.positions[i].position);
    EXPECT_EQ(back.positions[i].phase, p.positions[i].phase);
    for (int k = 0; k < 3; ++k) EXPECT_EQ(back.positions[i].enc_deg[k], p.positions[i].enc_deg[k]);
  }
}

// ---- metadata, extra columns, layouts
// --------------------------------------------------------------------------

TEST(SessionCsv, MetadataLinesAreParsedAndCommentsIgnored) {
  const Session s = read(
      "# format: compasscal-session/1\n"
      "#   seed :  42  \n"
      "# a plain comment, not metadata\n"
      "#no_space:value: with colon\n"
      "# compass: C:\\data\\truth.json\n"
      "#\n"
      "mag_x,mag_y,mag_z\n"
      "# after_header: ignored\n"
      "1,2,3\n");
  EXPECT_EQ(s.metadata.at("format"), "compasscal-session/1");
  EXPECT_EQ(s.metadata.at("no_space"), "value: with colon");
  EXPECT_EQ(s.metadata.at("compass"), "C:\\data\\truth.json");
  // A key is one word right before the colon: "seed :" and comments with spaces are not metadata, nor is a
  // "# key: value" line after the header.
  EXPECT_EQ(s.metadata.size(), 3u);
  EXPECT_EQ(s.metadata.count("seed"), 0u);
  EXPECT_EQ(s.metadata.count("after_header"), 0u);
  ASSERT_EQ(s.readings.size(), 1u);
}

TEST(SessionCsv, UnknownExtraColumnsAreAllowedAnywhere) {
  const Session s = read(
      "temperature_c,position,phase,enc_x_deg,enc_y_deg,enc_z_deg,mag_x,mag_y,mag_z,note,acc_x,acc_y,acc_z\n"
      "21.5,7,sweep_z,0,0,30,1.5,-2,3,hello,10,20,-1000\n");
  ASSERT_EQ(s.readings.size(), 1u);
  const Reading& r = s.readings[0];
  EXPECT_EQ(r.position, 7);
  EXPECT_EQ(r.phase, "sweep_z");
  EXPECT_EQ(r.enc_deg, Vec3(0, 0, 30));
  EXPECT_EQ(r.mag, Vec3(1.5, -2, 3));
  EXPECT_EQ(r.acc, Vec3(10, 20, -1000));
}

TEST(SessionCsv, WhitespaceCrLfAndByteOrderMarkAreTolerated) {
  const Session s = read("\xEF\xBB\xBFmag_x, mag_y ,mag_z\r\n 1 ,+2,\t3\r\n");
  ASSERT_EQ(s.readings.size(), 1u);
  EXPECT_EQ(s.readings[0].mag, Vec3(1, 2, 3));
}

TEST(SessionCsv, PlatformFreeMagnetometerOnly) {
  const Session s = read("mag_x,mag_y,mag_z\n1,2,3\n4,5,6\n");
  EXPECT_FALSE(s.has_platform);
  EXPECT_FALSE(s.has_acc);
  ASSERT_EQ(s.readings.size(), 2u);
  EXPECT_EQ(s.readings[1].mag, Vec3(4, 5, 6));
  // Without a position column every row is its own position, numbered from 1.
  EXPECT_EQ(s.readings[0].position, 1);
  EXPECT_EQ(s.readings[1].position, 2);
  EXPECT_EQ(io::session_to_csv(s), "mag_x,mag_y,mag_z\n1,2,3\n4,5,6\n");
}

TEST(SessionCsv, PlatformFreeMagnetometerAndAccelerometer) {
  const Session s = read("acc_x,acc_y,acc_z,mag_x,mag_y,mag_z\n0.5,-0.25,-1000,1,2,3\n");
  EXPECT_FALSE(s.has_platform);
  EXPECT_TRUE(s.has_acc);
  ASSERT_EQ(s.readings.size(), 1u);
  EXPECT_EQ(s.readings[0].acc, Vec3(0.5, -0.25, -1000));
  EXPECT_EQ(io::session_to_csv(s), "mag_x,mag_y,mag_z,acc_x,acc_y,acc_z\n1,2,3,0.5,-0.25,-1000\n");
}

TEST(SessionCsv, PlatformFreeRoundTripsBitExact) {
  Session s = simulate(paper_compass(), default_plan(), {2, 5});
  s.has_platform = false;
  for (std::size_t i = 0; i < s.readings.size(); ++i) {
    s.readings[i].position = int(i) + 1;
    s.readings[i].phase.clear();
    s.readings[i].enc_deg.setZero();
  }
  expect_same_readings(s, read(io::session_to_csv(s)));
  s.has_acc = false;
  for (Reading& r : s.readings) r.acc.setZero();
  const Session back = read(io::session_to_csv(s));
  EXPECT_FALSE(back.has_acc);
  expect_same_readings(s, back);
}

TEST(SessionCsv, PhaseColumnIsOptionalAndRepeatsMayBeApart) {
  const Session s = read(
      "position,enc_x_deg,enc_y_deg,enc_z_deg,mag_x,mag_y,mag_z\n"
      "1,0,0,0,1,2,3\n"
      "2,0,0,90,1,2,3\n"
      "1,0,0,0,1,2,4\n");
  EXPECT_TRUE(s.has_platform);
  ASSERT_EQ(s.readings.size(), 3u);
  EXPECT_EQ(s.readings[0].phase, "");
  const auto groups = group_by_position(s);
  ASSERT_EQ(groups.size(), 2u);
  EXPECT_EQ(groups[0].readings.size(), 2u);
}

// ---- bad input
// -------------------------------------------------------------------------------------------------

TEST(SessionCsvBadInput, MissingMagColumn) {
  EXPECT_EQ(session_error("# c: 1\nmag_x,mag_y\n1,2\n"),
            "bad.csv:2: missing column 'mag_z' (every session has the magnetometer's raw output)");
}

TEST(SessionCsvBadInput, AnotherFormatIsRefusedNotMisread) {
  EXPECT_EQ(session_error("# format: compasscal-session/2\nmag_x,mag_y,mag_z\n1,2,3\n"),
            "bad.csv: unknown format 'compasscal-session/2' in its '# format:' line (expected "
            "'compasscal-session/1')");
  EXPECT_EQ(session_error("# format: compasscal-plan/1\nmag_x,mag_y,mag_z\n1,2,3\n"),
            "bad.csv: unknown format 'compasscal-plan/1' in its '# format:' line (expected "
            "'compasscal-session/1')");
}

TEST(SessionCsvBadInput, MissingColumnNamesTheHeaderLineEvenWithCommentsBeforeTheData) {
  EXPECT_EQ(session_error("mag_x,mag_y\n# comment\n\n1,2\n"),
            "bad.csv:1: missing column 'mag_z' (every session has the magnetometer's raw output)");
  EXPECT_EQ(session_error("\n\nmag_x,mag_z\n"),
            "bad.csv:3: missing column 'mag_y' (every session has the magnetometer's raw output)");
}

TEST(SessionCsvBadInput, MissingOneEncoderColumnWhenOthersArePresent) {
  EXPECT_EQ(session_error("position,phase,enc_x_deg,enc_z_deg,mag_x,mag_y,mag_z\n1,a,0,0,1,2,3\n"),
            "bad.csv:1: missing column 'enc_y_deg' (a platform session has position and the three encoder "
            "columns)");
}

TEST(SessionCsvBadInput, EncodersWithoutPositionOrPositionWithoutEncoders) {
  EXPECT_EQ(session_error("enc_x_deg,enc_y_deg,enc_z_deg,mag_x,mag_y,mag_z\n0,0,0,1,2,3\n"),
            "bad.csv:1: missing column 'position' (a platform session has position and the three encoder "
            "columns)");
  EXPECT_EQ(session_error("position,mag_x,mag_y,mag_z\n1,1,2,3\n"),
            "bad.csv:1: missing column 'enc_x_deg' (a platform session has position and the three encoder "
            "columns)");
}

TEST(SessionCsvBadInput, PartialAccColumns) {
  EXPECT_EQ(session_error("mag_x,mag_y,mag_z,acc_x,acc_z\n1,2,3,4,5\n"),
            "bad.csv:1: missing column 'acc_y' (acc_x, acc_y and acc_z come together)");
}

TEST(SessionCsvBadInput, NonNumber) {
  EXPECT_EQ(session_error("mag_x,mag_y,mag_z\n1,2,3\n1,abc,3\n"),
            "bad.csv:3: column 'mag_y': 'abc' is not a number");
  EXPECT_EQ(session_error("mag_x,mag_y,mag_z\n1,2,3x\n"), "bad.csv:2: column 'mag_z': '3x' is not a number");
  EXPECT_EQ(session_error("mag_x,mag_y,mag_z\n1,,3\n"), "bad.csv:2: column 'mag_y': '' is not a number");
  EXPECT_EQ(session_error("mag_x,mag_y,mag_z\n+-1,2,3\n"),
            "bad.csv:2: column 'mag_x': '+-1' is not a number");
  EXPECT_EQ(session_error("mag_x,mag_y,mag_z\n+,2,3\n"), "bad.csv:2: column 'mag_x': '+' is not a number");
  EXPECT_EQ(session_error("mag_x,mag_y,mag_z\n0x10,2,3\n"),
            "bad.csv:2: column 'mag_x': '0x10' is not a number");
  EXPECT_EQ(session_error("mag_x,mag_y,mag_z,acc_x,acc_y,acc_z\n1,2,3,4,5,six\n"),
            "bad.csv:2: column 'acc_z': 'six' is not a number");
  EXPECT_EQ(session_error(std::string(kPlatformHeader) + "1,a,0,zero,0,1,2,3,4,5,6\n"),
            "bad.csv:2: column 'enc_y_deg': 'zero' is not a number");
}

TEST(SessionCsvBadInput, NanInfAndOverflowAreNotFiniteNumbers) {
  for (const char* bad : {"nan", "NaN", "-nan", "inf", "-inf", "+inf", "infinity", "1e999", "-1e999"}) {
    EXPECT_EQ(session_error(std::string("mag_x,mag_y,mag_z\n1,2,3\n1,2,") + bad + "\n"),
              std::string("bad.csv:3: column 'mag_z': '") + bad + "' is not a finite number")
        << bad;
  }
  EXPECT_EQ(session_error(std::string(kPlatformHeader) + "1,a,0,0,inf,1,2,3,4,5,6\n"),
            "bad.csv:2: column 'enc_z_deg': 'inf' is not a finite number");
}

TEST(SessionCsvBadInput, WrongFieldCount) {
  EXPECT_EQ(session_error("mag_x,mag_y,mag_z\n1,2,3\n1,2\n"),
            "bad.csv:3: 2 fields, but the header has 3 columns");
  EXPECT_EQ(session_error("mag_x,mag_y,mag_z\n1,2,3,4\n"),
            "bad.csv:2: 4 fields, but the header has 3 columns");
}

TEST(SessionCsvBadInput, DuplicateColumn) {
  EXPECT_EQ(session_error("# k: v\nmag_x,mag_y,mag_z,mag_y\n1,2,3,4\n"),
            "bad.csv:2: column 'mag_y' appears twice");
}

TEST(SessionCsvBadInput, EmptyColumnName) {
  EXPECT_EQ(session_error("mag_x,,mag_z\n1,2,3\n"), "bad.csv:1: empty column name in the header");
}

TEST(SessionCsvBadInput, EmptyFileOrOnlyComments) {
  EXPECT_EQ(session_error(""), "bad.csv: no header row (the file is empty or only comments)");
  EXPECT_EQ(session_error("\n\n"), "bad.csv: no header row (the file is empty or only comments)");
  EXPECT_EQ(session_error("# format: compasscal-session/1\n# only comments\n"),
            "bad.csv: no header row (the file is empty or only comments)");
}

TEST(SessionCsvBadInput, HeaderOnly) {
  EXPECT_EQ(session_error("mag_x,mag_y,mag_z\n"), "bad.csv: no readings (only a header)");
  EXPECT_EQ(session_error(std::string("# a: b\n") + kPlatformHeader + "\n# trailing comment\n"),
            "bad.csv: no readings (only a header)");
}

TEST(SessionCsvBadInput, PositionNotAnInteger) {
  for (const char* bad : {"1.5", "x", "", "1e3", "+1", "99999999999"}) {
    EXPECT_EQ(session_error(std::string(kPlatformHeader) + "1,a,0,0,0,1,2,3,4,5,6\n" + bad +
                            ",a,0,0,0,1,2,3,4,5,6\n"),
              std::string("bad.csv:3: column 'position': '") + bad + "' is not an integer")
        << bad;
  }
}

TEST(SessionCsvBadInput, EncodersDifferingBetweenRepeatsOfAPosition) {
  EXPECT_EQ(session_error(std::string(kPlatformHeader) + "1,a,0,0,0,1,2,3,4,5,6\n"
                                                         "2,a,0,0,90,1,2,3,4,5,6\n"
                                                         "1,a,0,0,0.001,1,2,3,4,5,6\n"),
            "bad.csv:4: position 1 has encoder angles different from its first reading on line 2");
}

TEST(SessionCsvBadInput, NulByte) {
  EXPECT_EQ(session_error(std::string("mag_x,mag_y,mag_z\n1,2") + '\0' + "3\n"),
            "bad.csv:2: binary data (a NUL byte) in a text file");
}

TEST(PlanCsvBadInput, MissingColumnsDuplicatePositionsAndNonNumbers) {
  EXPECT_EQ(plan_error("position,phase,enc_x_deg,enc_y_deg\n1,a,0,0\n"),
            "bad.csv:1: missing column 'enc_z_deg' (a plan gives the three encoder angles)");
  EXPECT_EQ(plan_error("phase,enc_x_deg,enc_y_deg,enc_z_deg\na,0,0,0\n"),
            "bad.csv:1: missing column 'position' (a plan lists numbered positions)");
  EXPECT_EQ(plan_error("position,enc_x_deg,enc_y_deg,enc_z_deg\n1,0,0,0\n1,0,0,30\n"),
            "bad.csv:3: position 1 appears twice");
  EXPECT_EQ(plan_error("position,enc_x_deg,enc_y_deg,enc_z_deg\n1,0,nan,0\n"),
            "bad.csv:2: column 'enc_y_deg': 'nan' is not a finite number");
  EXPECT_EQ(plan_error("position,enc_x_deg,enc_y_deg,enc_z_deg\n"), "bad.csv: no positions (only a header)");
}

TEST(SessionCsvBadInput, ErrorIsAnInputErrorNamingTheGivenSource) {
  try {
    io::session_from_csv(io::parse_csv("mag_x\n1\n", "dir/my session.csv"));
    FAIL() << "no error";
  } catch (const io::InputError& e) {
    EXPECT_EQ(
        std::string(e.what()),
        "dir/my session.csv:1: missing column 'mag_y' (every session has the magnetometer's raw output)");
  }
}

}  // namespace
}  // namespace compasscal
