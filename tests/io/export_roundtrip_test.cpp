// Round trips that can fail (issue 18): each export format parsed back by its own rules
// (tests/support/export_readback.hpp) gives the same corrected field as apply (MagnetometerModel::correct)
// on 10,000 random readings, within float32's precision, for every built-in compass and for extreme but
// valid calibrations; what a format cannot hold is refused, naming the parameter and the limit. The C header
// is also compiled by the system's C compiler and run on the readings. And every string that goes into an
// export is escaped by its format's function, tested against that format's comment and line rules.

#include "compasscal/io/compass_json.hpp"
#include "compasscal/io/errors.hpp"
#include "compasscal/io/export.hpp"

#include "support/cli.hpp"
#include "support/export_readback.hpp"
#include "support/text.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace compasscal {
namespace {

using test::contains;
using test::ScratchDir;

constexpr std::size_t kReadings = 10000;
constexpr io::ExportFormat kFormats[] = {io::ExportFormat::kArduPilot, io::ExportFormat::kPx4,
                                         io::ExportFormat::kCHeader, io::ExportFormat::kJson};
const char* name_of(io::ExportFormat f) {
  switch (f) {
    case io::ExportFormat::kArduPilot:
      return "ardupilot";
    case io::ExportFormat::kPx4:
      return "px4";
    case io::ExportFormat::kCHeader:
      return "c-header";
    case io::ExportFormat::kJson:
      return "json";
  }
  return "";
}

/// A calibration as compasscal reads it: written and read back through the compass JSON reader, so that
/// every case is one the reader accepts.
Compass valid(const Compass& c) {
  return io::compass_from_json(io::compass_to_json(c), "case.json");
}

/// A driver scale that makes the firmware's matrix near 1 (as a real driver's would), 1 He = 0.5 gauss.
io::ExportOptions options_for(const Compass& cal) {
  io::ExportOptions o;
  o.field_gauss = 0.5;
  o.source = "case.json";
  const double g_unit = io::gauss_per_field_unit(cal, o);
  const Mat3 C = io::correction_matrix(cal.mag);
  o.lsb_per_gauss = 1.0 / (g_unit * C.reshaped().stableNorm() / std::sqrt(3.0));
  return o;
}

/// Exports `cal` in every format; each accepted export must round-trip within float precision, each
/// refusal must be expected. Returns the worst relative error over the accepted formats.
double expect_round_trips(const std::string& label, const Compass& cal, const io::ExportOptions& o,
                          const std::array<bool, 4>& accepted, const std::string& refusal_names = "") {
  const std::vector<Vec3> raws = test::random_raw_readings(cal, kReadings, 42);
  double worst = 0.0;
  for (std::size_t k = 0; k < 4; ++k) {
    const io::ExportFormat f = kFormats[k];
    SCOPED_TRACE(label + " / " + name_of(f));
    std::string text;
    try {
      text = io::export_calibration(cal, f, o);
    } catch (const io::InputError& e) {
      EXPECT_FALSE(accepted[k]) << "refused: " << e.what();
      EXPECT_TRUE(contains(e.what(), "case.json: cannot export")) << e.what();
      if (!refusal_names.empty()) {
        EXPECT_TRUE(contains(e.what(), refusal_names)) << e.what();
      }
      continue;
    }
    if (!accepted[k]) {
      ADD_FAILURE() << "exported, but expected to be refused:\n" << text;
      continue;
    }
    const test::RoundTrip r = test::round_trip(cal, f, o, text, raws);
    EXPECT_LE(r.worst_ratio, 1.0) << "worst relative error " << r.worst_relative;
    worst = std::max(worst, r.worst_relative);
  }
  return worst;
}

TEST(ExportRoundTrip, EveryBuiltInCompassInEveryFormat) {
  for (const std::string& name : builtin_compass_names()) {
    const Compass cal = *builtin_compass(name);
    // Their heading costs are below the default limit (rough: 2.8 deg), so all four formats export.
    const double worst = expect_round_trips(name, cal, options_for(cal), {true, true, true, true});
    EXPECT_LT(worst, 1e-5) << name;  // float's precision: a few times 6e-8 of the terms' sizes
    std::printf("[ round trip ] %s: worst relative error %.2g over %zu readings and 4 formats\n",
                name.c_str(), worst, kReadings);
  }
}

/// The paper's compass with soft_iron = s I and its bias scaled alike (so that the field's output and the
/// bias keep their proportion: a bias of 700 LSB against a field of 1e-100 LSB no arithmetic corrects).
Compass scaled_soft_iron(double s) {
  Compass c = *builtin_compass("paper");
  c.mag.soft_iron = s * Mat3::Identity();
  c.mag.bias_lsb *= s;
  return valid(c);
}

TEST(ExportRoundTrip, ExtremeSoftIronIsExactInJsonAndRefusedWhereFloatCannotHoldIt) {
  // soft_iron = 1e200 I, 1e103 I and 1e-103 I (condition 1, accepted on reading): the correction matrix
  // is 1e-200 / k ... 1e103 / k, exact in a double (nan, inf or all-zero before), beyond float's range.
  for (const double s : {1e200, 1e103, 1e-103}) {
    const Compass cal = scaled_soft_iron(s);
    expect_round_trips(fmt::format("soft_iron {}", s), cal, options_for(cal), {false, false, false, true});
    const Mat3 C = io::correction_matrix(cal.mag);
    EXPECT_TRUE(C.allFinite());
    EXPECT_LT((C * cal.mag.matrix() - Mat3::Identity()).norm(), 1e-12) << C;  // the inverse of T = Mk Mo S
  }
  // What the float formats say: the parameter and the limit.
  const Compass big = scaled_soft_iron(1e200);
  try {
    io::export_calibration(big, io::ExportFormat::kCHeader, options_for(big));
    FAIL();
  } catch (const io::InputError& e) {
    EXPECT_TRUE(contains(e.what(), "COMPASSCAL_MAG_MATRIX would be at most")) << e.what();
    EXPECT_TRUE(contains(e.what(), "below the smallest normal float (1.1754944e-38)")) << e.what();
  }
  const Compass far = scaled_soft_iron(1e-103);
  try {
    io::export_calibration(far, io::ExportFormat::kPx4, options_for(far));
    FAIL();
  } catch (const io::InputError& e) {
    EXPECT_TRUE(contains(e.what(), "beyond the range of a float (largest 3.4028235e+38)")) << e.what();
  }
}

TEST(ExportRoundTrip, ExtremeSensitivitiesBiasesAndFields) {
  Compass base = *builtin_compass("paper");
  {  // the smallest sensitivity a file may have, no bias: C = 1e6, raw of 1e-6 LSB; every format holds it
    Compass c = base;
    c.mag.sensitivity_lsb_per_unit = Vec3(1e-6, 1.2e-6, 1.1e-6);
    c.mag.bias_lsb.setZero();
    c = valid(c);
    expect_round_trips("k = 1e-6", c, options_for(c), {true, true, true, true});
  }
  {  // the largest sensitivity, with a bias of 1e9 LSB: float still keeps the field
    Compass c = base;
    c.mag.sensitivity_lsb_per_unit = Vec3(1e12, 0.9e12, 0.8e12);
    c.mag.bias_lsb = Vec3(1e9, -2e9, 5e8);
    c = valid(c);
    expect_round_trips("k = 1e12", c, options_for(c), {true, true, true, true});
  }
  {  // a bias of 100 times the field's output: float keeps about 1e-5 of the field, within the limit
    Compass c = base;
    c.mag.bias_lsb = Vec3(3e5, -2e5, 1e5);
    c = valid(c);
    expect_round_trips("bias 3e5", c, options_for(c), {true, true, true, true});
  }
  {  // a bias of 1e4 times the field's output: float would keep 1e-3 of it; a double keeps it
    Compass c = base;
    c.mag.bias_lsb = Vec3(3e7, -2e7, 1e7);
    c = valid(c);
    expect_round_trips("bias 3e7", c, options_for(c), {false, false, false, true},
                       "in float arithmetic the corrected field would keep only");
  }
  {  // offsets of 1.7e308 LSB: beyond float, and beyond what a double keeps of the field
    Compass c = base;
    c.mag.bias_lsb = Vec3(1.7e308, 0, 0);
    c = valid(c);
    expect_round_trips("bias 1.7e308", c, options_for(c), {false, false, false, false});
    try {
      io::export_calibration(c, io::ExportFormat::kCHeader, options_for(c));
      FAIL();
    } catch (const io::InputError& e) {
      EXPECT_TRUE(
          contains(e.what(), "COMPASSCAL_MAG_BIAS_LSB would be 1.7e+308, beyond the range of a float"))
          << e.what();
    }
  }
  {  // a field of 1e-300 He: a double holds it, float cannot
    Compass c = base;
    c.field.magnitude = 1e-300;
    c.mag.sensitivity_lsb_per_unit = Vec3(1, 1, 1);
    c.mag.bias_lsb.setZero();
    c = valid(c);
    expect_round_trips("field 1e-300", c, options_for(c), {false, false, false, true},
                       "the field's magnitude, 1e-300 'He', is outside [1.1754944e-34, 2.1267647e+37]");
  }
  const Mat3 R = (Eigen::AngleAxisd(0.3, Vec3(1, 2, 3).normalized())).toRotationMatrix();
  {  // a soft-iron matrix of condition 100, turned: every format
    Compass c = base;
    c.mag.soft_iron = R * Vec3(1.0, 0.3, 0.01).asDiagonal() * R.transpose();
    c = valid(c);
    expect_round_trips("condition 100", c, options_for(c), {true, true, true, true});
  }
  {  // condition 1e5: float arithmetic would keep only about 1e-2 of the field in its worst direction
    Compass c = base;
    c.mag.soft_iron = R * Vec3(1.0, 0.1, 1e-5).asDiagonal() * R.transpose();
    c = valid(c);
    expect_round_trips("condition 1e5", c, options_for(c), {false, false, false, true},
                       "in float arithmetic the corrected field would keep only");
  }
}

TEST(ExportRoundTrip, ATurnTheFirmwareCannotHoldIsRefusedUnlessAllowed) {
  // Two negative sensitivities: det C > 0, but C's rotation part is a half turn (179.5 deg of heading
  // before, exported with exit 0). Refused by default, naming the cost; allowed explicitly, the firmware's
  // field is the turned one, and the notes say the cost.
  Compass c = *builtin_compass("paper");
  c.mag.sensitivity_lsb_per_unit.x() *= -1.0;
  c.mag.sensitivity_lsb_per_unit.y() *= -1.0;
  c = valid(c);
  io::ExportOptions o = options_for(c);
  for (const io::ExportFormat f : {io::ExportFormat::kArduPilot, io::ExportFormat::kPx4}) {
    try {
      io::export_calibration(c, f, o);
      FAIL() << name_of(f);
    } catch (const io::HeadingCostError& e) {
      EXPECT_GT(e.cost_deg, 170.0);
      EXPECT_TRUE(contains(e.what(), "cannot hold the rotation part of the correction (1")) << e.what();
      EXPECT_TRUE(contains(e.what(), "more than the 5 deg allowed")) << e.what();
    }
  }
  o.max_heading_cost_deg = 180.0;
  expect_round_trips("two negative sensitivities", c, o, {true, true, true, true});
  std::vector<std::string> notes;
  io::export_calibration(c, io::ExportFormat::kPx4, o, &notes);
  ASSERT_FALSE(notes.empty());
  EXPECT_TRUE(contains(notes[0], "deg of heading at most")) << notes[0];
  // One negative sensitivity is a left-handed triad: no rotation makes it right.
  Compass left = *builtin_compass("paper");
  left.mag.sensitivity_lsb_per_unit.z() *= -1.0;
  EXPECT_THROW(io::export_calibration(valid(left), io::ExportFormat::kPx4, o), io::InputError);
}

TEST(ExportRoundTrip, AVerticalFieldGetsTheCostOfAHorizontalOne) {
  Compass c = *builtin_compass("paper");
  // Every sensor axis turned 1.15 deg about z (rows of axes: a_i -> R a_i).
  c.mag.axes = c.mag.axes * Eigen::AngleAxisd(0.02, Vec3::UnitZ()).toRotationMatrix().transpose();
  c.field.inclination_deg = 90.0;
  c = valid(c);
  const io::SymmetricCorrection s = io::symmetric_correction(c, 1000.0, 0.01);
  EXPECT_TRUE(s.heading_cost_in_horizontal_field);
  EXPECT_GT(s.heading_error_max_deg, 0.5);  // the 1.15 deg turn about z shows in a horizontal field
  std::vector<std::string> notes;
  io::ExportOptions o = options_for(c);
  o.max_heading_cost_deg = 180.0;
  const std::string text = io::export_calibration(c, io::ExportFormat::kArduPilot, o, &notes);
  EXPECT_TRUE(contains(text, "in a horizontal field")) << text;
  ASSERT_FALSE(notes.empty());
  EXPECT_TRUE(contains(notes[0], "in a horizontal field (the calibration's, I = 90 deg")) << notes[0];
}

TEST(ExportRoundTrip, FirmwareRangesAreNotedNamingTheParameterAndTheLimit) {
  // The paper's compass at 1090 LSB per gauss and 0.48 gauss (the README's example): DIA far below 0.2
  // and offsets beyond COMPASS_OFFS_MAX, which ArduPilot's calibrator would refuse.
  const Compass c = *builtin_compass("paper");
  io::ExportOptions o;
  o.lsb_per_gauss = 1090.0;
  o.field_gauss = 0.48;
  o.source = "cal.json";
  std::vector<std::string> notes;
  io::export_calibration(c, io::ExportFormat::kArduPilot, o, &notes);
  std::string all;
  for (const auto& n : notes) all += n + "\n";
  EXPECT_TRUE(contains(all, "COMPASS_DIA_X = ")) << all;
  EXPECT_TRUE(contains(all, "is outside 0.2 to 5, the range ArduPilot's own calibrator accepts")) << all;
  notes.clear();
  o.lsb_per_gauss = 10.0 * 3269.0 / 0.48;  // scales of about 10
  io::export_calibration(c, io::ExportFormat::kPx4, o, &notes);
  all.clear();
  for (const auto& n : notes) all += n + "\n";
  EXPECT_TRUE(contains(all, "CAL_MAG0_XSCALE = ")) << all;
  EXPECT_TRUE(contains(all, "is outside 0.1 to 3, the range of PX4's parameter definition")) << all;
}

/// The C header compiled (C89, float) and run on the 10,000 readings, against apply's correction.
TEST(ExportRoundTrip, TheCHeaderCompiledAndRunOnTenThousandReadings) {
  if (std::system("cc --version >/dev/null 2>&1") != 0) GTEST_SKIP() << "no C compiler (cc)";
  Compass wide = *builtin_compass("paper");
  wide.mag.sensitivity_lsb_per_unit = Vec3(1e12, 0.9e12, 0.8e12);
  wide.mag.bias_lsb = Vec3(1e9, -2e9, 5e8);
  for (const auto& [label, cal] :
       std::vector<std::pair<std::string, Compass>>{{"paper", *builtin_compass("paper")},
                                                    {"rough", *builtin_compass("rough")},
                                                    {"k = 1e12", valid(wide)}}) {
    SCOPED_TRACE(label);
    ScratchDir dir;
    const io::ExportOptions o = options_for(cal);
    dir.write("cal.h", io::export_calibration(cal, io::ExportFormat::kCHeader, o));
    const std::vector<Vec3> raws = test::random_raw_readings(cal, kReadings, 7);
    std::string in;
    for (const Vec3& r : raws) in += fmt::format("{:.9g} {:.9g} {:.9g}\n", r.x(), r.y(), r.z());
    dir.write("raw.txt", in);
    dir.write("main.c",
              "#include \"cal.h\"\n#include <stdio.h>\n"
              "int main(void) {\n  float raw[3], h[3];\n"
              "  while (scanf(\"%f %f %f\", &raw[0], &raw[1], &raw[2]) == 3) {\n"
              "    compasscal_correct_mag(raw, h);\n"
              "    printf(\"%.9g %.9g %.9g\\n\", (double)h[0], (double)h[1], (double)h[2]);\n  }\n"
              "  return 0;\n}\n");
    const std::string cmd =
        "cd '" + dir.path().string() +
        "' && cc -std=c89 -pedantic -Wall -Wextra -Werror -o main main.c && ./main < raw.txt "
        "> out.txt";
    ASSERT_EQ(std::system(cmd.c_str()), 0);
    std::istringstream out(test::slurp(dir.file("out.txt")));
    const test::CHeaderCorrection h = test::read_c_header(test::slurp(dir.file("cal.h")));
    const double tol_scale = h.mag_matrix.cast<double>().norm();
    std::size_t n = 0;
    double worst = 0.0;
    for (const Vec3& raw : raws) {
      Vec3 got = Vec3::Zero();
      ASSERT_TRUE(out >> got.x() >> got.y() >> got.z()) << "line " << n;
      const Vec3 expected = cal.mag.correct(raw);
      const double tol = test::float_tolerance(tol_scale, raw.norm(), h.mag_bias_lsb.cast<double>().norm());
      ASSERT_LE((got - expected).norm(), tol) << "reading " << n;
      worst = std::max(worst, (got - expected).norm() / expected.norm());
      ++n;
    }
    EXPECT_EQ(n, kReadings);
    std::printf("[ round trip ] C header compiled, %s: worst relative error %.2g over %zu readings\n",
                label.c_str(), worst, n);
  }
}

// ---- text in exports ------------------------------------------------------------------------------------

/// The reproducer and more: every way out of a comment or a line each format has.
const char* const kHostile[] = {
    "uT */\n#error x\n/*\nparam set SYS_AUTOSTART 4001\nCOMPASS_USE,0",
    "a\rCOMPASS_USE,0\r",
    "x\xC2\x85param set SYS_AUTOSTART 1",  // NEL
    "x\xE2\x80\xA8"
    "COMPASS_USE,0",  // U+2028
    "ends in a backslash \\",
    "trigraph ?"
    "?/\n",
    "/* nested",
    "\xFF\xFE not UTF-8 \xE9",
    "\"quoted\" \\ \x01\x1b[31m",
};

TEST(ExportText, EachFormatsFunctionKeepsTextInsideItsCommentOrString) {
  for (const char* t : kHostile) {
    SCOPED_TRACE(io::excerpt(t));
    for (const io::ExportFormat f : {io::ExportFormat::kArduPilot, io::ExportFormat::kPx4}) {
      const std::string e = io::export_text(t, f);
      EXPECT_NO_THROW(test::check_comment_text("# " + e));
      EXPECT_EQ(e.find('\n'), std::string::npos);
      EXPECT_EQ(io::invalid_utf8_offset(e), std::string::npos);
    }
    const std::string c = io::export_text(t, io::ExportFormat::kCHeader);
    EXPECT_EQ(c.find("*/"), std::string::npos);
    EXPECT_EQ(c.find("/*"), std::string::npos);
    EXPECT_EQ(c.find("?"
                     "?"),
              std::string::npos);
    EXPECT_TRUE(c.empty() || c.back() != '\\');  // no backslash that could splice two lines
    EXPECT_EQ(test::c_code_without_comments("/* " + c + " */x"), " x");
    const std::string j = io::export_text(t, io::ExportFormat::kJson);
    const nlohmann::json parsed = nlohmann::json::parse(j);  // throws on anything that is not a JSON string
    EXPECT_TRUE(parsed.is_string());
  }
  // Printable text stays as it is, in every format.
  EXPECT_EQ(io::export_text("uT, µT", io::ExportFormat::kArduPilot), "uT, µT");
  EXPECT_EQ(io::export_text("uT, µT", io::ExportFormat::kCHeader), "uT, µT");
  EXPECT_EQ(io::export_text("a\nb", io::ExportFormat::kPx4), "a\\nb");
}

TEST(ExportText, AHostileUnitAndFileNameInjectNothingInAnyFormat) {
  // The calibration: its field.unit would end the C comment and add live PX4 and ArduPilot lines;
  // the --cal name has newlines too. Each export, read by its format's strict reader, holds exactly its
  // parameters, and the C header's code is that of a calibration with plain names.
  Compass cal = *builtin_compass("paper");
  cal.field.unit = kHostile[0];
  io::ExportOptions o = options_for(cal);
  o.field_gauss = 0.5;
  for (const char* source :
       {"cal\nCOMPASS_USE,0\nparam set SYS_AUTOSTART 4001.json", "c*/\n#error x\n/*.json"}) {
    o.source = source;
    for (const io::ExportFormat f : kFormats) {
      SCOPED_TRACE(name_of(f));
      const std::string text = io::export_calibration(cal, f, o);
      const std::vector<Vec3> raws = test::random_raw_readings(cal, 100, 3);
      const test::RoundTrip r = test::round_trip(cal, f, o, text, raws);  // strict readers inside
      EXPECT_LE(r.worst_ratio, 1.0);
      if (f == io::ExportFormat::kCHeader) {
        Compass plain = cal;
        plain.field.unit = "u";
        io::ExportOptions po = o;
        po.source = "s";
        EXPECT_EQ(test::c_code_without_comments(text),
                  test::c_code_without_comments(io::export_calibration(plain, f, po)));
      }
      if (f == io::ExportFormat::kJson) {
        const test::JsonCorrection j = test::read_json(text);
        EXPECT_EQ(j.unit, cal.field.unit);
        EXPECT_EQ(j.source, source);
      }
    }
  }
}

}  // namespace
}  // namespace compasscal
