// The compass file (docs/formats.md): JSON with "format": "compasscal/1". Round trips are exact, absent keys
// take documented defaults, and every bad input is refused with a message naming the file, the JSON path and
// the problem.

#include "compasscal/io/compass_json.hpp"
#include "compasscal/io/errors.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include <functional>
#include <set>
#include <string>

namespace compasscal {
namespace {

using nlohmann::json;

void expect_same_compass(const Compass& e, const Compass& a) {
  EXPECT_EQ(e.name, a.name);
  // Bit-exact: Eigen's == compares every coefficient with ==.
  EXPECT_TRUE(e.mag.bias_lsb == a.mag.bias_lsb);
  EXPECT_TRUE(e.mag.sensitivity_lsb_per_unit == a.mag.sensitivity_lsb_per_unit);
  EXPECT_TRUE(e.mag.axes == a.mag.axes);
  EXPECT_TRUE(e.mag.soft_iron == a.mag.soft_iron);
  EXPECT_EQ(e.mag.noise_lsb, a.mag.noise_lsb);
  EXPECT_EQ(e.mag.resolution_lsb, a.mag.resolution_lsb);
  EXPECT_EQ(e.mag.saturation_lsb, a.mag.saturation_lsb);
  EXPECT_TRUE(e.acc.matrix == a.acc.matrix);
  EXPECT_TRUE(e.acc.offset_g == a.acc.offset_g);
  EXPECT_EQ(e.acc.noise_lsb, a.acc.noise_lsb);
  EXPECT_EQ(e.acc.resolution_lsb, a.acc.resolution_lsb);
  EXPECT_EQ(e.acc.saturation_lsb, a.acc.saturation_lsb);
  EXPECT_EQ(e.field.declination_deg, a.field.declination_deg);
  EXPECT_EQ(e.field.inclination_deg, a.field.inclination_deg);
  EXPECT_EQ(e.field.magnitude, a.field.magnitude);
  EXPECT_EQ(e.field.unit, a.field.unit);
  EXPECT_EQ(e.platform.base_tilt_x_deg, a.platform.base_tilt_x_deg);
  EXPECT_EQ(e.platform.base_tilt_y_deg, a.platform.base_tilt_y_deg);
  EXPECT_EQ(e.platform.nonperp_yz_deg, a.platform.nonperp_yz_deg);
  EXPECT_EQ(e.platform.nonperp_xz_deg, a.platform.nonperp_xz_deg);
  EXPECT_EQ(e.platform.nonperp_xy_deg, a.platform.nonperp_xy_deg);
  EXPECT_TRUE(e.platform.mount_deg == a.platform.mount_deg);
  EXPECT_EQ(e.platform.encoder_resolution_deg, a.platform.encoder_resolution_deg);
  EXPECT_EQ(e.platform.setting_error_deg, a.platform.setting_error_deg);
}

Compass round_trip(const Compass& c) {
  return io::compass_from_json(io::compass_to_json(c), "c.json");
}

/// A compass with every field away from its default, none exact in binary.
Compass everything_set() {
  Compass c = paper_compass();
  c.name = "unit \"quoted\" name";
  c.mag.soft_iron << 1.01, 0.013, -0.007,  //
      0.013, 0.97, 0.021,                  //
      -0.007, 0.021, 1.003;
  c.mag.noise_lsb = 0.7;
  c.mag.resolution_lsb = 0.1;
  c.mag.saturation_lsb = 4095.5;
  c.acc.noise_lsb = 1.0 / 3.0;
  c.acc.resolution_lsb = 0.3;
  c.acc.saturation_lsb = 2047.0;
  c.field.declination_deg = -123.456789012345;
  c.field.inclination_deg = 78.1;
  c.field.magnitude = 0.4823;
  c.field.unit = "gauss";
  c.platform.base_tilt_x_deg = 0.1;
  c.platform.base_tilt_y_deg = -0.2;
  c.platform.nonperp_yz_deg = 0.3;
  c.platform.nonperp_xz_deg = -0.4;
  c.platform.nonperp_xy_deg = 0.5;
  c.platform.mount_deg = Vec3(0.6, -0.7, 0.8);
  c.platform.encoder_resolution_deg = 0.001;
  c.platform.setting_error_deg = 0.05;
  return c;
}

// ---- round trips and defaults
// ----------------------------------------------------------------------------------

TEST(CompassJson, PaperCompassRoundTripsExactly) {
  const Compass c = paper_compass();
  ASSERT_FALSE(c.platform.is_perfect());
  expect_same_compass(c, round_trip(c));
  EXPECT_EQ(io::compass_to_json(round_trip(c)), io::compass_to_json(c));
}

TEST(CompassJson, SoftIronAndEveryPlatformImperfectionRoundTripExactly) {
  const Compass c = everything_set();
  expect_same_compass(c, round_trip(c));
}

TEST(CompassJson, WrittenKeysAreTheDocumentedSchema) {
  const json doc = json::parse(io::compass_to_json(everything_set()));
  auto keys = [](const json& o) {
    std::set<std::string> k;
    for (auto it = o.begin(); it != o.end(); ++it) k.insert(it.key());
    return k;
  };
  using S = std::set<std::string>;
  EXPECT_EQ(keys(doc), (S{"format", "name", "magnetometer", "accelerometer", "field", "platform"}));
  EXPECT_EQ(doc["format"], "compasscal/1");
  EXPECT_EQ(keys(doc["magnetometer"]), (S{"bias_lsb", "sensitivity_lsb_per_unit", "axes", "soft_iron",
                                          "noise_lsb", "resolution_lsb", "saturation_lsb"}));
  EXPECT_EQ(keys(doc["accelerometer"]),
            (S{"matrix", "offset_g", "noise_lsb", "resolution_lsb", "saturation_lsb"}));
  EXPECT_EQ(keys(doc["field"]), (S{"declination_deg", "inclination_deg", "magnitude", "unit"}));
  EXPECT_EQ(keys(doc["platform"]), (S{"base_tilt_deg", "axis_nonperpendicularity_deg", "mount_deg",
                                      "encoder_resolution_deg", "setting_error_deg"}));
  EXPECT_EQ(keys(doc["platform"]["axis_nonperpendicularity_deg"]), (S{"yz", "xz", "xy"}));
  EXPECT_EQ(doc["platform"]["base_tilt_deg"], json::array({0.1, -0.2}));
}

TEST(CompassJson, PerfectPlatformIsOmittedAndReadBackPerfect) {
  Compass c = paper_compass();
  c.platform = PlatformModel{};
  const std::string text = io::compass_to_json(c);
  EXPECT_FALSE(json::parse(text).contains("platform"));
  const Compass back = io::compass_from_json(text, "c.json");
  EXPECT_TRUE(back.platform.is_perfect());
  expect_same_compass(c, back);
}

TEST(CompassJson, PlatformWithOnlyEncoderResolutionOrSettingErrorIsWritten) {
  Compass c = paper_compass();
  c.platform = PlatformModel{};
  c.platform.encoder_resolution_deg = 0.01;
  expect_same_compass(c, round_trip(c));
  c.platform = PlatformModel{};
  c.platform.setting_error_deg = 0.02;
  expect_same_compass(c, round_trip(c));
}

TEST(CompassJson, AbsentOptionalKeysTakeTheirDefaults) {
  const Compass c = io::compass_from_json(R"({
    "format": "compasscal/1",
    "magnetometer": {"bias_lsb": [1, 2, 3], "sensitivity_lsb_per_unit": [10, 20, 30],
                     "axes": [[1, 0, 0], [0, 1, 0], [0, 0, 1]]}
  })",
                                          "min.json");
  Compass expected;
  expected.mag.bias_lsb = Vec3(1, 2, 3);
  expected.mag.sensitivity_lsb_per_unit = Vec3(10, 20, 30);
  expect_same_compass(expected, c);
  EXPECT_TRUE(c.mag.soft_iron == Mat3::Identity());
  EXPECT_TRUE(c.acc.matrix == Mat3::Identity());
  EXPECT_EQ(c.field.magnitude, 1.0);
  EXPECT_EQ(c.field.unit, "He");
  EXPECT_TRUE(c.platform.is_perfect());
}

TEST(CompassJson, PartialSectionsTakeDefaultsPerKey) {
  const Compass c = io::compass_from_json(R"({
    "format": "compasscal/1",
    "magnetometer": {"bias_lsb": [0, 0, 0], "sensitivity_lsb_per_unit": [1, 1, 1],
                     "axes": [[1, 0, 0], [0, 1, 0], [0, 0, 1]]},
    "field": {"declination_deg": 2.7},
    "platform": {"axis_nonperpendicularity_deg": {"xz": 0.25}, "mount_deg": [0, 0, 1]}
  })",
                                          "p.json");
  EXPECT_EQ(c.field.declination_deg, 2.7);
  EXPECT_EQ(c.field.inclination_deg, 0.0);
  EXPECT_EQ(c.field.magnitude, 1.0);
  EXPECT_EQ(c.platform.nonperp_xz_deg, 0.25);
  EXPECT_EQ(c.platform.nonperp_yz_deg, 0.0);
  EXPECT_EQ(c.platform.base_tilt_x_deg, 0.0);
  EXPECT_TRUE(c.platform.mount_deg == Vec3(0, 0, 1));
}

TEST(CompassJson, UnknownKeysAreIgnored) {
  json doc = json::parse(io::compass_to_json(paper_compass()));
  doc["calibration"] = {{"method", "two-step"}, {"residual_rms", 1.2}};
  doc["magnetometer"]["comment"] = "from Table 3";
  expect_same_compass(paper_compass(), io::compass_from_json(doc.dump(), "x.json"));
}

TEST(CompassJson, ExtraJsonKeysAreAddedOnWrite) {
  const json doc =
      json::parse(io::compass_to_json(paper_compass(), R"({"summary": {"termination": "converged"}})"));
  EXPECT_EQ(doc["summary"]["termination"], "converged");
  EXPECT_EQ(doc["format"], "compasscal/1");
}

TEST(CompassJson, ReadCompassPaperGivesThePapersTables) {
  // Against the paper's printed Table 3 and field, typed here, not against paper_compass() itself.
  const Compass c = io::read_compass("paper");
  EXPECT_EQ(c.mag.sensitivity_lsb_per_unit, Vec3(3269.025, 3164.3724, 3201.5393));
  EXPECT_EQ(c.mag.bias_lsb, Vec3(423.2436, -480.5164, 301.2213));
  EXPECT_DOUBLE_EQ(c.field.declination_deg, 2.7);
  EXPECT_DOUBLE_EQ(c.field.inclination_deg, 44.1);
  // Table 1: y_m and z_m lie along y_b and z_b (angle 0; the rows are normalised direction cosines).
  EXPECT_NEAR(c.mag.axes(1, 1), 1.0, 1e-3);
  EXPECT_NEAR(c.mag.axes(2, 2), 1.0, 1e-3);
}

// ---- bad input
// -------------------------------------------------------------------------------------------------

/// The message of the InputError thrown by reading `text` ("" when nothing is thrown).
std::string json_error(const std::string& text) {
  try {
    io::compass_from_json(text, "bad.json");
  } catch (const io::InputError& e) {
    return e.what();
  }
  return "";
}

/// The error for the paper compass's JSON changed by `edit`.
std::string edited_error(const std::function<void(json&)>& edit) {
  json doc = json::parse(io::compass_to_json(paper_compass()));
  edit(doc);
  return json_error(doc.dump());
}

bool starts_with(const std::string& s, const std::string& prefix) {
  return s.rfind(prefix, 0) == 0;
}
bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

TEST(CompassJsonBadInput, NotJson) {
  const std::string e = json_error("this is not json");
  EXPECT_TRUE(starts_with(e, "bad.json: not valid JSON: ")) << e;
  EXPECT_TRUE(contains(e, "line 1, column")) << e;
  const std::string truncated = json_error("{\"format\": \"compasscal/1\",\n \"magnetometer\": {");
  EXPECT_TRUE(starts_with(truncated, "bad.json: not valid JSON: ")) << truncated;
  EXPECT_TRUE(contains(truncated, "line 2")) << truncated;
  EXPECT_TRUE(starts_with(json_error(""), "bad.json: not valid JSON: "));
  EXPECT_EQ(edited_error([](json&) {}), "") << "the unedited document is valid";
}

TEST(CompassJsonBadInput, NumberOverflowingADoubleIsBadInput) {
  // nlohmann reports this as out_of_range.406, not a parse_error; it must still be an InputError (exit 2).
  const std::string e =
      json_error(R"({"format": "compasscal/1", "magnetometer": {"bias_lsb": [1e999, 0, 0]}})");
  EXPECT_TRUE(starts_with(e, "bad.json: not valid JSON: ")) << e;
  EXPECT_TRUE(contains(e, "1e999")) << e;
  // JSON has no NaN or infinity literals.
  for (const char* literal : {"NaN", "Infinity", "-Infinity"}) {
    const std::string n = json_error(std::string(R"({"format": "compasscal/1", "x": )") + literal + "}");
    EXPECT_TRUE(starts_with(n, "bad.json: not valid JSON: ")) << n;
  }
}

TEST(CompassJsonBadInput, NotAnObject) {
  EXPECT_EQ(json_error("[1, 2, 3]"), "bad.json: $: expected a JSON object");
}

TEST(CompassJsonBadInput, UnknownFormat) {
  EXPECT_EQ(edited_error([](json& d) { d["format"] = "compasscal/2"; }),
            "bad.json: format: unknown format \"compasscal/2\" (expected \"compasscal/1\")");
  EXPECT_EQ(edited_error([](json& d) { d["format"] = 1; }),
            "bad.json: format: unknown format 1 (expected \"compasscal/1\")");
}

TEST(CompassJsonBadInput, MissingFormat) {
  EXPECT_EQ(edited_error([](json& d) { d.erase("format"); }),
            "bad.json: format: missing (expected \"compasscal/1\")");
}

TEST(CompassJsonBadInput, MissingOrMistypedSections) {
  EXPECT_EQ(edited_error([](json& d) { d.erase("magnetometer"); }), "bad.json: magnetometer: missing");
  EXPECT_EQ(edited_error([](json& d) { d["magnetometer"] = json::array(); }),
            "bad.json: magnetometer: expected an object");
  EXPECT_EQ(edited_error([](json& d) { d["platform"] = 0; }), "bad.json: platform: expected an object");
  EXPECT_EQ(edited_error([](json& d) { d["magnetometer"].erase("axes"); }),
            "bad.json: magnetometer.axes: missing");
  EXPECT_EQ(edited_error([](json& d) { d["magnetometer"].erase("bias_lsb"); }),
            "bad.json: magnetometer.bias_lsb: missing");
  EXPECT_EQ(edited_error([](json& d) { d["accelerometer"].erase("offset_g"); }),
            "bad.json: accelerometer.offset_g: missing");
  EXPECT_EQ(edited_error([](json& d) { d["accelerometer"].erase("matrix"); }),
            "bad.json: accelerometer.matrix: missing");
}

TEST(CompassJsonBadInput, WrongLengthBias) {
  EXPECT_EQ(edited_error([](json& d) {
              d["magnetometer"]["bias_lsb"] = {1.0, 2.0};
            }),
            "bad.json: magnetometer.bias_lsb: expected an array of 3 numbers, got 2 elements");
  EXPECT_EQ(edited_error([](json& d) {
              d["magnetometer"]["bias_lsb"] = {1.0, 2.0, 3.0, 4.0};
            }),
            "bad.json: magnetometer.bias_lsb: expected an array of 3 numbers, got 4 elements");
  EXPECT_EQ(edited_error([](json& d) { d["magnetometer"]["bias_lsb"] = 5; }),
            "bad.json: magnetometer.bias_lsb: expected an array of 3 numbers, got 5");
  EXPECT_EQ(edited_error([](json& d) { d["accelerometer"]["offset_g"] = json::array(); }),
            "bad.json: accelerometer.offset_g: expected an array of 3 numbers, got 0 elements");
  EXPECT_EQ(edited_error([](json& d) {
              d["platform"]["base_tilt_deg"] = {0.0, 0.0, 0.0};
            }),
            "bad.json: platform.base_tilt_deg: expected an array of 2 numbers, got 3 elements");
  EXPECT_EQ(edited_error([](json& d) { d["platform"]["mount_deg"] = {0.0}; }),
            "bad.json: platform.mount_deg: expected an array of 3 numbers, got 1 elements");
}

TEST(CompassJsonBadInput, WrongLengthRowOfAxes) {
  EXPECT_EQ(edited_error([](json& d) {
              d["magnetometer"]["axes"][1] = {0.0, 1.0, 0.0, 0.0};
            }),
            "bad.json: magnetometer.axes[1]: expected an array of 3 numbers, got 4 elements");
  EXPECT_EQ(edited_error([](json& d) { d["magnetometer"]["axes"].erase(2); }),
            "bad.json: magnetometer.axes: expected an array of 3 rows, got 2 elements");
  EXPECT_EQ(edited_error([](json& d) {
              d["accelerometer"]["matrix"][2] = {1.0, 0.0};
            }),
            "bad.json: accelerometer.matrix[2]: expected an array of 3 numbers, got 2 elements");
  EXPECT_EQ(edited_error([](json& d) { d["magnetometer"]["soft_iron"][0] = "identity"; }),
            "bad.json: magnetometer.soft_iron[0]: expected an array of 3 numbers, got \"identity\"");
}

TEST(CompassJsonBadInput, NonUnitAxisRow) {
  EXPECT_EQ(
      edited_error([](json& d) {
        d["magnetometer"]["axes"][2] = {0.0, 0.0, 2.0};
      }),
      "bad.json: magnetometer.axes[2]: a sensor axis must be a unit vector, this row has norm 2.000000000");
  EXPECT_EQ(
      edited_error([](json& d) {
        d["magnetometer"]["axes"][0] = {0.6, 0.8, 0.1};
      }),
      "bad.json: magnetometer.axes[0]: a sensor axis must be a unit vector, this row has norm 1.004987562");
}

TEST(CompassJsonBadInput, CoplanarAxesAndSingularMatrices) {
  EXPECT_EQ(edited_error([](json& d) {
              d["magnetometer"]["axes"] = {{1, 0, 0}, {0, 1, 0}, {1, 0, 0}};
            }),
            "bad.json: magnetometer.axes: the three sensor axes are coplanar");
  EXPECT_EQ(edited_error([](json& d) {
              d["magnetometer"]["soft_iron"] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 0}};
            }),
            "bad.json: magnetometer.soft_iron: singular or nearly so (condition number inf, at most 1e+06 "
            "accepted)");
  EXPECT_EQ(
      edited_error([](json& d) {
        d["accelerometer"]["matrix"] = {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}};
      }),
      "bad.json: accelerometer.matrix: singular or nearly so (condition number inf, at most 1e+06 accepted)");
}

TEST(CompassJsonBadInput, StringWhereANumberIsExpected) {
  EXPECT_EQ(edited_error([](json& d) { d["magnetometer"]["bias_lsb"][1] = "12"; }),
            "bad.json: magnetometer.bias_lsb[1]: expected a number, got \"12\"");
  EXPECT_EQ(edited_error([](json& d) { d["magnetometer"]["noise_lsb"] = "2.0"; }),
            "bad.json: magnetometer.noise_lsb: expected a number, got \"2.0\"");
  EXPECT_EQ(edited_error([](json& d) { d["magnetometer"]["axes"][0][2] = nullptr; }),
            "bad.json: magnetometer.axes[0][2]: expected a number, got null");
  EXPECT_EQ(edited_error([](json& d) { d["field"]["declination_deg"] = "east"; }),
            "bad.json: field.declination_deg: expected a number, got \"east\"");
  EXPECT_EQ(edited_error([](json& d) { d["platform"]["axis_nonperpendicularity_deg"]["xy"] = true; }),
            "bad.json: platform.axis_nonperpendicularity_deg.xy: expected a number, got true");
  EXPECT_EQ(edited_error([](json& d) { d["platform"]["mount_deg"][0] = "0"; }),
            "bad.json: platform.mount_deg[0]: expected a number, got \"0\"");
  EXPECT_EQ(edited_error([](json& d) { d["field"]["unit"] = 1; }), "bad.json: field.unit: expected a string");
}

TEST(CompassJsonBadInput, ValuesOutOfTheirDomain) {
  EXPECT_EQ(edited_error([](json& d) { d["magnetometer"]["sensitivity_lsb_per_unit"][2] = 0; }),
            "bad.json: magnetometer.sensitivity_lsb_per_unit[2]: must be between 1e-06 and 1e+12 in "
            "magnitude, not 0");
  EXPECT_EQ(edited_error([](json& d) { d["magnetometer"]["noise_lsb"] = -1; }),
            "bad.json: magnetometer: noise_lsb, resolution_lsb and saturation_lsb must not be negative");
  EXPECT_EQ(edited_error([](json& d) { d["accelerometer"]["resolution_lsb"] = -1; }),
            "bad.json: accelerometer: noise_lsb, resolution_lsb and saturation_lsb must not be negative");
  EXPECT_EQ(edited_error([](json& d) { d["field"]["inclination_deg"] = 90.5; }),
            "bad.json: field.inclination_deg: must be within [-90, 90]");
  EXPECT_EQ(edited_error([](json& d) { d["field"]["magnitude"] = 0; }),
            "bad.json: field.magnitude: must be a positive number of at most 1e9 (and not subnormal)");
  EXPECT_EQ(edited_error([](json& d) { d["platform"]["setting_error_deg"] = -0.1; }),
            "bad.json: platform: encoder_resolution_deg and setting_error_deg must not be negative");
}

TEST(CompassJsonBadInput, ReadCompassNamesTheFile) {
  try {
    io::read_compass("/nonexistent/dir/truth.json");
    FAIL() << "no error";
  } catch (const io::InputError& e) {
    EXPECT_TRUE(starts_with(e.what(), "/nonexistent/dir/truth.json: cannot open: ")) << e.what();
  }
}

}  // namespace
}  // namespace compasscal

namespace compasscal::io {
namespace {

TEST(CompassJsonWarnings, AMisspeltKeyIsNamedNotSilentlyDefaulted) {
  nlohmann::json doc = nlohmann::json::parse(compass_to_json(paper_compass()));
  doc["platfrom"] = doc["platform"];                             // a misspelt section
  doc["platform"]["mount_degs"] = doc["platform"]["mount_deg"];  // a misspelt key in a known section
  doc["platform"]["axis_nonperpendicularity_deg"]["zy"] = 0.1;
  doc["quality"] = nlohmann::json::object();  // a calibration file's keys are known
  std::vector<std::string> warnings;
  compass_from_json(doc.dump(), "typo.json", &warnings);
  ASSERT_EQ(warnings.size(), 3u);
  EXPECT_EQ(warnings[0], "typo.json: platfrom: unknown key, ignored");
  EXPECT_EQ(warnings[1], "typo.json: platform.mount_degs: unknown key, ignored");
  EXPECT_EQ(warnings[2], "typo.json: platform.axis_nonperpendicularity_deg.zy: unknown key, ignored");
  std::vector<std::string> none;
  compass_from_json(compass_to_json(paper_compass()), "good.json", &none);
  EXPECT_TRUE(none.empty());
}

}  // namespace
}  // namespace compasscal::io
