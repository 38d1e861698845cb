#include "compasscal/report/html_report.hpp"

#include "compasscal/calibration/calibration.hpp"
#include "compasscal/core/forward_model.hpp"
#include "compasscal/core/phases.hpp"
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
#include <limits>
#include <map>
#include <optional>
#include <string_view>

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
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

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

// ---- named sizes and precisions
// ---------------------------------------------------------------------------------

constexpr int kFigW = 980;  // px: the width of every figure's SVG (it scales with its viewBox)
constexpr int kResponseH = 500, kResponseResidualH = 300;  // Figure 1, upper and lower panels
constexpr int kStagesH = 480;                              // Figure 2
constexpr int kAttitudesH = 500;                           // Figure 3
constexpr int kPitchRollH = 420;                           // Figure 4, each panel
constexpr int kDeviationH = 460;                           // Figure 5
constexpr double kManySeriesLineWidth = 1.2;  // px: thinner lines keep the many attitude series apart
constexpr int kPitchRollTicks = 6;            // intervals of the y axis the pitch and roll panels share
constexpr int kCardStepDeg = 5;               // the deviation card is drawn and written every 5 deg
constexpr int kFullTurnDeg = 360;
constexpr double kHeadingTickDeg = 45.0;

// Decimals of the printed numbers.
constexpr int kDeg = 3;        // heading, pitch and roll errors; D and I in prose
constexpr int kDegFine = 4;    // against the truth; the field and the axis angles
constexpr int kLsb = 3;        // sensitivities, biases, residuals in tables (LSB)
constexpr int kLsbCoarse = 2;  // residual RMS in a caption (LSB)
constexpr int kAmplitude = 1;  // sweep amplitudes (LSB)
constexpr int kRatio = 2;      // errors in units of their standard error; repeat spread / noise
constexpr int kChi2 = 3;
constexpr int kStdDigits = 2;  // significant digits of a standard error printed with gx
constexpr int kResidualGDigits = 3;
constexpr int kCorrelation = 3;
constexpr int kWeight = 3;  // the robust loss's weight of an outlier
constexpr int kSeconds = 2;
/// The parameter correlation note lists the pairs of largest |correlation|, at most this many.
constexpr int kTopCorrelations = 5;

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
  a.max = double(kFullTurnDeg);
  a.step = kHeadingTickDeg;
  return a;
}

/// The true field component on each sensor axis (columns) at each attitude (rows), H_i = u_i^T R_l_b^T H_l
/// (docs/model.md M3 with the calibration's own axes u_i; the same quantity as the error-separation method's
/// step (c), computed here so that the report depends on no method).
Eigen::MatrixX3d field_on_sensor_axes(const Mat3& axes, const Vec3& H_l, const std::vector<Mat3>& R_l_b) {
  Eigen::MatrixX3d H(Eigen::Index(R_l_b.size()), 3);
  for (std::size_t p = 0; p < R_l_b.size(); ++p)
    H.row(Eigen::Index(p)) = (axes * (R_l_b[p].transpose() * H_l)).transpose();
  return H;
}

// ---- what every section reads
// ------------------------------------------------------------------------------------

/// The inputs, the calibration file's JSON and what is derived from the session and the evaluation once.
/// Holds pointers into itself: neither copied nor moved.
struct Context {
  Context(const ReportInput& input, const std::string& file_stem);
  Context(const Context&) = delete;
  Context& operator=(const Context&) = delete;

  const ReportInput& in;
  const Compass& cal;
  const Session& session;
  const Evaluation& ev;
  const Compass* truth;
  std::string stem;
  json cj;                        ///< the calibration file; {} when empty or not a JSON object
  const json* quality = nullptr;  ///< its "quality", or null
  const json* joint = nullptr;    ///< its "quality.joint" (the joint method's summary), or null
  std::string unit;               ///< the calibration's field unit
  std::string method;             ///< its "method", or empty
  std::vector<PositionGroup> groups;
  bool session_has_eval = false;
  std::vector<AttitudeSeries> attitudes;  ///< one per ev.attitudes
  const AttitudeSeries* level = nullptr;  ///< the level attitude, or null
  const AttitudeGroup* level_group = nullptr;
  std::string reference_html;  ///< what the errors are computed against, for captions

  std::string csv_name(const char* figure) const { return fmt::format("{}_{}.csv", stem, figure); }
};

std::string describe_reference(const Context& c) {
  if (c.ev.against_truth)
    return fmt::format(
        "the simulated truth{}: the true attitude of the case (the truth's platform chain) and the "
        "true field (D = {}\u00b0)",
        c.in.truth_source.empty() ? "" : " (" + esc(c.in.truth_source) + ")",
        c.truth ? fx(c.truth->field.declination_deg, kDeg) : std::string(kDash));
  return fmt::format(
      "the platform: heading enc<sub>z</sub> \u2212 D with the calibrated D = {}\u00b0, pitch "
      "enc<sub>y</sub>, roll enc<sub>x</sub> (in general the Euler angles of the calibration's "
      "platform "
      "chain: a pitch encoder beyond 90\u00b0 is the same attitude turned by 180\u00b0 in roll and "
      "yaw)",
      fx(c.cal.field.declination_deg, kDeg));
}

Context::Context(const ReportInput& input, const std::string& file_stem)
    : in(input),
      cal(*input.cal),
      session(*input.session),
      ev(*input.evaluation),
      truth(input.truth),
      stem(file_stem) {
  cj = in.cal_json.empty() ? json::object() : json::parse(in.cal_json, nullptr, false);
  if (cj.is_discarded() || !cj.is_object()) cj = json::object();
  quality = get(&cj, {"quality"});
  joint = get(quality, {"joint"});
  if (joint && !joint->is_object()) joint = nullptr;
  unit = cal.field.unit.empty() ? "field unit" : cal.field.unit;
  method = text(get(&cj, {"method"})).value_or("");
  groups = group_by_position(session);
  for (const auto& g : groups) session_has_eval |= g.phase == kPhaseEval;
  attitudes = attitude_series(ev);
  for (std::size_t k = 0; k < ev.attitudes.size(); ++k)
    if (ev.attitudes[k].is_level()) level = &attitudes[k], level_group = &ev.attitudes[k];
  reference_html = describe_reference(*this);
}

/// A figure's markup and its data file.
struct FigureFiles {
  std::string html;
  std::string csv_name, csv;
};

// ---- Figure 1: response curves (paper Fig. 3)
// --------------------------------------------------------------------

FigureFiles response_figure(const Context& c) {
  const Compass& cal = c.cal;
  std::vector<const PositionGroup*> cal_positions;
  for (const auto& g : c.groups)
    if (!c.session_has_eval || g.phase != kPhaseEval) cal_positions.push_back(&g);
  std::vector<Mat3> R;
  for (const auto* g : cal_positions)
    R.push_back(cal.platform.R_l_b(g->enc_deg, mounting_turn(g->mounting).value_or(Mat3::Identity())));
  const Eigen::MatrixX3d H = field_on_sensor_axes(cal.mag.axes, cal.field.H_l(), R);
  std::vector<Vec3> outs;
  for (const auto* g : cal_positions) outs.push_back(g->mean_mag());
  auto residual = [&](std::size_t p, int i) {
    return outs[p][i] - (cal.mag.sensitivity_lsb_per_unit[i] * H(Eigen::Index(p), i) + cal.mag.bias_lsb[i]);
  };

  Plot top, bottom;
  top.id = "fig-response";
  top.title = "Output of each magnetometer axis against its true field component";
  top.x.label = fmt::format("true field component on the sensor axis, H\u1d62 ({})", c.unit);
  top.y.label = "averaged output (LSB)";
  bottom.id = "fig-response-residual";
  bottom.title = "Output minus the calibrated line k\u00b7H + b";
  bottom.x.label = top.x.label;
  bottom.y.label = "residual (LSB)";
  std::array<double, 3> rms{};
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

  FigureFiles f;
  f.csv_name = c.csv_name("response");
  f.csv =
      "position,phase,enc_x_deg,enc_y_deg,enc_z_deg,true_x,true_y,true_z,out_x,out_y,out_z,residual_x,"
      "residual_y,"
      "residual_z\n";
  for (std::size_t p = 0; p < cal_positions.size(); ++p) {
    const PositionGroup& g = *cal_positions[p];
    f.csv += fmt::format("{},{},{},{},{}", g.position, csv_text(g.phase), csv_num(g.enc_deg.x()),
                         csv_num(g.enc_deg.y()), csv_num(g.enc_deg.z()));
    for (int i = 0; i < 3; ++i) (f.csv += ',') += csv_num(H(Eigen::Index(p), i));
    for (int i = 0; i < 3; ++i) (f.csv += ',') += csv_num(outs[p][i]);
    for (int i = 0; i < 3; ++i) (f.csv += ',') += csv_num(residual(p, i));
    f.csv += "\n";
  }

  const bool soft_iron = !cal.mag.soft_iron.isIdentity(0.0);
  Html h;
  align_panels({&top, &bottom}, kFigW, kResponseH);
  figure(
      h, "figure-1", 1, {top.to_svg(kFigW, kResponseH), bottom.to_svg(kFigW, kResponseResidualH)},
      fmt::format(
          "Response of each magnetometer axis (cf. paper Fig. 3 and eq. 8). Upper panel, markers: the "
          "averaged output of each of the {} calibration positions of the session (the eval phase "
          "excluded) against the true field component on that axis, H<sub>i</sub> = "
          "u<sub>i</sub><sup>T</sup> R<sub>l_b</sub><sup>T</sup> H<sub>l</sub>, computed with the "
          "calibration's own sensor axes u<sub>i</sub>, field (D = {}\u00b0, I = {}\u00b0, |H| = {} {}) "
          "and platform chain; lines: the calibrated response k<sub>i</sub> H<sub>i</sub> + "
          "b<sub>i</sub>. Lower panel: the output minus that line (RMS {} {}, {} {}, {} {} LSB).{}",
          cal_positions.size(), fx(cal.field.declination_deg, kDeg), fx(cal.field.inclination_deg, kDeg),
          gx(cal.field.magnitude), esc(c.unit), kAxisHtml[0], fx(rms[0], kLsbCoarse), kAxisHtml[1],
          fx(rms[1], kLsbCoarse), kAxisHtml[2], fx(rms[2], kLsbCoarse),
          soft_iron ? " The calibration has a soft-iron matrix S \u2260 I, which the line leaves out." : ""),
      f.csv_name);
  f.html = std::move(h.s);
  return f;
}

// ---- Figure 2: level heading error by stage (paper Fig. 5)
// -------------------------------------------------------

FigureFiles level_heading_figure(const Context& c) {
  Plot p;
  p.id = "fig-heading-stages";
  p.title = "Level heading error at each stage of magnetometer correction";
  p.x = heading_axis();
  p.y.label = "heading error (deg)";
  p.empty_message = "no level positions in the evaluation";
  for (int s = 0; s < kStageCount; ++s) {
    Series ser{kStageLabel[s], {}, SeriesStyle::kLineMarkers, s, false};
    if (c.level)
      for (const auto* e : c.level->positions)
        ser.points.push_back({e->heading_ref_deg, e->heading_error_deg[s]});
    p.series.push_back(ser);
  }

  FigureFiles f;
  f.csv_name = c.csv_name("heading_stages");
  f.csv = "position,phase,heading_ref_deg,error_raw_deg,error_bias_deg,error_bias_scale_deg,error_all_deg\n";
  if (c.level)
    for (const auto* e : c.level->positions) {
      f.csv += fmt::format("{},{},{}", e->position, csv_text(e->phase), csv_num(e->heading_ref_deg));
      for (int s = 0; s < kStageCount; ++s) (f.csv += ',') += csv_num(e->heading_error_deg[s]);
      f.csv += "\n";
    }

  std::string maxes;
  if (c.level_group) {
    maxes = " Largest |error|: ";
    for (int s = 0; s < kStageCount; ++s)
      maxes += fmt::format("{}{} {}\u00b0", s ? ", " : "", kStageLabel[s],
                           fx(c.level_group->heading[s].max, kDeg));
    maxes += ".";
  }
  Html h;
  figure(h, "figure-2", 2, {p.to_svg(kFigW, kStagesH)},
         fmt::format(
             "Heading error of the compass held level (pitch and roll 0\u00b0 on the platform) against the "
             "reference heading, at each stage of magnetometer correction (cf. paper Fig. 5): the raw "
             "output, the bias b removed, bias and scale (Mk) removed, and all corrected with eq. 11 (the "
             "sensor axes Mo too); the accelerometer is always corrected. {} level positions; reference: "
             "{}.{}",
             c.level ? c.level->positions.size() : 0, c.reference_html, maxes),
         f.csv_name);
  f.html = std::move(h.s);
  return f;
}

// ---- Figure 3: heading error at each attitude (paper Fig. 6)
// -----------------------------------------------------

FigureFiles attitude_heading_figure(const Context& c) {
  const Evaluation& ev = c.ev;
  constexpr int all = int(MagStage::kAll);
  Plot p;
  p.id = "fig-heading-attitudes";
  p.line_width = kManySeriesLineWidth;
  p.title = "Heading error after full correction, at each attitude";
  p.x = heading_axis();
  p.y.label = "heading error (deg)";

  FigureFiles f;
  f.csv_name = c.csv_name("heading_attitudes");
  f.csv = "position,phase,nominal_pitch_deg,nominal_roll_deg,heading_ref_deg,heading_deg,heading_error_deg";
  f.csv += ev.against_truth ? ",true_cal_heading_error_deg,calibration_heading_error_deg\n" : "\n";
  for (std::size_t k = 0; k < c.attitudes.size(); ++k) {
    const AttitudeSeries& a = c.attitudes[k];
    Series ser{attitude_label(a.pitch_deg, a.roll_deg), {}, SeriesStyle::kLineMarkers, int(k), false};
    for (const auto* e : a.positions) {
      ser.points.push_back({e->heading_ref_deg, e->heading_error_deg[all]});
      f.csv +=
          fmt::format("{},{},{},{},{},{},{}", e->position, csv_text(e->phase), csv_num(e->nominal_pitch_deg),
                      csv_num(e->nominal_roll_deg), csv_num(e->heading_ref_deg), csv_num(e->heading_deg[all]),
                      csv_num(e->heading_error_deg[all]));
      if (ev.against_truth)
        f.csv += fmt::format(",{},{}", csv_num(e->true_cal_heading_error_deg),
                             csv_num(e->calibration_heading_error_deg));
      f.csv += "\n";
    }
    p.series.push_back(ser);
  }

  const ErrorStats& stats = ev.heading[all];
  Html h;
  figure(h, "figure-3", 3, {p.to_svg(kFigW, kAttitudesH)},
         fmt::format(
             "Heading error after full correction (eq. 11) against the reference heading, one series per "
             "attitude (cf. paper Fig. 6); pitch and roll are the platform's settings (enc<sub>y</sub>, "
             "enc<sub>x</sub>). {} positions in {} attitudes; largest |error| {}\u00b0, RMS {}\u00b0. "
             "Reference: {}.",
             ev.positions.size(), c.attitudes.size(), fx(stats.max, kDeg), fx(stats.rms, kDeg),
             c.reference_html),
         f.csv_name);
  f.html = std::move(h.s);
  return f;
}

// ---- Figure 4: pitch and roll errors (paper Fig. 4)
// --------------------------------------------------------------

/// One y range for all panels, so that their errors compare at a glance.
void share_y_range(std::initializer_list<Plot*> panels) {
  double lo = 0.0, hi = 0.0;
  for (const Plot* p : panels)
    for (const Series& ser : p->series)
      for (const Point& q : ser.points)
        if (std::isfinite(q.y)) lo = std::min(lo, q.y), hi = std::max(hi, q.y);
  const Ticks common = nice_ticks(lo, hi, kPitchRollTicks);
  for (Plot* p : panels) p->y.min = common.lo, p->y.max = common.hi;
}

FigureFiles pitch_roll_figure(const Context& c) {
  const Evaluation& ev = c.ev;
  Plot pp, pr;
  pp.id = "fig-pitch";
  pp.title = "Pitch error";
  pr.id = "fig-roll";
  pr.title = "Roll error";
  pp.x = pr.x = heading_axis();
  pp.line_width = pr.line_width = kManySeriesLineWidth;
  pp.y.label = "pitch error (deg)";
  pr.y.label = "roll error (deg)";

  FigureFiles f;
  f.csv_name = c.csv_name("pitch_roll");
  f.csv =
      "position,phase,nominal_pitch_deg,nominal_roll_deg,heading_ref_deg,pitch_ref_deg,pitch_deg,pitch_"
      "error_deg,"
      "roll_ref_deg,roll_deg,roll_error_deg\n";
  for (std::size_t k = 0; k < c.attitudes.size(); ++k) {
    const AttitudeSeries& a = c.attitudes[k];
    Series sp{attitude_label(a.pitch_deg, a.roll_deg), {}, SeriesStyle::kLineMarkers, int(k), false};
    Series sr = sp;
    for (const auto* e : a.positions) {
      sp.points.push_back({e->heading_ref_deg, e->pitch_error_deg});
      sr.points.push_back({e->heading_ref_deg, e->roll_error_deg});
      f.csv += fmt::format("{},{},{},{},{},{},{},{},{},{},{}\n", e->position, csv_text(e->phase),
                           csv_num(e->nominal_pitch_deg), csv_num(e->nominal_roll_deg),
                           csv_num(e->heading_ref_deg), csv_num(e->pitch_ref_deg), csv_num(e->pitch_deg),
                           csv_num(e->pitch_error_deg), csv_num(e->roll_ref_deg), csv_num(e->roll_deg),
                           csv_num(e->roll_error_deg));
    }
    pp.series.push_back(sp);
    pr.series.push_back(sr);
  }
  share_y_range({&pp, &pr});
  align_panels({&pp, &pr}, kFigW, kPitchRollH);

  Html h;
  figure(h, "figure-4", 4, {pp.to_svg(kFigW, kPitchRollH), pr.to_svg(kFigW, kPitchRollH)},
         fmt::format(
             "Pitch (upper) and roll (lower) errors of the calibrated accelerometer, computed minus "
             "reference, against the reference heading at each attitude (cf. paper Fig. 4, where one angle "
             "is swept with the other fixed; here each attitude of the evaluation is turned through the "
             "headings). Largest |error|: pitch {}\u00b0 (RMS {}\u00b0), roll {}\u00b0 (RMS {}\u00b0). "
             "Reference: {}.",
             fx(ev.pitch.max, kDeg), fx(ev.pitch.rms, kDeg), fx(ev.roll.max, kDeg), fx(ev.roll.rms, kDeg),
             c.reference_html),
         f.csv_name);
  f.html = std::move(h.s);
  return f;
}

// ---- Figure 5: deviation card
// ------------------------------------------------------------------------------------

FigureFiles deviation_figure(const Context& c) {
  Plot p;
  p.id = "fig-deviation";
  p.title = "Deviation card of the fully corrected compass (level)";
  p.x = heading_axis("magnetic heading \u03c8 (deg)");
  p.y.label = "deviation (deg)";
  p.empty_message = "no deviation card: fewer than 5 distinct level headings";

  FigureFiles f;
  f.csv_name = c.csv_name("deviation");
  f.csv =
      "heading_deg,card_all_deg,constant_all_deg,one_cycle_all_deg,two_cycle_all_deg,card_raw_deg,"
      "card_bias_deg,card_bias_scale_deg\n";
  std::string caption_numbers;
  if (c.ev.deviation) {
    const auto& cards = *c.ev.deviation;
    const DeviationCard& card = cards[int(MagStage::kAll)];
    Series meas{"measured (all corrected)", {}, SeriesStyle::kMarkers, 0, false};
    if (c.level)
      for (const auto* e : c.level->positions)
        meas.points.push_back({e->heading_ref_deg, e->heading_error_deg[int(MagStage::kAll)]});
    Series fit{
        "card A + B sin\u03c8 + C cos\u03c8 + D sin2\u03c8 + E cos2\u03c8", {}, SeriesStyle::kLine, 1, false};
    Series constant{"constant A", {}, SeriesStyle::kLine, 2, true};
    Series one{"one-cycle B sin\u03c8 + C cos\u03c8", {}, SeriesStyle::kLine, 3, true};
    Series two{"two-cycle D sin2\u03c8 + E cos2\u03c8", {}, SeriesStyle::kLine, 4, true};
    for (int d = 0; d <= kFullTurnDeg; d += kCardStepDeg) {
      const double psi = d, r = deg2rad(psi);
      const double v1 = card.B * std::sin(r) + card.C * std::cos(r),
                   v2 = card.D * std::sin(2 * r) + card.E * std::cos(2 * r);
      fit.points.push_back({psi, card_value(card, psi)});
      constant.points.push_back({psi, card.A});
      one.points.push_back({psi, v1});
      two.points.push_back({psi, v2});
      f.csv += fmt::format("{},{},{},{},{},{},{},{}\n", d, csv_num(card_value(card, psi)), csv_num(card.A),
                           csv_num(v1), csv_num(v2), csv_num(card_value(cards[0], psi)),
                           csv_num(card_value(cards[1], psi)), csv_num(card_value(cards[2], psi)));
    }
    p.series = {meas, fit, constant, one, two};
    caption_numbers = fmt::format(" Fitted to {} level headings; residual RMS {}\u00b0.", card.n,
                                  fx(card.residual_rms_deg, kDeg));
  }

  Html h;
  figure(h, "figure-5", 5, {p.to_svg(kFigW, kDeviationH)},
         "Deviation card of the fully corrected compass: its level heading error (markers) and the "
         "least-squares "
         "card \u03b4\u03c8 = A + B sin \u03c8 + C cos \u03c8 + D sin 2\u03c8 + E cos 2\u03c8 (solid "
         "line), with "
         "its constant, one-cycle and two-cycle parts (dashed). The card's D is a harmonic coefficient, "
         "not the "
         "declination. The CSV has the card of every stage every 5\u00b0." +
             caption_numbers,
         f.csv_name);
  f.html = std::move(h.s);
  return f;
}

// ---- the page's head and sections
// --------------------------------------------------------------------------------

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
      c.method.empty() ? "" : " (method " + esc(c.method) + ")",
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
    << (c.joint ? "<li><a href=\"#joint\">Joint fit</a></li>" : "")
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
      fx(level.heading[0].max, kDeg), fx(level.heading[kStageCount - 1].max, kDeg), kStepName[best],
      fx(level.heading[best - 1].max, kDeg), fx(level.heading[best].max, kDeg));
}

std::string summary_section(const Context& c) {
  const Evaluation& ev = c.ev;
  Html h;
  h << "<section id=\"summary\"><h2>Summary</h2>\n";
  h << "<div class=\"wide\"><table><caption>Heading error by stage of magnetometer correction "
       "(deg)</caption><thead><tr><th>stage</th>"
       "<th class=\"num\">level max</th><th class=\"num\">level RMS</th><th class=\"num\">all attitudes "
       "max</th>"
       "<th class=\"num\">all attitudes RMS</th></tr></thead><tbody>";
  for (int s = 0; s < kStageCount; ++s)
    h << "<tr>" << td(kStageLabel[s])
      << num_td(c.level_group ? fx(c.level_group->heading[s].max, kDeg) : kDash)
      << num_td(c.level_group ? fx(c.level_group->heading[s].rms, kDeg) : kDash)
      << num_td(fx(ev.heading[s].max, kDeg)) << num_td(fx(ev.heading[s].rms, kDeg)) << "</tr>";
  h << "</tbody></table></div>\n";
  if (c.level_group) h << largest_step_sentence(*c.level_group);
  h << fmt::format(
      "<p>Pitch error: largest {}\u00b0, RMS {}\u00b0; roll error: largest {}\u00b0, RMS {}\u00b0 "
      "({} positions).</p>\n",
      fx(ev.pitch.max, kDeg), fx(ev.pitch.rms, kDeg), fx(ev.roll.max, kDeg), fx(ev.roll.rms, kDeg),
      ev.pitch.n);
  if (ev.noise_floor && ev.calibration_error)
    h << fmt::format(
        "<p>Against the truth: the true calibration, given the same readings, errs by up to {}\u00b0 "
        "(RMS {}\u00b0, the noise floor); this calibration's heading differs from the true "
        "calibration's by up to {}\u00b0 (RMS {}\u00b0).</p>\n",
        fx(ev.noise_floor->max, kDeg), fx(ev.noise_floor->rms, kDeg), fx(ev.calibration_error->max, kDeg),
        fx(ev.calibration_error->rms, kDeg));
  if (c.in.budget)
    h << fmt::format(
        "<p>Error budget: predicted heading RMS {}\u00b0 against {}\u00b0 measured; dominant error "
        "group: {}.</p>\n",
        fx(c.in.budget->predicted_rms_deg, kDeg), fx(c.in.budget->measured_rms_deg, kDeg),
        esc(to_string(c.in.budget->dominant)));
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
    h << "<tr>" << td("<code>" + esc(r.name) + "</code>") << num_td(gx(r.value, 4))
      << num_td(gx(r.uncertainty, 2)) << num_td(r.limit ? gx(*r.limit, 4) : kDash)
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

std::string heading_by_attitude_table(const Evaluation& ev) {
  Html h;
  h << "<div class=\"wide\"><table><caption>Heading error by attitude and stage (deg)</caption><thead><tr>"
       "<th rowspan=\"2\">attitude</th><th rowspan=\"2\" class=\"num\">n</th>";
  for (int s = 0; s < kStageCount; ++s) h << "<th colspan=\"2\">" << kStageLabel[s] << "</th>";
  h << "</tr><tr>";
  for (int s = 0; s < kStageCount; ++s) h << "<th class=\"num\">max</th><th class=\"num\">RMS</th>";
  h << "</tr></thead><tbody>";
  for (const AttitudeGroup& a : ev.attitudes) {
    h << "<tr>" << td(esc(attitude_label(a.pitch_deg, a.roll_deg))) << num_td(fmt::format("{}", a.n));
    for (int s = 0; s < kStageCount; ++s)
      h << num_td(fx(a.heading[s].max, kDeg)) << num_td(fx(a.heading[s].rms, kDeg));
    h << "</tr>";
  }
  h << "<tr class=\"total\">" << td("all attitudes") << num_td(fmt::format("{}", ev.heading[0].n));
  for (int s = 0; s < kStageCount; ++s)
    h << num_td(fx(ev.heading[s].max, kDeg)) << num_td(fx(ev.heading[s].rms, kDeg));
  h << "</tr></tbody></table></div>\n";
  return std::move(h.s);
}

std::string pitch_roll_by_attitude_table(const Evaluation& ev) {
  Html h;
  h << "<div class=\"wide\"><table><caption>Pitch and roll errors by attitude "
       "(deg)</caption><thead><tr><th>attitude</th>"
       "<th class=\"num\">n</th><th class=\"num\">pitch max</th><th class=\"num\">pitch RMS</th>"
       "<th class=\"num\">roll max</th><th class=\"num\">roll RMS</th></tr></thead><tbody>";
  for (const AttitudeGroup& a : ev.attitudes)
    h << "<tr>" << td(esc(attitude_label(a.pitch_deg, a.roll_deg))) << num_td(fmt::format("{}", a.n))
      << num_td(fx(a.pitch.max, kDeg)) << num_td(fx(a.pitch.rms, kDeg)) << num_td(fx(a.roll.max, kDeg))
      << num_td(fx(a.roll.rms, kDeg)) << "</tr>";
  h << "<tr class=\"total\">" << td("all attitudes") << num_td(fmt::format("{}", ev.pitch.n))
    << num_td(fx(ev.pitch.max, kDeg)) << num_td(fx(ev.pitch.rms, kDeg)) << num_td(fx(ev.roll.max, kDeg))
    << num_td(fx(ev.roll.rms, kDeg)) << "</tr></tbody></table></div>\n";
  return std::move(h.s);
}

std::string against_truth_table(const Evaluation& ev) {
  Html h;
  h << "<div class=\"wide\"><table><caption>Against the simulated truth "
       "(deg)</caption><thead><tr><th>quantity</th>"
       "<th class=\"num\">max</th><th class=\"num\">RMS</th><th class=\"num\">n</th></tr></thead><tbody>";
  auto row = [&](const char* what, const std::optional<ErrorStats>& st) {
    if (st)
      h << "<tr>" << td(what) << num_td(fx(st->max, kDegFine)) << num_td(fx(st->rms, kDegFine))
        << num_td(fmt::format("{}", st->n)) << "</tr>";
  };
  row("noise floor: heading error of the true calibration on the same readings", ev.noise_floor);
  row("calibration error: heading of this calibration minus the true calibration's", ev.calibration_error);
  row("calibration error: pitch", ev.calibration_pitch_error);
  row("calibration error: roll", ev.calibration_roll_error);
  h << "</tbody></table></div>\n";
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
  if (ev.deviation) {
    h << "<div class=\"wide\"><table><caption>Deviation card per stage "
         "(deg)</caption><thead><tr><th>stage</th><th class=\"num\">A</th>"
         "<th class=\"num\">B</th><th class=\"num\">C</th><th class=\"num\">D</th><th class=\"num\">E</th>"
         "<th class=\"num\">one-cycle \u221a(B\u00b2+C\u00b2)</th><th class=\"num\">two-cycle "
         "\u221a(D\u00b2+E\u00b2)</th>"
         "<th class=\"num\">residual RMS</th><th class=\"num\">n</th></tr></thead><tbody>";
    for (int s = 0; s < kStageCount; ++s) {
      const DeviationCard& d = (*ev.deviation)[std::size_t(s)];
      h << "<tr>" << td(kStageLabel[s]) << num_td(fx(d.A, kDeg)) << num_td(fx(d.B, kDeg))
        << num_td(fx(d.C, kDeg)) << num_td(fx(d.D, kDeg)) << num_td(fx(d.E, kDeg))
        << num_td(fx(std::hypot(d.B, d.C), kDeg)) << num_td(fx(std::hypot(d.D, d.E), kDeg))
        << num_td(fx(d.residual_rms_deg, kDeg)) << num_td(fmt::format("{}", d.n)) << "</tr>";
    }
    h << "</tbody></table></div>\n";
  } else {
    h << "<p>No deviation card: the evaluation has fewer than 5 distinct level headings.</p>\n";
  }
  h << "</section>\n";
  return std::move(h.s);
}

// ---- the Parameters section: one table each
// ------------------------------------------------------------------------------

/// A per-axis figure of the file's quality.magnetometer.axes[i], or nullopt.
std::optional<double> axis_quality(const Context& c, int i, const char* key) {
  return number(get(item(get(c.quality, {"magnetometer", "axes"}), std::size_t(i)), {key}));
}

std::string magnetometer_table(const Context& c) {
  const Compass& cal = c.cal;
  const Compass* truth = c.truth;
  const double t_scale = truth ? truth->field.magnitude / cal.field.magnitude : 1.0;
  // The residual of each axis's line and its number of positions: only a method that fits the lines (error
  // separation's step (c)) writes them.
  bool has_line_fit = false;
  for (int i = 0; i < 3; ++i)
    has_line_fit |= axis_quality(c, i, "residual_std_lsb") || axis_quality(c, i, "positions");
  Html h;
  h << fmt::format(
      "<div class=\"wide\"><table><caption>Magnetometer response (paper eq. 8, Table "
      "3)</caption><thead><tr><th>axis</th>"
      "<th class=\"num\">sensitivity k (LSB/{0})</th><th class=\"num\">bias b (LSB)</th>",
      esc(c.unit));
  if (has_line_fit) h << "<th class=\"num\">residual (LSB)</th><th class=\"num\">n</th>";
  if (truth)
    h << "<th class=\"num\">true k</th><th class=\"num\">\u0394k/\u03c3</th><th class=\"num\">true b</th>"
         "<th class=\"num\">\u0394b/\u03c3</th>";
  h << "</tr></thead><tbody>";
  for (int i = 0; i < 3; ++i) {
    const double k = cal.mag.sensitivity_lsb_per_unit[i], b = cal.mag.bias_lsb[i];
    const auto ks = axis_quality(c, i, "sensitivity_std"), bs = axis_quality(c, i, "bias_std");
    const auto res = axis_quality(c, i, "residual_std_lsb"), n = axis_quality(c, i, "positions");
    h << "<tr>" << td(kAxisHtml[i]) << num_td(pm(k, ks, kLsb)) << num_td(pm(b, bs, kLsb));
    if (has_line_fit)
      h << num_td(res ? fx(*res, kLsb) : kDash) << num_td(n ? fmt::format("{}", std::llround(*n)) : kDash);
    if (truth) {
      const double kt = truth->mag.sensitivity_lsb_per_unit[i] * t_scale, bt = truth->mag.bias_lsb[i];
      h << num_td(fx(kt, kLsb)) << num_td(ks && *ks > 0 ? fx((k - kt) / *ks, kRatio) : kDash)
        << num_td(fx(bt, kLsb)) << num_td(bs && *bs > 0 ? fx((b - bt) / *bs, kRatio) : kDash);
    }
    h << "</tr>";
  }
  h << "</tbody></table></div>\n";
  if (truth && t_scale != 1.0)
    h << fmt::format(
        "<p>The true k is the truth's sensitivity times its field magnitude ({} {}), since the "
        "calibration's unit is the field's own magnitude.</p>\n",
        gx(truth->field.magnitude), esc(truth->field.unit));
  return std::move(h.s);
}

/// The sensor axes in the form of paper Table 1, and the soft-iron matrix when there is one.
std::string axes_table(const Context& c) {
  const Compass& cal = c.cal;
  const Compass* truth = c.truth;
  std::optional<Mat3> ang = mat3(get(&c.cj, {"axis_angles_deg"}));
  const bool ang_from_file = ang.has_value();
  if (!ang) ang = angles_deg_from_axes(cal.mag.axes);
  Html h;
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
    for (int j = 0; j < 3; ++j) h << num_td(fx((*ang)(i, j), kDegFine));
    const auto sd = axis_quality(c, i, "axis_std_deg");
    h << num_td(sd ? fx(*sd, kDegFine) : kDash);
    if (truth) {
      for (int j = 0; j < 3; ++j) h << num_td(fx(t_ang(i, j), kDegFine));
      const Vec3 u = cal.mag.axes.row(i).transpose().normalized(),
                 ut = truth->mag.axes.row(i).transpose().normalized();
      h << num_td(fx(rad2deg(std::atan2(u.cross(ut).norm(), u.dot(ut))), kDegFine));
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
  return std::move(h.s);
}

std::string field_table(const Context& c) {
  const Compass& cal = c.cal;
  const Compass* truth = c.truth;
  const auto d_std = number(get(c.quality, {"field", "declination_std_deg"}));
  const auto i_std = number(get(c.quality, {"field", "inclination_std_deg"}));
  Html h;
  h << "<div class=\"wide\"><table><caption>Field (relative to the "
       "platform)</caption><thead><tr><th>quantity</th>"
       "<th class=\"num\">value</th>"
    << (truth ? "<th class=\"num\">truth</th><th class=\"num\">error/\u03c3</th>" : "")
    << "</tr></thead><tbody>";
  auto field_row = [&](const char* what, double v, std::optional<double> sd, std::optional<double> t) {
    h << "<tr>" << td(what) << num_td(pm(v, sd, kDegFine));
    if (truth)
      h << num_td(t ? fx(*t, kDegFine) : kDash)
        << num_td(t && sd && *sd > 0 ? fx((v - *t) / *sd, kRatio) : kDash);
    h << "</tr>";
  };
  field_row("declination D (deg)", cal.field.declination_deg, d_std,
            truth ? std::optional<double>(truth->field.declination_deg) : std::nullopt);
  field_row("inclination I (deg)", cal.field.inclination_deg, i_std,
            truth ? std::optional<double>(truth->field.inclination_deg) : std::nullopt);
  h << "<tr>" << td("magnitude (" + esc(c.unit) + ")") << num_td(gx(cal.field.magnitude));
  if (truth) h << num_td(gx(truth->field.magnitude) + " " + esc(truth->field.unit)) << num_td(kDash);
  h << "</tr></tbody></table></div>\n";
  return std::move(h.s);
}

std::string accelerometer_table(const Context& c) {
  const Compass& cal = c.cal;
  const Compass* truth = c.truth;
  const json* acc_q = get(c.quality, {"accelerometer"});
  const auto a_std = mat3(get(acc_q, {"matrix_std"}));
  const auto a0_std = vec3(get(acc_q, {"offset_std_g"}));
  Html h;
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
        np ? fmt::format("{}", std::llround(*np)) : kDash, na ? fmt::format("{}", std::llround(*na)) : kDash,
        r ? gx(*r, kResidualGDigits) : kDash);
  }
  return std::move(h.s);
}

/// The data and fit quality every method writes, when the file has a quality section.
std::string quality_table(const Context& c) {
  if (!c.quality) return {};
  Html h;
  h << "<div class=\"wide\"><table><caption>Data and fit quality</caption><tbody>";
  auto qrow = [&](const std::string& what, const std::string& v) {
    h << "<tr><th>" << what << "</th>" << num_td(v) << "</tr>";
  };
  auto qnum = [&](std::initializer_list<const char*> path, int decimals) {
    const auto v = number(get(c.quality, path));
    return v ? fx(*v, decimals) : std::string(kDash);
  };
  qrow("positions used for fitting", qnum({"positions_used"}, 0));
  qrow("readings used", qnum({"readings_used"}, 0));
  qrow("readings averaged per position",
       qnum({"repeats_averaged", "min"}, 0) + "\u2013" + qnum({"repeats_averaged", "max"}, 0));
  qrow("magnetometer noise per reading (LSB)", qnum({"mag_noise_lsb"}, kLsb));
  qrow("accelerometer noise per reading (LSB)", qnum({"acc_noise_lsb"}, kLsb));
  qrow("worst repeat spread / noise (position)",
       qnum({"repeat_disagreement", "worst_ratio_to_noise"}, kRatio) + " (" +
           qnum({"repeat_disagreement", "worst_position"}, 0) + ")");
  if (number(get(c.quality, {"magnetometer", "harmonic_chi2_per_dof"})))  // error separation's step (b)
    qrow("harmonic fit \u03c7\u00b2 per degree of freedom",
         qnum({"magnetometer", "harmonic_chi2_per_dof"}, kChi2));
  h << "</tbody></table></div>\n";
  return std::move(h.s);
}

/// The error-separation method's step (a), when the file has its sweeps.
std::string sweeps_table(const Context& c) {
  const json* sweeps = get(c.quality, {"sweeps"});
  if (!sweeps || !sweeps->is_array() || sweeps->empty()) return {};
  Html h;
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
      const auto ang_max = number(get(a, {"max_output_angle_deg"})), amp = number(get(a, {"amplitude_lsb"}));
      h << num_td((ang_max ? fx(*ang_max, kDeg) : kDash) + " / " + (amp ? fx(*amp, kAmplitude) : kDash));
    }
    h << "</tr>";
  }
  h << "</tbody></table></div>\n";
  return std::move(h.s);
}

// ---- the parameter vector: correlations and the parameters beyond the core
// ----------------------------------------------

/// The file's quality.parameters (docs/formats.md): names, units, values, standard errors and, when given,
/// the dense covariance. Entries that are missing or of the wrong type are NaN (shown as a dash).
struct FileParameters {
  std::vector<std::string> names, units;
  std::vector<double> value, std;
  std::optional<Eigen::MatrixXd> covariance;  ///< when an n x n array of numbers
};

std::optional<FileParameters> file_parameters(const Context& c) {
  const json* p = get(c.quality, {"parameters"});
  const json* names = get(p, {"names"});
  if (!names || !names->is_array() || names->empty()) return std::nullopt;
  FileParameters fp;
  const std::size_t n = names->size();
  for (std::size_t i = 0; i < n; ++i) {
    fp.names.push_back(text(item(names, i)).value_or(kDash));
    fp.units.push_back(text(item(get(p, {"units"}), i)).value_or(""));
    fp.value.push_back(number(item(get(p, {"value"}), i)).value_or(kNaN));
    fp.std.push_back(number(item(get(p, {"std"}), i)).value_or(kNaN));
  }
  const json* cov = get(p, {"covariance"});
  if (cov && cov->is_array() && cov->size() == n) {
    const Eigen::Index size = Eigen::Index(n);
    Eigen::MatrixXd C(size, size);
    bool ok = true;
    for (std::size_t i = 0; i < n && ok; ++i) {
      const json* row = item(cov, i);
      ok = row && row->is_array() && row->size() == n;
      for (std::size_t j = 0; j < n && ok; ++j) {
        const auto v = number(item(row, j));
        ok = v && std::isfinite(*v);
        if (ok) C(Eigen::Index(i), Eigen::Index(j)) = *v;
      }
    }
    if (ok) fp.covariance = std::move(C);
  }
  return fp;
}

struct Correlation {
  int i = 0, j = 0;
  double rho = 0.0;
};

/// The pairs of parameters with the largest |correlation| rho_ij = C_ij / (sigma_i sigma_j), at most `count`,
/// largest first; parameters held fixed (zero variance) and uncorrelated pairs are left out.
std::vector<Correlation> largest_correlations(const Eigen::MatrixXd& C, int count) {
  std::vector<Correlation> all;
  for (Eigen::Index i = 0; i < C.rows(); ++i)
    for (Eigen::Index j = i + 1; j < C.cols(); ++j) {
      const double vi = C(i, i), vj = C(j, j);
      if (!(vi > 0.0 && vj > 0.0) || C(i, j) == 0.0) continue;
      all.push_back({int(i), int(j), C(i, j) / std::sqrt(vi * vj)});
    }
  std::stable_sort(all.begin(), all.end(), [](const Correlation& a, const Correlation& b) {
    return std::abs(a.rho) > std::abs(b.rho);
  });
  if (int(all.size()) > count) all.resize(std::size_t(count));
  return all;
}

/// The parameter correlation note, when the file has the covariance.
std::string correlation_note(const Context& c) {
  const auto fp = file_parameters(c);
  if (!fp || !fp->covariance) return {};
  const std::vector<Correlation> top = largest_correlations(*fp->covariance, kTopCorrelations);
  Html h;
  h << fmt::format(
      "<h3>Parameter correlations</h3>\n<p>From the covariance of the {} parameters in the calibration "
      "file, the correlation \u03c1<sub>ij</sub> = C<sub>ij</sub> / (\u03c3<sub>i</sub> \u03c3<sub>j</sub>) "
      "of the pairs with the largest |\u03c1| (parameters held fixed left out). A |\u03c1| near 1 means the "
      "session determines a combination of the two much better than either alone. Correlations a method "
      "does not estimate are 0 in its file (error separation solves in steps and leaves those between its "
      "steps 0).</p>\n",
      fp->names.size());
  if (top.empty()) {
    h << "<p>The covariance has no correlation between any two parameters.</p>\n";
    return std::move(h.s);
  }
  h << "<div class=\"wide\"><table><caption>Largest parameter correlations</caption><thead><tr>"
       "<th>parameter</th><th>parameter</th><th class=\"num\">correlation</th></tr></thead><tbody>";
  for (const Correlation& r : top)
    h << "<tr>" << td("<code>" + esc(fp->names[std::size_t(r.i)]) + "</code>")
      << td("<code>" + esc(fp->names[std::size_t(r.j)]) + "</code>") << num_td(fx(r.rho, kCorrelation))
      << "</tr>";
  h << "</tbody></table></div>\n";
  return std::move(h.s);
}

/// The truth's value of a parameter beyond the core, when it is one of the platform's errors
/// ("platform_<name>", kPlatformErrorNames, in deg).
std::optional<double> true_extra_parameter(const Compass* truth, const std::string& name,
                                           const std::string& unit) {
  constexpr std::string_view kPrefix = "platform_";
  if (!truth || !name.starts_with(kPrefix) || unit != "deg") return std::nullopt;
  const std::array<double, kPlatformErrorCount> e = truth->platform.errors_rad();
  for (int k = 0; k < kPlatformErrorCount; ++k)
    if (name.substr(kPrefix.size()) == kPlatformErrorNames[k]) return rad2deg(e[std::size_t(k)]);
  return std::nullopt;
}

/// The parameters a method appends to the core (kCoreParameterCount): the joint method's platform errors.
std::string extra_parameters_table(const Context& c) {
  const auto fp = file_parameters(c);
  if (!fp || int(fp->names.size()) <= kCoreParameterCount) return {};
  const Compass* truth = c.truth;
  Html h;
  h << "<div class=\"wide\"><table><caption>Parameters beyond the core (the platform's errors and any others "
       "of the method), with their standard errors (1\u03c3); held ones at their assumed "
       "value</caption><thead><tr><th>parameter</th><th>unit</th>"
       "<th class=\"num\">value</th>"
    << (truth ? "<th class=\"num\">truth</th><th class=\"num\">error/\u03c3</th>" : "")
    << "</tr></thead><tbody>";
  for (std::size_t i = std::size_t(kCoreParameterCount); i < fp->names.size(); ++i) {
    const double v = fp->value[i], sd = fp->std[i];
    h << "<tr>" << td("<code>" + esc(fp->names[i]) + "</code>") << td(esc(fp->units[i]))
      << num_td(sd == 0.0 ? fx(v, kDegFine) + " (held)"  // a held parameter has zero variance (P1)
                          : pm(v, std::isfinite(sd) ? std::optional<double>(sd) : std::nullopt, kDegFine));
    if (truth) {
      const auto t = true_extra_parameter(truth, fp->names[i], fp->units[i]);
      h << num_td(t ? fx(*t, kDegFine) : kDash) << num_td(t && sd > 0 ? fx((v - *t) / sd, kRatio) : kDash);
    }
    h << "</tr>";
  }
  h << "</tbody></table></div>\n";
  return std::move(h.s);
}

// ---- the joint fit (quality.joint)
// -------------------------------------------------------------------------------

/// The strings of a JSON array, escaped, as "<code>a</code>, <code>b</code>"; `none` when empty or absent.
std::string code_list(const json* list, const char* none) {
  std::string s;
  if (list && list->is_array())
    for (const json& v : *list)
      s += (s.empty() ? "" : ", ") + ("<code>" + esc(json_scalar_text(v)) + "</code>");
  return s.empty() ? std::string(none) : s;
}

std::string joint_summary_table(const json* j) {
  Html h;
  h << "<div class=\"wide\"><table class=\"kv\"><caption>Solver summary</caption><tbody>";
  auto row = [&](const char* what, const std::string& v_html) {
    h << "<tr><th>" << what << "</th>" << td(v_html) << "</tr>";
  };
  auto num = [&](const char* key, int decimals) {
    const auto v = number(get(j, {key}));
    return v ? fx(*v, decimals) : std::string(kDash);
  };
  const auto soft_iron = get(j, {"soft_iron"});
  row("termination", esc(text(get(j, {"termination"})).value_or(kDash)));
  row("iterations", num("iterations", 0));
  row("\u03c7\u00b2 per degree of freedom", num("chi2_per_dof", kChi2));
  row("residuals / free parameters", num("residuals", 0) + " / " + num("free_parameters", 0));
  row("robust loss", esc(text(get(j, {"loss"})).value_or(kDash)));
  row("soft iron", !soft_iron || !soft_iron->is_boolean() ? std::string(kDash)
                   : soft_iron->get<bool>()               ? "fitted: T a general 3\u00d73 matrix"
                                                          : "not fitted: T = Mk\u00b7Mo");
  row("solve time (s)", num("solve_seconds", kSeconds));
  h << "</tbody></table></div>\n";
  return std::move(h.s);
}

std::string outliers_table(const json* outliers) {
  if (!outliers || !outliers->is_array() || outliers->empty())
    return "<p>No position was down-weighted by the robust loss.</p>\n";
  Html h;
  h << "<div class=\"wide\"><table><caption>Outliers: positions the robust loss "
       "down-weighted</caption><thead>"
       "<tr><th class=\"num\">position</th><th>phase</th><th>mounting</th><th class=\"num\">line</th>"
       "<th class=\"num\">normalised residual</th><th class=\"num\">weight</th></tr></thead><tbody>";
  for (const json& o : *outliers) {
    auto num = [&](const char* key, int decimals) {
      const auto v = number(get(&o, {key}));
      return v ? fx(*v, decimals) : std::string(kDash);
    };
    h << "<tr>" << num_td(num("position", 0)) << td(esc(text(get(&o, {"phase"})).value_or(kDash)))
      << td(esc(text(get(&o, {"mounting"})).value_or(kDash))) << num_td(num("line", 0))
      << num_td(num("normalised_residual", kRatio)) << num_td(num("weight", kWeight)) << "</tr>";
  }
  h << "</tbody></table></div>\n";
  return std::move(h.s);
}

/// The joint method's section, when the file has quality.joint.
std::string joint_section(const Context& c) {
  const json* j = c.joint;
  if (!j) return {};
  Html h;
  h << "<section id=\"joint\"><h2>Joint fit</h2>\n<p>The calibration was estimated as one weighted "
       "least-squares problem over the static positions of the session, every parameter at once; the "
       "solver's "
       "summary as the calibration file reports it.</p>\n";
  const std::string termination = text(get(j, {"termination"})).value_or("");
  if (!termination.empty() && termination != "CONVERGENCE" && termination != "USER_SUCCESS")
    h << "<p class=\"note\">The solver ended with " << esc(termination)
      << ", not with convergence: the parameters may not be a solution.</p>\n";
  h << joint_summary_table(j);
  if (const json* s = get(j, {"soft_iron"}); s && s->is_boolean() && s->get<bool>())
    h << "<p class=\"note\">Soft iron was fitted: T is a general 3\u00d73 matrix. Soft iron fixed to the "
         "body cannot be told apart from the sensitivities and the sensor axes with magnetometer data alone, "
         "so the split of T into sensitivities (Mk), axes (Mo) and soft iron (S) shown under Parameters is "
         "not separable: only T as a whole, and the headings it gives, are determined.</p>\n";
  h << "<h3>Platform errors</h3>\n<p>Estimated: " << code_list(get(j, {"platform_freed"}), "none")
    << ". Held at the assumed value: " << code_list(get(j, {"platform_held"}), "none")
    << " (the calibration's notes say why). Mountings in the session: "
    << code_list(get(j, {"mountings"}), kDash) << ".</p>\n";
  h << extra_parameters_table(c);
  h << "<h3>Outliers</h3>\n" << outliers_table(get(j, {"outliers"}));
  h << "</section>\n";
  return std::move(h.s);
}

std::string parameters_section(const Context& c) {
  Html h;
  h << "<section id=\"parameters\"><h2>Parameters</h2>\n<p>The calibration's parameters with their standard "
       "errors "
       "(1\u03c3) as its file reports them";
  if (!c.quality) h << " (this file has no <code>quality</code> section, so no standard errors are shown)";
  h << "."
    << (c.truth ? " The truth's values are beside, with the error in units of the standard error." : "")
    << "</p>\n";
  h << magnetometer_table(c) << axes_table(c) << field_table(c) << accelerometer_table(c) << quality_table(c)
    << sweeps_table(c);
  if (!c.joint) h << extra_parameters_table(c);  // otherwise in the joint fit's section
  h << correlation_note(c);
  h << "</section>\n";
  return std::move(h.s);
}

// ---- error budget and provenance
// ---------------------------------------------------------------------------------

std::string budget_section(const ErrorBudget* budget) {
  Html h;
  h << "<section id=\"budget\"><h2>Error budget</h2>\n";
  if (!budget) {
    h << "<p>No error budget in this report: it needs the calibration's standard errors (the "
         "<code>quality</code> "
         "section of a calibration file).</p>\n</section>\n";
    return std::move(h.s);
  }
  const ErrorBudget& b = *budget;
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
      << num_td(fx(r.predicted_rms_deg, kDeg)) << num_td(fx(r.measured_rms_deg, kDeg))
      << num_td(fx(r.predicted_max_deg, kDeg)) << num_td(fx(r.measured_max_deg, kDeg))
      << td(esc(to_string(r.dominant))) << "</tr>";
  h << "<tr class=\"total\">" << td("all positions") << num_td(kDash) << num_td(fx(b.predicted_rms_deg, kDeg))
    << num_td(fx(b.measured_rms_deg, kDeg)) << num_td(kDash) << num_td(kDash)
    << td(esc(to_string(b.dominant))) << "</tr></tbody></table></div>\n";
  h << "<div class=\"wide\"><table><caption>Predicted RMS contribution of each error group "
       "(deg)</caption><thead><tr>"
       "<th>attitude</th>";
  for (int g = 0; g < kBudgetGroupCount; ++g)
    h << "<th class=\"num\">" << esc(to_string(BudgetGroup(g))) << "</th>";
  h << "</tr></thead><tbody>";
  for (const BudgetRow& r : b.rows) {
    h << "<tr>" << td(esc(attitude_label(r.pitch_deg, r.roll_deg)));
    for (int g = 0; g < kBudgetGroupCount; ++g) h << num_td(fx(r.group_rms_deg[std::size_t(g)], kDegFine));
    h << "</tr>";
  }
  h << "</tbody></table></div>\n";
  h << "</section>\n";
  return std::move(h.s);
}

/// "eval 24, cal 42": the session's positions per phase, in order of first appearance.
std::string positions_per_phase(const std::vector<PositionGroup>& groups) {
  std::map<std::string, int> phase_count;
  std::vector<std::string> order;
  for (const auto& g : groups) {
    if (!phase_count.count(g.phase)) order.push_back(g.phase);
    ++phase_count[g.phase];
  }
  std::string phases;
  for (const auto& p : order)
    phases +=
        (phases.empty() ? "" : ", ") + esc(p.empty() ? "(no phase)" : p) + fmt::format(" {}", phase_count[p]);
  return phases;
}

std::string provenance_section(const Context& c, const std::vector<FigureFiles>& figures) {
  const ReportInput& in = c.in;
  Html h;
  h << "<section id=\"provenance\"><h2>Provenance</h2>\n<div class=\"wide\"><table "
       "class=\"kv\"><caption>Files and programs</caption><tbody>";
  auto prow = [&](const std::string& k, const std::string& v_html) {
    h << "<tr><th>" << k << "</th>" << td(v_html) << "</tr>";
  };
  prow("report made by", "compasscal " + esc(kVersion));
  prow("calibration file", "<code>" + esc(in.cal_source.empty() ? "(unnamed)" : in.cal_source) + "</code>");
  if (!c.cal.name.empty()) prow("calibration name", esc(c.cal.name));
  prow("calibration method", c.method.empty() ? std::string(kDash) : esc(c.method));
  if (const json* src = get(&c.cj, {"source"}); src && src->is_object())
    for (const auto& [k, v] : src->items()) prow("calibration source: " + esc(k), esc(json_scalar_text(v)));
  prow("session file",
       "<code>" + esc(in.session_source.empty() ? "(unnamed)" : in.session_source) + "</code>");
  prow("session contents",
       fmt::format("{} readings at {} positions; positions per phase: {}", c.session.readings.size(),
                   c.groups.size(), positions_per_phase(c.groups)));
  for (const auto& [k, v] : c.session.metadata) prow("session metadata: " + esc(k), esc(v));
  prow("truth",
       in.truth_source.empty() ? (c.truth ? "given" : "none") : "<code>" + esc(in.truth_source) + "</code>");
  prow("evaluation", fmt::format("{} positions, {}; reference: {}", c.ev.positions.size(),
                                 c.ev.used_eval_phase ? "the session's eval phase (never used for fitting)"
                                                      : "every position of the session in mounting 0",
                                 c.reference_html));
  std::string links;
  for (const FigureFiles& f : figures)
    links += (links.empty() ? "" : ", ") + fmt::format("<a href=\"{0}\">{0}</a>", esc(f.csv_name));
  prow("figure data", links);
  h << "</tbody></table></div>\n";
  for (const char* key : {"assumptions", "notes"}) {
    const json* list = get(&c.cj, {key});
    if (!list || !list->is_array() || list->empty()) continue;
    h << "<h3>"
      << (std::string(key) == "assumptions" ? "Assumptions of the calibration" : "Notes of the calibration")
      << "</h3><ul class=\"plain\">";
    for (const json& a : *list) h << "<li>" << esc(json_scalar_text(a)) << "</li>";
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

ReportFiles make_report(const ReportInput& in, const std::string& stem) {
  assert(in.cal && in.session && in.evaluation);
  const Context c(in, stem);
  // In the order of kReportFigureNames.
  const std::vector<FigureFiles> figures = {response_figure(c), level_heading_figure(c),
                                            attitude_heading_figure(c), pitch_roll_figure(c),
                                            deviation_figure(c)};
  ReportFiles files;
  for (const FigureFiles& f : figures) files.csv.emplace_back(f.csv_name, f.csv);
  files.html = page_head(c) + certificate_section(in.verdict) + summary_section(c) +
               figures_section(figures) + separation_section(c) + deviation_section(c.ev) +
               parameters_section(c) + joint_section(c) + budget_section(in.budget) +
               provenance_section(c, figures) + kFooter;
  return files;
}

}  // namespace compasscal::report
