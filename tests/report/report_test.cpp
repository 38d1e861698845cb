// The HTML report (include/compasscal/report/html_report.hpp) of the paper's compass, simulated, calibrated
// by error separation and evaluated against the truth: five figures as inline SVG, no scripts and no external
// references, well-formed, the numbers it prints computed from the inputs, hostile text escaped, and one CSV
// per figure with a header and one row per point.

#include "compasscal/calibration/error_separation.hpp"
#include "compasscal/evaluation/error_budget.hpp"
#include "compasscal/evaluation/evaluation.hpp"
#include "compasscal/io/calibration_json.hpp"
#include "compasscal/report/html_report.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "support/text.hpp"

#include <algorithm>
#include <cmath>
#include <memory>
#include <regex>
#include <set>
#include <string>
#include <vector>

namespace compasscal::report {
namespace {

using compasscal::test::contains;

std::size_t count(const std::string& s, const std::string& part) {
  std::size_t n = 0;
  for (std::size_t p = s.find(part); p != std::string::npos; p = s.find(part, p + part.size())) ++n;
  return n;
}

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::size_t pos = 0;
  while (true) {
    const std::size_t end = s.find(sep, pos);
    out.push_back(s.substr(pos, end == std::string::npos ? std::string::npos : end - pos));
    if (end == std::string::npos) break;
    pos = end + 1;
  }
  return out;
}

/// Lines of a CSV text (the trailing newline does not make an empty line).
std::vector<std::string> csv_lines(const std::string& text) {
  std::vector<std::string> l = split(text, '\n');
  if (!l.empty() && l.back().empty()) l.pop_back();
  return l;
}

std::string fx(double v, int decimals) {
  return fmt::format("{:.{}f}", v, decimals);
}

/// The paper's compass simulated with the default plan (5 repeats, seed 1), calibrated by error separation
/// and evaluated against the truth, with its error budget. Built once for all tests.
struct Fixture {
  Compass truth = paper_compass();
  Session session;
  CalibrationResult result;
  std::string cal_json;
  Evaluation ev;
  ErrorBudget budget;

  Fixture() {
    session = simulate(truth, default_plan(), {5, 1});
    session.source = "paper.csv";
    result = ErrorSeparationCalibrator().calibrate(session);
    cal_json = io::calibration_to_json(result, {{"session", "paper.csv"}});
    ev = evaluate(result.compass, session, {&truth, true});
    budget = predict_error_budget(result.compass, uncertainty_of(result), ev, false);
  }
  ReportInput input() const {
    ReportInput in;
    in.cal = &result.compass;
    in.cal_json = cal_json;
    in.cal_source = "cal.json";
    in.session_source = "paper.csv";
    in.truth_source = "paper";
    in.session = &session;
    in.evaluation = &ev;
    in.truth = &truth;
    in.budget = &budget;
    return in;
  }
};

const Fixture& fixture() {
  static const Fixture f;
  return f;
}

TEST(Report, CalibrationOfThePaperCompassSucceeds) {
  ASSERT_TRUE(fixture().result.ok()) << fixture().result.message;
}

TEST(Report, HasTheFiveFiguresAsInlineSvg) {
  const Fixture& f = fixture();
  ASSERT_TRUE(f.result.ok());
  const ReportFiles r = make_report(f.input(), "report");
  const std::string& html = r.html;
  EXPECT_EQ(html.rfind("<!DOCTYPE html>", 0), 0u);
  EXPECT_TRUE(contains(html, "<meta charset=\"utf-8\">"));
  EXPECT_EQ(count(html, "<figure "), 5u);
  for (int k = 1; k <= 5; ++k) {
    const std::size_t start = html.find(fmt::format("<figure id=\"figure-{}\">", k));
    ASSERT_NE(start, std::string::npos) << "figure " << k;
    const std::size_t end = html.find("</figure>", start);
    const std::string fig = html.substr(start, end - start);
    EXPECT_TRUE(contains(fig, "<svg")) << "figure " << k;
    EXPECT_TRUE(contains(fig, fmt::format("<figcaption><b>Figure {}.</b>", k)));
    EXPECT_TRUE(contains(fig, fmt::format("report_{}.csv", kReportFigureNames[k - 1])));
    EXPECT_TRUE(contains(fig, "class=\"legend\"")) << "figure " << k;
  }
  // Figures 1 and 4 have two panels each.
  EXPECT_EQ(count(html, "<svg "), 7u);
  EXPECT_EQ(test::markup_problem(html, test::Markup::kHtml), "");
}

TEST(Report, IsSelfContained) {
  const ReportFiles r = make_report(fixture().input(), "report");
  const std::string& html = r.html;
  EXPECT_FALSE(contains(html, "<script"));
  EXPECT_FALSE(contains(html, "http://"));
  EXPECT_FALSE(contains(html, "https://"));
  EXPECT_FALSE(contains(html, "<link"));
  EXPECT_FALSE(contains(html, "<img"));
  EXPECT_FALSE(contains(html, "<iframe"));
  EXPECT_FALSE(contains(html, "@import"));
  EXPECT_FALSE(contains(html, " src="));
  static const std::regex handler(R"re(<[^>]*\son[a-z]+\s*=)re");  // no event handler attributes (onload=...)
  EXPECT_FALSE(std::regex_search(html, handler));
  // url() only for the SVG clip paths in the same page.
  for (std::size_t p = html.find("url("); p != std::string::npos; p = html.find("url(", p + 1))
    EXPECT_EQ(html.substr(p, 5), "url(#");
  // Links only to the CSV files beside the page and to anchors within it.
  static const std::regex href("href=\"([^\"]*)\"");
  for (auto it = std::sregex_iterator(html.begin(), html.end(), href); it != std::sregex_iterator(); ++it) {
    const std::string target = (*it)[1];
    EXPECT_TRUE(target.starts_with("#") || (target.starts_with("report_") && target.ends_with(".csv")))
        << target;
  }
}

TEST(Report, EveryFigureHasACsvWithAHeaderAndOneRowPerPoint) {
  const Fixture& f = fixture();
  const ReportFiles r = make_report(f.input(), "report");
  ASSERT_EQ(r.csv.size(), 5u);
  std::size_t cal_positions = 0, level = 0;
  for (const auto& g : group_by_position(f.session)) cal_positions += g.phase != kPhaseEval;
  for (const auto& e : f.ev.positions) level += f.ev.attitudes[e.attitude].is_level();
  ASSERT_GT(level, 5u);
  const std::size_t expected_rows[] = {cal_positions, level, f.ev.positions.size(), f.ev.positions.size(),
                                       73};
  const char* expected_header_start[] = {
      "position,phase,enc_x_deg", "position,phase,heading_ref_deg,error_raw_deg",
      "position,phase,nominal_pitch_deg", "position,phase,nominal_pitch_deg", "heading_deg,card_all_deg"};
  for (std::size_t k = 0; k < 5; ++k) {
    const auto& [name, text] = r.csv[k];
    SCOPED_TRACE(name);
    EXPECT_EQ(name, fmt::format("report_{}.csv", kReportFigureNames[k]));
    const std::vector<std::string> lines = csv_lines(text);
    ASSERT_FALSE(lines.empty());
    EXPECT_EQ(lines[0].rfind(expected_header_start[k], 0), 0u) << lines[0];
    EXPECT_EQ(lines.size() - 1, expected_rows[k]);
    const std::size_t fields = split(lines[0], ',').size();
    for (std::size_t i = 1; i < lines.size(); ++i) {
      const std::vector<std::string> row = split(lines[i], ',');
      ASSERT_EQ(row.size(), fields) << "line " << i + 1;
      for (const auto& cell : row) {
        EXPECT_FALSE(cell.empty()) << "line " << i + 1;
        EXPECT_FALSE(contains(cell, "nan") || contains(cell, "inf")) << "line " << i + 1;
      }
    }
  }
  // The response CSV has the columns `compasscal response` reads.
  const std::string header = csv_lines(r.csv[0].second)[0];
  for (const char* c : {"out_x", "out_y", "out_z", "true_x", "true_y", "true_z"})
    EXPECT_TRUE(contains(header, c));
}

TEST(Report, CsvNamesFollowTheStem) {
  const ReportFiles r = make_report(fixture().input(), "run-7");
  ASSERT_EQ(r.csv.size(), 5u);
  EXPECT_EQ(r.csv[0].first, "run-7_response.csv");
  EXPECT_EQ(r.csv[4].first, "run-7_deviation.csv");
  EXPECT_TRUE(contains(r.html, "href=\"run-7_heading_stages.csv\""));
}

TEST(Report, PrintsTheEvaluationsNumbers) {
  const Fixture& f = fixture();
  const ReportFiles r = make_report(f.input(), "report");
  const std::string& html = r.html;
  for (int s = 0; s < kStageCount; ++s) {
    EXPECT_TRUE(contains(html, fx(f.ev.heading[std::size_t(s)].max, 3))) << s;
    EXPECT_TRUE(contains(html, fx(f.ev.heading[std::size_t(s)].rms, 3))) << s;
  }
  EXPECT_TRUE(contains(html, fx(f.ev.pitch.max, 3)));
  EXPECT_TRUE(contains(html, fx(f.ev.roll.rms, 3)));
  ASSERT_TRUE(f.ev.noise_floor && f.ev.calibration_error && f.ev.deviation);
  EXPECT_TRUE(contains(html, fx(f.ev.noise_floor->max, 4)));
  EXPECT_TRUE(contains(html, fx(f.ev.calibration_error->rms, 4)));
  EXPECT_TRUE(contains(html, fx((*f.ev.deviation)[0].B, 3)));
  EXPECT_TRUE(contains(html, fx(f.budget.predicted_rms_deg, 3)));
  // Parameters with their standard errors, from the calibration file's quality.
  const LinearFit& kx = f.result.error_separation->response[0];
  EXPECT_TRUE(contains(html, fx(kx.slope, 3) + " \u00b1 " + fx(kx.slope_std, 3)));
  EXPECT_TRUE(contains(html, fx(f.result.compass.field.declination_deg, 4) + " \u00b1 " +
                                 fx(f.result.error_separation->declination_std_deg, 4)));
  // Attitude labels, the deviation card's explanation, provenance.
  EXPECT_TRUE(contains(html, "pitch 30\u00b0, roll -30\u00b0"));
  EXPECT_TRUE(contains(html, "hard iron"));
  EXPECT_TRUE(contains(html, "two cycles per turn"));
  EXPECT_TRUE(contains(html, "error-separation"));
  EXPECT_TRUE(contains(html, "compasscal "));
  for (const auto& a : f.result.assumptions) EXPECT_TRUE(contains(html, a.substr(0, 20))) << a;
  EXPECT_TRUE(contains(html, "Against the simulated truth"));
  EXPECT_TRUE(contains(html, "Predicted RMS contribution of each error group"));
}

TEST(Report, WithoutTruthBudgetOrQualityItStillRenders) {
  const Fixture& f = fixture();
  const Evaluation ev = evaluate(f.result.compass, f.session, {nullptr, true});
  for (const std::string& cal_json :
       {std::string(), std::string("{}"), std::string("not json"),
        std::string("{\"quality\": {\"magnetometer\": {\"axes\": [1, {}]}}}")}) {
    SCOPED_TRACE(cal_json);
    ReportInput in = f.input();
    in.cal_json = cal_json;
    in.truth = nullptr;
    in.truth_source.clear();
    in.budget = nullptr;
    in.evaluation = &ev;
    const ReportFiles r = make_report(in, "report");
    EXPECT_EQ(count(r.html, "<figure "), 5u);
    EXPECT_EQ(test::markup_problem(r.html, test::Markup::kHtml), "");
    EXPECT_FALSE(contains(r.html, "Against the simulated truth"));
    EXPECT_TRUE(contains(r.html, "No error budget"));
    EXPECT_TRUE(contains(r.html, "the platform: heading enc"));
    static const std::regex not_a_number("[^a-z](nan|inf)[^a-z]");
    EXPECT_FALSE(std::regex_search(r.html, not_a_number));
    ASSERT_EQ(r.csv.size(), 5u);
  }
}

TEST(Report, SessionWithoutEvalPhaseOrLevelPositions) {
  const Fixture& f = fixture();
  PlanOptions po;
  po.evaluation = false;
  const Session s = simulate(f.truth, default_plan(po), {2, 3});
  const Evaluation ev = evaluate(f.result.compass, s, {nullptr, true});
  ReportInput in = f.input();
  in.session = &s;
  in.evaluation = &ev;
  in.truth = nullptr;
  in.budget = nullptr;
  const ReportFiles r = make_report(in, "report");
  EXPECT_TRUE(contains(r.html, "no eval phase"));
  EXPECT_EQ(test::markup_problem(r.html, test::Markup::kHtml), "");
  EXPECT_EQ(csv_lines(r.csv[0].second).size() - 1, group_by_position(s).size());

  // Only tilted positions: no level figure data and no deviation card, said so.
  Plan tilted;
  for (int k = 0; k < 8; ++k) tilted.positions.push_back({k + 1, "eval", Vec3(30, 30, 45.0 * k)});
  const Session t = simulate(f.truth, tilted, {1, 4});
  const Evaluation evt = evaluate(f.result.compass, t, {nullptr, true});
  in.session = &t;
  in.evaluation = &evt;
  const ReportFiles rt = make_report(in, "report");
  EXPECT_EQ(test::markup_problem(rt.html, test::Markup::kHtml), "");
  EXPECT_TRUE(contains(rt.html, "no level positions in the evaluation"));
  EXPECT_TRUE(contains(rt.html, "No deviation card"));
  EXPECT_EQ(csv_lines(rt.csv[1].second).size(), 1u);  // header only
  EXPECT_EQ(csv_lines(rt.csv[4].second).size(), 1u);
}

TEST(Report, EscapesTextFromTheInputs) {
  const Fixture& f = fixture();
  Session s = f.session;
  s.metadata["note"] = "<script>alert('x')</script> & \"quoted\"";
  Compass cal = f.result.compass;
  cal.name = "<b>bold</b>";
  ReportInput in = f.input();
  in.session = &s;
  in.cal = &cal;
  in.session_source = "a<b>.csv";
  in.cal_json = R"({"method": "<i>m</i>", "notes": ["1 < 2 & 3 > 2"], "source": {"x": "<y>"}})";
  const ReportFiles r = make_report(in, "report");
  EXPECT_FALSE(contains(r.html, "<script"));
  EXPECT_FALSE(contains(r.html, "<b>bold"));
  EXPECT_FALSE(contains(r.html, "<i>m"));
  EXPECT_TRUE(contains(r.html, "&lt;script&gt;"));
  EXPECT_TRUE(contains(r.html, "1 &lt; 2 &amp; 3 &gt; 2"));
  EXPECT_EQ(test::markup_problem(r.html, test::Markup::kHtml), "");
}

// ---- method-neutral: the joint method's block, and a file without error separation's own keys
// ---------------------------

/// The text of the page's <section id="id">, or "" when it has none.
std::string section(const std::string& html, const std::string& id) {
  const std::size_t start = html.find("<section id=\"" + id + "\">");
  if (start == std::string::npos) return "";
  return html.substr(start, html.find("</section>", start) - start);
}

/// The fixture's calibration file as another method writes it: no error-separation report, so no sweeps,
/// harmonic fit or per-axis line residuals (io/calibration_json.cpp, its branch for any other method).
std::string file_without_error_separation(const CalibrationResult& r) {
  CalibrationResult other = r;
  other.error_separation.reset();
  other.method = "some-method";
  return io::calibration_to_json(other, {{"session", "paper.csv"}});
}

/// A hand-written `quality.joint` block and two parameters beyond the core (a platform base tilt and a
/// non-perpendicularity) put into the fixture's calibration file, with a covariance of hand-picked
/// correlations in place of the method's.
nlohmann::json hand_written_joint_file(const std::string& cal_json) {
  nlohmann::json j = nlohmann::json::parse(cal_json);
  j["method"] = "joint";
  nlohmann::json& q = j["quality"];
  q.erase("sweeps");
  q["magnetometer"].erase("harmonic_chi2_per_dof");
  nlohmann::json& p = q["parameters"];
  p["names"].push_back("platform_base_tilt_x");
  p["names"].push_back("platform_nonperp_yz");
  p["units"].push_back("deg");
  p["units"].push_back("deg");
  p["value"].push_back(0.0123);
  p["value"].push_back(-0.0456);
  p["std"].push_back(0.0051);
  p["std"].push_back(0.0062);
  p["names"].push_back("platform_mount_x");  // held: zero variance
  p["units"].push_back("deg");
  p["value"].push_back(0.0);
  p["std"].push_back(0.0);
  const std::size_t n = p["names"].size();
  nlohmann::json cov = nlohmann::json::array();
  for (std::size_t i = 0; i < n; ++i) {
    nlohmann::json row = nlohmann::json::array();
    for (std::size_t k = 0; k < n; ++k) {
      const double si = p["std"][i].get<double>();
      row.push_back(i == k ? si * si : 0.0);
    }
    cov.push_back(row);
  }
  auto correlate = [&](std::size_t a, std::size_t b, double rho) {
    const double c = rho * p["std"][a].get<double>() * p["std"][b].get<double>();
    cov[a][b] = c;
    cov[b][a] = c;
  };
  correlate(n - 3, n - 2, -0.62);  // platform_base_tilt_x with platform_nonperp_yz
  correlate(0, 24, 0.35);          // mag_T_xx with field_D
  p["covariance"] = cov;
  q["joint"] = {{"termination", "CONVERGENCE"},
                {"iterations", 7},
                {"initial_cost", 812.5},
                {"final_cost", 101.25},
                {"chi2_per_dof", 1.0234},
                {"residuals", 252},
                {"free_parameters", 31},
                {"loss", "huber"},
                {"soft_iron", true},
                {"platform_freed", {"base_tilt_x", "nonperp_yz"}},
                {"platform_held", {"mount_x", "mount_y", "mount_z"}},
                {"mountings", {"0", "z180"}},
                {"outliers",
                 {{{"position", 17},
                   {"phase", "cal-z"},
                   {"mounting", "z180"},
                   {"line", 345},
                   {"normalised_residual", 12.5},
                   {"weight", 0.083}}}},
                {"solve_seconds", 0.42}};
  return j;
}

TEST(ReportJoint, RendersTheJointSectionWithTheOutlierAndThePlatformParameters) {
  const Fixture& f = fixture();
  ASSERT_TRUE(f.result.ok());
  ReportInput in = f.input();
  in.cal_json = hand_written_joint_file(f.cal_json).dump();
  const ReportFiles r = make_report(in, "report");
  EXPECT_EQ(test::markup_problem(r.html, test::Markup::kHtml), "");
  EXPECT_TRUE(contains(r.html, "<a href=\"#joint\">Joint fit</a>"));
  const std::string joint = section(r.html, "joint");
  ASSERT_FALSE(joint.empty());
  // The solver summary.
  for (const char* s : {"<h2>Joint fit</h2>", "<td>CONVERGENCE</td>", "<td>7</td>", "<td>1.023</td>",
                        "<td>252 / 31</td>", "<td>huber</td>", "<td>0.42</td>"})
    EXPECT_TRUE(contains(joint, s)) << s;
  // Soft iron fitted: the split of T is said not to be separable.
  EXPECT_TRUE(contains(joint, "fitted: T a general 3\u00d73 matrix"));
  EXPECT_TRUE(contains(joint, "is not separable"));
  // The platform errors with their standard errors, against the truth's; those held; the mountings.
  const double tilt_true = rad2deg(f.truth.platform.errors_rad()[kBaseTiltX]);
  EXPECT_TRUE(contains(joint,
                       "<td><code>platform_base_tilt_x</code></td><td>deg</td><td class=\"num\">0.0123 "
                       "\u00b1 0.0051</td><td class=\"num\">" +
                           fx(tilt_true, 4) + "</td>"))
      << joint;
  EXPECT_TRUE(contains(joint,
                       "<code>platform_nonperp_yz</code></td><td>deg</td><td class=\"num\">-0.0456 "
                       "\u00b1 0.0062</td>"));
  EXPECT_TRUE(contains(joint,
                       "<td><code>platform_mount_x</code></td><td>deg</td><td class=\"num\">0.0000 "
                       "(held)</td>"))
      << joint;
  EXPECT_TRUE(contains(joint, "Estimated: <code>base_tilt_x</code>, <code>nonperp_yz</code>."));
  EXPECT_TRUE(contains(joint,
                       "Held at the assumed value: <code>mount_x</code>, <code>mount_y</code>, "
                       "<code>mount_z</code>"));
  EXPECT_TRUE(contains(joint, "Mountings in the session: <code>0</code>, <code>z180</code>."));
  // The outlier, named by position, phase, mounting and line, with its residual and weight.
  EXPECT_TRUE(contains(joint,
                       "<tr><td class=\"num\">17</td><td>cal-z</td><td>z180</td><td class=\"num\">345</td>"
                       "<td class=\"num\">12.50</td><td class=\"num\">0.083</td></tr>"))
      << joint;
  // Not in the Parameters section as well.
  EXPECT_FALSE(contains(section(r.html, "parameters"), "platform_base_tilt_x</code></td><td>deg"));
  // The correlation note: the two hand-picked pairs, largest |rho| first, and nothing else.
  const std::string params = section(r.html, "parameters");
  const std::size_t a = params.find(
      "<td><code>platform_base_tilt_x</code></td><td><code>platform_nonperp_yz</code></td><td "
      "class=\"num\">-0.620</td>");
  const std::size_t b =
      params.find("<td><code>mag_T_xx</code></td><td><code>field_D</code></td><td class=\"num\">0.350</td>");
  ASSERT_NE(a, std::string::npos) << params;
  ASSERT_NE(b, std::string::npos);
  EXPECT_LT(a, b);
  const std::size_t table = params.find("<caption>Largest parameter correlations</caption>");
  ASSERT_NE(table, std::string::npos);
  EXPECT_EQ(count(params.substr(table, params.find("</table>", table) - table), "<tr>"), 3u);  // head + 2
}

TEST(ReportJoint, SaysSoWhenNothingWasDownWeightedAndTheSplitOfTIsNotInQuestion) {
  const Fixture& f = fixture();
  nlohmann::json j = hand_written_joint_file(f.cal_json);
  j["quality"]["joint"]["outliers"] = nlohmann::json::array();
  j["quality"]["joint"]["soft_iron"] = false;
  j["quality"]["joint"]["termination"] = "NO_CONVERGENCE";
  ReportInput in = f.input();
  in.cal_json = j.dump();
  in.truth = nullptr;
  const ReportFiles r = make_report(in, "report");
  EXPECT_EQ(test::markup_problem(r.html, test::Markup::kHtml), "");
  const std::string joint = section(r.html, "joint");
  EXPECT_TRUE(contains(joint, "No position was down-weighted by the robust loss."));
  EXPECT_TRUE(contains(joint, "not fitted: T = Mk\u00b7Mo"));
  EXPECT_FALSE(contains(joint, "not separable"));
  EXPECT_TRUE(contains(joint, "ended with NO_CONVERGENCE"));
  EXPECT_FALSE(contains(joint, "<caption>Outliers"));
}

TEST(ReportJoint, RendersTheBlockTheCalibrationWriterWrites) {
  // The same keys as io::calibration_to_json writes them for a JointReport, so that the report and the
  // writer cannot drift apart.
  const Fixture& f = fixture();
  CalibrationResult r = f.result;
  r.error_separation.reset();
  r.method = "joint";
  JointReport jr;
  jr.termination = "CONVERGENCE";
  jr.iterations = 9;
  jr.chi2_dof = 0.987;
  jr.residuals = 300;
  jr.free_parameters = 29;
  jr.loss = "cauchy";
  jr.platform_freed = {"nonperp_xy"};
  jr.mountings = {"0"};
  jr.outliers.push_back({23, "cal-x", "0", 99, 8.25, 0.125});
  r.joint = jr;
  ParameterVector& pv = r.parameters;
  const int n = pv.size();
  pv.names.push_back("platform_nonperp_xy");
  pv.units.push_back("deg");
  pv.value.conservativeResize(n + 1);
  pv.value[n] = 0.0321;
  pv.covariance.conservativeResize(n + 1, n + 1);
  pv.covariance.row(n).setZero();
  pv.covariance.col(n).setZero();
  pv.covariance(n, n) = 0.0042 * 0.0042;
  ReportInput in = f.input();
  in.cal_json = io::calibration_to_json(r, {{"session", "paper.csv"}});
  const ReportFiles rep = make_report(in, "report");
  EXPECT_EQ(test::markup_problem(rep.html, test::Markup::kHtml), "");
  const std::string joint = section(rep.html, "joint");
  EXPECT_TRUE(contains(joint, "<td>cauchy</td>"));
  EXPECT_TRUE(contains(joint, "<td>300 / 29</td>"));
  EXPECT_TRUE(contains(joint,
                       "<code>platform_nonperp_xy</code></td><td>deg</td><td class=\"num\">0.0321 "
                       "\u00b1 0.0042</td>"))
      << joint;
  EXPECT_TRUE(contains(joint,
                       "<tr><td class=\"num\">23</td><td>cal-x</td><td>0</td><td class=\"num\">99</td>"
                       "<td class=\"num\">8.25</td><td class=\"num\">0.125</td></tr>"))
      << joint;
}

TEST(ReportMethodNeutral, AFileWithoutSweepsRendersWithoutTheErrorSeparationSections) {
  const Fixture& f = fixture();
  // The error-separation file has them (so that the checks below can fail) ...
  const std::string es = make_report(f.input(), "report").html;
  EXPECT_TRUE(contains(es, "<caption>Sweeps (step (a))"));
  EXPECT_TRUE(contains(es, "harmonic fit \u03c7\u00b2"));
  EXPECT_TRUE(contains(es, "<th class=\"num\">residual (LSB)</th>"));
  EXPECT_FALSE(contains(es, "<section id=\"joint\">"));
  EXPECT_FALSE(contains(es, "href=\"#joint\""));
  // ... a file of another method does not, and renders without them and without dashes in their place.
  ReportInput in = f.input();
  in.cal_json = file_without_error_separation(f.result);
  const ReportFiles r = make_report(in, "report");
  EXPECT_EQ(test::markup_problem(r.html, test::Markup::kHtml), "");
  EXPECT_EQ(count(r.html, "<figure "), 5u);
  EXPECT_EQ(r.csv.size(), 5u);
  EXPECT_FALSE(contains(r.html, "Sweeps (step (a))"));
  EXPECT_FALSE(contains(r.html, "harmonic fit"));
  EXPECT_FALSE(contains(r.html, "residual (LSB)</th>"));
  EXPECT_FALSE(contains(r.html, "<section id=\"joint\">"));
  EXPECT_TRUE(contains(r.html, "(method some-method)"));
  static const std::regex not_a_number("[^a-z](nan|inf)[^a-z]");
  EXPECT_FALSE(std::regex_search(r.html, not_a_number));
  // Its standard errors still come from the file (the covariance, in the keys every method writes).
  const ParameterVector& pv = f.result.parameters;
  EXPECT_GT(pv.std_dev(kParamD), 0.0);
  EXPECT_TRUE(contains(
      r.html, fx(f.result.compass.field.declination_deg, 4) + " \u00b1 " + fx(pv.std_dev(kParamD), 4)));
  EXPECT_TRUE(contains(r.html, "<caption>Largest parameter correlations</caption>"));
}

}  // namespace
}  // namespace compasscal::report
