// The compass file's platform.remount_std_deg (docs/formats.md): read, written only when set (so the files of
// compasses without it stay as they were), and refused when negative.

#include "compasscal/io/compass_json.hpp"
#include "compasscal/io/errors.hpp"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <string>

namespace compasscal {
namespace {

using json = nlohmann::json;

TEST(RemountJson, WrittenOnlyWhenSetAndReadBackExactly) {
  Compass c = paper_compass();
  EXPECT_FALSE(json::parse(io::compass_to_json(c))["platform"].contains("remount_std_deg"));
  c.platform.remount_std_deg = 0.03;
  const std::string text = io::compass_to_json(c);
  EXPECT_EQ(json::parse(text)["platform"]["remount_std_deg"], 0.03);
  EXPECT_EQ(io::compass_from_json(text, "c.json").platform.remount_std_deg, 0.03);
  // A perfect platform with only a re-seating error still writes the platform object.
  c.platform = PlatformModel{};
  c.platform.remount_std_deg = 0.01;
  EXPECT_EQ(io::compass_from_json(io::compass_to_json(c), "c.json").platform.remount_std_deg, 0.01);
}

TEST(RemountJson, NegativeIsRefusedWithItsPath) {
  json doc = json::parse(io::compass_to_json(paper_compass()));
  doc["platform"]["remount_std_deg"] = -0.1;
  try {
    io::compass_from_json(doc.dump(), "bad.json");
    FAIL() << "accepted";
  } catch (const io::InputError& e) {
    EXPECT_EQ(std::string(e.what()), "bad.json: platform.remount_std_deg: must not be negative");
  }
}

}  // namespace
}  // namespace compasscal
