// The calibration commands run as a user would (tests/support/cli.hpp): simulate -> calibrate -> evaluate,
// the calibration file's keys, each refusal of the error-separation method (exit 1, the reason on stderr,
// nothing written), the evaluation's JSON shape, diff after an added hard iron, and the demo with its
// acceptance figures.

#include "support/cli.hpp"

#include "compasscal/io/compass_json.hpp"
#include "compasscal/io/csv.hpp"
#include "compasscal/sim/plan.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include "support/text.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <memory>
#include <regex>
#include <set>
#include <string>
#include <vector>

namespace compasscal::test {
namespace {

using nlohmann::json;

int eval_position_count(const Plan& p) {
  return int(p.positions.size()) - calibration_position_count(p);
}

/// The default plan restricted to some phases.
std::string plan_with_phases(const std::vector<std::string>& phases) {
  Plan p;
  for (const auto& pos : default_plan().positions)
    if (std::find(phases.begin(), phases.end(), pos.phase) != phases.end()) p.positions.push_back(pos);
  return io::plan_to_csv(p);
}

void expect_stats(const json& j, const std::string& where) {
  ASSERT_TRUE(j.is_object()) << where;
  ASSERT_TRUE(j.contains("max") && j["max"].is_number()) << where << ": " << j.dump();
  ASSERT_TRUE(j.contains("rms") && j["rms"].is_number()) << where << ": " << j.dump();
  EXPECT_GE(j["max"].get<double>(), 0.0) << where;
  EXPECT_GE(j["max"].get<double>(), j["rms"].get<double>() - 1e-12) << where;
}

const char* const kStages[] = {"raw", "bias", "bias_scale", "all"};

void expect_stage_stats(const json& j, const std::string& where) {
  ASSERT_TRUE(j.is_object()) << where;
  for (const char* s : kStages) {
    ASSERT_TRUE(j.contains(s)) << where << " has no stage " << s;
    expect_stats(j[s], where + "." + s);
  }
}

/// One simulated session of the paper's compass and its calibration, made through the CLI once for the suite.
class CliCalibrate : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    shared_ = std::make_unique<ScratchDir>();
    const CliResult s = run_cli("simulate --compass paper --repeats 5 --seed 11 --out session.csv", *shared_);
    ASSERT_EQ(s.code, 0) << s.err;
    calibrate_ = run_cli("calibrate session.csv --out calibration.json", *shared_);
    ASSERT_EQ(calibrate_.code, 0) << calibrate_.err;
  }
  static void TearDownTestSuite() { shared_.reset(); }

  /// Copies the shared files into `dir`.
  static void copy_shared(const ScratchDir& dir) {
    for (const char* f : {"session.csv", "calibration.json"}) dir.write(f, slurp(shared_->file(f)));
  }
  static std::string shared_file(const std::string& name) { return shared_->file(name); }

  static std::unique_ptr<ScratchDir> shared_;
  static CliResult calibrate_;
};
std::unique_ptr<ScratchDir> CliCalibrate::shared_;
CliResult CliCalibrate::calibrate_;

// ---- calibrate
// -------------------------------------------------------------------------------------------------

TEST_F(CliCalibrate, CalibrationFileHasTheSchemaAndTheQualityKeys) {
  const json doc = json::parse(slurp(shared_file("calibration.json")));
  // The compass file schema: it reads back as a compass.
  EXPECT_EQ(doc.at("format"), "compasscal/1");
  const Compass c = io::read_compass(shared_file("calibration.json"));
  const Compass truth = paper_compass();
  for (const char* k : {"magnetometer", "accelerometer", "field", "method", "axis_angles_deg", "quality"})
    EXPECT_TRUE(doc.contains(k)) << k;
  EXPECT_EQ(doc.at("method"), "error-separation");

  // field: D and I as estimated, near the paper's 2.7 and 44.1 deg.
  const json& f = doc.at("field");
  EXPECT_NEAR(f.at("declination_deg").get<double>(), truth.field.declination_deg, 0.1);
  EXPECT_NEAR(f.at("inclination_deg").get<double>(), truth.field.inclination_deg, 0.1);
  EXPECT_DOUBLE_EQ(f.at("declination_deg").get<double>(), c.field.declination_deg);

  // axis_angles_deg: Table 1 form, 3 x 3, diagonal near 0 and off-diagonal near 90 deg.
  const json& ang = doc.at("axis_angles_deg");
  ASSERT_TRUE(ang.is_array());
  ASSERT_EQ(ang.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    ASSERT_EQ(ang[i].size(), 3u);
    for (int j = 0; j < 3; ++j) {
      const double a = ang[i][j].get<double>();
      if (i == j)
        EXPECT_LT(a, 5.0) << i << j;
      else
        EXPECT_NEAR(a, 90.0, 5.0) << i << j;
      EXPECT_NEAR(a, rad2deg(std::acos(std::clamp(c.mag.axes(i, j), -1.0, 1.0))), 1e-9);
    }
  }

  const json& q = doc.at("quality");
  // Error separation (calibrate's default method) uses the default plan's 42 positions in mounting 0.
  int mounting_zero = 0;
  for (const PlanPosition& p : default_plan().positions)
    mounting_zero += p.phase != kPhaseEval && is_first_mounting(p.mounting);
  ASSERT_EQ(mounting_zero, 42);
  EXPECT_EQ(q.at("positions_used").get<int>(), mounting_zero);
  EXPECT_EQ(q.at("repeats_averaged").at("min").get<int>(), 5);
  EXPECT_EQ(q.at("repeats_averaged").at("max").get<int>(), 5);
  const json& axes = q.at("magnetometer").at("axes");
  ASSERT_EQ(axes.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    SCOPED_TRACE(i);
    for (const char* k : {"residual_std_lsb", "sensitivity_std", "bias_std"}) {
      ASSERT_TRUE(axes[i].contains(k) && axes[i][k].is_number()) << k;
      EXPECT_GT(axes[i][k].get<double>(), 0.0) << k;
    }
    // Residuals of averaged readings: about the noise (2 LSB) over sqrt(5), far below a disturbance.
    EXPECT_LT(axes[i]["residual_std_lsb"].get<double>(), 3.0);
    EXPECT_LT(axes[i]["bias_std"].get<double>(), 2.0);
    EXPECT_NEAR(axes[i]["bias_lsb"].get<double>(), truth.mag.bias_lsb[i], 5.0);
  }
  const json& rd = q.at("repeat_disagreement");
  ASSERT_TRUE(rd.is_object());
  EXPECT_TRUE(rd.contains("worst_ratio_to_noise"));
  EXPECT_LT(rd["worst_ratio_to_noise"].get<double>(), 10.0);
  ASSERT_TRUE(rd.contains("positions") && rd["positions"].is_array());
  EXPECT_EQ(int(rd["positions"].size()), mounting_zero);
  for (const json& p : rd["positions"]) {
    EXPECT_EQ(p.at("repeats").get<int>(), 5);
    EXPECT_EQ(p.at("mag_std_lsb").size(), 3u);
  }
}

TEST_F(CliCalibrate, SummaryNamesDAndI) {
  const Compass c = io::read_compass(shared_file("calibration.json"));
  EXPECT_TRUE(contains(calibrate_.out, "D = ")) << calibrate_.out;
  EXPECT_TRUE(contains(calibrate_.out, "I = ")) << calibrate_.out;
  EXPECT_TRUE(contains(calibrate_.out, fmt::format("D = {:.3f}", c.field.declination_deg))) << calibrate_.out;
  EXPECT_TRUE(contains(calibrate_.out, fmt::format("I = {:.3f}", c.field.inclination_deg))) << calibrate_.out;
  EXPECT_TRUE(contains(calibrate_.out, "wrote calibration.json")) << calibrate_.out;
}

TEST_F(CliCalibrate, OutDashWritesTheFileToStdoutAndTheSummaryToStderr) {
  ScratchDir dir;
  copy_shared(dir);
  const CliResult r = run_cli("calibrate session.csv --out -", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.out, slurp(dir.file("calibration.json")));  // deterministic
  EXPECT_TRUE(contains(r.err, "D = ")) << r.err;
  EXPECT_EQ(dir.count(), 2u);
}

TEST_F(CliCalibrate, ApplyWorksOnTheCalibration) {
  ScratchDir dir;
  copy_shared(dir);
  const CliResult r = run_cli("apply --cal calibration.json session.csv --out h.csv", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const Session s = io::read_session(dir.file("session.csv"));
  const Compass c = io::read_compass(dir.file("calibration.json"));
  const std::vector<std::string> h = lines_of(slurp(dir.file("h.csv")));
  ASSERT_EQ(h.size(), s.readings.size() + 1);
  // The default plan's session has the mounting column, and apply passes it through.
  EXPECT_EQ(h[0], "position,phase,mounting,enc_x_deg,enc_y_deg,enc_z_deg,heading_deg,pitch_deg,roll_deg");
  // Each eval reading's heading is the platform's enc_z - D within the noise.
  int checked = 0;
  for (std::size_t i = 0; i < s.readings.size(); ++i) {
    const Reading& rd = s.readings[i];
    if (rd.phase != kPhaseEval) continue;
    const std::string& line = h[i + 1];
    const std::size_t a = line.rfind(',', line.rfind(',', line.rfind(',') - 1) - 1);  // heading_deg's comma
    const double heading = std::stod(line.substr(a + 1, line.find(',', a + 1) - a - 1));
    double e = std::fmod(heading - (rd.enc_deg.z() - c.field.declination_deg) + 540.0, 360.0) - 180.0;
    EXPECT_LT(std::abs(e), 1.0) << "row " << i + 1 << ": " << line;
    ++checked;
  }
  EXPECT_EQ(checked, 5 * eval_position_count(default_plan()));
}

// ---- refusals
// --------------------------------------------------------------------------------------------------

/// `calibrate IN --out cal.json` exits 1 with every `expected` part on stderr, without and with an existing
/// file.
void expect_calibration_refused(const ScratchDir& dir, const std::string& session,
                                const std::vector<std::string>& expected) {
  const std::size_t before = dir.count();
  const std::string args = "calibrate " + session + " --out cal.json";
  CliResult r = run_cli(args, dir);
  EXPECT_EQ(r.code, 1) << args << "\n" << r.out << r.err;
  for (const std::string& e : expected)
    EXPECT_TRUE(contains(r.err, e)) << "expected: " << e << "\nstderr: " << r.err;
  EXPECT_TRUE(r.out.empty()) << r.out;
  EXPECT_FALSE(std::filesystem::exists(dir.file("cal.json")));
  EXPECT_EQ(dir.count(), before) << "a file was left behind";

  const std::string precious = "{\"precious\": true}\n";
  dir.write("cal.json", precious);
  r = run_cli(args, dir);
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_EQ(slurp(dir.file("cal.json")), precious) << "cal.json clobbered";
  EXPECT_EQ(dir.count(), before + 1) << "a file was left behind";
  std::filesystem::remove(dir.file("cal.json"));
}

TEST(CliCalibrateRefuses, OnlyALevelSweepLeavesAnAxisUnexcitedAndDNotSeparable) {
  ScratchDir dir;
  dir.write("p.csv", plan_with_phases({kPhaseSweepZ, kPhaseAccel, kPhaseEval}));
  ASSERT_EQ(run_cli("simulate --compass paper --plan p.csv --seed 1 --out s.csv", dir).code, 0);
  expect_calibration_refused(
      dir, "s.csv",
      {"compasscal: error-separation:", "z_m is not excited",
       "D cannot be separated from a common turn of the sensor triad", "sweep_y or sweep_x"});
}

TEST(CliCalibrateRefuses, TooFewPositions) {
  ScratchDir dir;
  dir.write("p.csv", plan_with_phases({kPhaseAccel, kPhaseEval}));
  ASSERT_EQ(run_cli("simulate --compass paper --plan p.csv --repeats 3 --seed 1 --out s.csv", dir).code, 0);
  expect_calibration_refused(dir, "s.csv", {"only 6 calibration positions", "compasscal plan"});
}

TEST(CliCalibrateRefuses, RepeatsThatDisagreeFarBeyondTheNoise) {
  ScratchDir dir;
  ASSERT_EQ(run_cli("simulate --compass paper --repeats 5 --seed 2 --out s.csv", dir).code, 0);
  // The unedited session calibrates; one reading at position 17 (in sweep_y) with +250 LSB on mag_y does not.
  ASSERT_EQ(run_cli("calibrate s.csv --out ok.json", dir).code, 0);
  std::filesystem::remove(dir.file("ok.json"));
  Session s = io::read_session(dir.file("s.csv"));
  for (Reading& r : s.readings)
    if (r.position == 17) {
      ASSERT_EQ(r.phase, kPhaseSweepY);
      r.mag.y() += 250.0;
      break;
    }
  dir.write("s.csv", io::session_to_csv(s));
  expect_calibration_refused(
      dir, "s.csv",
      {"position 17 (phase sweep_y", "mag_y disagree far beyond the noise", "magnetic disturbance"});
}

TEST(CliCalibrateRefuses, ASaturatedReading) {
  ScratchDir dir;
  json c = json::parse(io::compass_to_json(paper_compass()));
  c["magnetometer"]["saturation_lsb"] = 3000.0;  // x_m reaches 3269 + 423 LSB along the field
  dir.write("low.json", c.dump(2));
  ASSERT_EQ(run_cli("simulate --compass low.json --repeats 3 --seed 1 --out s.csv", dir).code, 0);
  expect_calibration_refused(dir, "s.csv", {"reaches the saturation level (3000 LSB)", "saturated"});
}

TEST(CliCalibrateRefuses, ASessionMissingAColumnIsBadInput) {
  ScratchDir dir;
  ASSERT_EQ(run_cli("simulate --compass paper --repeats 1 --seed 1 --out s.csv", dir).code, 0);
  // Drop the mag_z column (the 9th, after position, phase, mounting and the encoders) from the header and
  // every row.
  std::string bad;
  for (const std::string& line : lines_of(slurp(dir.file("s.csv")))) {
    if (line.empty() || line[0] == '#') {
      bad += line + "\n";
      continue;
    }
    std::vector<std::string> f;
    std::size_t pos = 0;
    for (std::size_t end; (end = line.find(',', pos)) != std::string::npos; pos = end + 1)
      f.push_back(line.substr(pos, end - pos));
    f.push_back(line.substr(pos));
    ASSERT_EQ(f.size(), 12u) << line;
    f.erase(f.begin() + 8);
    std::string joined;
    for (std::size_t i = 0; i < f.size(); ++i) joined += (i ? "," : "") + f[i];
    bad += joined + "\n";
  }
  ASSERT_TRUE(contains(bad, "mag_x,mag_y,acc_x"));
  dir.write("bad.csv", bad);
  for (bool existing : {false, true}) {
    if (existing) dir.write("cal.json", "keep\n");
    const CliResult r = run_cli("calibrate bad.csv --out cal.json", dir);
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_TRUE(contains(r.err, "compasscal: error: bad.csv:")) << r.err;
    EXPECT_TRUE(contains(r.err, "missing column 'mag_z'")) << r.err;
    if (existing)
      EXPECT_EQ(slurp(dir.file("cal.json")), "keep\n");
    else
      EXPECT_FALSE(std::filesystem::exists(dir.file("cal.json")));
  }
  EXPECT_EQ(dir.count(), 3u);
}

// ---- evaluate
// --------------------------------------------------------------------------------------------------

TEST_F(CliCalibrate, EvaluateJsonHasExactlyTheShape) {
  ScratchDir dir;
  copy_shared(dir);
  const CliResult r = run_cli("evaluate --cal calibration.json session.csv --json", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const json doc = json::parse(r.out);
  ASSERT_TRUE(doc.is_object());
  ASSERT_EQ(doc.at("stages"), json({"raw", "bias", "bias_scale", "all"}));

  const json& att = doc.at("attitudes");
  ASSERT_TRUE(att.is_array());
  EXPECT_EQ(att.size(), 9u);  // the paper's nine attitudes
  int n = 0;
  std::set<std::pair<double, double>> seen;
  for (std::size_t i = 0; i < att.size(); ++i) {
    const json& a = att[i];
    const std::string where = "attitudes[" + std::to_string(i) + "]";
    ASSERT_TRUE(a.contains("pitch_deg") && a["pitch_deg"].is_number()) << where;
    ASSERT_TRUE(a.contains("roll_deg") && a["roll_deg"].is_number()) << where;
    ASSERT_TRUE(a.contains("n") && a["n"].is_number_integer()) << where;
    EXPECT_EQ(a["n"].get<int>(), 12) << where;
    n += a["n"].get<int>();
    seen.emplace(a["pitch_deg"].get<double>(), a["roll_deg"].get<double>());
    ASSERT_TRUE(a.contains("heading_error_deg")) << where;
    expect_stage_stats(a["heading_error_deg"], where + ".heading_error_deg");
  }
  EXPECT_EQ(seen.size(), att.size()) << "an attitude appears twice";
  EXPECT_TRUE(seen.count({0.0, 0.0}));
  EXPECT_EQ(n, eval_position_count(default_plan()));

  const json& o = doc.at("overall");
  expect_stage_stats(o.at("heading_error_deg"), "overall.heading_error_deg");
  expect_stats(o.at("pitch_error_deg"), "overall.pitch_error_deg");
  expect_stats(o.at("roll_error_deg"), "overall.roll_error_deg");
  EXPECT_FALSE(o.contains("noise_floor_deg")) << "without --truth";
  EXPECT_FALSE(o.contains("calibration_error_deg")) << "without --truth";
  // The stages improve: raw is poor, the full correction good.
  const json& h = o["heading_error_deg"];
  EXPECT_GT(h["raw"]["max"].get<double>(), 10.0);
  EXPECT_LT(h["all"]["max"].get<double>(), 0.6);
  EXPECT_LT(h["all"]["max"].get<double>(), h["bias_scale"]["max"].get<double>());
}

TEST_F(CliCalibrate, EvaluateWithTruthAddsNoiseFloorAndCalibrationError) {
  ScratchDir dir;
  copy_shared(dir);
  dir.write("truth.json", io::compass_to_json(paper_compass()));
  const CliResult r = run_cli("evaluate --cal calibration.json session.csv --truth truth.json --json", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const json doc = json::parse(r.out);
  const json& o = doc.at("overall");
  expect_stage_stats(o.at("heading_error_deg"), "overall.heading_error_deg");
  expect_stats(o.at("pitch_error_deg"), "pitch");
  expect_stats(o.at("roll_error_deg"), "roll");
  ASSERT_TRUE(o.contains("noise_floor_deg"));
  ASSERT_TRUE(o.contains("calibration_error_deg"));
  expect_stats(o["noise_floor_deg"], "overall.noise_floor_deg");
  expect_stats(o["calibration_error_deg"], "overall.calibration_error_deg");
  EXPECT_LT(o["calibration_error_deg"]["max"].get<double>(), 0.5);
  int n = 0;
  for (const json& a : doc.at("attitudes")) n += a.at("n").get<int>();
  EXPECT_EQ(n, eval_position_count(default_plan()));
}

TEST_F(CliCalibrate, EvaluateTableHasAHeaderRowWithTheFourStages) {
  ScratchDir dir;
  copy_shared(dir);
  const CliResult r = run_cli("evaluate --cal calibration.json session.csv", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(r.out.find('{') == std::string::npos) << "a table, not JSON";
  bool header = false;
  for (const std::string& line : lines_of(r.out)) {
    const std::size_t a = line.find(" raw"), b = line.find(" bias "), c = line.find(" bias_scale"),
                      d = line.find(" all");
    if (a != std::string::npos && b != std::string::npos && c != std::string::npos &&
        d != std::string::npos && a < b && b < c && c < d)
      header = true;
  }
  EXPECT_TRUE(header) << r.out;
  EXPECT_TRUE(contains(r.out, "Deviation card")) << r.out;
  EXPECT_EQ(dir.count(), 2u);
}

// ---- diff
// ------------------------------------------------------------------------------------------------------

TEST_F(CliCalibrate, DiffAfterAnAddedHardIronNamesBias) {
  ScratchDir dir;
  copy_shared(dir);
  json c = json::parse(io::compass_to_json(paper_compass()));
  c["magnetometer"]["bias_lsb"][0] = c["magnetometer"]["bias_lsb"][0].get<double>() + 400.0;
  c["magnetometer"]["bias_lsb"][1] = c["magnetometer"]["bias_lsb"][1].get<double>() - 300.0;
  dir.write("mounted.json", c.dump(2));
  ASSERT_EQ(run_cli("simulate --compass mounted.json --repeats 5 --seed 12 --out s2.csv", dir).code, 0);
  const CliResult cal2 = run_cli("calibrate s2.csv --out cal2.json", dir);
  ASSERT_EQ(cal2.code, 0) << cal2.err;

  CliResult r = run_cli("diff calibration.json cal2.json --json", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const json d = json::parse(r.out);
  EXPECT_EQ(d.at("largest"), "bias");
  ASSERT_TRUE(d.at("groups").is_array());
  double bias_max = -1, other_max = 0;
  for (const json& g : d["groups"]) {
    const double m = g.at("heading_error_deg").at("max").get<double>();
    if (g.at("group") == "bias")
      bias_max = m;
    else
      other_max = std::max(other_max, m);
  }
  EXPECT_GT(bias_max, 2.0);
  EXPECT_GT(bias_max, 5.0 * other_max);

  r = run_cli("diff calibration.json cal2.json", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(contains(r.out, "bias")) << r.out;
  EXPECT_TRUE(contains(r.out, "the largest effect: bias")) << r.out;
}

// ---- demo
// ------------------------------------------------------------------------------------------------------

const json* attitude(const json& ev, double pitch, double roll) {
  for (const json& a : ev.at("attitudes"))
    if (a.at("pitch_deg").get<double>() == pitch && a.at("roll_deg").get<double>() == roll) return &a;
  return nullptr;
}

TEST(CliDemo, WritesTheFilesAndMeetsTheAcceptanceFigures) {
  ScratchDir dir;
  const CliResult r = run_cli("demo --out out --seed 1", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  std::set<std::string> files;
  for (const auto& e : std::filesystem::directory_iterator(dir.path() / "out"))
    files.insert(e.path().filename().string());
  std::set<std::string> expected = {"plan.csv",         "truth.json",      "session.csv",
                                    "calibration.json", "evaluation.json", "report.html"};
  expected.insert("report_error_separation.html");
  for (const char* f : {"response", "heading_stages", "heading_attitudes", "pitch_roll", "deviation"}) {
    expected.insert(std::string("report_") + f + ".csv");
    expected.insert(std::string("report_error_separation_") + f + ".csv");
  }
  for (const char* f :
       {"plan_mountings.csv", "session_mountings.csv", "calibration_joint.json", "evaluation_joint.json"})
    expected.insert(f);
  EXPECT_EQ(files, expected);

  const std::string out = (dir.path() / "out").string() + "/";
  // plan.csv: the paper's protocol, which error separation's part of the demo uses; plan_mountings.csv: the
  // default protocol, which the joint method's recommended result uses.
  EXPECT_EQ(slurp(out + "plan.csv"), io::plan_to_csv(default_plan(one_mounting_protocol())));
  EXPECT_EQ(slurp(out + "plan_mountings.csv"), io::plan_to_csv(default_plan()));
  EXPECT_NO_THROW(io::read_compass(out + "truth.json"));
  EXPECT_NO_THROW(io::read_compass(out + "calibration.json"));
  EXPECT_NO_THROW(io::read_session(out + "session.csv"));
  // report.html is of the recommended calibration (the joint one on three mountings), the paper's method's
  // beside it.
  EXPECT_TRUE(contains(slurp(out + "report.html"), "calibration_joint.json")) << "report.html";
  EXPECT_TRUE(contains(slurp(out + "report_error_separation.html"), "calibration.json"));

  const json ev = json::parse(slurp(out + "evaluation.json"));
  ASSERT_EQ(ev.at("stages"), json({"raw", "bias", "bias_scale", "all"}));
  const json* level = attitude(ev, 0, 0);
  ASSERT_NE(level, nullptr);
  const json& h = level->at("heading_error_deg");
  const double raw = h["raw"]["max"], bias = h["bias"]["max"], bias_scale = h["bias_scale"]["max"],
               all = h["all"]["max"];
  std::printf("demo level max heading error: raw %.3f, bias %.3f, bias_scale %.3f, all %.3f deg\n", raw, bias,
              bias_scale, all);
  EXPECT_NEAR(raw, 17.7, 0.3);
  EXPECT_NEAR(bias, 2.4, 0.5);
  EXPECT_NEAR(bias_scale, 2.0, 0.5);
  EXPECT_LE(all, 0.2);
  int sixty = 0;
  for (double p : {60.0, -60.0})
    for (double q : {60.0, -60.0}) {
      const json* a = attitude(ev, p, q);
      ASSERT_NE(a, nullptr) << p << " " << q;
      EXPECT_LE(a->at("heading_error_deg")["all"]["max"].get<double>(), 0.4) << p << " " << q;
      ++sixty;
    }
  EXPECT_EQ(sixty, 4);
  // The demo's evaluation is against the truth: the --truth keys are there.
  EXPECT_TRUE(ev.at("overall").contains("noise_floor_deg"));
  EXPECT_TRUE(ev.at("overall").contains("calibration_error_deg"));
  EXPECT_TRUE(contains(r.out, "wrote 21 files")) << r.out;
  // The joint method on three mountings beside error separation; its file reads back as a calibration.
  EXPECT_TRUE(contains(r.out, "Methods side by side")) << r.out;
  const json joint = json::parse(slurp(out + "calibration_joint.json"));
  EXPECT_EQ(joint.at("method"), "joint");
  EXPECT_EQ(joint.at("quality").at("joint").at("platform_held"), json::array());
  const json evj = json::parse(slurp(out + "evaluation_joint.json"));
  EXPECT_LE(evj.at("overall").at("calibration_error_deg").at("max").get<double>(), 0.06);
}

TEST(CliDemo, DefaultOutDirectory) {
  ScratchDir dir;
  const CliResult r = run_cli("demo", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(std::filesystem::is_directory(dir.path() / "compasscal-demo"));
  EXPECT_TRUE(std::filesystem::exists(dir.path() / "compasscal-demo" / "evaluation.json"));
}

TEST(CliDemo, OutAnExistingRegularFileFailsAndLeavesItUnchanged) {
  ScratchDir dir;
  dir.write("taken", "not a directory\n");
  const CliResult r = run_cli("demo --out taken", dir);
  EXPECT_NE(r.code, 0);
  EXPECT_TRUE(contains(r.err, "taken")) << r.err;
  EXPECT_EQ(slurp(dir.file("taken")), "not a directory\n");
  EXPECT_TRUE(std::filesystem::is_regular_file(dir.file("taken")));
  EXPECT_EQ(dir.count(), 1u);
}

double fig7_value(const std::string& out, const std::string& label) {
  const std::regex re(label + R"(\s+([0-9.]+) deg)");
  std::smatch m;
  if (!std::regex_search(out, m, re)) return NAN;
  return std::stod(m[1]);
}

TEST(CliDemo, IntegrationScenarioPrintsTheFourFig7Lines) {
  ScratchDir dir;
  const CliResult r = run_cli("demo --out out --scenario integration", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const double raw = fig7_value(r.out, "the compass alone, before calibration \\(raw\\)");
  const double alone = fig7_value(r.out, "the compass alone, after calibration");
  const double old_cal = fig7_value(r.out, "mounted on the device, the old calibration");
  const double again = fig7_value(r.out, "mounted on the device, calibrated again");
  ASSERT_FALSE(std::isnan(raw) || std::isnan(alone) || std::isnan(old_cal) || std::isnan(again)) << r.out;
  std::printf("Fig. 7: raw %.3f, calibrated %.3f, mounted old %.3f, recalibrated %.3f deg\n", raw, alone,
              old_cal, again);
  EXPECT_NEAR(raw, 17.7, 0.3);
  EXPECT_LE(alone, 0.2);
  EXPECT_GT(old_cal, 2.0);
  EXPECT_LE(again, 0.2);
  for (const char* f : {"calibration_integrated.json", "diff.json", "evaluation_integrated.json"})
    EXPECT_TRUE(std::filesystem::exists(dir.path() / "out" / f)) << f;
  const json d = json::parse(slurp((dir.path() / "out" / "diff.json").string()));
  EXPECT_EQ(d.at("largest"), "bias");
}

}  // namespace
}  // namespace compasscal::test
