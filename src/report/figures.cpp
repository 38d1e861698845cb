#include "figures.hpp"

#include "html_format.hpp"

#include "compasscal/core/phases.hpp"
#include "svg_plot.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <initializer_list>

namespace compasscal::report::detail {

namespace {

void figure(Html& h, const std::string& id, int number, const std::vector<std::string>& svgs,
            const std::string& caption_html, const std::string& csv_name) {
  h << "<figure id=\"" << id << "\">";
  for (const auto& svg : svgs) h << svg;
  h << fmt::format("<figcaption><b>Figure {}.</b> {} Data: <a href=\"{}\">{}</a>.</figcaption></figure>\n",
                   number, caption_html, esc(csv_name), esc(csv_name));
}

// ---- named sizes
// -------------------------------------------------------------------------------------------------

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

// ---- the data of the figures
// -------------------------------------------------------------------------------------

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
          cal_positions.size(), fixed(cal.field.declination_deg, kDegDecimals),
          fixed(cal.field.inclination_deg, kDegDecimals), general(cal.field.magnitude), esc(c.unit),
          kAxisHtml[0], fixed(rms[0], kLsbCoarseDecimals), kAxisHtml[1], fixed(rms[1], kLsbCoarseDecimals),
          kAxisHtml[2], fixed(rms[2], kLsbCoarseDecimals),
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
                           fixed(c.level_group->heading[s].max, kDegDecimals));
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
             ev.positions.size(), c.attitudes.size(), fixed(stats.max, kDegDecimals),
             fixed(stats.rms, kDegDecimals), c.reference_html),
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
             fixed(ev.pitch.max, kDegDecimals), fixed(ev.pitch.rms, kDegDecimals),
             fixed(ev.roll.max, kDegDecimals), fixed(ev.roll.rms, kDegDecimals), c.reference_html),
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
                                  fixed(card.residual_rms_deg, kDegDecimals));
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

}  // namespace

std::vector<FigureFiles> make_figures(const Context& c) {
  return {response_figure(c), level_heading_figure(c), attitude_heading_figure(c), pitch_roll_figure(c),
          deviation_figure(c)};
}

}  // namespace compasscal::report::detail
