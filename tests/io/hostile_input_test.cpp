// The readers under hostile input (docs/hostile-input.md): every problem is an InputError naming the place,
// never a crash, a raw library exception or a whole value echoed.

#include "compasscal/io/calibration_record.hpp"
#include "compasscal/io/compass_json.hpp"
#include "compasscal/io/csv.hpp"
#include "compasscal/io/errors.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <string>

namespace compasscal {
namespace {

std::string message_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const io::InputError& e) {
    return e.what();
  }
  return "(no InputError)";
}

TEST(HostileJson, DeepArraysAndObjectsAreRefusedAtTheCap) {
  const std::string deep = std::string(100000, '[') + std::string(100000, ']');
  EXPECT_NE(message_of([&] { io::compass_from_json(deep, "d.json"); }).find("nested deeper than 32"),
            std::string::npos);
  std::string objects;
  for (int i = 0; i < 40; ++i) objects += "{\"a\":";
  objects += "1" + std::string(40, '}');
  EXPECT_NE(message_of([&] { io::compass_from_json(objects, "o.json"); }).find("o.json: a.a.a"),
            std::string::npos);
  EXPECT_NE(message_of([&] { io::calibration_record_from_json(deep, "c.json"); }).find("nested deeper"),
            std::string::npos);
}

TEST(HostileJson, NestingUpToTheCapIsParsed) {
  const std::string ok =
      "{\"format\": \"compasscal/1\", \"notes\": " + std::string(30, '[') + std::string(30, ']') + "}";
  EXPECT_EQ(message_of([&] { io::compass_from_json(ok, "ok.json"); }).find("nested"), std::string::npos);
}

TEST(HostileJson, ADuplicateKeyIsNamed) {
  const std::string m = message_of(
      [] { io::compass_from_json("{\"format\": \"compasscal/1\", \"format\": \"x\"}", "d.json"); });
  EXPECT_NE(m.find("d.json: $: key 'format' appears twice"), std::string::npos) << m;
}

TEST(HostileJson, ANearlySingularMatrixIsRefusedWithItsCondition) {
  std::string json = io::compass_to_json(paper_compass());
  const std::string key = "\"soft_iron\": [";
  json.insert(json.find(key) + key.size(), "[1, 0, 0], [0, 1, 0], [0, 0, 1e-9]], \"x\": [");
  const std::string m = message_of([&] { io::compass_from_json(json, "s.json"); });
  EXPECT_NE(m.find("magnetometer.soft_iron: singular or nearly so (condition number 1e+09"),
            std::string::npos)
      << m;
}

TEST(HostileJson, ANegativeUncertaintyIsRefused) {
  nlohmann::json doc = nlohmann::json::parse(io::compass_to_json(paper_compass()));
  doc["quality"] = {{"mag_noise_lsb", -1}};
  const std::string m = message_of([&] { io::calibration_record_from_json(doc.dump(), "c.json"); });
  EXPECT_NE(m.find("an uncertainty must be a finite number >= 0"), std::string::npos) << m;
}

TEST(HostileCsv, ABadByteIsNamedByLineAndColumn) {
  const std::string m = message_of([] { io::parse_csv("mag_x,mag_y,mag_z\n1,2,3\n1,\xE9,3\n", "s.csv"); });
  EXPECT_EQ(m, "s.csv:3: byte 0xE9 at column 3 is not UTF-8 (text files are UTF-8)");
}

TEST(HostileCsv, MetadataWithANewlineIsWrittenOnOneLine) {
  Session s;
  s.metadata["compass"] = "a\nb\rc";
  s.readings.push_back(Reading{});
  const std::string csv = io::session_to_csv(s);
  EXPECT_NE(csv.find("# compass: a\\nb\\rc\n"), std::string::npos) << csv;
  EXPECT_EQ(io::session_from_csv(io::parse_csv(csv, "back")).readings.size(), 1u);
}

}  // namespace
}  // namespace compasscal
