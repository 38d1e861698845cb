// The hand-held methods through the tool, as a user runs them: simulate --handheld, calibrate --method
// sphere|ellipsoid|ellipsoid-ml|auto [--align accel|none], and the commands that read a calibration
// (evaluate, apply, diff, report) on the result.

#include "support/cli.hpp"
#include "support/text.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <string>

namespace compasscal {
namespace {

using test::contains;
using test::run_cli;
using test::ScratchDir;
using test::slurp;

TEST(CliHandheld, SimulateCalibrateAndUseTheCalibration) {
  ScratchDir d;
  ASSERT_EQ(
      run_cli("simulate --handheld --compass paper --samples 300 --pose-readings 20 --out hh.csv", d).code,
      0);
  const std::string text = slurp(d.file("hh.csv"));
  EXPECT_TRUE(contains(text, "mag_x,mag_y,mag_z,acc_x,acc_y,acc_z,t_s,pose"));
  EXPECT_TRUE(contains(text, ",nose_down\n"));
  for (const std::string method : {"sphere", "ellipsoid", "ellipsoid-ml", "auto"}) {
    const auto r = run_cli("calibrate hh.csv --method " + method + " --out " + method + ".json", d);
    ASSERT_EQ(r.code, 0) << method << ": " << r.err;
    EXPECT_TRUE(contains(r.out, "hand-held: ")) << r.out;
    EXPECT_TRUE(contains(r.out, "D not observable by hand")) << r.out;
    const nlohmann::json j = nlohmann::json::parse(slurp(d.file(method + ".json")));
    const nlohmann::json& h = j.at("quality").at("handheld");
    EXPECT_EQ(h.at("model"), method == "auto" ? "ellipsoid-ml" : method);
    EXPECT_TRUE(h.at("aligned").get<bool>())
        << "accelerometer columns and varied attitudes: aligned by default";
    EXPECT_EQ(j.at("quality").at("parameters").at("names").size(), 29u);
  }
  // Not aligned on request, and said so.
  auto r = run_cli("calibrate hh.csv --method ellipsoid --align none --out none.json", d);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(contains(r.out, "not aligned")) << r.out;
  // The calibration in the commands that read one.
  ASSERT_EQ(run_cli("simulate --compass paper --out p.csv", d).code, 0);
  r = run_cli("evaluate p.csv --cal ellipsoid-ml.json --truth paper --json", d);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(nlohmann::json::parse(r.out).at("overall").contains("noise_floor_deg"));
  r = run_cli("apply hh.csv --cal ellipsoid-ml.json --out headings.csv", d);
  EXPECT_EQ(r.code, 0) << r.err;
  r = run_cli("diff none.json ellipsoid-ml.json", d);
  EXPECT_EQ(r.code, 0) << r.err;
  r = run_cli("report p.csv --cal ellipsoid-ml.json --truth paper --out report.html", d);
  EXPECT_EQ(r.code, 0) << r.err;
}

TEST(CliHandheld, BadOptionsAreBadInput) {
  ScratchDir d;
  ASSERT_EQ(run_cli("simulate --handheld --compass paper --samples 50 --out hh.csv", d).code, 0);
  auto r = run_cli("calibrate hh.csv --method ellipsoid --align gyro", d);
  EXPECT_EQ(r.code, 2);
  EXPECT_TRUE(contains(r.err, "--align")) << r.err;
  r = run_cli("simulate --compass paper --samples 50", d);
  EXPECT_EQ(r.code, 2) << "hand-held options need --handheld";
  r = run_cli("simulate --handheld --compass paper --coverage 5", d);
  EXPECT_EQ(r.code, 2);
  EXPECT_TRUE(contains(r.err, "coverage")) << r.err;
  // Too few readings: refused (exit 1) with the reason.
  ASSERT_EQ(
      run_cli("simulate --handheld --compass paper --samples 5 --pose-readings 0 --out few.csv", d).code, 0);
  r = run_cli("calibrate few.csv --method ellipsoid-ml", d);
  EXPECT_EQ(r.code, 1);
  EXPECT_TRUE(contains(r.err, "5 readings")) << r.err;
}

}  // namespace
}  // namespace compasscal
