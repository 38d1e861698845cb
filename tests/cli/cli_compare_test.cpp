// compasscal compare, run as a user would: the table, the JSON's documented keys (docs/formats.md, "Compare
// output"), and bad options refused.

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

TEST(CliCompare, JsonHasTheDocumentedKeys) {
  ScratchDir dir;
  const auto r = run_cli("compare --methods error-separation --trials 2 --threads 2 --seed 5 --json", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.err, "");  // no progress bar when standard error is not a terminal
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j.at("format"), "compasscal-compare/1");
  EXPECT_EQ(j.at("compass"), "paper");
  EXPECT_EQ(j.at("trials"), 2);
  EXPECT_EQ(j.at("seed"), 5);
  EXPECT_EQ(j.at("eval_positions_per_trial"), 108);
  ASSERT_EQ(j.at("methods").size(), 1u);
  const auto& m = j.at("methods")[0];
  EXPECT_EQ(m.at("method"), "error-separation");
  EXPECT_EQ(m.at("session"), "platform");
  EXPECT_EQ(m.at("trials_ok"), 2);
  for (const char* region : {"level", "tilted60", "all"}) {
    for (const char* k : {"max", "mean_max", "rms", "n"}) {
      EXPECT_TRUE(m.at("heading_error_deg").at(region).contains(k)) << region << k;
      EXPECT_TRUE(m.at("noise_floor_deg").at(region).contains(k)) << region << k;
    }
    EXPECT_GT(m.at("rms_over_floor").at(region).get<double>(), 0.5);
    EXPECT_LT(m.at("rms_over_floor").at(region).get<double>(), 3.0);
  }
  for (const char* k : {"mag_bias_field_units", "mag_matrix_relative", "inclination_deg", "acc_offset_g",
                        "acc_matrix_relative"})
    EXPECT_TRUE(m.at("parameter_errors").contains(k)) << k;
  EXPECT_GT(m.at("seconds_per_calibration").at("median").get<double>(), 0.0);
  // The same seed with another thread count prints the same figures.
  const auto one = run_cli("compare --methods error-separation --trials 2 --threads 1 --seed 5 --json", dir);
  ASSERT_EQ(one.code, 0) << one.err;
  auto a = j, b = nlohmann::json::parse(one.out);
  for (auto* d : {&a, &b}) {
    (*d)["threads"] = 0;
    (*d)["methods"][0]["seconds_per_calibration"] = nullptr;
  }
  EXPECT_EQ(a, b);
}

TEST(CliCompare, TableNamesEveryMethodAndTheFloor) {
  ScratchDir dir;
  const auto r = run_cli("compare --methods error-separation,joint --trials 1 --compass high-dip", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(contains(r.out, "Monte Carlo study of compass 'high-dip': 1 trials")) << r.out;
  EXPECT_TRUE(contains(r.out, "\nerror-separation   platform")) << r.out;
  EXPECT_TRUE(contains(r.out, "\njoint              platform")) << r.out;
  EXPECT_TRUE(contains(r.out, "\nnoise floor")) << r.out;
}

TEST(CliCompare, BadOptionsAreRefused) {
  ScratchDir dir;
  const auto m = run_cli("compare --methods error-separation,nope", dir);
  EXPECT_EQ(m.code, 2);
  EXPECT_TRUE(contains(m.err, "'nope' is not a calibration method")) << m.err;
  const auto t = run_cli("compare --trials 0", dir);
  EXPECT_NE(t.code, 0);
  const auto c = run_cli("compare --compass no-such-file.json --trials 1", dir);
  EXPECT_EQ(c.code, 2);
  EXPECT_TRUE(contains(c.err, "no-such-file.json")) << c.err;
  const auto mt = run_cli("compare --mountings 0,z45 --trials 1", dir);
  EXPECT_EQ(mt.code, 2);
  EXPECT_TRUE(contains(mt.err, "--mountings")) << mt.err;
}

}  // namespace
}  // namespace compasscal
