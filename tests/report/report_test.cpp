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

}  // namespace
}  // namespace compasscal::report
