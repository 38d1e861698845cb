#include "compasscal/report/html_report.hpp"

#include "compasscal/calibration/error_separation.hpp"
#include "compasscal/io/csv.hpp"
#include "compasscal/report/svg_plot.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/version.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cassert>
#include <cmath>
#include <initializer_list>
#include <map>
#include <optional>

namespace compasscal::report {

namespace {

using nlohmann::json;

constexpr const char* kAxisName[] = {"x_m", "y_m", "z_m"};
constexpr const char* kAxisHtml[] = {"x<sub>m</sub>", "y<sub>m</sub>", "z<sub>m</sub>"};
constexpr const char* kBodyHtml[] = {"x<sub>b</sub>", "y<sub>b</sub>", "z<sub>b</sub>"};
constexpr const char* kStageLabel[kStageCount] = {"raw (no correction)", "bias removed",
                                                  "bias and scale removed", "all corrected (eq. 11)"};
constexpr const char* kStageKey[kStageCount] = {"raw", "bias", "bias_scale", "all"};
constexpr const char* kDash = "\u2014";  // shown for a value that is not available

std::string esc(std::string_view s) {
  return xml_escape(s);
}

/// Fixed-point text; never "-0.000"; a dash for a non-finite value.
std::string fx(double v, int decimals) {
  if (!std::isfinite(v)) return kDash;
  std::string s = fmt::format("{:.{}f}", v, decimals);
  if (s.front() == '-' && s.find_first_not_of("-0.") == std::string::npos) s.erase(0, 1);
  return s;
}
/// General text with `digits` significant digits.
std::string gx(double v, int digits = 6) {
  if (!std::isfinite(v)) return kDash;
  if (v == 0.0) return "0";
  return fmt::format("{:.{}g}", v, digits);
}
/// "value ± std", or the value alone when the std is not available.
std::string pm(double v, std::optional<double> s, int decimals, int std_decimals = -1) {
  if (!s) return fx(v, decimals);
  return fx(v, decimals) + " \u00b1 " + fx(*s, std_decimals < 0 ? decimals : std_decimals);
}
std::string pm_g(double v, std::optional<double> s) {
  if (!s) return gx(v);
  return gx(v) + " \u00b1 " + gx(*s, 2);
}
/// An angle as a short label: "30", "-30", "2.5".
std::string angle_label(double deg) {
  const double r = std::round(deg * 100.0) / 100.0;
  std::string s = fmt::format("{}", r == 0.0 ? 0.0 : r);
  return s;
}
std::string attitude_label(double pitch_deg, double roll_deg) {
  return fmt::format("pitch {}\u00b0, roll {}\u00b0", angle_label(pitch_deg), angle_label(roll_deg));
}
std::string csv_num(double v) {
  return io::format_number(v);
}
/// A text field for CSV: the project's dialect has no quoting, so commas and line breaks are replaced.
std::string csv_text(std::string s) {
  for (char& c : s)
    if (c == ',' || c == '\n' || c == '\r') c = ';';
  return s;
}

// ---- the calibration file's JSON, tolerant of missing keys
// -------------------------------------------------------

const json* get(const json* j, std::initializer_list<const char*> keys) {
  for (const char* k : keys) {
    if (!j || !j->is_object()) return nullptr;
    const auto it = j->find(k);
    if (it == j->end()) return nullptr;
    j = &*it;
  }
  return j;
}
const json* item(const json* j, std::size_t i) {
  if (!j || !j->is_array() || i >= j->size()) return nullptr;
  return &(*j)[i];
}
std::optional<double> number(const json* j) {
  if (j && j->is_number()) return j->get<double>();
  return std::nullopt;
}
std::optional<std::string> text(const json* j) {
  if (j && j->is_string()) return j->get<std::string>();
  return std::nullopt;
}
/// A [3] array of numbers, or nullopt.
std::optional<Vec3> vec3(const json* j) {
  if (!j || !j->is_array() || j->size() != 3) return std::nullopt;
  Vec3 v;
  for (int i = 0; i < 3; ++i) {
    const auto x = number(item(j, std::size_t(i)));
    if (!x) return std::nullopt;
    v[i] = *x;
  }
  return v;
}
std::optional<Mat3> mat3(const json* j) {
  if (!j || !j->is_array() || j->size() != 3) return std::nullopt;
  Mat3 m;
  for (int i = 0; i < 3; ++i) {
    const auto r = vec3(item(j, std::size_t(i)));
    if (!r) return std::nullopt;
    m.row(i) = r->transpose();
  }
  return m;
}
std::string json_scalar_text(const json& j) {
  if (j.is_string()) return j.get<std::string>();
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

// ---- HTML pieces
// -------------------------------------------------------------------------------------------------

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

struct Html {
  std::string s;
  Html& operator<<(std::string_view t) {
    s += t;
    return *this;
  }
};

/// A table cell holding a number (right-aligned).
std::string num_td(const std::string& v) {
  return "<td class=\"num\">" + v + "</td>";
}
std::string td(const std::string& v) {
  return "<td>" + v + "</td>";
}

void figure(Html& h, const std::string& id, int number, const std::vector<std::string>& svgs,
            const std::string& caption_html, const std::string& csv_name) {
  h << "<figure id=\"" << id << "\">";
  for (const auto& svg : svgs) h << svg;
  h << fmt::format("<figcaption><b>Figure {}.</b> {} Data: <a href=\"{}\">{}</a>.</figcaption></figure>\n",
                   number, caption_html, esc(csv_name), esc(csv_name));
}

// ---- the data of the figures
// -------------------------------------------------------------------------------------

/// Evaluated positions of one attitude group, sorted by reference heading.
struct AttitudeSeries {
  double pitch_deg = 0.0, roll_deg = 0.0;
  std::vector<const EvaluatedPosition*> positions;
};
std::vector<AttitudeSeries> attitude_series(const Evaluation& ev) {
  std::vector<AttitudeSeries> out;
  for (const AttitudeGroup& a : ev.attitudes) out.push_back({a.pitch_deg, a.roll_deg, {}});
  for (const EvaluatedPosition& e : ev.positions) out[e.attitude].positions.push_back(&e);
  for (auto& a : out)
    std::stable_sort(a.positions.begin(), a.positions.end(),
                     [](const EvaluatedPosition* p, const EvaluatedPosition* q) {
                       return p->heading_ref_deg < q->heading_ref_deg;
                     });
  return out;
}

double card_value(const DeviationCard& c, double psi_deg) {
  const double p = deg2rad(psi_deg);
  return c.A + c.B * std::sin(p) + c.C * std::cos(p) + c.D * std::sin(2 * p) + c.E * std::cos(2 * p);
}

Axis heading_axis(const std::string& label = "reference magnetic heading (deg)") {
  Axis a;
  a.label = label;
  a.min = 0.0;
  a.max = 360.0;
  a.step = 45.0;
  return a;
}

constexpr int kFigW = 980;

}  // namespace

ReportFiles make_report(const ReportInput& in, const std::string& stem) {
  assert(in.cal && in.session && in.evaluation);
  const Compass& cal = *in.cal;
  const Session& session = *in.session;
  const Evaluation& ev = *in.evaluation;
  const Compass* truth = in.truth;

  json cj = in.cal_json.empty() ? json::object() : json::parse(in.cal_json, nullptr, false);
  if (cj.is_discarded() || !cj.is_object()) cj = json::object();
  const json* quality = get(&cj, {"quality"});
  const std::string unit = cal.field.unit.empty() ? "field unit" : cal.field.unit;
  auto csv_name = [&](const char* figure) { return fmt::format("{}_{}.csv", stem, figure); };

  ReportFiles files;
  std::vector<std::string> figures_html;

  const std::vector<PositionGroup> groups = group_by_position(session);
  bool session_has_eval = false;
  for (const auto& g : groups) session_has_eval |= g.phase == kPhaseEval;
  const std::vector<AttitudeSeries> attitudes = attitude_series(ev);
  const AttitudeSeries* level = nullptr;
  const AttitudeGroup* level_group = nullptr;
  for (std::size_t k = 0; k < ev.attitudes.size(); ++k)
    if (ev.attitudes[k].is_level()) level = &attitudes[k], level_group = &ev.attitudes[k];

  const std::string reference_html =
      ev.against_truth
          ? fmt::format(
                "the simulated truth{}: the true attitude of the case (the truth's platform chain) and the "
                "true field (D = {}\u00b0)",
                in.truth_source.empty() ? "" : " (" + esc(in.truth_source) + ")",
                truth ? fx(truth->field.declination_deg, 3) : std::string(kDash))
          : fmt::format(
                "the platform: heading enc<sub>z</sub> \u2212 D with the calibrated D = {}\u00b0, pitch "
                "enc<sub>y</sub>, roll enc<sub>x</sub> (in general the Euler angles of the calibration's "
                "platform "
                "chain: a pitch encoder beyond 90\u00b0 is the same attitude turned by 180\u00b0 in roll and "
                "yaw)",
                fx(cal.field.declination_deg, 3));

  // ---- Figure 1: response curves (paper Fig. 3)
  // --------------------------------------------------------------------
  {
    std::vector<const PositionGroup*> cal_positions;
    for (const auto& g : groups)
      if (!session_has_eval || g.phase != kPhaseEval) cal_positions.push_back(&g);
    std::vector<Mat3> R;
    for (const auto* g : cal_positions) R.push_back(cal.platform.R_l_b(g->enc_deg));
    const Eigen::MatrixX3d H = true_field_components(cal.mag.axes, cal.field.H_l(), R);
    Plot top, bottom;
    top.id = "fig-response";
    top.title = "Output of each magnetometer axis against its true field component";
    top.x.label = fmt::format("true field component on the sensor axis, H\u1d62 ({})", unit);
    top.y.label = "averaged output (LSB)";
    bottom.id = "fig-response-residual";
    bottom.title = "Output minus the calibrated line k\u00b7H + b";
    bottom.x.label = top.x.label;
    bottom.y.label = "residual (LSB)";
    std::array<double, 3> rms{};
    std::string csv =
        "position,phase,enc_x_deg,enc_y_deg,enc_z_deg,true_x,true_y,true_z,out_x,out_y,out_z,residual_x,"
        "residual_y,"
        "residual_z\n";
    std::vector<Vec3> outs;
    for (const auto* g : cal_positions) outs.push_back(g->mean_mag());
    for (int i = 0; i < 3; ++i) {
      const double k = cal.mag.sensitivity_lsb_per_unit[i], b = cal.mag.bias_lsb[i];
      Series meas{fmt::format("{} output", kAxisName[i]), {}, SeriesStyle::kMarkers, i, false};
      Series res{kAxisName[i], {}, SeriesStyle::kMarkers, i, false};
      double lo = 0.0, hi = 0.0, ss = 0.0;
      for (std::size_t p = 0; p < cal_positions.size(); ++p) {
        const double h = H(Eigen::Index(p), i), o = outs[p][i];
        meas.points.push_back({h, o});
        res.points.push_back({h, o - (k * h + b)});
        ss += (o - (k * h + b)) * (o - (k * h + b));
        lo = p == 0 ? h : std::min(lo, h);
        hi = p == 0 ? h : std::max(hi, h);
      }
      rms[std::size_t(i)] = cal_positions.empty() ? 0.0 : std::sqrt(ss / double(cal_positions.size()));
      top.series.push_back(meas);
      if (!cal_positions.empty())
        top.series.push_back(Series{fmt::format("{} line k\u00b7H + b", kAxisName[i]),
                                    {{lo, k * lo + b}, {hi, k * hi + b}},
                                    SeriesStyle::kLine,
                                    i,
                                    false});
      bottom.series.push_back(res);
    }
    for (std::size_t p = 0; p < cal_positions.size(); ++p) {
      const PositionGroup& g = *cal_positions[p];
      csv += fmt::format("{},{},{},{},{}", g.position, csv_text(g.phase), csv_num(g.enc_deg.x()),
                         csv_num(g.enc_deg.y()), csv_num(g.enc_deg.z()));
      for (int i = 0; i < 3; ++i) (csv += ',') += csv_num(H(Eigen::Index(p), i));
      for (int i = 0; i < 3; ++i) (csv += ',') += csv_num(outs[p][i]);
      for (int i = 0; i < 3; ++i)
        (csv += ',') += csv_num(
            outs[p][i] - (cal.mag.sensitivity_lsb_per_unit[i] * H(Eigen::Index(p), i) + cal.mag.bias_lsb[i]));
      csv += "\n";
    }
    files.csv.emplace_back(csv_name("response"), csv);
    const bool soft_iron = !cal.mag.soft_iron.isIdentity(0.0);
    Html h;
    align_panels({&top, &bottom}, kFigW, 500);
    figure(h, "figure-1", 1, {top.to_svg(kFigW, 500), bottom.to_svg(kFigW, 300)},
           fmt::format(
               "Response of each magnetometer axis (cf. paper Fig. 3 and eq. 8). Upper panel, markers: the "
               "averaged output of each of the {} calibration positions of the session (the eval phase "
               "excluded) against the true field component on that axis, H<sub>i</sub> = "
               "u<sub>i</sub><sup>T</sup> R<sub>l_b</sub><sup>T</sup> H<sub>l</sub>, computed with the "
               "calibration's own sensor axes u<sub>i</sub>, field (D = {}\u00b0, I = {}\u00b0, |H| = {} {}) "
               "and platform chain; lines: the calibrated response k<sub>i</sub> H<sub>i</sub> + "
               "b<sub>i</sub>. Lower panel: the output minus that line (RMS {} {}, {} {}, {} {} LSB).{}",
               cal_positions.size(), fx(cal.field.declination_deg, 3), fx(cal.field.inclination_deg, 3),
               gx(cal.field.magnitude), esc(unit), kAxisHtml[0], fx(rms[0], 2), kAxisHtml[1], fx(rms[1], 2),
               kAxisHtml[2], fx(rms[2], 2),
               soft_iron ? " The calibration has a soft-iron matrix S \u2260 I, which the line leaves out."
                         : ""),
           csv_name("response"));
    figures_html.push_back(h.s);
  }

  // ---- Figure 2: level heading error by stage (paper Fig. 5)
  // -------------------------------------------------------
  {
    Plot p;
    p.id = "fig-heading-stages";
    p.title = "Level heading error at each stage of magnetometer correction";
    p.x = heading_axis();
    p.y.label = "heading error (deg)";
    p.empty_message = "no level positions in the evaluation";
    std::string csv =
        "position,phase,heading_ref_deg,error_raw_deg,error_bias_deg,error_bias_scale_deg,error_all_deg\n";
    for (int s = 0; s < kStageCount; ++s) {
      Series ser{kStageLabel[s], {}, SeriesStyle::kLineMarkers, s, false};
      if (level)
        for (const auto* e : level->positions)
          ser.points.push_back({e->heading_ref_deg, e->heading_error_deg[s]});
      p.series.push_back(ser);
    }
    if (level)
      for (const auto* e : level->positions) {
        csv += fmt::format("{},{},{}", e->position, csv_text(e->phase), csv_num(e->heading_ref_deg));
        for (int s = 0; s < kStageCount; ++s) (csv += ',') += csv_num(e->heading_error_deg[s]);
        csv += "\n";
      }
    files.csv.emplace_back(csv_name("heading_stages"), csv);
    std::string maxes;
    if (level_group) {
      maxes = " Largest |error|: ";
      for (int s = 0; s < kStageCount; ++s)
        maxes +=
            fmt::format("{}{} {}\u00b0", s ? ", " : "", kStageLabel[s], fx(level_group->heading[s].max, 3));
      maxes += ".";
    }
    Html h;
    figure(h, "figure-2", 2, {p.to_svg(kFigW, 480)},
           fmt::format(
               "Heading error of the compass held level (pitch and roll 0\u00b0 on the platform) against the "
               "reference heading, at each stage of magnetometer correction (cf. paper Fig. 5): the raw "
               "output, the bias b removed, bias and scale (Mk) removed, and all corrected with eq. 11 (the "
               "sensor axes Mo too); the accelerometer is always corrected. {} level positions; reference: "
               "{}.{}",
               level ? level->positions.size() : 0, reference_html, maxes),
           csv_name("heading_stages"));
    figures_html.push_back(h.s);
  }

  // ---- Figure 3: heading error at each attitude (paper Fig. 6)
  // -----------------------------------------------------
  {
    Plot p;
    p.id = "fig-heading-attitudes";
    p.line_width = 1.2;
    p.title = "Heading error after full correction, at each attitude";
    p.x = heading_axis();
    p.y.label = "heading error (deg)";
    std::string csv =
        "position,phase,nominal_pitch_deg,nominal_roll_deg,heading_ref_deg,heading_deg,heading_error_deg";
    csv += ev.against_truth ? ",true_cal_heading_error_deg,calibration_heading_error_deg\n" : "\n";
    for (std::size_t k = 0; k < attitudes.size(); ++k) {
      const AttitudeSeries& a = attitudes[k];
      Series ser{attitude_label(a.pitch_deg, a.roll_deg), {}, SeriesStyle::kLineMarkers, int(k), false};
      for (const auto* e : a.positions) {
        const int all = int(MagStage::kAll);
        ser.points.push_back({e->heading_ref_deg, e->heading_error_deg[all]});
        csv += fmt::format("{},{},{},{},{},{},{}", e->position, csv_text(e->phase),
                           csv_num(e->nominal_pitch_deg), csv_num(e->nominal_roll_deg),
                           csv_num(e->heading_ref_deg), csv_num(e->heading_deg[all]),
                           csv_num(e->heading_error_deg[all]));
        if (ev.against_truth)
          csv += fmt::format(",{},{}", csv_num(e->true_cal_heading_error_deg),
                             csv_num(e->calibration_heading_error_deg));
        csv += "\n";
      }
      p.series.push_back(ser);
    }
    files.csv.emplace_back(csv_name("heading_attitudes"), csv);
    const ErrorStats& all = ev.heading[int(MagStage::kAll)];
    Html h;
    figure(h, "figure-3", 3, {p.to_svg(kFigW, 500)},
           fmt::format(
               "Heading error after full correction (eq. 11) against the reference heading, one series per "
               "attitude (cf. paper Fig. 6); pitch and roll are the platform's settings (enc<sub>y</sub>, "
               "enc<sub>x</sub>). {} positions in {} attitudes; largest |error| {}\u00b0, RMS {}\u00b0. "
               "Reference: {}.",
               ev.positions.size(), attitudes.size(), fx(all.max, 3), fx(all.rms, 3), reference_html),
           csv_name("heading_attitudes"));
    figures_html.push_back(h.s);
  }

  // ---- Figure 4: pitch and roll errors (paper Fig. 4)
  // --------------------------------------------------------------
  {
    Plot pp, pr;
    pp.id = "fig-pitch";
    pp.title = "Pitch error";
    pr.id = "fig-roll";
    pr.title = "Roll error";
    pp.x = pr.x = heading_axis();
    pp.line_width = pr.line_width = 1.2;
    pp.y.label = "pitch error (deg)";
    pr.y.label = "roll error (deg)";
    std::string csv =
        "position,phase,nominal_pitch_deg,nominal_roll_deg,heading_ref_deg,pitch_ref_deg,pitch_deg,pitch_"
        "error_deg,"
        "roll_ref_deg,roll_deg,roll_error_deg\n";
    for (std::size_t k = 0; k < attitudes.size(); ++k) {
      const AttitudeSeries& a = attitudes[k];
      Series sp{attitude_label(a.pitch_deg, a.roll_deg), {}, SeriesStyle::kLineMarkers, int(k), false};
      Series sr = sp;
      for (const auto* e : a.positions) {
        sp.points.push_back({e->heading_ref_deg, e->pitch_error_deg});
        sr.points.push_back({e->heading_ref_deg, e->roll_error_deg});
        csv += fmt::format("{},{},{},{},{},{},{},{},{},{},{}\n", e->position, csv_text(e->phase),
                           csv_num(e->nominal_pitch_deg), csv_num(e->nominal_roll_deg),
                           csv_num(e->heading_ref_deg), csv_num(e->pitch_ref_deg), csv_num(e->pitch_deg),
                           csv_num(e->pitch_error_deg), csv_num(e->roll_ref_deg), csv_num(e->roll_deg),
                           csv_num(e->roll_error_deg));
      }
      pp.series.push_back(sp);
      pr.series.push_back(sr);
    }
    files.csv.emplace_back(csv_name("pitch_roll"), csv);
    // One y range for both panels, so that pitch and roll errors compare at a glance.
    double lo = 0.0, hi = 0.0;
    for (const Plot* p : {&pp, &pr})
      for (const Series& ser : p->series)
        for (const Point& q : ser.points)
          if (std::isfinite(q.y)) lo = std::min(lo, q.y), hi = std::max(hi, q.y);
    const Ticks common = nice_ticks(lo, hi, 6);
    for (Plot* p : {&pp, &pr}) p->y.min = common.lo, p->y.max = common.hi;
    align_panels({&pp, &pr}, kFigW, 420);
    Html h;
    figure(
        h, "figure-4", 4, {pp.to_svg(kFigW, 420), pr.to_svg(kFigW, 420)},
        fmt::format(
            "Pitch (upper) and roll (lower) errors of the calibrated accelerometer, computed minus "
            "reference, against the reference heading at each attitude (cf. paper Fig. 4, where one angle "
            "is swept with the other fixed; here each attitude of the evaluation is turned through the "
            "headings). Largest |error|: pitch {}\u00b0 (RMS {}\u00b0), roll {}\u00b0 (RMS {}\u00b0). "
            "Reference: {}.",
            fx(ev.pitch.max, 3), fx(ev.pitch.rms, 3), fx(ev.roll.max, 3), fx(ev.roll.rms, 3), reference_html),
        csv_name("pitch_roll"));
    figures_html.push_back(h.s);
  }

  // ---- Figure 5: deviation card
  // ------------------------------------------------------------------------------------
  {
    Plot p;
    p.id = "fig-deviation";
    p.title = "Deviation card of the fully corrected compass (level)";
    p.x = heading_axis("magnetic heading \u03c8 (deg)");
    p.y.label = "deviation (deg)";
    p.empty_message = "no deviation card: fewer than 5 distinct level headings";
    std::string csv =
        "heading_deg,card_all_deg,constant_all_deg,one_cycle_all_deg,two_cycle_all_deg,card_raw_deg,"
        "card_bias_deg,card_bias_scale_deg\n";
    std::string caption_numbers;
    if (ev.deviation) {
      const auto& cards = *ev.deviation;
      const DeviationCard& c = cards[int(MagStage::kAll)];
      Series meas{"measured (all corrected)", {}, SeriesStyle::kMarkers, 0, false};
      if (level)
        for (const auto* e : level->positions)
          meas.points.push_back({e->heading_ref_deg, e->heading_error_deg[int(MagStage::kAll)]});
      Series fit{"card A + B sin\u03c8 + C cos\u03c8 + D sin2\u03c8 + E cos2\u03c8",
                 {},
                 SeriesStyle::kLine,
                 1,
                 false};
      Series constant{"constant A", {}, SeriesStyle::kLine, 2, true};
      Series one{"one-cycle B sin\u03c8 + C cos\u03c8", {}, SeriesStyle::kLine, 3, true};
      Series two{"two-cycle D sin2\u03c8 + E cos2\u03c8", {}, SeriesStyle::kLine, 4, true};
      for (int d = 0; d <= 360; d += 5) {
        const double psi = d, r = deg2rad(psi);
        const double v1 = c.B * std::sin(r) + c.C * std::cos(r),
                     v2 = c.D * std::sin(2 * r) + c.E * std::cos(2 * r);
        fit.points.push_back({psi, card_value(c, psi)});
        constant.points.push_back({psi, c.A});
        one.points.push_back({psi, v1});
        two.points.push_back({psi, v2});
        csv += fmt::format("{},{},{},{},{},{},{},{}\n", d, csv_num(card_value(c, psi)), csv_num(c.A),
                           csv_num(v1), csv_num(v2), csv_num(card_value(cards[0], psi)),
                           csv_num(card_value(cards[1], psi)), csv_num(card_value(cards[2], psi)));
      }
      p.series = {meas, fit, constant, one, two};
      caption_numbers =
          fmt::format(" Fitted to {} level headings; residual RMS {}\u00b0.", c.n, fx(c.residual_rms_deg, 3));
    }
    files.csv.emplace_back(csv_name("deviation"), csv);
    Html h;
    figure(h, "figure-5", 5, {p.to_svg(kFigW, 460)},
           "Deviation card of the fully corrected compass: its level heading error (markers) and the "
           "least-squares "
           "card \u03b4\u03c8 = A + B sin \u03c8 + C cos \u03c8 + D sin 2\u03c8 + E cos 2\u03c8 (solid "
           "line), with "
           "its constant, one-cycle and two-cycle parts (dashed). The card's D is a harmonic coefficient, "
           "not the "
           "declination. The CSV has the card of every stage every 5\u00b0." +
               caption_numbers,
           csv_name("deviation"));
    figures_html.push_back(h.s);
  }

  // ---- the page
  // ----------------------------------------------------------------------------------------------------
  Html h;
  const std::string name = cal.name.empty() ? std::string("compass") : cal.name;
  const std::string method = text(get(&cj, {"method"})).value_or("");
  h << "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
    << "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n"
    << "<meta name=\"generator\" content=\"compasscal " << esc(kVersion) << "\">\n"
    << "<title>Calibration report: " << esc(name) << "</title>\n<style>" << kCss
    << "</style>\n</head>\n<body>\n<main>\n";
  h << "<h1>Calibration report: " << esc(name) << "</h1>\n";
  h << fmt::format(
      "<p class=\"lede\">Calibration <code>{}</code>{} evaluated on the session <code>{}</code> ({} "
      "positions, {} readings). Reference: {}. Made by compasscal {}.</p>\n",
      esc(in.cal_source.empty() ? "(unnamed)" : in.cal_source),
      method.empty() ? "" : " (method " + esc(method) + ")",
      esc(in.session_source.empty() ? "(unnamed)" : in.session_source), ev.positions.size(),
      session.readings.size(), reference_html, esc(kVersion));
  if (!ev.used_eval_phase)
    h << "<p class=\"note\">The session has no eval phase (or it was not used): the evaluation runs on every "
         "position, "
         "including those a calibration from this session was fitted to, so its errors are optimistic.</p>\n";
  h << "<nav><ol><li><a href=\"#summary\">Summary</a></li><li><a href=\"#figures\">Figures</a></li>"
       "<li><a href=\"#separation\">Error separation</a></li><li><a href=\"#deviation\">Deviation "
       "card</a></li>"
       "<li><a href=\"#parameters\">Parameters</a></li><li><a href=\"#budget\">Error budget</a></li>"
       "<li><a href=\"#provenance\">Provenance</a></li></ol></nav>\n";

  // Summary.
  h << "<section id=\"summary\"><h2>Summary</h2>\n";
  {
    h << "<div class=\"wide\"><table><caption>Heading error by stage of magnetometer correction "
         "(deg)</caption><thead><tr><th>stage</th>"
         "<th class=\"num\">level max</th><th class=\"num\">level RMS</th><th class=\"num\">all attitudes "
         "max</th>"
         "<th class=\"num\">all attitudes RMS</th></tr></thead><tbody>";
    for (int s = 0; s < kStageCount; ++s)
      h << "<tr>" << td(kStageLabel[s]) << num_td(level_group ? fx(level_group->heading[s].max, 3) : kDash)
        << num_td(level_group ? fx(level_group->heading[s].rms, 3) : kDash)
        << num_td(fx(ev.heading[s].max, 3)) << num_td(fx(ev.heading[s].rms, 3)) << "</tr>";
    h << "</tbody></table></div>\n";
    if (level_group) {
      // Which correction step removes most of the level error.
      int best = 1;
      double best_drop = -1.0;
      for (int s = 1; s < kStageCount; ++s) {
        const double drop = level_group->heading[s - 1].max - level_group->heading[s].max;
        if (drop > best_drop) best_drop = drop, best = s;
      }
      const char* step_name[] = {"", "removing the bias", "removing the scale mismatch",
                                 "correcting the sensor axes"};
      h << fmt::format(
          "<p>At level the largest heading error goes from {}\u00b0 uncorrected to {}\u00b0 fully "
          "corrected; the step that removes most is {} ({}\u00b0 \u2192 {}\u00b0).</p>\n",
          fx(level_group->heading[0].max, 3), fx(level_group->heading[3].max, 3), step_name[best],
          fx(level_group->heading[best - 1].max, 3), fx(level_group->heading[best].max, 3));
    }
    h << fmt::format(
        "<p>Pitch error: largest {}\u00b0, RMS {}\u00b0; roll error: largest {}\u00b0, RMS {}\u00b0 "
        "({} positions).</p>\n",
        fx(ev.pitch.max, 3), fx(ev.pitch.rms, 3), fx(ev.roll.max, 3), fx(ev.roll.rms, 3), ev.pitch.n);
    if (ev.noise_floor && ev.calibration_error)
      h << fmt::format(
          "<p>Against the truth: the true calibration, given the same readings, errs by up to {}\u00b0 "
          "(RMS {}\u00b0, the noise floor); this calibration's heading differs from the true "
          "calibration's by up to {}\u00b0 (RMS {}\u00b0).</p>\n",
          fx(ev.noise_floor->max, 3), fx(ev.noise_floor->rms, 3), fx(ev.calibration_error->max, 3),
          fx(ev.calibration_error->rms, 3));
    if (in.budget)
      h << fmt::format(
          "<p>Error budget: predicted heading RMS {}\u00b0 against {}\u00b0 measured; dominant error "
          "group: {}.</p>\n",
          fx(in.budget->predicted_rms_deg, 3), fx(in.budget->measured_rms_deg, 3),
          esc(to_string(in.budget->dominant)));
  }
  h << "</section>\n";

  h << "<section id=\"figures\"><h2>Figures</h2>\n";
  for (const auto& f : figures_html) h << f;
  h << "</section>\n";

  // Separation tables.
  h << "<section id=\"separation\"><h2>Error separation</h2>\n<p>Each error group of the magnetometer has "
       "its own "
       "parameters, so its effect on the heading is removed alone and judged alone (paper section 3.3 (d)). "
       "Errors are computed minus reference, in degrees; reference: "
    << reference_html << ".</p>\n";
  {
    h << "<div class=\"wide\"><table><caption>Heading error by attitude and stage (deg)</caption><thead><tr>"
         "<th rowspan=\"2\">attitude</th><th rowspan=\"2\" class=\"num\">n</th>";
    for (int s = 0; s < kStageCount; ++s) h << "<th colspan=\"2\">" << kStageLabel[s] << "</th>";
    h << "</tr><tr>";
    for (int s = 0; s < kStageCount; ++s) h << "<th class=\"num\">max</th><th class=\"num\">RMS</th>";
    h << "</tr></thead><tbody>";
    for (const AttitudeGroup& a : ev.attitudes) {
      h << "<tr>" << td(esc(attitude_label(a.pitch_deg, a.roll_deg))) << num_td(fmt::format("{}", a.n));
      for (int s = 0; s < kStageCount; ++s)
        h << num_td(fx(a.heading[s].max, 3)) << num_td(fx(a.heading[s].rms, 3));
      h << "</tr>";
    }
    h << "<tr class=\"total\">" << td("all attitudes") << num_td(fmt::format("{}", ev.heading[0].n));
    for (int s = 0; s < kStageCount; ++s)
      h << num_td(fx(ev.heading[s].max, 3)) << num_td(fx(ev.heading[s].rms, 3));
    h << "</tr></tbody></table></div>\n";

    h << "<div class=\"wide\"><table><caption>Pitch and roll errors by attitude "
         "(deg)</caption><thead><tr><th>attitude</th>"
         "<th class=\"num\">n</th><th class=\"num\">pitch max</th><th class=\"num\">pitch RMS</th>"
         "<th class=\"num\">roll max</th><th class=\"num\">roll RMS</th></tr></thead><tbody>";
    for (const AttitudeGroup& a : ev.attitudes)
      h << "<tr>" << td(esc(attitude_label(a.pitch_deg, a.roll_deg))) << num_td(fmt::format("{}", a.n))
        << num_td(fx(a.pitch.max, 3)) << num_td(fx(a.pitch.rms, 3)) << num_td(fx(a.roll.max, 3))
        << num_td(fx(a.roll.rms, 3)) << "</tr>";
    h << "<tr class=\"total\">" << td("all attitudes") << num_td(fmt::format("{}", ev.pitch.n))
      << num_td(fx(ev.pitch.max, 3)) << num_td(fx(ev.pitch.rms, 3)) << num_td(fx(ev.roll.max, 3))
      << num_td(fx(ev.roll.rms, 3)) << "</tr></tbody></table></div>\n";

    if (ev.against_truth) {
      h << "<div class=\"wide\"><table><caption>Against the simulated truth "
           "(deg)</caption><thead><tr><th>quantity</th>"
           "<th class=\"num\">max</th><th class=\"num\">RMS</th><th class=\"num\">n</th></tr></thead><tbody>";
      auto row = [&](const char* what, const std::optional<ErrorStats>& st) {
        if (st)
          h << "<tr>" << td(what) << num_td(fx(st->max, 4)) << num_td(fx(st->rms, 4))
            << num_td(fmt::format("{}", st->n)) << "</tr>";
      };
      row("noise floor: heading error of the true calibration on the same readings", ev.noise_floor);
      row("calibration error: heading of this calibration minus the true calibration's",
          ev.calibration_error);
      row("calibration error: pitch", ev.calibration_pitch_error);
      row("calibration error: roll", ev.calibration_roll_error);
      h << "</tbody></table></div>\n";
    }
  }
  h << "</section>\n";

  // Deviation card.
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
  if (ev.deviation) {
    h << "<div class=\"wide\"><table><caption>Deviation card per stage "
         "(deg)</caption><thead><tr><th>stage</th><th class=\"num\">A</th>"
         "<th class=\"num\">B</th><th class=\"num\">C</th><th class=\"num\">D</th><th class=\"num\">E</th>"
         "<th class=\"num\">one-cycle \u221a(B\u00b2+C\u00b2)</th><th class=\"num\">two-cycle "
         "\u221a(D\u00b2+E\u00b2)</th>"
         "<th class=\"num\">residual RMS</th><th class=\"num\">n</th></tr></thead><tbody>";
    for (int s = 0; s < kStageCount; ++s) {
      const DeviationCard& c = (*ev.deviation)[std::size_t(s)];
      h << "<tr>" << td(kStageLabel[s]) << num_td(fx(c.A, 3)) << num_td(fx(c.B, 3)) << num_td(fx(c.C, 3))
        << num_td(fx(c.D, 3)) << num_td(fx(c.E, 3)) << num_td(fx(std::hypot(c.B, c.C), 3))
        << num_td(fx(std::hypot(c.D, c.E), 3)) << num_td(fx(c.residual_rms_deg, 3))
        << num_td(fmt::format("{}", c.n)) << "</tr>";
    }
    h << "</tbody></table></div>\n";
  } else {
    h << "<p>No deviation card: the evaluation has fewer than 5 distinct level headings.</p>\n";
  }
  h << "</section>\n";

  // Parameters.
  h << "<section id=\"parameters\"><h2>Parameters</h2>\n<p>The calibration's parameters with their standard "
       "errors "
       "(1\u03c3) as its file reports them";
  if (!quality) h << " (this file has no <code>quality</code> section, so no standard errors are shown)";
  h << "." << (truth ? " The truth's values are beside, with the error in units of the standard error." : "")
    << "</p>\n";
  {
    const json* axes_q = get(quality, {"magnetometer", "axes"});
    auto axis_q = [&](int i, const char* key) { return number(get(item(axes_q, std::size_t(i)), {key})); };
    const double t_scale = truth ? truth->field.magnitude / cal.field.magnitude : 1.0;
    h << fmt::format(
        "<div class=\"wide\"><table><caption>Magnetometer response (paper eq. 8, Table "
        "3)</caption><thead><tr><th>axis</th>"
        "<th class=\"num\">sensitivity k (LSB/{0})</th><th class=\"num\">bias b (LSB)</th>"
        "<th class=\"num\">residual (LSB)</th><th class=\"num\">n</th>",
        esc(unit));
    if (truth)
      h << fmt::format(
          "<th class=\"num\">true k</th><th class=\"num\">\u0394k/\u03c3</th><th class=\"num\">true b</th>"
          "<th class=\"num\">\u0394b/\u03c3</th>",
          "");
    h << "</tr></thead><tbody>";
    for (int i = 0; i < 3; ++i) {
      const double k = cal.mag.sensitivity_lsb_per_unit[i], b = cal.mag.bias_lsb[i];
      const auto ks = axis_q(i, "sensitivity_std"), bs = axis_q(i, "bias_std");
      const auto res = axis_q(i, "residual_std_lsb"), n = axis_q(i, "positions");
      h << "<tr>" << td(kAxisHtml[i]) << num_td(pm(k, ks, 3)) << num_td(pm(b, bs, 3))
        << num_td(res ? fx(*res, 3) : kDash) << num_td(n ? fmt::format("{}", std::llround(*n)) : kDash);
      if (truth) {
        const double kt = truth->mag.sensitivity_lsb_per_unit[i] * t_scale, bt = truth->mag.bias_lsb[i];
        h << num_td(fx(kt, 3)) << num_td(ks && *ks > 0 ? fx((k - kt) / *ks, 2) : kDash) << num_td(fx(bt, 3))
          << num_td(bs && *bs > 0 ? fx((b - bt) / *bs, 2) : kDash);
      }
      h << "</tr>";
    }
    h << "</tbody></table></div>\n";
    if (truth && t_scale != 1.0)
      h << fmt::format(
          "<p>The true k is the truth's sensitivity times its field magnitude ({} {}), since the "
          "calibration's unit is the field's own magnitude.</p>\n",
          gx(truth->field.magnitude), esc(truth->field.unit));

    // Table 1 form.
    std::optional<Mat3> ang = mat3(get(&cj, {"axis_angles_deg"}));
    const bool ang_from_file = ang.has_value();
    if (!ang) ang = angles_deg_from_axes(cal.mag.axes);
    h << "<div class=\"wide\"><table><caption>Sensor axes: angles to the body axes (deg, paper Table "
         "1)</caption><thead><tr><th>axis</th>";
    for (int j = 0; j < 3; ++j) h << "<th class=\"num\">\u2220 " << kBodyHtml[j] << "</th>";
    h << "<th class=\"num\">axis std (deg)</th>";
    if (truth)
      for (int j = 0; j < 3; ++j) h << "<th class=\"num\">true \u2220 " << kBodyHtml[j] << "</th>";
    if (truth) h << "<th class=\"num\">angle to true axis (deg)</th>";
    h << "</tr></thead><tbody>";
    const Mat3 t_ang = truth ? angles_deg_from_axes(truth->mag.axes) : Mat3::Zero();
    for (int i = 0; i < 3; ++i) {
      h << "<tr>" << td(kAxisHtml[i]);
      for (int j = 0; j < 3; ++j) h << num_td(fx((*ang)(i, j), 4));
      const auto sd = axis_q(i, "axis_std_deg");
      h << num_td(sd ? fx(*sd, 4) : kDash);
      if (truth) {
        for (int j = 0; j < 3; ++j) h << num_td(fx(t_ang(i, j), 4));
        const Vec3 u = cal.mag.axes.row(i).transpose().normalized(),
                   ut = truth->mag.axes.row(i).transpose().normalized();
        h << num_td(fx(rad2deg(std::atan2(u.cross(ut).norm(), u.dot(ut))), 4));
      }
      h << "</tr>";
    }
    h << "</tbody></table></div>\n";
    if (!ang_from_file) h << "<p>(Angles computed from the file's <code>magnetometer.axes</code>.)</p>\n";
    if (!cal.mag.soft_iron.isIdentity(0.0)) {
      h << "<div class=\"wide\"><table><caption>Soft-iron matrix S</caption><tbody>";
      for (int i = 0; i < 3; ++i) {
        h << "<tr>";
        for (int j = 0; j < 3; ++j) h << num_td(gx(cal.mag.soft_iron(i, j)));
        h << "</tr>";
      }
      h << "</tbody></table></div>\n";
    }

    // Field.
    const auto d_std = number(get(quality, {"field", "declination_std_deg"}));
    const auto i_std = number(get(quality, {"field", "inclination_std_deg"}));
    h << "<div class=\"wide\"><table><caption>Field (relative to the "
         "platform)</caption><thead><tr><th>quantity</th>"
         "<th class=\"num\">value</th>"
      << (truth ? "<th class=\"num\">truth</th><th class=\"num\">error/\u03c3</th>" : "")
      << "</tr></thead><tbody>";
    auto field_row = [&](const char* what, double v, std::optional<double> sd, std::optional<double> t) {
      h << "<tr>" << td(what) << num_td(pm(v, sd, 4));
      if (truth)
        h << num_td(t ? fx(*t, 4) : kDash) << num_td(t && sd && *sd > 0 ? fx((v - *t) / *sd, 2) : kDash);
      h << "</tr>";
    };
    field_row("declination D (deg)", cal.field.declination_deg, d_std,
              truth ? std::optional<double>(truth->field.declination_deg) : std::nullopt);
    field_row("inclination I (deg)", cal.field.inclination_deg, i_std,
              truth ? std::optional<double>(truth->field.inclination_deg) : std::nullopt);
    h << "<tr>" << td("magnitude (" + esc(unit) + ")") << num_td(gx(cal.field.magnitude));
    if (truth) h << num_td(gx(truth->field.magnitude) + " " + esc(truth->field.unit)) << num_td(kDash);
    h << "</tr></tbody></table></div>\n";

    // Accelerometer.
    const json* acc_q = get(quality, {"accelerometer"});
    const auto a_std = mat3(get(acc_q, {"matrix_std"}));
    const auto a0_std = vec3(get(acc_q, {"offset_std_g"}));
    h << "<div class=\"wide\"><table><caption>Accelerometer f<sub>b</sub> = A\u00b7raw + A<sub>0</sub> "
         "(paper eq. 12, "
         "Table 4)</caption><thead><tr><th>row</th><th class=\"num\">A, column x (g/LSB)</th>"
         "<th class=\"num\">A, column y (g/LSB)</th><th class=\"num\">A, column z (g/LSB)</th>"
         "<th class=\"num\">A<sub>0</sub> (g)</th></tr></thead><tbody>";
    for (int i = 0; i < 3; ++i) {
      h << "<tr>" << td(kBodyHtml[i]);
      for (int j = 0; j < 3; ++j)
        h << num_td(pm_g(cal.acc.matrix(i, j), a_std ? std::optional<double>((*a_std)(i, j)) : std::nullopt));
      h << num_td(pm_g(cal.acc.offset_g[i], a0_std ? std::optional<double>((*a0_std)[i]) : std::nullopt))
        << "</tr>";
      if (truth) {
        h << "<tr class=\"truth\">" << td(std::string(kBodyHtml[i]) + ", truth");
        for (int j = 0; j < 3; ++j) h << num_td(gx(truth->acc.matrix(i, j)));
        h << num_td(gx(truth->acc.offset_g[i])) << "</tr>";
      }
    }
    h << "</tbody></table></div>\n";
    if (acc_q) {
      const auto r = number(get(acc_q, {"residual_rms_g"}));
      const auto np = number(get(acc_q, {"positions_used"})),
                 na = number(get(acc_q, {"accel_phase_positions"}));
      h << fmt::format(
          "<p>Accelerometer fit: {} static positions ({} of the accel phase), residual RMS {} g.</p>\n",
          np ? fmt::format("{}", std::llround(*np)) : kDash,
          na ? fmt::format("{}", std::llround(*na)) : kDash, r ? gx(*r, 3) : kDash);
    }

    // Noise and fit quality.
    if (quality) {
      h << "<div class=\"wide\"><table><caption>Data and fit quality</caption><tbody>";
      auto qrow = [&](const std::string& what, const std::string& v) {
        h << "<tr><th>" << what << "</th>" << num_td(v) << "</tr>";
      };
      auto qnum = [&](std::initializer_list<const char*> path, int decimals) {
        const auto v = number(get(quality, path));
        return v ? fx(*v, decimals) : std::string(kDash);
      };
      qrow("positions used for fitting", qnum({"positions_used"}, 0));
      qrow("readings used", qnum({"readings_used"}, 0));
      qrow("readings averaged per position",
           qnum({"repeats_averaged", "min"}, 0) + "\u2013" + qnum({"repeats_averaged", "max"}, 0));
      qrow("magnetometer noise per reading (LSB)", qnum({"mag_noise_lsb"}, 3));
      qrow("accelerometer noise per reading (LSB)", qnum({"acc_noise_lsb"}, 3));
      qrow("worst repeat spread / noise (position)",
           qnum({"repeat_disagreement", "worst_ratio_to_noise"}, 2) + " (" +
               qnum({"repeat_disagreement", "worst_position"}, 0) + ")");
      qrow("harmonic fit \u03c7\u00b2 per degree of freedom",
           qnum({"magnetometer", "harmonic_chi2_per_dof"}, 3));
      h << "</tbody></table></div>\n";
    }

    // Sweeps (step a).
    const json* sweeps = get(quality, {"sweeps"});
    if (sweeps && sweeps->is_array() && !sweeps->empty()) {
      h << "<div class=\"wide\"><table><caption>Sweeps (step (a)): for each sensor axis, the turning angle "
           "of its "
           "maximum output (deg) / the amplitude of its output (LSB)</caption><thead><tr><th>turning "
           "axis</th>"
           "<th>fixed encoders (deg)</th><th class=\"num\">positions</th>";
      for (int i = 0; i < 3; ++i) h << "<th class=\"num\">" << kAxisHtml[i] << "</th>";
      h << "</tr></thead><tbody>";
      for (const json& s : *sweeps) {
        std::string fixed;
        if (const json* f = get(&s, {"fixed"}); f && f->is_object())
          for (const auto& [k, v] : f->items())
            fixed += fmt::format("{}{} {}", fixed.empty() ? "" : ", ", esc(k),
                                 v.is_number() ? gx(v.get<double>()) : esc(json_scalar_text(v)));
        const auto np = number(get(&s, {"positions"}));
        h << "<tr>" << td(esc(text(get(&s, {"turning_axis"})).value_or(kDash)))
          << td(fixed.empty() ? kDash : fixed) << num_td(np ? fmt::format("{}", std::llround(*np)) : kDash);
        for (int i = 0; i < 3; ++i) {
          const json* a = item(get(&s, {"axes"}), std::size_t(i));
          const auto ang_max = number(get(a, {"max_output_angle_deg"})),
                     amp = number(get(a, {"amplitude_lsb"}));
          h << num_td((ang_max ? fx(*ang_max, 3) : kDash) + " / " + (amp ? fx(*amp, 1) : kDash));
        }
        h << "</tr>";
      }
      h << "</tbody></table></div>\n";
    }
  }
  h << "</section>\n";

  // Error budget.
  h << "<section id=\"budget\"><h2>Error budget</h2>\n";
  if (in.budget) {
    const ErrorBudget& b = *in.budget;
    h << "<p>The heading error predicted at each attitude by propagating the calibration's standard errors "
         "and the "
         "sensors' noise (linear propagation), beside the measured error, with each error group's own RMS "
         "contribution (deg).</p>\n";
    h << "<div class=\"wide\"><table><caption>Predicted and measured heading error (deg)</caption><thead><tr>"
         "<th>attitude</th><th class=\"num\">n</th><th class=\"num\">predicted RMS</th>"
         "<th class=\"num\">measured RMS</th><th class=\"num\">predicted max</th><th class=\"num\">measured "
         "max</th>"
         "<th>dominant group</th></tr></thead><tbody>";
    for (const BudgetRow& r : b.rows)
      h << "<tr>" << td(esc(attitude_label(r.pitch_deg, r.roll_deg))) << num_td(fmt::format("{}", r.n))
        << num_td(fx(r.predicted_rms_deg, 3)) << num_td(fx(r.measured_rms_deg, 3))
        << num_td(fx(r.predicted_max_deg, 3)) << num_td(fx(r.measured_max_deg, 3))
        << td(esc(to_string(r.dominant))) << "</tr>";
    h << "<tr class=\"total\">" << td("all positions") << num_td(kDash) << num_td(fx(b.predicted_rms_deg, 3))
      << num_td(fx(b.measured_rms_deg, 3)) << num_td(kDash) << num_td(kDash) << td(esc(to_string(b.dominant)))
      << "</tr></tbody></table></div>\n";
    h << "<div class=\"wide\"><table><caption>Predicted RMS contribution of each error group "
         "(deg)</caption><thead><tr>"
         "<th>attitude</th>";
    for (int g = 0; g < kBudgetGroupCount; ++g)
      h << "<th class=\"num\">" << esc(to_string(BudgetGroup(g))) << "</th>";
    h << "</tr></thead><tbody>";
    for (const BudgetRow& r : b.rows) {
      h << "<tr>" << td(esc(attitude_label(r.pitch_deg, r.roll_deg)));
      for (int g = 0; g < kBudgetGroupCount; ++g) h << num_td(fx(r.group_rms_deg[std::size_t(g)], 4));
      h << "</tr>";
    }
    h << "</tbody></table></div>\n";
  } else {
    h << "<p>No error budget in this report: it needs the calibration's standard errors (the "
         "<code>quality</code> "
         "section of a calibration file).</p>\n";
  }
  h << "</section>\n";

  // Provenance.
  h << "<section id=\"provenance\"><h2>Provenance</h2>\n<div class=\"wide\"><table "
       "class=\"kv\"><caption>Files and programs</caption><tbody>";
  auto prow = [&](const std::string& k, const std::string& v_html) {
    h << "<tr><th>" << k << "</th>" << td(v_html) << "</tr>";
  };
  prow("report made by", "compasscal " + esc(kVersion));
  prow("calibration file", "<code>" + esc(in.cal_source.empty() ? "(unnamed)" : in.cal_source) + "</code>");
  if (!cal.name.empty()) prow("calibration name", esc(cal.name));
  prow("calibration method", method.empty() ? std::string(kDash) : esc(method));
  if (const json* src = get(&cj, {"source"}); src && src->is_object())
    for (const auto& [k, v] : src->items()) prow("calibration source: " + esc(k), esc(json_scalar_text(v)));
  prow("session file",
       "<code>" + esc(in.session_source.empty() ? "(unnamed)" : in.session_source) + "</code>");
  {
    std::map<std::string, int> phase_count;
    std::vector<std::string> order;
    for (const auto& g : groups) {
      if (!phase_count.count(g.phase)) order.push_back(g.phase);
      ++phase_count[g.phase];
    }
    std::string phases;
    for (const auto& p : order)
      phases += (phases.empty() ? "" : ", ") + esc(p.empty() ? "(no phase)" : p) +
                fmt::format(" {}", phase_count[p]);
    prow("session contents", fmt::format("{} readings at {} positions; positions per phase: {}",
                                         session.readings.size(), groups.size(), phases));
  }
  for (const auto& [k, v] : session.metadata) prow("session metadata: " + esc(k), esc(v));
  prow("truth",
       in.truth_source.empty() ? (truth ? "given" : "none") : "<code>" + esc(in.truth_source) + "</code>");
  prow("evaluation", fmt::format("{} positions, {}; reference: {}", ev.positions.size(),
                                 ev.used_eval_phase ? "the session's eval phase (never used for fitting)"
                                                    : "every position of the session",
                                 reference_html));
  prow("figure data", [&] {
    std::string s;
    for (const auto& [n, c] : files.csv)
      s += (s.empty() ? "" : ", ") + fmt::format("<a href=\"{0}\">{0}</a>", esc(n));
    return s;
  }());
  h << "</tbody></table></div>\n";
  for (const char* key : {"assumptions", "notes"}) {
    const json* list = get(&cj, {key});
    if (!list || !list->is_array() || list->empty()) continue;
    h << "<h3>"
      << (std::string(key) == "assumptions" ? "Assumptions of the calibration" : "Notes of the calibration")
      << "</h3><ul class=\"plain\">";
    for (const json& a : *list) h << "<li>" << esc(json_scalar_text(a)) << "</li>";
    h << "</ul>\n";
  }
  h << "</section>\n";
  h << "<footer>Self-contained report: no scripts and no external resources. Frames, angles and units as in "
       "compasscal's docs/conventions.md; heading errors wrapped to [\u2212180\u00b0, 180\u00b0).</footer>\n";
  h << "</main>\n</body>\n</html>\n";
  files.html = std::move(h.s);
  return files;
}

}  // namespace compasscal::report
