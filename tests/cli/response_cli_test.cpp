#include "support/cli.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <string>

namespace compasscal::test {
namespace {

std::string table2_path() {
  return std::string(COMPASSCAL_SOURCE_DIR) + "/tests/data/paper_table2.csv";
}

TEST(ResponseCli, HelpWorks) {
  ScratchDir dir;
  const CliResult r = run_cli("response --help", dir);
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("--json"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("eq. 8"), std::string::npos) << r.out;
}

TEST(ResponseCli, TableOfThePaperTable2) {
  ScratchDir dir;
  const CliResult r = run_cli("response '" + table2_path() + "'", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  for (const char* s : {"sensitivity", "bias", "residual_std", "sensitivity_std", "bias_std", "LSB/unit",
                        "LSB", "3269.0250", "3164.3724", "3201.5393", "423.2436", "-480.5164", "301.2213"})
    EXPECT_NE(r.out.find(s), std::string::npos) << s << "\n" << r.out;
  EXPECT_TRUE(r.err.empty()) << r.err;
}

TEST(ResponseCli, JsonShapeAndValues) {
  ScratchDir dir;
  const CliResult r = run_cli("response --json '" + table2_path() + "'", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  ASSERT_TRUE(j.is_object());
  ASSERT_EQ(j.size(), 1u);
  ASSERT_TRUE(j["axes"].is_array());
  ASSERT_EQ(j["axes"].size(), 3u);
  for (const auto& a : j["axes"]) {
    EXPECT_EQ(a.size(), 6u) << a.dump();
    for (const char* k : {"sensitivity", "bias", "residual_std", "sensitivity_std", "bias_std"})
      EXPECT_TRUE(a.at(k).is_number_float()) << k;
    EXPECT_EQ(a.at("n").get<int>(), 12);
  }
  const double k[] = {3269.025, 3164.3724, 3201.5393}, b[] = {423.2436, -480.5164, 301.2213};
  const double tol_k[] = {0.5e-3, 0.5e-4, 0.5e-4};
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(j["axes"][i]["sensitivity"].get<double>(), k[i], tol_k[i]);
    EXPECT_NEAR(j["axes"][i]["bias"].get<double>(), b[i], 0.5e-4);
  }
  EXPECT_NEAR(j["axes"][1]["residual_std"].get<double>(), 4.9, 0.05);
}

TEST(ResponseCli, MissingColumnIsBadInput) {
  ScratchDir dir;
  dir.write("r.csv", "out_x,out_y,out_z,true_x,true_z\n1,2,3,0.1,0.2\n2,3,4,0.2,0.3\n3,4,5,0.3,0.4\n");
  const CliResult r = run_cli("response r.csv", dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("r.csv"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("true_y"), std::string::npos) << r.err;
  EXPECT_TRUE(r.out.empty()) << r.out;
}

TEST(ResponseCli, NonNumberIsBadInputNamingTheLine) {
  ScratchDir dir;
  dir.write("r.csv",
            "# a comment\nout_x,out_y,out_z,true_x,true_y,true_z\n1,2,3,0.1,0.2,0.3\n"
            "2,3,4,0.2,abc,0.4\n3,4,5,0.3,0.4,0.5\n");
  const CliResult r = run_cli("response r.csv --json", dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("r.csv:4:"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("true_y"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("'abc'"), std::string::npos) << r.err;
  EXPECT_TRUE(r.out.empty()) << r.out;
}

TEST(ResponseCli, RefusedFitExitsOne) {
  ScratchDir dir;
  dir.write("r.csv",
            "out_x,out_y,out_z,true_x,true_y,true_z\n1,2,3,0.1,0.2,0.5\n2,3,4,0.2,0.3,0.5\n"
            "3,4,5,0.3,0.4,0.5\n");
  const CliResult r = run_cli("response r.csv", dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("axis z"), std::string::npos) << r.err;
  EXPECT_TRUE(r.out.empty()) << r.out;
}

}  // namespace
}  // namespace compasscal::test
