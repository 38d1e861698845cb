// compasscal export (io/export.hpp and the CLI): each format against values computed by hand for two
// calibrations, one whose correction is symmetric (nothing lost) and one whose sensor axes are turned 2 deg
// about z (a rotation no symmetric matrix holds: 2 deg of heading at every heading).

#include "compasscal/io/export.hpp"
#include "compasscal/io/compass_json.hpp"
#include "compasscal/io/errors.hpp"

#include "support/cli.hpp"
#include "support/text.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdlib>
#include <map>
#include <sstream>
#include <string>
#include <vector>

namespace compasscal::test {
namespace {

constexpr double kTol = 1e-12;

// b = (100, -200, 50) LSB, k = 1000 LSB/He, axes = I, S = [[1, 0.1, 0], [0.1, 1, 0], [0, 0, 1]]:
// C = S^-1 / 1000 = [[1, -0.1, 0], [-0.1, 1, 0], [0, 0, 0.99]] / 990, symmetric positive definite.
const char* kSymmetricCal = R"({"format": "compasscal/1",
  "magnetometer": {"bias_lsb": [100, -200, 50], "sensitivity_lsb_per_unit": [1000, 1000, 1000],
                   "axes": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "soft_iron": [[1, 0.1, 0], [0.1, 1, 0], [0, 0, 1]]},
  "accelerometer": {"matrix": [[0.001, 0, 0], [0, 0.002, 0], [0, 0, 0.004]], "offset_g": [0.01, -0.02, 0.03]},
  "field": {"declination_deg": 0, "inclination_deg": 60}})";

/// Sensor axes Rz(2 deg) (rows), k = 1000, b = 0: C = Rz(-2 deg) / 1000 = U P with U = Rz(-2 deg), P = I /
/// 1000.
std::string rotated_cal() {
  const double c = std::cos(2.0 * M_PI / 180.0), s = std::sin(2.0 * M_PI / 180.0);
  return fmt::format(R"({{"format": "compasscal/1",
  "magnetometer": {{"bias_lsb": [0, 0, 0], "sensitivity_lsb_per_unit": [1000, 1000, 1000],
                   "axes": [[{}, {}, 0], [{}, {}, 0], [0, 0, 1]]}},
  "field": {{"declination_deg": 10, "inclination_deg": 60}}}})",
                     c, -s, s, c);
}

/// NAME -> value from "NAME,VALUE" (ArduPilot) or "param set NAME VALUE" (PX4) lines.
std::map<std::string, double> params(const std::string& text) {
  std::map<std::string, double> p;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    if (line.starts_with("param set ")) line = line.substr(10);
    const std::size_t sep = line.find_first_of(", ");
    p[line.substr(0, sep)] = std::stod(line.substr(sep + 1));
  }
  return p;
}

/// M = 0.5 S^-1 of the symmetric calibration: diagonal (0.5, 0.5, 0.5 * 0.99) / 0.99, off-diagonal
/// (-0.05 / 0.99, 0, 0), under the format's six names (diagonal x, y, z; then (0,1), (0,2), (1,2)).
void expect_symmetric_matrix(const std::map<std::string, double>& p, const std::vector<std::string>& names) {
  const double expected[6] = {0.5 / 0.99, 0.5 / 0.99, 0.5, -0.05 / 0.99, 0.0, 0.0};
  for (int i = 0; i < 6; ++i)
    EXPECT_NEAR(p.at(names[std::size_t(i)]), expected[i], kTol) << names[std::size_t(i)];
}

io::ExportOptions options() {
  io::ExportOptions o;
  o.lsb_per_gauss = 1000.0;  // 0.001 gauss per LSB
  o.field_gauss = 0.5;       // 1 He = 0.5 gauss
  o.source = "cal.json";
  return o;
}

TEST(Export, FormatNamesRoundTrip) {
  EXPECT_EQ(io::export_format_names(), (std::vector<std::string>{"ardupilot", "px4", "c-header", "json"}));
  for (const std::string& name : io::export_format_names()) {
    const std::optional<io::ExportFormat> format = io::export_format_from_string(name);
    ASSERT_TRUE(format.has_value()) << name;
    EXPECT_EQ(io::to_string(*format), name);
  }
  EXPECT_FALSE(io::export_format_from_string("PX4").has_value());
}

TEST(Export, ArduPilotByHand) {
  const Compass cal = io::compass_from_json(kSymmetricCal, "cal.json");
  const std::string text = io::export_calibration(cal, io::ExportFormat::kArduPilot, options());
  const auto p = params(text);
  // OFS = -b * 1000 / lsb_per_gauss mG; M = (0.5 G/He / 0.001 G/LSB) C = 0.5 S^-1.
  EXPECT_NEAR(p.at("COMPASS_OFS_X"), -100.0, kTol);
  EXPECT_NEAR(p.at("COMPASS_OFS_Y"), 200.0, kTol);
  EXPECT_NEAR(p.at("COMPASS_OFS_Z"), -50.0, kTol);
  expect_symmetric_matrix(p, {"COMPASS_DIA_X", "COMPASS_DIA_Y", "COMPASS_DIA_Z", "COMPASS_ODI_X",
                              "COMPASS_ODI_Y", "COMPASS_ODI_Z"});
  EXPECT_EQ(p.at("COMPASS_SCALE"), 1.0);
  EXPECT_EQ(p.size(), 10u);
  EXPECT_TRUE(contains(text, "it costs 0.0000 deg of heading at most")) << text;
  EXPECT_TRUE(contains(text, "accelerometer")) << text;
}

TEST(Export, Px4ByHand) {
  const Compass cal = io::compass_from_json(kSymmetricCal, "cal.json");
  const auto p = params(io::export_calibration(cal, io::ExportFormat::kPx4, options()));
  // OFF = b / lsb_per_gauss gauss (subtracted); the same matrix as ArduPilot's.
  EXPECT_NEAR(p.at("CAL_MAG0_XOFF"), 0.1, kTol);
  EXPECT_NEAR(p.at("CAL_MAG0_YOFF"), -0.2, kTol);
  EXPECT_NEAR(p.at("CAL_MAG0_ZOFF"), 0.05, kTol);
  expect_symmetric_matrix(p, {"CAL_MAG0_XSCALE", "CAL_MAG0_YSCALE", "CAL_MAG0_ZSCALE", "CAL_MAG0_XODIAG",
                              "CAL_MAG0_YODIAG", "CAL_MAG0_ZODIAG"});
  EXPECT_EQ(p.at("CAL_MAG0_ROT"), 0.0);
}

TEST(Export, TheRotationLostCostsItsAngleOfHeading) {
  const Compass cal = io::compass_from_json(rotated_cal(), "cal.json");
  const io::SymmetricCorrection s = io::symmetric_correction(cal, 1000.0, 0.5);
  EXPECT_NEAR(s.rotation_lost_deg, 2.0, 1e-9);
  EXPECT_NEAR(s.heading_error_max_deg, 2.0, 1e-9);
  EXPECT_NEAR(s.heading_error_rms_deg, 2.0, 1e-9);
  EXPECT_TRUE(s.matrix.isApprox(0.5 * Mat3::Identity(), kTol)) << s.matrix;
  io::ExportOptions o = options();
  o.max_heading_cost_deg = 5.0;  // 2 deg is the default limit itself, which a rounding could cross
  const std::string text = io::export_calibration(cal, io::ExportFormat::kArduPilot, o);
  EXPECT_TRUE(contains(text, "the rotation part of compasscal's correction, 2.0000 deg")) << text;
  EXPECT_TRUE(contains(text, "it costs 2.0000 deg of heading at most, 2.0000 deg rms")) << text;
}

TEST(Export, FieldUnitsAndMissingOptions) {
  Compass cal = io::compass_from_json(kSymmetricCal, "cal.json");
  io::ExportOptions o = options();
  o.field_gauss.reset();
  EXPECT_THROW(io::export_calibration(cal, io::ExportFormat::kPx4, o), io::InputError);  // He needs it
  cal.field.unit = "uT";  // 1 uT = 0.01 gauss: M = (0.01 / 0.001) C = 10 C
  const auto p = params(io::export_calibration(cal, io::ExportFormat::kPx4, o));
  EXPECT_NEAR(p.at("CAL_MAG0_ZSCALE"), 0.01, kTol);
  o.lsb_per_gauss.reset();
  try {
    io::export_calibration(cal, io::ExportFormat::kArduPilot, o);
    FAIL();
  } catch (const io::InputError& e) {
    EXPECT_TRUE(contains(e.what(), "the driver's scale in LSB per gauss is needed")) << e.what();
  }
  EXPECT_NO_THROW(io::export_calibration(cal, io::ExportFormat::kJson, o));  // needs neither
}

TEST(Export, JsonByHand) {
  const Compass cal = io::compass_from_json(kSymmetricCal, "cal.json");
  const auto j = nlohmann::json::parse(io::export_calibration(cal, io::ExportFormat::kJson, options()));
  EXPECT_EQ(j.at("format"), "compasscal-correction/1");
  const auto& m = j.at("magnetometer");
  EXPECT_EQ(m.at("unit"), "He");
  const double expected[3][3] = {{1 / 990.0, -0.1 / 990.0, 0}, {-0.1 / 990.0, 1 / 990.0, 0}, {0, 0, 0.001}};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c)
      EXPECT_NEAR(m.at("matrix")[r][c].get<double>(), expected[r][c], 1e-15) << r << c;
  EXPECT_EQ(m.at("offset_lsb"), nlohmann::json::parse("[100.0, -200.0, 50.0]"));
  const auto& a = j.at("accelerometer");
  EXPECT_EQ(a.at("matrix")[1][1].get<double>(), 0.002);
  EXPECT_EQ(a.at("offset_g"), nlohmann::json::parse("[0.01, -0.02, 0.03]"));
}

/// The C header compiled by the system's C compiler, its functions run on one reading.
TEST(Export, CHeaderCompilesAndCorrectsByHand) {
  ScratchDir dir;
  dir.write("cal.json", kSymmetricCal);
  const test::CliResult r = run_cli("export --cal cal.json --format c-header --out cal.h", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  if (std::system("cc --version >/dev/null 2>&1") != 0) GTEST_SKIP() << "no C compiler (cc)";
  dir.write("main.c",
            "#define COMPASSCAL_REAL double\n#include \"cal.h\"\n#include <stdio.h>\n"
            "int main(void) {\n  const double m[3] = {1100, -200, 50}, a[3] = {1000, 500, 250};\n"
            "  double h[3], f[3];\n  compasscal_correct_mag(m, h);\n  compasscal_correct_acc(a, f);\n"
            "  printf(\"%.17g %.17g %.17g %.17g %.17g %.17g\\n\", h[0], h[1], h[2], f[0], f[1], f[2]);\n"
            "  return 0;\n}\n");
  const std::string cmd = "cd '" + dir.path().string() +
                          "' && cc -std=c99 -Wall -Wextra -Werror -o main main.c && ./main > out.txt";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  std::istringstream out(slurp(dir.file("out.txt")));
  double v[6];
  for (double& x : v) out >> x;
  // raw - b = (1000, 0, 0): h = 1000 C e_x = (1, -0.1, 0) / 0.99; f = A raw + A0 = (1.01, 0.98, 1.03).
  EXPECT_NEAR(v[0], 1 / 0.99, kTol);
  EXPECT_NEAR(v[1], -0.1 / 0.99, kTol);
  EXPECT_NEAR(v[2], 0.0, kTol);
  EXPECT_NEAR(v[3], 1.01, kTol);
  EXPECT_NEAR(v[4], 0.98, kTol);
  EXPECT_NEAR(v[5], 1.03, kTol);
}

TEST(Export, CliWritesEachFormatAndRefusesWithoutItsOptions) {
  ScratchDir dir;
  dir.write("cal.json", kSymmetricCal);
  for (const char* f : {"ardupilot", "px4"}) {
    const test::CliResult r = run_cli(
        std::string("export --cal cal.json --lsb-per-gauss 1000 --field-gauss 0.5 --format ") + f, dir);
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_EQ(r.out, io::export_calibration(io::compass_from_json(kSymmetricCal, "cal.json"),
                                            *io::export_format_from_string(f), options()));
    const test::CliResult bad =
        run_cli(std::string("export --cal cal.json --format ") + f + " --out x.txt", dir);
    EXPECT_EQ(bad.code, 2);
    EXPECT_TRUE(contains(bad.err, "--lsb-per-gauss is required")) << bad.err;
    EXPECT_FALSE(std::filesystem::exists(dir.file("x.txt")));
  }
  const test::CliResult no_field = run_cli("export --cal cal.json --format px4 --lsb-per-gauss 1000", dir);
  EXPECT_EQ(no_field.code, 2);
  EXPECT_TRUE(
      contains(no_field.err, "--field-gauss is required for --format px4: the local field's magnitude"))
      << no_field.err;
  EXPECT_EQ(run_cli("export --cal cal.json --format json", dir).code, 0);
  EXPECT_EQ(run_cli("export --cal cal.json --format mavlink", dir).code, 2);
}

}  // namespace
}  // namespace compasscal::test
