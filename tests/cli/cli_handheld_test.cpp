// The hand-held methods through the tool, as a user runs them: simulate --handheld, calibrate --method
// sphere|ellipsoid|ellipsoid-ml|auto [--align accel|none], and the commands that read a calibration
// (evaluate, apply, diff, report) on the result.

#include "support/cli.hpp"
#include "support/text.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <sstream>
#include <string>
#include <vector>

namespace compasscal::test {
namespace {

/// `simulate --handheld --compass paper` with 300 free samples and the six poses of 20 readings, written to
/// hh.csv in `d`; its text ("" when the simulation failed).
std::string simulated_paper_session(const ScratchDir& d) {
  if (run_cli("simulate --handheld --compass paper --samples 300 --pose-readings 20 --out hh.csv", d).code !=
      0)
    return "";
  return slurp(d.file("hh.csv"));
}

TEST(CliHandheld, SimulateCalibrateAndUseTheCalibration) {
  ScratchDir d;
  const std::string text = simulated_paper_session(d);
  ASSERT_FALSE(text.empty());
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

// K1 through the tool: readings with the case never tilted more than 10 deg are refused by the ellipsoid
// methods, with the coverage and what to do in words; the sphere (4 parameters) still fits them.
TEST(CliHandheld, ALogThatRestsBetweenTurnsIsCalibratedFromItsRests) {
  ScratchDir d;
  ASSERT_EQ(run_cli("simulate --handheld --compass paper --samples 40 --rest-readings 15 --turn-readings 20 "
                    "--motion 0.05 --pose-readings 0 --out rt.csv",
                    d)
                .code,
            0);
  auto r = run_cli("calibrate rt.csv --method ellipsoid-ml --out seg.json", d);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(contains(r.out, "static segments")) << r.out;
  nlohmann::json h = nlohmann::json::parse(slurp(d.file("seg.json"))).at("quality").at("handheld");
  EXPECT_EQ(h.at("accel_protocol"), "static-segments");
  EXPECT_GE(h.at("static_segments").get<int>(), 40);
  const int at_rest = h.at("static_readings").get<int>();
  EXPECT_GE(at_rest, 40 * 13);
  // By |f| alone, turning readings pass for resting ones.
  r = run_cli("calibrate rt.csv --method ellipsoid-ml --at-rest readings --out all.json", d);
  ASSERT_EQ(r.code, 0) << r.err;
  h = nlohmann::json::parse(slurp(d.file("all.json"))).at("quality").at("handheld");
  EXPECT_EQ(h.at("accel_protocol"), "static-readings");
  EXPECT_GT(h.at("static_readings").get<int>(), at_rest + 100);
  r = run_cli("calibrate rt.csv --method ellipsoid-ml --at-rest sometimes --out x.json", d);
  EXPECT_EQ(r.code, 2);
  EXPECT_FALSE(std::filesystem::exists(d.file("x.json")));
  r = run_cli("simulate --handheld --compass paper --rest-readings 0 --out y.csv", d);
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_TRUE(contains(r.err, "free orientation")) << r.err;
}

// HH15 through the tool: a log longer than --max-readings, read from standard input, is held within the limit
// and the calibration file and summary say what was held; a limit that is not a count is bad input.
TEST(CliHandheld, ALongLogIsHeldWithinMaxReadings) {
  ScratchDir d;
  ASSERT_EQ(run_cli("simulate --handheld --compass paper --samples 600 --rest-readings 15 --turn-readings 15 "
                    "--motion 0.02 --out long.csv",
                    d)
                .code,
            0);
  std::istringstream lines(slurp(d.file("long.csv")));
  int rows = -1;  // the header
  for (std::string l; std::getline(lines, l);) rows += !l.empty() && l[0] != '#';
  auto r = run_cli("calibrate - --method auto --max-readings 4096 --out held.json", d, d.file("long.csv"));
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(slurp(d.file("held.json")));
  EXPECT_EQ(j.at("source").at("session_readings"), std::to_string(rows));
  EXPECT_LE(std::stoi(j.at("source").at("readings_held").get<std::string>()), 4096);
  bool noted = false;
  for (const auto& n : j.at("notes")) noted = noted || contains(n.get<std::string>(), "readings are held as");
  EXPECT_TRUE(noted) << j.at("notes").dump();
  EXPECT_TRUE(contains(r.out, "readings are held as")) << r.out;
  // Held whole below the limit: no such keys.
  r = run_cli("calibrate long.csv --method auto --out whole.json", d);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_FALSE(nlohmann::json::parse(slurp(d.file("whole.json"))).at("source").contains("readings_held"));
  for (const std::string bad : {"-1", "0x10", "abc", "1e3"}) {
    r = run_cli("calibrate long.csv --method auto --max-readings " + bad + " --out bad.json", d);
    EXPECT_EQ(r.code, 2) << bad << ": " << r.err;
    EXPECT_TRUE(contains(r.err, "--max-readings")) << bad << ": " << r.err;
  }
  EXPECT_FALSE(std::filesystem::exists(d.file("bad.json")));
}

TEST(CliHandheld, NarrowCoverageIsRefusedWithAdvice) {
  ScratchDir d;
  ASSERT_EQ(run_cli("simulate --handheld --compass paper --samples 300 --pose-readings 0 --coverage 10 "
                    "--out narrow.csv",
                    d)
                .code,
            0);
  for (const std::string method : {"ellipsoid", "ellipsoid-ml"}) {
    const auto r = run_cli("calibrate narrow.csv --method " + method + " --out n.json", d);
    EXPECT_EQ(r.code, 1) << method << ": " << r.out;
    EXPECT_TRUE(contains(r.err, "the ellipsoid is not determined")) << r.err;
    EXPECT_TRUE(contains(r.err, "of 80 directions")) << r.err;
    EXPECT_TRUE(contains(r.err, "turn it upside down")) << r.err;
  }
  // The full session is not refused, and its coverage is in the calibration file.
  ASSERT_EQ(
      run_cli("simulate --handheld --compass paper --samples 300 --pose-readings 0 --out full.csv", d).code,
      0);
  const auto r = run_cli("calibrate full.csv --method ellipsoid-ml --out f.json", d);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json h = nlohmann::json::parse(slurp(d.file("f.json"))).at("quality").at("handheld");
  EXPECT_EQ(h.at("coverage_cells_total"), 80);
  EXPECT_GE(h.at("coverage_cells").get<int>(), 72);
  EXPECT_GE(h.at("down_coverage").get<double>(), 0.9);
}

/// The session `in` with the magnetometer readings of data rows [first, last] (0-based, header and comments
/// not counted) moved away from the centre `c` by `factor`: a field magnitude `factor` times the rest's.
std::string disturb_rows(const std::string& in, int first, int last, double factor) {
  std::istringstream ss(in);
  std::string line, out;
  bool header = false;
  std::vector<std::string> lines;
  while (std::getline(ss, line)) lines.push_back(line);
  // The centre of the readings (close to the offset for readings in all directions).
  double c[3] = {0, 0, 0};
  int mag_column = 0;
  int n = 0;
  for (const std::string& l : lines) {
    if (l.empty() || l[0] == '#') continue;
    if (!header) {
      header = true;
      for (std::size_t at = 0, next = 0; next != std::string::npos; at = next + 1) {
        next = l.find(',', at);
        if (l.substr(at, next == std::string::npos ? std::string::npos : next - at) == "mag_x") break;
        ++mag_column;
      }
      continue;
    }
    std::string fields = l;
    for (int k = 0; k < mag_column; ++k) fields = fields.substr(fields.find(',') + 1);
    double v[3];
    char comma;
    std::istringstream ls(fields);
    ls >> v[0] >> comma >> v[1] >> comma >> v[2];
    for (int k = 0; k < 3; ++k) c[k] += v[k];
    ++n;
  }
  for (double& x : c) x /= n;
  header = false;
  int row = -1;
  for (const std::string& l : lines) {
    if (l.empty() || l[0] == '#' || !header) {
      if (!(l.empty() || l[0] == '#')) header = true;
      out += l + "\n";
      continue;
    }
    ++row;
    if (row < first || row > last) {
      out += l + "\n";
      continue;
    }
    // the columns before mag_x (the phase, where written) pass unchanged
    std::string rest = l, prefix;
    for (int k = 0; k < mag_column; ++k) {
      const std::size_t comma = rest.find(',');
      prefix += rest.substr(0, comma + 1);
      rest = rest.substr(comma + 1);
    }
    double v[3];
    for (int k = 0; k < 3; ++k) {
      const std::size_t comma = rest.find(',');
      v[k] = std::stod(rest.substr(0, comma));
      rest = rest.substr(comma + 1);
    }
    char buf[128];
    std::snprintf(buf, sizeof buf, "%.3f,%.3f,%.3f,", c[0] + factor * (v[0] - c[0]),
                  c[1] + factor * (v[1] - c[1]), c[2] + factor * (v[2] - c[2]));
    out += prefix + buf + rest + "\n";
  }
  return out;
}

// K3 through the tool: a magnet passing the case during 20 consecutive readings (t = 2.00-2.38 s at 50 Hz) is
// named by its time and line span, in a note (5 % of the readings: ellipsoid-ml's robust loss sets them
// aside) and in quality.handheld.magnitude_worst_span; during 120 readings (29 %) the calibration is refused.
TEST(CliHandheld, AMovingDisturbanceIsNamedByItsTimeSpan) {
  ScratchDir d;
  const std::string text = simulated_paper_session(d);
  ASSERT_FALSE(text.empty());
  d.write("short.csv", disturb_rows(text, 100, 119, 1.3));
  auto r = run_cli("calibrate short.csv --method ellipsoid-ml --out s.json", d);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(
      contains(r.out, "note: field magnitude: a moving disturbance between t = 2.0 s and 2.4 s (lines"))
      << r.out;
  EXPECT_TRUE(contains(r.out, "the robust loss down-weights them")) << r.out;
  const nlohmann::json h = nlohmann::json::parse(slurp(d.file("s.json"))).at("quality").at("handheld");
  EXPECT_TRUE(contains(h.at("magnitude_worst_span").get<std::string>(), "between t = 2.0 s and 2.4 s"))
      << h.dump();
  EXPECT_GE(h.at("magnitude_outliers").get<int>(), 20);
  EXPECT_LE(h.at("magnitude_outliers").get<int>(), 22);
  // The sphere has no robust loss, and says so.
  r = run_cli("calibrate short.csv --method ellipsoid --out e.json", d);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(contains(r.out, "ellipsoid has no robust loss")) << r.out;
  // Too many disturbed readings: refused, with the span.
  d.write("long.csv", disturb_rows(text, 100, 219, 1.3));
  r = run_cli("calibrate long.csv --method ellipsoid-ml --out l.json", d);
  EXPECT_EQ(r.code, 1) << r.out;
  // (fitted to the readings balanced over directions, of which the disturbed are a larger part, the robust
  // fit may be pulled so far that the spread is judged throughout rather than by its span: refused either
  // way)
  EXPECT_TRUE((contains(r.err, "a moving disturbance between t = 2.0 s and 4.4 s") &&
               contains(r.err, "more than the 10 % a robust fit can set aside")) ||
              contains(r.err, "the field is disturbed throughout"))
      << r.err;
  // The clean session: no disturbance named.
  r = run_cli("calibrate hh.csv --method ellipsoid-ml --out c.json", d);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_FALSE(contains(r.out, "moving disturbance")) << r.out;
}

// The summary of a hand-held calibration gives the fit's noise (a hand-held session has no repeated
// positions) and T's unit as a hand-held session sees it.
TEST(CliHandheld, SummaryGivesTheFitsNoise) {
  ScratchDir d;
  ASSERT_EQ(
      run_cli("simulate --handheld --compass paper --samples 300 --pose-readings 0 --out hh.csv", d).code, 0);
  const auto r = run_cli("calibrate hh.csv --method ellipsoid-ml --out c.json", d);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json h = nlohmann::json::parse(slurp(d.file("c.json"))).at("quality").at("handheld");
  const double sigma = h.at("mag_sigma_lsb").get<double>();
  EXPECT_GT(sigma, 0.05) << "the paper's noise, from the residuals";
  char expected[96];
  std::snprintf(expected, sizeof expected, "noise: magnetometer %.2f LSB from the fit's residuals", sigma);
  EXPECT_TRUE(contains(r.out, expected)) << r.out;
  EXPECT_FALSE(contains(r.out, "noise: magnetometer 0.00 LSB")) << r.out;
  EXPECT_TRUE(contains(r.out, "k (LSB per |H|)")) << r.out;
  EXPECT_FALSE(contains(r.out, "LSB/He")) << r.out;
}

}  // namespace
}  // namespace compasscal::test
