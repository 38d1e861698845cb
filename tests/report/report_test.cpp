// The HTML report (include/compasscal/report/html_report.hpp) of the paper's compass, simulated, calibrated
// by error separation and evaluated against the truth: five figures as inline SVG, no scripts and no external
// references, well-formed, the numbers it prints computed from the inputs, hostile text escaped, and one CSV
// per figure with a header and one row per point. The page is read as a tree (support/html.hpp): sections by
// id, tables by caption, cells by row and column, their numbers parsed and compared with the values within
// the rounding of the printed digits; not as markup text, so that a change of presentation does not fail.

#include "compasscal/calibration/error_separation.hpp"
#include "compasscal/evaluation/error_budget.hpp"
#include "compasscal/evaluation/evaluation.hpp"
#include "compasscal/io/calibration_json.hpp"
#include "compasscal/io/calibration_record.hpp"
#include "compasscal/io/compass_json.hpp"
#include "compasscal/report/html_report.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "support/html.hpp"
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

namespace html = compasscal::test::html;

/// The numbers of a table cell; ADD_FAILURE and an empty list when the cell is missing.
std::vector<double> cell_numbers(const html::Table& t, const std::string& row, const std::string& column) {
  const std::string c = t.cell(row, column);
  if (c.empty())
    ADD_FAILURE() << "table '" << t.caption << "': no cell at row '" << row << "', column '" << column << "'";
  return html::numbers(c);
}

/// `printed` holds, first, `value` to the rounding of `decimals` printed decimals.
::testing::AssertionResult prints(const std::vector<double>& printed, double value, int decimals) {
  if (printed.empty()) return ::testing::AssertionFailure() << "no number where " << value << " belongs";
  if (std::abs(printed[0] - value) <= html::half_unit(decimals)) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure()
         << "printed " << printed[0] << ", the value is " << value << " (" << decimals << " decimals)";
}

/// `printed` is "value ± std", each to the rounding of `decimals`.
::testing::AssertionResult prints_with_std(const std::vector<double>& printed, double value, double std_dev,
                                           int decimals) {
  if (printed.size() < 2) return ::testing::AssertionFailure() << "not a value with its standard error";
  if (std::abs(printed[0] - value) <= html::half_unit(decimals) &&
      std::abs(printed[1] - std_dev) <= html::half_unit(decimals))
    return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "printed " << printed[0] << " +- " << printed[1]
                                       << ", the values are " << value << " +- " << std_dev;
}

/// The texts of the first cells of a table's rows.
std::vector<std::string> row_labels(const html::Table& t) {
  std::vector<std::string> out;
  for (const auto& r : t.rows)
    if (!r.empty()) out.push_back(r[0]);
  return out;
}

bool has_label(const html::Table& t, const std::string& label) {
  const auto l = row_labels(t);
  return std::find(l.begin(), l.end(), label) != l.end();
}

/// Whether the page has a table whose caption starts with `caption`.
bool has_table(const html::Element& e, const std::string& caption) {
  return !html::table(e, caption).caption.empty();
}

/// The paper's compass simulated with the default plan (5 repeats, seed 1), calibrated by error separation
/// and evaluated against the truth, with its error budget. Built once for all tests.
struct Fixture {
  Compass truth = paper_compass();
  Session session;
  CalibrationResult result;
  std::string cal_json;
  io::CalibrationRecord record;  ///< cal_json read back, as `report` reads it
  Evaluation ev;
  ErrorBudget budget;

  Fixture() {
    session = simulate(truth, default_plan(), {5, 1});
    session.source = "paper.csv";
    result = ErrorSeparationCalibrator().calibrate(session);
    cal_json = io::calibration_to_json(result, {{"session", "paper.csv"}});
    record = io::calibration_record_from_json(cal_json, "cal.json");
    ev = evaluate(result.compass, session, {&truth, true});
    budget = predict_error_budget(result.compass, uncertainty_of(result), ev, false);
  }
  ReportInput input() const {
    ReportInput in;
    in.cal = &result.compass;
    in.record = &record;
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
  EXPECT_EQ(test::markup_problem(html, test::Markup::kHtml), "");
  const auto page = html::parse(html);
  bool utf8 = false;
  for (const html::Element* m : html::by_tag(*page, "meta")) utf8 |= m->attribute("charset") == "utf-8";
  EXPECT_TRUE(utf8) << "no <meta charset=\"utf-8\">";
  EXPECT_EQ(html::by_tag(*page, "figure").size(), 5u);
  for (int k = 1; k <= 5; ++k) {
    SCOPED_TRACE(fmt::format("figure {}", k));
    const html::Element* fig = html::by_id(*page, fmt::format("figure-{}", k));
    ASSERT_NE(fig, nullptr);
    EXPECT_EQ(fig->tag, "figure");
    EXPECT_FALSE(html::by_tag(*fig, "svg").empty());
    const auto captions = html::by_tag(*fig, "figcaption");
    ASSERT_EQ(captions.size(), 1u);
    EXPECT_EQ(html::text(*captions[0]).rfind(fmt::format("Figure {}.", k), 0), 0u)
        << html::text(*captions[0]);
    bool linked = false;
    for (const html::Element* a : html::by_tag(*captions[0], "a"))
      linked |= a->attribute("href") == fmt::format("report_{}.csv", kReportFigureNames[k - 1]);
    EXPECT_TRUE(linked) << "the caption links no CSV of its data";
    EXPECT_FALSE(html::find_all(*fig, [](const html::Element& e) { return e.has_class("legend"); }).empty());
  }
  // Figures 1 and 4 have two panels each.
  EXPECT_EQ(html::by_tag(*page, "svg").size(), 7u);
}

TEST(Report, IsSelfContained) {
  const ReportFiles r = make_report(fixture().input(), "report");
  const auto page = html::parse(r.html);
  // No element that loads or runs something, no attribute that does.
  for (const char* tag : {"script", "link", "img", "iframe", "object", "embed"})
    EXPECT_TRUE(html::by_tag(*page, tag).empty()) << "<" << tag << ">";
  for (const html::Element* e : html::find_all(*page, [](const html::Element&) { return true; })) {
    for (const auto& [name, value] : e->attributes) {
      EXPECT_NE(name, "src") << "<" << e->tag << " src=" << value << ">";
      EXPECT_NE(name.rfind("on", 0), 0u) << "<" << e->tag << " " << name << "> (an event handler)";
      // Links only to the CSV files beside the page and to anchors within it.
      if (name == "href") {
        EXPECT_TRUE(value.starts_with("#") || (value.starts_with("report_") && value.ends_with(".csv")))
            << value;
      }
    }
  }
  // Nothing external from the style sheet or the SVG: url() only for the clip paths in the same page.
  const std::string& html = r.html;
  EXPECT_FALSE(contains(html, "@import"));
  EXPECT_FALSE(contains(html, "http://"));
  EXPECT_FALSE(contains(html, "https://"));
  for (std::size_t p = html.find("url("); p != std::string::npos; p = html.find("url(", p + 1))
    EXPECT_EQ(html.substr(p, 5), "url(#");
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
  const auto page = html::parse(r.html);
  ASSERT_TRUE(f.ev.noise_floor && f.ev.calibration_error && f.ev.deviation);
  // Heading by stage, over all positions (3 decimals).
  const html::Table stages = html::table(*page, "Heading error by stage of magnetometer correction");
  ASSERT_EQ(stages.rows.size(), std::size_t(1 + kStageCount)) << stages.caption;
  const int max_col = stages.column("all attitudes max"), rms_col = stages.column("all attitudes RMS");
  ASSERT_GE(max_col, 0);
  ASSERT_GE(rms_col, 0);
  for (int st = 0; st < kStageCount; ++st) {
    SCOPED_TRACE(stages.rows[std::size_t(1 + st)][0]);
    const auto& row = stages.rows[std::size_t(1 + st)];
    EXPECT_TRUE(prints(html::numbers(row[std::size_t(max_col)]), f.ev.heading[std::size_t(st)].max, 3));
    EXPECT_TRUE(prints(html::numbers(row[std::size_t(rms_col)]), f.ev.heading[std::size_t(st)].rms, 3));
  }
  const html::Table tilt = html::table(*page, "Pitch and roll errors by attitude");
  EXPECT_TRUE(prints(cell_numbers(tilt, "all attitudes", "pitch max"), f.ev.pitch.max, 3));
  EXPECT_TRUE(prints(cell_numbers(tilt, "all attitudes", "roll RMS"), f.ev.roll.rms, 3));
  const html::Table truth = html::table(*page, "Against the simulated truth");
  EXPECT_TRUE(prints(cell_numbers(truth, "noise floor", "max"), f.ev.noise_floor->max, 4));
  EXPECT_TRUE(
      prints(cell_numbers(truth, "calibration error: heading", "RMS"), f.ev.calibration_error->rms, 4));
  const html::Table card = html::table(*page, "Deviation card per stage");
  ASSERT_GT(card.rows.size(), 1u);
  ASSERT_GE(card.column("B"), 0);
  EXPECT_TRUE(prints(html::numbers(card.rows[1][std::size_t(card.column("B"))]), (*f.ev.deviation)[0].B, 3));
  const html::Table budget = html::table(*page, "Predicted and measured heading error");
  EXPECT_TRUE(prints(cell_numbers(budget, "all positions", "predicted RMS"), f.budget.predicted_rms_deg, 3));
  // Parameters with their standard errors, from the calibration file's quality.
  const LinearFit& kx = report_of<ErrorSeparationReport>(f.result)->response[0];
  const html::Table response = html::table(*page, "Magnetometer response");
  EXPECT_TRUE(
      prints_with_std(cell_numbers(response, "x", "sensitivity k (LSB/He)"), kx.slope, kx.slope_std, 3));
  const html::Table field = html::table(*page, "Field");
  EXPECT_TRUE(prints_with_std(cell_numbers(field, "declination D", "value"),
                              f.result.compass.field.declination_deg,
                              report_of<ErrorSeparationReport>(f.result)->declination_std_deg, 4));
  // Attitude labels, the deviation card's explanation, provenance.
  EXPECT_TRUE(
      has_label(html::table(*page, "Heading error by attitude and stage"), "pitch 30\u00b0, roll -30\u00b0"));
  const html::Element* deviation = html::by_id(*page, "deviation");
  ASSERT_NE(deviation, nullptr);
  EXPECT_TRUE(contains(html::text(*deviation), "hard iron"));
  EXPECT_TRUE(contains(html::text(*deviation), "two cycles per turn"));
  const html::Element* provenance = html::by_id(*page, "provenance");
  ASSERT_NE(provenance, nullptr);
  const html::Table files = html::table(*provenance, "Files and programs");
  ASSERT_NE(files.row("calibration method"), nullptr);
  EXPECT_EQ(files.row("calibration method")->back(), "error-separation");
  ASSERT_NE(files.row("report made by"), nullptr);
  EXPECT_EQ(files.row("report made by")->back().rfind("compasscal ", 0), 0u);
  std::vector<std::string> items;
  for (const html::Element* li : html::by_tag(*provenance, "li")) items.push_back(html::text(*li));
  for (const auto& a : f.result.assumptions)
    EXPECT_NE(std::find(items.begin(), items.end(), a), items.end()) << a;
  EXPECT_TRUE(has_table(*page, "Predicted RMS contribution of each error group"));
}

TEST(Report, WithoutTruthBudgetOrQualityItStillRenders) {
  const Fixture& f = fixture();
  const Evaluation ev = evaluate(f.result.compass, f.session, {nullptr, true});
  // No record, a compass file's, and one whose quality holds nothing.
  io::CalibrationRecord empty_quality;
  empty_quality.has_quality = true;
  const std::vector<std::optional<io::CalibrationRecord>> records = {
      std::nullopt, io::calibration_record_from_json(io::compass_to_json(f.result.compass), "c.json"),
      empty_quality};
  for (std::size_t k = 0; k < records.size(); ++k) {
    SCOPED_TRACE(k);
    ReportInput in = f.input();
    in.record = records[k] ? &*records[k] : nullptr;
    in.truth = nullptr;
    in.truth_source.clear();
    in.budget = nullptr;
    in.evaluation = &ev;
    const ReportFiles r = make_report(in, "report");
    EXPECT_EQ(test::markup_problem(r.html, test::Markup::kHtml), "");
    const auto page = html::parse(r.html);
    EXPECT_EQ(html::by_tag(*page, "figure").size(), 5u);
    const std::string text = html::text(*page);
    EXPECT_FALSE(has_table(*page, "Against the simulated truth"));
    EXPECT_FALSE(contains(text, "Against the simulated truth"));
    EXPECT_TRUE(contains(text, "No error budget"));
    EXPECT_TRUE(contains(text, "the platform: heading enc"));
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
  io::CalibrationRecord hostile;
  hostile.result.method = "<i>m</i>";
  hostile.result.notes = {"1 < 2 & 3 > 2"};
  hostile.source = {{"x", "<y>"}};
  in.record = &hostile;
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

/// The fixture's calibration file as another method writes it: no error-separation report, so no sweeps,
/// harmonic fit or per-axis line residuals (io/calibration_json.cpp, its branch for any other method).
std::string file_without_error_separation(const CalibrationResult& r) {
  CalibrationResult other = r;
  *other.report = std::monostate{};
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

/// The value of a two-column table's row (th, td) labelled `label`, or "".
std::string kv(const html::Table& t, const std::string& label) {
  const auto* r = t.row(label);
  return r && r->size() >= 2 ? r->back() : std::string();
}

/// The row of `t` whose first cell is `label` exactly, or nullptr.
const std::vector<std::string>* row_named(const html::Table& t, const std::string& label) {
  for (const auto& r : t.rows)
    if (!r.empty() && r[0] == label) return &r;
  return nullptr;
}

TEST(ReportJoint, RendersTheJointSectionWithTheOutlierAndThePlatformParameters) {
  const Fixture& f = fixture();
  ASSERT_TRUE(f.result.ok());
  ReportInput in = f.input();
  const io::CalibrationRecord rec =
      io::calibration_record_from_json(hand_written_joint_file(f.cal_json).dump(), "j.json");
  in.record = &rec;
  const ReportFiles r = make_report(in, "report");
  EXPECT_EQ(test::markup_problem(r.html, test::Markup::kHtml), "");
  const auto page = html::parse(r.html);
  bool linked = false;
  for (const html::Element* a : html::by_tag(*page, "a")) linked |= a->attribute("href") == "#joint";
  EXPECT_TRUE(linked) << "no link to the joint section";
  const html::Element* joint = html::by_id(*page, "joint");
  ASSERT_NE(joint, nullptr);
  ASSERT_FALSE(html::by_tag(*joint, "h2").empty());
  EXPECT_EQ(html::text(*html::by_tag(*joint, "h2")[0]), "Joint fit");
  // The solver summary, its numbers parsed.
  const html::Table summary = html::table(*joint, "Solver summary");
  EXPECT_EQ(kv(summary, "termination"), "CONVERGENCE");
  EXPECT_TRUE(prints(html::numbers(kv(summary, "iterations")), 7, 0));
  EXPECT_TRUE(prints(html::numbers(kv(summary, "\u03c7\u00b2 per degree of freedom")), 1.0234, 3));
  EXPECT_EQ(html::numbers(kv(summary, "residuals / free parameters")), (std::vector<double>{252, 31}));
  EXPECT_EQ(kv(summary, "robust loss"), "huber");
  EXPECT_TRUE(prints(html::numbers(kv(summary, "solve time")), 0.42, 2));
  // Soft iron fitted: the split of T is said not to be separable.
  const std::string joint_text = html::text(*joint);
  EXPECT_TRUE(contains(joint_text, "fitted: T a general 3\u00d73 matrix"));
  EXPECT_TRUE(contains(joint_text, "is not separable"));
  // The platform errors with their standard errors, against the truth's; those held; the mountings.
  const html::Table platform = html::table(*joint, "Parameters beyond the core");
  ASSERT_FALSE(platform.rows.empty()) << joint_text;
  const double tilt_true = rad2deg(f.truth.platform.errors_rad()[kBaseTiltX]);
  EXPECT_EQ(platform.cell("platform_base_tilt_x", "unit"), "deg");
  EXPECT_TRUE(prints_with_std(cell_numbers(platform, "platform_base_tilt_x", "value"), 0.0123, 0.0051, 4));
  EXPECT_TRUE(prints(cell_numbers(platform, "platform_base_tilt_x", "truth"), tilt_true, 4));
  EXPECT_TRUE(prints_with_std(cell_numbers(platform, "platform_nonperp_yz", "value"), -0.0456, 0.0062, 4));
  const std::string held = platform.cell("platform_mount_x", "value");
  EXPECT_TRUE(prints(html::numbers(held), 0.0, 4));
  EXPECT_TRUE(contains(held, "held")) << held;
  EXPECT_TRUE(contains(joint_text, "Estimated: base_tilt_x, nonperp_yz."));
  EXPECT_TRUE(contains(joint_text, "Held at the assumed value: mount_x, mount_y, mount_z"));
  EXPECT_TRUE(contains(joint_text, "Mountings in the session: 0, z180."));
  // The outlier, named by position, phase, mounting and line, with its residual and weight.
  const html::Table outliers = html::table(*joint, "Outliers");
  const auto* o = row_named(outliers, "17");
  ASSERT_NE(o, nullptr) << joint_text;
  ASSERT_EQ(o->size(), 6u);
  EXPECT_EQ((*o)[1], "cal-z");
  EXPECT_EQ((*o)[2], "z180");
  EXPECT_TRUE(prints(html::numbers((*o)[3]), 345, 0));
  EXPECT_TRUE(prints(html::numbers((*o)[4]), 12.5, 2));
  EXPECT_TRUE(prints(html::numbers((*o)[5]), 0.083, 3));
  // Not in the Parameters section as well, but in its correlations: the two hand-picked pairs, largest |rho|
  // first, and nothing else.
  const html::Element* params = html::by_id(*page, "parameters");
  ASSERT_NE(params, nullptr);
  for (const html::Table& t : html::tables(*params)) {
    if (t.caption.rfind("Largest parameter correlations", 0) == 0) continue;
    EXPECT_EQ(row_named(t, "platform_base_tilt_x"), nullptr) << t.caption;
  }
  const html::Table corr = html::table(*params, "Largest parameter correlations");
  ASSERT_EQ(corr.rows.size(), 3u);  // head + 2
  EXPECT_EQ(corr.rows[1][0], "platform_base_tilt_x");
  EXPECT_EQ(corr.rows[1][1], "platform_nonperp_yz");
  EXPECT_TRUE(prints(html::numbers(corr.rows[1][2]), -0.62, 3));
  EXPECT_EQ(corr.rows[2][0], "mag_T_xx");
  EXPECT_EQ(corr.rows[2][1], "field_D");
  EXPECT_TRUE(prints(html::numbers(corr.rows[2][2]), 0.35, 3));
}

TEST(ReportJoint, SaysSoWhenNothingWasDownWeightedAndTheSplitOfTIsNotInQuestion) {
  const Fixture& f = fixture();
  nlohmann::json j = hand_written_joint_file(f.cal_json);
  j["quality"]["joint"]["outliers"] = nlohmann::json::array();
  j["quality"]["joint"]["soft_iron"] = false;
  j["quality"]["joint"]["termination"] = "NO_CONVERGENCE";
  ReportInput in = f.input();
  const io::CalibrationRecord rec = io::calibration_record_from_json(j.dump(), "j.json");
  in.record = &rec;
  in.truth = nullptr;
  const ReportFiles r = make_report(in, "report");
  EXPECT_EQ(test::markup_problem(r.html, test::Markup::kHtml), "");
  const auto page = html::parse(r.html);
  const html::Element* joint = html::by_id(*page, "joint");
  ASSERT_NE(joint, nullptr);
  const std::string text = html::text(*joint);
  EXPECT_TRUE(contains(text, "No position was down-weighted by the robust loss."));
  EXPECT_TRUE(contains(text, "not fitted: T = Mk\u00b7Mo"));
  EXPECT_FALSE(contains(text, "not separable"));
  EXPECT_TRUE(contains(text, "ended with NO_CONVERGENCE"));
  EXPECT_FALSE(has_table(*joint, "Outliers"));
}

TEST(ReportJoint, RendersTheBlockTheCalibrationWriterWrites) {
  // The same keys as io::calibration_to_json writes them for a JointReport, so that the report and the
  // writer cannot drift apart.
  const Fixture& f = fixture();
  CalibrationResult r = f.result;
  *r.report = std::monostate{};
  r.method = "joint";
  JointReport jr;
  jr.termination = "CONVERGENCE";
  jr.iterations = 9;
  jr.chi2_dof = 0.987;
  jr.residuals = 300;
  jr.free_parameters = 29;
  jr.loss = Loss::kCauchy;
  jr.platform_freed = {"nonperp_xy"};
  jr.mountings = {"0"};
  jr.outliers.push_back({23, "cal-x", "0", 99, 8.25, 0.125});
  *r.report = jr;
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
  const io::CalibrationRecord rec =
      io::calibration_record_from_json(io::calibration_to_json(r, {{"session", "paper.csv"}}), "j.json");
  in.record = &rec;
  const ReportFiles rep = make_report(in, "report");
  EXPECT_EQ(test::markup_problem(rep.html, test::Markup::kHtml), "");
  const auto page = html::parse(rep.html);
  const html::Element* joint = html::by_id(*page, "joint");
  ASSERT_NE(joint, nullptr);
  const html::Table summary = html::table(*joint, "Solver summary");
  EXPECT_EQ(kv(summary, "robust loss"), "cauchy");
  EXPECT_TRUE(prints(html::numbers(kv(summary, "iterations")), 9, 0));
  EXPECT_TRUE(prints(html::numbers(kv(summary, "\u03c7\u00b2 per degree of freedom")), 0.987, 3));
  EXPECT_EQ(html::numbers(kv(summary, "residuals / free parameters")), (std::vector<double>{300, 29}));
  const html::Table platform = html::table(*joint, "Parameters beyond the core");
  EXPECT_EQ(platform.cell("platform_nonperp_xy", "unit"), "deg");
  EXPECT_TRUE(prints_with_std(cell_numbers(platform, "platform_nonperp_xy", "value"), 0.0321, 0.0042, 4));
  const html::Table outliers = html::table(*joint, "Outliers");  // row_named points into it
  const auto* o = row_named(outliers, "23");
  ASSERT_NE(o, nullptr) << html::text(*joint);
  ASSERT_EQ(o->size(), 6u);
  EXPECT_EQ((*o)[1], "cal-x");
  EXPECT_EQ((*o)[2], "0");
  EXPECT_TRUE(prints(html::numbers((*o)[3]), 99, 0));
  EXPECT_TRUE(prints(html::numbers((*o)[4]), 8.25, 2));
  EXPECT_TRUE(prints(html::numbers((*o)[5]), 0.125, 3));
}

TEST(ReportMethodNeutral, AFileWithoutSweepsRendersWithoutTheErrorSeparationSections) {
  const Fixture& f = fixture();
  // Whether a page has the error-separation parts: the sweeps table, the harmonic fit's chi2 and the
  // response's residual column; the joint section and a link to it.
  struct Parts {
    bool sweeps, harmonic, residual, joint, joint_link;
  };
  auto parts = [](const html::Element& page) {
    Parts p{};
    p.sweeps = has_table(page, "Sweeps (step (a))");
    for (const html::Table& t : html::tables(page))
      for (const auto& row : t.rows)
        if (!row.empty() && row[0].rfind("harmonic fit", 0) == 0) p.harmonic = true;
    p.residual = html::table(page, "Magnetometer response").column("residual (LSB)") >= 0;
    p.joint = html::by_id(page, "joint") != nullptr;
    for (const html::Element* a : html::by_tag(page, "a")) p.joint_link |= a->attribute("href") == "#joint";
    return p;
  };
  // The error-separation file has them (so that the checks below can fail) ...
  const auto es = html::parse(make_report(f.input(), "report").html);
  const Parts with = parts(*es);
  EXPECT_TRUE(with.sweeps);
  EXPECT_TRUE(with.harmonic);
  EXPECT_TRUE(with.residual);
  EXPECT_FALSE(with.joint);
  EXPECT_FALSE(with.joint_link);
  // ... a file of another method does not, and renders without them and without dashes in their place.
  ReportInput in = f.input();
  const io::CalibrationRecord rec =
      io::calibration_record_from_json(file_without_error_separation(f.result), "o.json");
  in.record = &rec;
  const ReportFiles r = make_report(in, "report");
  EXPECT_EQ(test::markup_problem(r.html, test::Markup::kHtml), "");
  const auto page = html::parse(r.html);
  EXPECT_EQ(html::by_tag(*page, "figure").size(), 5u);
  EXPECT_EQ(r.csv.size(), 5u);
  const Parts without = parts(*page);
  EXPECT_FALSE(without.sweeps);
  EXPECT_FALSE(without.harmonic);
  EXPECT_FALSE(without.residual);
  EXPECT_FALSE(without.joint);
  EXPECT_TRUE(contains(html::text(*page), "(method some-method)"));
  static const std::regex not_a_number("[^a-z](nan|inf)[^a-z]");
  EXPECT_FALSE(std::regex_search(r.html, not_a_number));
  // Its standard errors still come from the file (the covariance, in the keys every method writes).
  const ParameterVector& pv = f.result.parameters;
  EXPECT_GT(pv.std_dev(kParamD), 0.0);
  EXPECT_TRUE(prints_with_std(cell_numbers(html::table(*page, "Field"), "declination D", "value"),
                              f.result.compass.field.declination_deg, pv.std_dev(kParamD), 4));
  EXPECT_TRUE(has_table(*page, "Largest parameter correlations"));
}

}  // namespace
}  // namespace compasscal::report
