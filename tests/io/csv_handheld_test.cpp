// Session files "as they come" (docs/formats.md, "Session files from other tools"): pose and time columns,
// another tool's column names through a mapping, accelerometer units and conventions, comments and CRLF,
// and the real CK-Explorer log read from ../shared.

#include "compasscal/io/columns.hpp"
#include "compasscal/io/csv.hpp"
#include "compasscal/io/errors.hpp"

#include "support/paths.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <string>

namespace compasscal {
namespace {

constexpr const char* kFile = "h.csv";

Session read(const std::string& text, const io::SessionReadOptions& options = {}) {
  return io::session_from_csv(io::parse_csv(text, kFile), options);
}

std::string error_of(const std::string& text, const io::SessionReadOptions& options = {}) {
  try {
    read(text, options);
  } catch (const io::InputError& e) {
    return e.what();
  }
  return "";
}

io::SessionReadOptions mapped(const std::string& spec) {
  io::SessionReadOptions o;
  o.columns = io::ColumnMapping::parse(spec);
  return o;
}

TEST(CsvHandheld, PoseAndTimeColumnsAreReadAndWrittenBack) {
  const std::string text =
      "t_s,pose,mag_x,mag_y,mag_z,acc_x,acc_y,acc_z\n"
      "0,level,1,2,3,0,0,-1\n"
      "0.01,level,1,2,3,0,0,-1\n"
      "0.02,,4,5,6,0.5,0,-0.8\n"
      "0.02,nose_down,4,5,6,1,0,0\n";
  const Session s = read(text);
  ASSERT_EQ(s.readings.size(), 4u);
  EXPECT_TRUE(s.has_pose);
  EXPECT_TRUE(s.has_time);
  EXPECT_FALSE(s.has_platform);
  EXPECT_EQ(s.readings[0].pose, "level");
  EXPECT_EQ(s.readings[2].pose, "");
  EXPECT_EQ(s.readings[3].pose, "nose_down");
  EXPECT_DOUBLE_EQ(s.readings[1].t_s, 0.01);
  EXPECT_EQ(s.readings[3].line, 5u);
  // The writer writes both columns, and what it writes reads back to the same session.
  const std::string back = io::session_to_csv(s);
  EXPECT_NE(back.find("mag_x,mag_y,mag_z,acc_x,acc_y,acc_z,t_s,pose\n"), std::string::npos) << back;
  const Session again = read(back);
  ASSERT_EQ(again.readings.size(), 4u);
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(again.readings[i].pose, s.readings[i].pose);
    EXPECT_EQ(again.readings[i].t_s, s.readings[i].t_s);
    EXPECT_EQ(again.readings[i].mag, s.readings[i].mag);
    EXPECT_EQ(again.readings[i].acc, s.readings[i].acc);
  }
}

TEST(CsvHandheld, EveryPoseNameIsAccepted) {
  for (const char* p : kPoseNames) {
    const Session s = read(std::string("pose,mag_x,mag_y,mag_z\n") + p + ",1,2,3\n");
    EXPECT_EQ(s.readings[0].pose, p);
  }
}

TEST(CsvHandheld, WithoutPoseOrTimeNeitherIsWritten) {
  const Session s = read("mag_x,mag_y,mag_z,acc_x,acc_y,acc_z\n1,2,3,0,0,-1\n");
  EXPECT_FALSE(s.has_pose);
  EXPECT_FALSE(s.has_time);
  EXPECT_TRUE(std::isnan(s.readings[0].t_s));
  EXPECT_EQ(io::session_to_csv(s), "mag_x,mag_y,mag_z,acc_x,acc_y,acc_z\n1,2,3,0,0,-1\n");
}

TEST(CsvHandheld, AnUnknownPoseIsRefusedNamingFileLineAndValue) {
  const std::string m = error_of("pose,mag_x,mag_y,mag_z\nlevel,1,2,3\nsideways,1,2,3\n");
  EXPECT_NE(m.find("h.csv:3"), std::string::npos) << m;
  EXPECT_NE(m.find("'sideways'"), std::string::npos) << m;
  EXPECT_NE(m.find("nose_down"), std::string::npos) << m;
  // Case matters: the names are those of kPoseNames.
  EXPECT_NE(error_of("pose,mag_x,mag_y,mag_z\nLevel,1,2,3\n").find("h.csv:2"), std::string::npos);
}

TEST(CsvHandheld, TimeMustBeFiniteAndNonDecreasing) {
  EXPECT_EQ(error_of("t_s,mag_x,mag_y,mag_z\n0,1,2,3\n0,1,2,3\n1,1,2,3\n"), "");
  const std::string back = error_of("t_s,mag_x,mag_y,mag_z\n0,1,2,3\n2,1,2,3\n1.5,1,2,3\n");
  EXPECT_NE(back.find("h.csv:4"), std::string::npos) << back;
  EXPECT_NE(back.find("earlier than 2 s on line 3"), std::string::npos) << back;
  const std::string nan = error_of("t_s,mag_x,mag_y,mag_z\nnan,1,2,3\n");
  EXPECT_NE(nan.find("h.csv:2: column 't_s'"), std::string::npos) << nan;
  const std::string empty = error_of("t_s,mag_x,mag_y,mag_z\n,1,2,3\n");
  EXPECT_NE(empty.find("h.csv:2: column 't_s'"), std::string::npos) << empty;
}

TEST(CsvHandheld, AnotherToolsNamesAreMappedAndTheMessageSuggestsTheMapping) {
  const std::string text = "ax,ay,az,mx,my,mz\n0.1,0.2,-0.9,10,20,30\n";
  const std::string m = error_of(text);
  EXPECT_NE(m.find("h.csv:1: missing column 'mag_x'"), std::string::npos) << m;
  EXPECT_NE(m.find("mag_x=mx,mag_y=my,mag_z=mz,acc_x=ax,acc_y=ay,acc_z=az"), std::string::npos) << m;
  const Session s = read(text, mapped("mag_x=mx,mag_y=my,mag_z=mz,acc_x=ax,acc_y=ay,acc_z=az"));
  EXPECT_TRUE(s.has_acc);
  EXPECT_EQ(s.readings[0].mag, Vec3(10, 20, 30));
  EXPECT_EQ(s.readings[0].acc, Vec3(0.1, 0.2, -0.9));
  // t_s and pose may be mapped too.
  const Session t =
      read("time,face,mx,my,mz\n0.5,left,1,2,3\n", mapped("mag_x=mx,mag_y=my,mag_z=mz,t_s=time,pose=face"));
  EXPECT_TRUE(t.has_time);
  EXPECT_EQ(t.readings[0].t_s, 0.5);
  EXPECT_EQ(t.readings[0].pose, "left");
}

TEST(CsvHandheld, SuggestedMappingsCoverCommonSpellings) {
  EXPECT_EQ(io::suggest_mapping({"MagX", "MagY", "MagZ"}), "mag_x=MagX,mag_y=MagY,mag_z=MagZ");
  EXPECT_EQ(io::suggest_mapping({"accel.x", "accel.y", "accel.z", "mag.x", "mag.y", "mag.z"}),
            "mag_x=mag.x,mag_y=mag.y,mag_z=mag.z,acc_x=accel.x,acc_y=accel.y,acc_z=accel.z");
  EXPECT_EQ(io::suggest_mapping({"Mag_X [uT]", "Mag_Y [uT]", "Mag_Z [uT]"}),
            "mag_x=Mag_X [uT],mag_y=Mag_Y [uT],mag_z=Mag_Z [uT]");
  EXPECT_EQ(io::suggest_mapping({"mx", "my"}), "");  // not all three: no suggestion
  EXPECT_EQ(io::suggest_mapping({"temperature", "pressure"}), "");
  // A header without a magnetometer at all keeps the plain message.
  const std::string m = error_of("temperature,pressure\n1,2\n");
  EXPECT_NE(m.find("missing column 'mag_x'"), std::string::npos) << m;
  EXPECT_EQ(m.find("mapping"), std::string::npos) << m;
}

TEST(CsvHandheld, AccelerometerUnitAndConventionAreAppliedOnReading) {
  const std::string text = "mag_x,mag_y,mag_z,acc_x,acc_y,acc_z\n1,2,3,0.980665,0,9.80665\n";
  io::SessionReadOptions o;
  o.acc_scale = *io::acc_unit_scale("m/s2");
  const Session si = read(text, o);
  EXPECT_NEAR(si.readings[0].acc.x(), 0.1, 1e-15);
  EXPECT_NEAR(si.readings[0].acc.z(), 1.0, 1e-15);
  o.acc_convention = io::AccConvention::kGravity;  // +1 g on the axis pointing down: specific force -1 g
  const Session sg = read(text, o);
  EXPECT_NEAR(sg.readings[0].acc.z(), -1.0, 1e-15);
  EXPECT_NEAR(sg.readings[0].acc.x(), -0.1, 1e-15);
  EXPECT_EQ(sg.readings[0].mag, Vec3(1, 2, 3));  // the magnetometer is never scaled: any unit goes
  EXPECT_EQ(io::acc_unit_scale("g"), 1.0);
  EXPECT_EQ(io::acc_unit_scale("m/s^2"), 1.0 / 9.80665);
  EXPECT_FALSE(io::acc_unit_scale("mg"));
  EXPECT_EQ(io::acc_convention_from_string("gravity"), io::AccConvention::kGravity);
  EXPECT_FALSE(io::acc_convention_from_string("up"));
}

TEST(CsvHandheld, TheMagnetometersUnitIsALabelInTheMetadata) {
  io::SessionReadOptions o;
  o.mag_unit = "uT";
  const Session s = read("mag_x,mag_y,mag_z\n31000.5,-2e-7,0.001\n", o);
  EXPECT_EQ(s.metadata.at("mag_unit"), "uT");
  EXPECT_EQ(s.readings[0].mag, Vec3(31000.5, -2e-7, 0.001));  // no range assumed of any unit
}

TEST(CsvHandheld, CommentLinesAndCrlfLineEnds) {
  const Session s = read(
      "# recorded by another tool\r\n# mag_unit: gauss\r\nax,ay,az,mx,my,mz\r\n# a comment between rows\r\n"
      "0,0,-1,0.1,0.2,0.3\r\n\r\n0,0,-1,0.1,0.2,0.4\r\n",
      mapped("mag_x=mx,mag_y=my,mag_z=mz,acc_x=ax,acc_y=ay,acc_z=az"));
  ASSERT_EQ(s.readings.size(), 2u);
  EXPECT_EQ(s.readings[1].mag, Vec3(0.1, 0.2, 0.4));
  EXPECT_EQ(s.readings[1].line, 7u);
  EXPECT_EQ(s.metadata.at("mag_unit"), "gauss");
}

/// The CK-Explorer log (../shared/data/ck-explorer-acc-mag, README there): ax..mz in g and gauss(?), the
/// accelerometer giving the gravity vector (az = -1.02 g at the start, with the board lying chip up).
std::string ck_explorer_log() {
  return (std::filesystem::path(COMPASSCAL_SOURCE_DIR) / ".." / "shared" / "data" / "ck-explorer-acc-mag" /
          "acc_mag_log.csv")
      .string();
}

TEST(CsvHandheld, ReadsTheRealCkExplorerLogWithItsMappingAndConvention) {
  const std::string path = ck_explorer_log();
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "no " << path << " (the shared data are not here)";
  io::SessionReadOptions o = mapped("mag_x=mx,mag_y=my,mag_z=mz,acc_x=ax,acc_y=ay,acc_z=az");
  o.acc_convention = io::AccConvention::kGravity;
  o.mag_unit = "gauss";
  const Session s = io::read_session(path, o);
  ASSERT_EQ(s.readings.size(), 12000u);
  EXPECT_TRUE(s.has_acc);
  EXPECT_FALSE(s.has_platform);
  EXPECT_FALSE(s.has_time);
  // The first row, ax,ay,az = -0.0969686,0.148642,-1.02146 as gravity, is +1.02 g on z as specific force.
  EXPECT_EQ(s.readings[0].acc, Vec3(0.0969686, -0.148642, 1.02146));
  EXPECT_EQ(s.readings[0].mag, Vec3(-0.13622, 0.2737, -0.17024));
  EXPECT_EQ(s.readings[0].line, 2u);
  double sum = 0.0;
  for (const Reading& r : s.readings) sum += r.acc.norm();
  EXPECT_NEAR(sum / double(s.readings.size()), 1.0, 0.01);  // in g, as the README measured
  // Without the mapping the message names the mapping to give.
  try {
    io::read_session(path);
    ADD_FAILURE() << "read without a mapping";
  } catch (const io::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("mag_x=mx,mag_y=my,mag_z=mz,acc_x=ax,acc_y=ay,acc_z=az"),
              std::string::npos)
        << e.what();
  }
}

TEST(CsvHandheld, GyroscopeColumnsAreReadInTheirStatedUnitKeptInRadiansAndWrittenBack) {
  const std::string body = "t_s,mag_x,mag_y,mag_z,gyr_x,gyr_y,gyr_z\n0,1,2,3,90,-180,0.5\n0.1,1,2,3,0,0,0\n";
  const Session deg = io::session_from_csv(io::parse_csv("# gyr_unit: deg/s\n" + body, "g.csv"));
  ASSERT_TRUE(deg.has_gyr);
  EXPECT_NEAR(deg.readings[0].gyr.x(), M_PI / 2, 1e-15);
  EXPECT_NEAR(deg.readings[0].gyr.y(), -M_PI, 1e-15);
  // The reading option wins over the file's line; written back in rad/s, it reads back the same.
  io::SessionReadOptions rad;
  rad.gyr_unit = "rad/s";
  const Session as_rad = io::session_from_csv(io::parse_csv("# gyr_unit: deg/s\n" + body, "g.csv"), rad);
  EXPECT_EQ(as_rad.readings[0].gyr, Vec3(90, -180, 0.5));
  const std::string written = io::session_to_csv(deg);
  EXPECT_NE(written.find("# gyr_unit: rad/s"), std::string::npos) << written;
  const Session again = io::session_from_csv(io::parse_csv(written, "w.csv"));
  ASSERT_TRUE(again.has_gyr);
  EXPECT_EQ(again.readings[0].gyr, deg.readings[0].gyr);
  // No unit, an unknown unit, two of three columns: refused, saying what to do.
  auto refusal = [](const std::string& text) {
    try {
      io::session_from_csv(io::parse_csv(text, "g.csv"));
    } catch (const io::InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(refusal(body).find("the gyroscope's unit is not given"), std::string::npos);
  EXPECT_NE(refusal("# gyr_unit: rpm\n" + body).find("'rpm' is not rad/s or deg/s"), std::string::npos);
  EXPECT_NE(refusal("# gyr_unit: rad/s\nmag_x,mag_y,mag_z,gyr_x,gyr_y\n1,2,3,4,5\n").find("come together"),
            std::string::npos);
  // Without them, nothing is written.
  EXPECT_FALSE(io::session_from_csv(io::parse_csv("mag_x,mag_y,mag_z\n1,2,3\n", "m.csv")).has_gyr);
}

}  // namespace
}  // namespace compasscal
