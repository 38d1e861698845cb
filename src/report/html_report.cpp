#include "compasscal/report/html_report.hpp"

#include "figures.hpp"
#include "html_format.hpp"
#include "report_context.hpp"
#include "tables.hpp"

#include "compasscal/core/ensure.hpp"
#include "compasscal/version.hpp"

#include <fmt/format.h>

#include <string>
#include <utility>
#include <vector>

// The page: its head, its sections in order (each of figures, figures.hpp, and tables, tables.hpp, with the
// prose around them) and its footer.

namespace compasscal::report {

namespace detail {

namespace {

constexpr const char* kCss = R"css(
:root { color-scheme: light; }
* { box-sizing: border-box; }
body { margin: 0; background: #f6f6f4; color: #1f1f1f;
  font: 16px/1.5 "DejaVu Sans", "Liberation Sans", Arial, Helvetica, sans-serif; }
main { max-width: 1060px; margin: 0 auto; padding: 28px 36px 56px; background: #ffffff; }
h1 { font-size: 1.75em; margin: 0 0 0.2em; line-height: 1.25; }
h2 { font-size: 1.3em; margin: 2.2em 0 0.6em; padding-bottom: 0.2em; border-bottom: 2px solid #d8d8d8; }
h3 { font-size: 1.08em; margin: 1.6em 0 0.4em; }
p { margin: 0.5em 0; max-width: 62em; }
.lede { color: #444444; }
.note { background: #fff6e0; border-left: 4px solid #E69F00; padding: 0.4em 0.8em; }
code, .mono { font-family: "DejaVu Sans Mono", "Liberation Mono", Consolas, monospace; font-size: 0.92em; }
nav ol { columns: 2; margin: 0.4em 0; padding-left: 1.4em; }
figure { margin: 1.6em 0 2em; }
figure svg { display: block; width: 100%; height: auto; max-width: 100%; margin: 0 0 0.4em; }
figcaption { font-size: 0.92em; color: #333333; max-width: 62em; }
figcaption b { color: #111111; }
table { border-collapse: collapse; margin: 0.6em 0 1.2em; font-size: 0.86em; }
caption { caption-side: top; text-align: left; font-weight: bold; padding: 0 0 0.3em; font-size: 1.02em; }
th, td { padding: 0.28em 0.6em; border-bottom: 1px solid #e2e2e2; vertical-align: top; }
th { background: #f0f0ee; text-align: left; font-weight: 600; }
thead th { border-bottom: 2px solid #c8c8c8; }
td.num, th.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
tbody tr:nth-child(even) td { background: #fafaf8; }
tr.total td { font-weight: 600; border-top: 2px solid #c8c8c8; }
tr.truth td { color: #555555; font-style: italic; }
tbody td:first-child { white-space: nowrap; }
table.kv th { white-space: nowrap; width: 1%; }
.wide { overflow-x: auto; max-width: 100%; }
.wide table { margin: 0.6em 0 1.2em; }
ul.plain { margin: 0.3em 0; padding-left: 1.3em; }
footer { margin-top: 3em; font-size: 0.85em; color: #555555; }
)css";

std::string page_head(const Context& c) {
  const std::string name = c.cal.name.empty() ? std::string("compass") : c.cal.name;
  Html h;
  h << "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
    << "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n"
    << "<meta name=\"generator\" content=\"compasscal " << esc(kVersion) << "\">\n"
    << "<title>Calibration report: " << esc(name) << "</title>\n<style>" << kCss
    << "</style>\n</head>\n<body>\n<main>\n";
  h << "<h1>Calibration report: " << esc(name) << "</h1>\n";
  h << fmt::format(
      "<p class=\"lede\">Calibration <code>{}</code>{} evaluated on the session <code>{}</code> ({} "
      "positions, {} readings). Reference: {}. Made by compasscal {}.</p>\n",
      esc(c.in.cal_source.empty() ? "(unnamed)" : c.in.cal_source),
      c.file.method.empty() ? "" : " (method " + esc(c.file.method) + ")",
      esc(c.in.session_source.empty() ? "(unnamed)" : c.in.session_source), c.ev.positions.size(),
      c.session.readings.size(), c.reference_html, esc(kVersion));
  if (!c.ev.used_eval_phase)
    h << "<p class=\"note\">The session has no eval phase (or it was not used): the evaluation runs on every "
         "position, "
         "including those a calibration from this session was fitted to, so its errors are optimistic.</p>\n";
  if (c.ev.skipped_other_mountings > 0)
    h << fmt::format(
        "<p class=\"note\">{} positions in mountings other than 0 (the case turned in its fixture) are left "
        "out of the evaluation: the case is judged as first fixed.</p>\n",
        c.ev.skipped_other_mountings);
  h << "<nav><ol>" << (c.in.verdict ? "<li><a href=\"#certificate\">Certificate</a></li>" : "")
    << "<li><a href=\"#summary\">Summary</a></li><li><a href=\"#figures\">Figures</a></li>"
       "<li><a href=\"#separation\">Error separation</a></li><li><a href=\"#deviation\">Deviation "
       "card</a></li>"
       "<li><a href=\"#parameters\">Parameters</a></li>"
    << (c.file.joint ? "<li><a href=\"#joint\">Joint fit</a></li>" : "")
    << "<li><a href=\"#budget\">Error budget</a></li>"
       "<li><a href=\"#provenance\">Provenance</a></li></ol></nav>\n";
  return std::move(h.s);
}

/// Which correction step removes most of the level error, as a sentence.
std::string largest_step_sentence(const AttitudeGroup& level) {
  int best = 1;
  double best_drop = -1.0;
  for (int s = 1; s < kStageCount; ++s) {
    const double drop = level.heading[s - 1].max - level.heading[s].max;
    if (drop > best_drop) best_drop = drop, best = s;
  }
  constexpr const char* kStepName[kStageCount] = {"", "removing the bias", "removing the scale mismatch",
                                                  "correcting the sensor axes"};
  return fmt::format(
      "<p>At level the largest heading error goes from {}\u00b0 uncorrected to {}\u00b0 fully "
      "corrected; the step that removes most is {} ({}\u00b0 \u2192 {}\u00b0).</p>\n",
      fixed(level.heading[0].max, kDegDecimals), fixed(level.heading[kStageCount - 1].max, kDegDecimals),
      kStepName[best], fixed(level.heading[best - 1].max, kDegDecimals),
      fixed(level.heading[best].max, kDegDecimals));
}

std::string summary_section(const Context& c) {
  const Evaluation& ev = c.ev;
  Html h;
  h << "<section id=\"summary\"><h2>Summary</h2>\n";
  h << stage_summary_table(c);
  if (c.level_group) h << largest_step_sentence(*c.level_group);
  h << fmt::format(
      "<p>Pitch error: largest {}\u00b0, RMS {}\u00b0; roll error: largest {}\u00b0, RMS {}\u00b0 "
      "({} positions).</p>\n",
      fixed(ev.pitch.max, kDegDecimals), fixed(ev.pitch.rms, kDegDecimals), fixed(ev.roll.max, kDegDecimals),
      fixed(ev.roll.rms, kDegDecimals), ev.pitch.n);
  if (ev.noise_floor && ev.calibration_error)
    h << fmt::format(
        "<p>Against the truth: the true calibration, given the same readings, errs by up to {}\u00b0 "
        "(RMS {}\u00b0, the noise floor); this calibration's heading differs from the true "
        "calibration's by up to {}\u00b0 (RMS {}\u00b0).</p>\n",
        fixed(ev.noise_floor->max, kDegDecimals), fixed(ev.noise_floor->rms, kDegDecimals),
        fixed(ev.calibration_error->max, kDegDecimals), fixed(ev.calibration_error->rms, kDegDecimals));
  if (c.in.budget)
    h << fmt::format(
        "<p>Error budget: predicted heading RMS {}\u00b0 against {}\u00b0 measured; dominant error "
        "group: {}.</p>\n",
        fixed(c.in.budget->predicted_rms_deg, kDegDecimals),
        fixed(c.in.budget->measured_rms_deg, kDegDecimals), esc(to_string(c.in.budget->dominant)));
  h << "</section>\n";
  return std::move(h.s);
}

/// The unit's verdict against its specification, when the report has one.
std::string certificate_section(const ReportVerdict* v) {
  if (!v) return {};
  Html h;
  h << "<section id=\"certificate\"><h2>Certificate</h2>\n";
  h << fmt::format("<p class=\"verdict {}\">Unit <code>{}</code>: <strong>{}</strong> ({})</p>\n",
                   v->pass ? "pass" : "fail", esc(v->unit), v->pass ? "PASS" : "FAIL", esc(v->time));
  if (!v->failures.empty()) {
    h << "<ul class=\"failures\">";
    for (const std::string& f : v->failures) h << "<li>" << esc(f) << "</li>";
    h << "</ul>\n";
  }
  h << "<div class=\"wide\"><table><caption>The unit's figures with their 1\u03c3 uncertainty and the "
       "specification's limits</caption><thead><tr><th>figure</th><th class=\"num\">value</th>"
       "<th class=\"num\">uncertainty</th><th class=\"num\">limit</th><th>verdict</th></tr></thead><tbody>";
  for (const ReportVerdict::Row& r : v->rows)
    h << "<tr>" << td("<code>" + esc(r.name) + "</code>") << num_td(general(r.value, 4))
      << num_td(general(r.uncertainty, 2)) << num_td(r.limit ? general(*r.limit, 4) : kDash)
      << td(r.limit ? (r.pass ? "pass" : "<strong>fail</strong>") : kDash) << "</tr>";
  h << "</tbody></table></div>\n</section>\n";
  return std::move(h.s);
}

std::string figures_section(const std::vector<FigureFiles>& figures) {
  Html h;
  h << "<section id=\"figures\"><h2>Figures</h2>\n";
  for (const auto& f : figures) h << f.html;
  h << "</section>\n";
  return std::move(h.s);
}

/// The evaluation by error group (paper section 3.3 (d)): every method's result is judged this way.
std::string separation_section(const Context& c) {
  Html h;
  h << "<section id=\"separation\"><h2>Error separation</h2>\n<p>Each error group of the magnetometer has "
       "its own "
       "parameters, so its effect on the heading is removed alone and judged alone (paper section 3.3 (d)). "
       "Errors are computed minus reference, in degrees; reference: "
    << c.reference_html << ".</p>\n";
  h << heading_by_attitude_table(c.ev) << pitch_roll_by_attitude_table(c.ev);
  if (c.ev.against_truth) h << against_truth_table(c.ev);
  h << "</section>\n";
  return std::move(h.s);
}

std::string deviation_section(const Evaluation& ev) {
  Html h;
  h << "<section id=\"deviation\"><h2>Deviation card</h2>\n<p>The level heading error fitted by least "
       "squares as "
       "\u03b4\u03c8 = A + B sin \u03c8 + C cos \u03c8 + D sin 2\u03c8 + E cos 2\u03c8 (\u03c8 the reference "
       "heading). "
       "<b>A</b>, the constant, is a misalignment of the case about the vertical or an error in the "
       "declination; "
       "<b>B</b> and <b>C</b>, one cycle per turn, come from hard iron and the sensor bias; <b>D</b> and "
       "<b>E</b>, "
       "two cycles per turn, from a scale mismatch between the axes, soft iron and non-orthogonality. The "
       "card's D is "
       "not the declination.</p>\n";
  if (ev.deviation)
    h << deviation_card_table(*ev.deviation);
  else
    h << "<p>No deviation card: the evaluation has fewer than 5 distinct level headings.</p>\n";
  h << "</section>\n";
  return std::move(h.s);
}

/// The joint method's section, when the file has quality.joint.
std::string joint_section(const Context& c) {
  if (!c.file.joint) return {};
  const JointView& j = *c.file.joint;
  Html h;
  h << "<section id=\"joint\"><h2>Joint fit</h2>\n<p>The calibration was estimated as one weighted "
       "least-squares problem over the static positions of the session, every parameter at once; the "
       "solver's "
       "summary as the calibration file reports it.</p>\n";
  const std::string termination = j.termination.value_or("");
  if (!termination.empty() && termination != "CONVERGENCE" && termination != "USER_SUCCESS")
    h << "<p class=\"note\">The solver ended with " << esc(termination)
      << ", not with convergence: the parameters may not be a solution.</p>\n";
  h << joint_summary_table(j);
  if (j.soft_iron.value_or(false))
    h << "<p class=\"note\">Soft iron was fitted: T is a general 3\u00d73 matrix. Soft iron fixed to the "
         "body cannot be told apart from the sensitivities and the sensor axes with magnetometer data alone, "
         "so the split of T into sensitivities (Mk), axes (Mo) and soft iron (S) shown under Parameters is "
         "not separable: only T as a whole, and the headings it gives, are determined.</p>\n";
  h << "<h3>Platform errors</h3>\n<p>Estimated: " << code_list(j.platform_freed, "none")
    << ". Held at the assumed value: " << code_list(j.platform_held, "none")
    << " (the calibration's notes say why). Mountings in the session: " << code_list(j.mountings, kDash)
    << ".</p>\n";
  h << extra_parameters_table(c);
  h << "<h3>Outliers</h3>\n" << outliers_table(j.outliers);
  h << "</section>\n";
  return std::move(h.s);
}

std::string parameters_section(const Context& c) {
  Html h;
  h << "<section id=\"parameters\"><h2>Parameters</h2>\n<p>The calibration's parameters with their standard "
       "errors "
       "(1\u03c3) as its file reports them";
  if (!c.file.has_quality)
    h << " (this file has no <code>quality</code> section, so no standard errors are shown)";
  h << "."
    << (c.truth ? " The truth's values are beside, with the error in units of the standard error." : "")
    << "</p>\n";
  h << magnetometer_table(c) << axes_table(c) << field_table(c) << accelerometer_table(c) << quality_table(c)
    << sweeps_table(c);
  if (!c.file.joint) h << extra_parameters_table(c);  // otherwise in the joint fit's section
  h << correlation_note(c);
  h << "</section>\n";
  return std::move(h.s);
}

std::string budget_section(const ErrorBudget* budget) {
  Html h;
  h << "<section id=\"budget\"><h2>Error budget</h2>\n";
  if (!budget) {
    h << "<p>No error budget in this report: it needs the calibration's standard errors (the "
         "<code>quality</code> "
         "section of a calibration file).</p>\n</section>\n";
    return std::move(h.s);
  }
  h << "<p>The heading error predicted at each attitude by propagating the calibration's standard errors "
       "and the "
       "sensors' noise (linear propagation), beside the measured error, with each error group's own RMS "
       "contribution (deg).</p>\n";
  h << budget_table(*budget) << budget_groups_table(*budget);
  h << "</section>\n";
  return std::move(h.s);
}

std::string provenance_section(const Context& c, const std::vector<FigureFiles>& figures) {
  std::vector<std::string> csv_names;
  for (const FigureFiles& f : figures) csv_names.push_back(f.csv_name);
  Html h;
  h << "<section id=\"provenance\"><h2>Provenance</h2>\n" << files_table(c, csv_names);
  for (const auto& [title, list] : {std::pair{"Assumptions of the calibration", &c.file.assumptions},
                                    std::pair{"Notes of the calibration", &c.file.notes}}) {
    if (list->empty()) continue;
    h << "<h3>" << title << "</h3><ul class=\"plain\">";
    for (const std::string& a : *list) h << "<li>" << esc(a) << "</li>";
    h << "</ul>\n";
  }
  h << "</section>\n";
  return std::move(h.s);
}

constexpr const char* kFooter =
    "<footer>Self-contained report: no scripts and no external resources. Frames, angles and units as in "
    "compasscal's docs/conventions.md; heading errors wrapped to [\u2212180\u00b0, 180\u00b0).</footer>\n"
    "</main>\n</body>\n</html>\n";

}  // namespace

}  // namespace detail

ReportFiles make_report(const ReportInput& in, const std::string& stem) {
  using namespace detail;
  COMPASSCAL_ENSURE(in.cal && in.session && in.evaluation,
                    "the report needs a calibration, a session and an "
                    "evaluation");
  const Context c(in, stem);
  const std::vector<FigureFiles> figures = make_figures(c);  // in the order of kReportFigureNames
  ReportFiles files;
  for (const FigureFiles& f : figures) files.csv.emplace_back(f.csv_name, f.csv);
  files.html = page_head(c) + certificate_section(in.verdict) + summary_section(c) +
               figures_section(figures) + separation_section(c) + deviation_section(c.ev) +
               parameters_section(c) + joint_section(c) + budget_section(in.budget) +
               provenance_section(c, figures) + kFooter;
  return files;
}

}  // namespace compasscal::report
