#include "svg_plot.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

namespace compasscal::report {

namespace {

// Okabe & Ito (2008), "Color universal design": blue, vermillion, bluish green, orange, reddish purple, sky
// blue, black. Their yellow is left out: it cannot be read on white.
constexpr const char* kPalette[kPaletteSize] = {"#0072B2", "#D55E00", "#009E73", "#E69F00",
                                                "#CC79A7", "#56B4E9", "#000000"};

constexpr const char* kFont = "'DejaVu Sans', 'Liberation Sans', Arial, Helvetica, sans-serif";
constexpr double kTickFont = 12.0, kLabelFont = 13.0, kTitleFont = 15.0, kLegendFont = 12.0;
constexpr double kLegendRow = 19.0, kSwatch = 30.0;

/// Number of code points of UTF-8 text: the width estimate counts characters, not bytes.
std::size_t text_length(std::string_view s) {
  std::size_t n = 0;
  for (unsigned char c : s) n += (c & 0xC0u) != 0x80u;
  return n;
}

/// Estimated width of text in a sans-serif font of size `px` (average glyph about 0.6 em).
double text_width(std::string_view s, double px) {
  return double(text_length(s)) * px * 0.6;
}

std::string num(double v) {
  std::string s = fmt::format("{:.2f}", v);
  if (s == "-0.00") s = "0.00";
  return s;
}

bool finite(const Point& p) {
  return std::isfinite(p.x) && std::isfinite(p.y);
}

struct Range {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -std::numeric_limits<double>::infinity();
  bool empty() const { return !(lo <= hi); }
  void add(double v) {
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
};

/// The ticks of one axis: its fixed ends where given, the data's otherwise.
Ticks axis_ticks(const Axis& axis, Range data) {
  if (data.empty()) data = Range{0.0, 1.0};
  const double lo = axis.min.value_or(data.lo), hi = axis.max.value_or(data.hi);
  Ticks t = nice_ticks(lo, hi, axis.target_ticks, axis.step);
  if (axis.min || axis.max) {
    if (axis.min) t.lo = *axis.min;
    if (axis.max) t.hi = *axis.max;
    if (t.hi <= t.lo) t = nice_ticks(t.lo, t.lo, axis.target_ticks, axis.step);
    const double eps = 1e-9 * t.step;
    std::erase_if(t.values, [&](double v) { return v < t.lo - eps || v > t.hi + eps; });
  }
  return t;
}

void marker_svg(std::string& out, Marker m, double cx, double cy) {
  constexpr double s = 4.6;
  auto poly = [&](std::initializer_list<Point> pts) {
    out += "<polygon points=\"";
    bool first = true;
    for (const Point& p : pts) {
      out += fmt::format("{}{},{}", first ? "" : " ", num(cx + p.x), num(cy + p.y));
      first = false;
    }
    out += "\"/>";
  };
  auto regular = [&](int n, double r_out, double r_in) {
    out += "<polygon points=\"";
    const int k = r_in > 0 ? 2 * n : n;
    for (int i = 0; i < k; ++i) {
      const double r = (r_in > 0 && i % 2 == 1) ? r_in : r_out;
      const double a = -std::numbers::pi / 2 + 2 * std::numbers::pi * i / k;
      out += fmt::format("{}{},{}", i ? " " : "", num(cx + r * std::cos(a)), num(cy + r * std::sin(a)));
    }
    out += "\"/>";
  };
  switch (m) {
    case Marker::kCircle:
      out += fmt::format("<circle cx=\"{}\" cy=\"{}\" r=\"{}\"/>", num(cx), num(cy), num(s * 0.9));
      break;
    case Marker::kSquare:
      out += fmt::format("<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\"/>", num(cx - s * 0.8),
                         num(cy - s * 0.8), num(s * 1.6), num(s * 1.6));
      break;
    case Marker::kTriangleUp:
      poly({{0, -s * 1.1}, {s, s * 0.75}, {-s, s * 0.75}});
      break;
    case Marker::kTriangleDown:
      poly({{0, s * 1.1}, {s, -s * 0.75}, {-s, -s * 0.75}});
      break;
    case Marker::kDiamond:
      poly({{0, -s * 1.15}, {s * 0.85, 0}, {0, s * 1.15}, {-s * 0.85, 0}});
      break;
    case Marker::kPlus:
      out += fmt::format("<path class=\"stroke\" d=\"M{} {}H{}M{} {}V{}\"/>", num(cx - s), num(cy),
                         num(cx + s), num(cx), num(cy - s), num(cy + s));
      break;
    case Marker::kCross:
      out += fmt::format("<path class=\"stroke\" d=\"M{} {}L{} {}M{} {}L{} {}\"/>", num(cx - s * 0.8),
                         num(cy - s * 0.8), num(cx + s * 0.8), num(cy + s * 0.8), num(cx - s * 0.8),
                         num(cy + s * 0.8), num(cx + s * 0.8), num(cy - s * 0.8));
      break;
    case Marker::kStar:
      regular(5, s * 1.25, s * 0.55);
      break;
    case Marker::kPentagon:
      regular(5, s * 1.0, 0.0);
      break;
  }
}

Marker marker_of(int index) {
  return Marker(((index % kMarkerCount) + kMarkerCount) % kMarkerCount);
}

bool has_line(SeriesStyle s) {
  return s != SeriesStyle::kMarkers;
}
bool has_markers(SeriesStyle s) {
  return s != SeriesStyle::kLine;
}

/// One series' group: the line (split at non-finite points) and the markers.
void series_svg(std::string& out, const Series& s, int index, double line_width, auto&& to_px) {
  const char* colour = palette_colour(index);
  const Marker m = marker_of(index);
  const bool stroked_marker = m == Marker::kPlus || m == Marker::kCross;
  out += fmt::format("<g class=\"series\" data-name=\"{}\">", xml_escape(s.name));
  if (has_line(s.style)) {
    std::string d;
    bool pen_down = false;
    for (const Point& p : s.points) {
      if (!finite(p)) {
        pen_down = false;
        continue;
      }
      const Point q = to_px(p);
      d += fmt::format("{}{} {}", pen_down ? "L" : "M", num(q.x), num(q.y));
      pen_down = true;
    }
    if (!d.empty())
      out += fmt::format(
          "<path d=\"{}\" fill=\"none\" stroke=\"{}\" stroke-width=\"{}\" stroke-linejoin=\"round\"{}/>", d,
          colour, num(line_width), s.dashed ? " stroke-dasharray=\"6 4\"" : "");
  }
  if (has_markers(s.style)) {
    if (stroked_marker)
      out += fmt::format("<g fill=\"none\" stroke=\"{}\" stroke-width=\"2\">", colour);
    else
      out += fmt::format("<g fill=\"{}\" stroke=\"#ffffff\" stroke-width=\"0.7\">", colour);
    for (const Point& p : s.points) {
      if (!finite(p)) continue;
      const Point q = to_px(p);
      marker_svg(out, m, q.x, q.y);
    }
    out += "</g>";
  }
  out += "</g>";
}

/// The legend swatch of a series at (x, y): a short line and/or its marker.
void swatch_svg(std::string& out, const Series& s, int index, double x, double y) {
  const char* colour = palette_colour(index);
  if (has_line(s.style))
    out += fmt::format("<path d=\"M{} {}H{}\" stroke=\"{}\" stroke-width=\"1.8\"{}/>", num(x), num(y),
                       num(x + kSwatch), colour, s.dashed ? " stroke-dasharray=\"6 4\"" : "");
  if (has_markers(s.style)) {
    const Marker m = marker_of(index);
    if (m == Marker::kPlus || m == Marker::kCross)
      out += fmt::format("<g fill=\"none\" stroke=\"{}\" stroke-width=\"2\">", colour);
    else
      out += fmt::format("<g fill=\"{}\" stroke=\"#ffffff\" stroke-width=\"0.7\">", colour);
    marker_svg(out, m, x + kSwatch / 2, y);
    out += "</g>";
  }
}

}  // namespace

const char* palette_colour(int index) {
  return kPalette[((index % kPaletteSize) + kPaletteSize) % kPaletteSize];
}

double nice_step(double raw_step) {
  if (!(raw_step > 0) || !std::isfinite(raw_step)) return 1.0;
  const double mag = std::pow(10.0, std::floor(std::log10(raw_step)));
  for (double f : {1.0, 2.0, 5.0, 10.0})
    if (f * mag >= raw_step * (1 - 1e-12)) return f * mag;
  return 10.0 * mag;
}

Ticks nice_ticks(double lo, double hi, int target_intervals, std::optional<double> fixed_step) {
  if (!std::isfinite(lo) || !std::isfinite(hi)) lo = 0.0, hi = 1.0;
  if (hi < lo) std::swap(lo, hi);
  const double scale = std::max({std::abs(lo), std::abs(hi), 1e-300});
  if (hi - lo <= 1e-12 * scale) {
    const double w = lo == 0.0 ? 1.0 : 0.1 * std::abs(lo);
    lo -= w;
    hi += w;
  }
  target_intervals = std::max(target_intervals, 1);
  double step = nice_step((hi - lo) / target_intervals);
  if (fixed_step && *fixed_step > 0 && std::isfinite(*fixed_step) && (hi - lo) / *fixed_step <= 1000.0)
    step = *fixed_step;
  Ticks t;
  t.step = step;
  const double k_lo = std::floor(lo / step + 1e-9), k_hi = std::ceil(hi / step - 1e-9);
  t.lo = k_lo * step;
  t.hi = std::max(k_hi, k_lo + 1) * step;
  for (double k = k_lo; k <= std::max(k_hi, k_lo + 1) + 0.5; k += 1.0) t.values.push_back(k * step);
  return t;
}

std::string format_tick(double value, double step) {
  int decimals = 0;
  if (step > 0 && std::isfinite(step)) {
    while (decimals < 12) {
      const double scaled = step * std::pow(10.0, decimals);
      if (std::abs(scaled - std::round(scaled)) < 1e-6 * std::max(1.0, std::abs(scaled))) break;
      ++decimals;
    }
  }
  if (std::abs(value) < 1e-9 * std::max(step, 1e-300)) value = 0.0;
  std::string s = fmt::format("{:.{}f}", value, decimals);
  if (s.find_first_not_of("-0.") == std::string::npos && s.front() == '-') s.erase(0, 1);
  return s;
}

std::string xml_escape(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (char c : text) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&#39;";
        break;
      default:
        // Control characters other than tab and newline are not allowed in XML 1.0.
        if (static_cast<unsigned char>(c) < 0x20 && c != '\t' && c != '\n')
          out += ' ';
        else
          out += c;
    }
  }
  return out;
}

namespace {

/// The geometry of a plot: ticks, margins and the legend's placement.
struct Layout {
  Ticks xt, yt;
  int n_points = 0;
  std::vector<int> entries;  ///< series with a legend entry
  double entry_w = 0.0;
  double top = 0.0, left = 0.0, right = 0.0, bottom = 0.0, bottom_axes = 0.0;
  LegendPlacement place = LegendPlacement::kNone;
  int legend_cols = 1, legend_rows = 0;
};

Layout layout(const Plot& plot, double W, double H) {
  Layout L;
  Range xr, yr;
  for (const Series& s : plot.series)
    for (const Point& p : s.points)
      if (finite(p)) {
        xr.add(p.x);
        yr.add(p.y);
        ++L.n_points;
      }
  L.xt = axis_ticks(plot.x, xr);
  L.yt = axis_ticks(plot.y, yr);

  for (int i = 0; i < int(plot.series.size()); ++i)
    if (!plot.series[std::size_t(i)].name.empty()) L.entries.push_back(i);
  double longest = 0.0;
  for (int i : L.entries)
    longest = std::max(longest, text_width(plot.series[std::size_t(i)].name, kLegendFont));
  L.entry_w = kSwatch + 8 + longest + 18;

  // Margins: room for the title, the tick labels and the axis labels.
  double widest_ytick = 0.0;
  for (double v : L.yt.values)
    widest_ytick = std::max(widest_ytick, text_width(format_tick(v, L.yt.step), kTickFont));
  L.top = plot.title.empty() ? 14.0 : 38.0;
  L.left = 14.0 + (plot.y.label.empty() ? 0.0 : kLabelFont + 8.0) + widest_ytick + 8.0;
  L.bottom_axes = 8.0 + kTickFont + 8.0 + (plot.x.label.empty() ? 0.0 : kLabelFont + 10.0) + 6.0;
  L.right = 18.0;

  L.place = L.entries.empty() ? LegendPlacement::kNone : plot.legend;
  const double plot_h_if_right = H - L.top - L.bottom_axes;
  if (L.place == LegendPlacement::kAuto) {
    const double plot_w_if_right = W - L.left - L.right - L.entry_w - 10;
    L.place = plot_w_if_right >= 0.62 * W && double(L.entries.size()) * kLegendRow <= plot_h_if_right
                  ? LegendPlacement::kRight
                  : LegendPlacement::kBelow;
  }
  L.bottom = L.bottom_axes;
  if (L.place == LegendPlacement::kRight) L.right += L.entry_w + 10;
  L.left = std::max(L.left, plot.min_margin_left);
  L.right = std::max(L.right, plot.min_margin_right);
  if (L.place == LegendPlacement::kBelow) {
    L.legend_cols = std::max(1, int((W - L.left - L.right) / L.entry_w));
    L.legend_cols = std::min(L.legend_cols, int(L.entries.size()));
    L.legend_rows = int((L.entries.size() + std::size_t(L.legend_cols) - 1) / std::size_t(L.legend_cols));
    L.bottom += 8.0 + L.legend_rows * kLegendRow;
  }
  return L;
}

}  // namespace

Plot::Margins Plot::margins(int width, int height) const {
  const Layout L = layout(*this, std::max(width, 120), std::max(height, 100));
  return {L.left, L.right};
}

void align_panels(std::vector<Plot*> panels, int width, int height) {
  Plot::Margins m;
  for (const Plot* p : panels) {
    const Plot::Margins q = p->margins(width, height);
    m.left = std::max(m.left, q.left);
    m.right = std::max(m.right, q.right);
  }
  for (Plot* p : panels) {
    p->min_margin_left = m.left;
    p->min_margin_right = m.right;
  }
}

namespace {

/// The axes' labels: x's below the plot area (px0..px1, py0..py1), y's turned at its left.
void axis_labels_svg(std::string& out, const Plot& plot, double px0, double px1, double py0, double py1) {
  if (!plot.x.label.empty())
    out += fmt::format(
        "<text x=\"{}\" y=\"{}\" font-size=\"{}\" text-anchor=\"middle\" fill=\"#222222\">{}</text>",
        num((px0 + px1) / 2), num(py1 + 8 + kTickFont + 10 + kLabelFont), kLabelFont,
        xml_escape(plot.x.label));
  if (!plot.y.label.empty()) {
    const double lx = 14.0 + kLabelFont * 0.8, ly = (py0 + py1) / 2;
    out += fmt::format(
        "<text x=\"{0}\" y=\"{1}\" font-size=\"{2}\" text-anchor=\"middle\" fill=\"#222222\" "
        "transform=\"rotate(-90 {0} {1})\">{3}</text>",
        num(lx), num(ly), kLabelFont, xml_escape(plot.y.label));
  }
}

/// The legend, outside the plot area (px0..px1, from py0 down): at its right or below it, as the layout
/// places it.
void legend_svg(std::string& out, const Plot& plot, const Layout& L, double H, double px0, double px1,
                double py0) {
  const std::vector<int>& entries = L.entries;
  const LegendPlacement place = L.place;
  const double bottom = L.bottom, bottom_axes = L.bottom_axes, entry_w = L.entry_w;
  const int legend_cols = L.legend_cols;
  if (place == LegendPlacement::kRight || place == LegendPlacement::kBelow) {
    out += fmt::format("<g class=\"legend\" font-size=\"{}\" fill=\"#222222\">", kLegendFont);
    for (std::size_t k = 0; k < entries.size(); ++k) {
      const int i = entries[k];
      const Series& s = plot.series[std::size_t(i)];
      double ex, ey;
      if (place == LegendPlacement::kRight) {
        ex = px1 + 14;
        ey = py0 + 8 + double(k) * kLegendRow;
      } else {
        const std::size_t row = k / std::size_t(legend_cols), col = k % std::size_t(legend_cols);
        ex = px0 + double(col) * entry_w;
        ey = H - bottom + bottom_axes + 6 + double(row) * kLegendRow + kLegendRow / 2;
      }
      swatch_svg(out, s, s.style_index >= 0 ? s.style_index : i, ex, ey);
      out += fmt::format("<text x=\"{}\" y=\"{}\">{}</text>", num(ex + kSwatch + 8),
                         num(ey + kLegendFont * 0.35), xml_escape(s.name));
    }
    out += "</g>";
  }
}

}  // namespace

std::string Plot::to_svg(int width, int height) const {
  const double W = std::max(width, 120), H = std::max(height, 100);
  const Layout L = layout(*this, W, H);
  const Ticks& xt = L.xt;
  const Ticks& yt = L.yt;
  const double top = L.top, left = L.left, right = L.right, bottom = L.bottom;
  const int n_points = L.n_points;
  const double px0 = left, px1 = std::max(left + 40.0, W - right);
  const double py0 = top, py1 = std::max(top + 40.0, H - bottom);

  auto to_px = [&](const Point& p) {
    return Point{px0 + (p.x - xt.lo) / (xt.hi - xt.lo) * (px1 - px0),
                 py1 - (p.y - yt.lo) / (yt.hi - yt.lo) * (py1 - py0)};
  };

  std::string out;
  out.reserve(16384);
  out += fmt::format(
      "<svg class=\"plot\" width=\"{0}\" height=\"{1}\" viewBox=\"0 0 {0} {1}\" role=\"img\" "
      "aria-labelledby=\"{2}-title\" "
      "font-family=\"{3}\">",
      int(W), int(H), xml_escape(id), kFont);
  out += fmt::format("<title id=\"{}-title\">{}</title>", xml_escape(id),
                     xml_escape(title.empty() ? id : title));
  out += fmt::format(
      "<defs><clipPath id=\"{}-clip\"><rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\"/></clipPath></defs>",
      xml_escape(id), num(px0 - 7), num(py0 - 7), num(px1 - px0 + 14), num(py1 - py0 + 14));
  out += fmt::format("<rect x=\"0\" y=\"0\" width=\"{}\" height=\"{}\" fill=\"#ffffff\"/>", int(W), int(H));
  if (!title.empty())
    out += fmt::format(
        "<text x=\"{}\" y=\"{}\" font-size=\"{}\" font-weight=\"bold\" fill=\"#222222\">{}</text>", num(px0),
        num(top - 16), kTitleFont, xml_escape(title));

  // Gridlines and tick labels.
  out += "<g class=\"grid\" stroke=\"#e3e3e3\" stroke-width=\"1\">";
  for (double v : xt.values) {
    const double X = to_px({v, yt.lo}).x;
    out += fmt::format("<path d=\"M{} {}V{}\"/>", num(X), num(py0), num(py1));
  }
  for (double v : yt.values) {
    const double Y = to_px({xt.lo, v}).y;
    out += fmt::format("<path d=\"M{} {}H{}\"/>", num(px0), num(Y), num(px1));
  }
  out += "</g>";
  if (yt.lo < 0 && yt.hi > 0) {
    const double Y = to_px({xt.lo, 0.0}).y;
    out += fmt::format("<path class=\"zero\" d=\"M{} {}H{}\" stroke=\"#9a9a9a\" stroke-width=\"1\"/>",
                       num(px0), num(Y), num(px1));
  }
  out += fmt::format("<g class=\"ticks\" font-size=\"{}\" fill=\"#333333\">", kTickFont);
  for (double v : xt.values) {
    const double X = to_px({v, yt.lo}).x;
    out += fmt::format("<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{}</text>", num(X),
                       num(py1 + 8 + kTickFont), xml_escape(format_tick(v, xt.step)));
  }
  for (double v : yt.values) {
    const double Y = to_px({xt.lo, v}).y;
    out += fmt::format("<text x=\"{}\" y=\"{}\" text-anchor=\"end\">{}</text>", num(px0 - 7),
                       num(Y + kTickFont * 0.35), xml_escape(format_tick(v, yt.step)));
  }
  out += "</g>";
  out += fmt::format(
      "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"#555555\" "
      "stroke-width=\"1\"/>",
      num(px0), num(py0), num(px1 - px0), num(py1 - py0));
  axis_labels_svg(out, *this, px0, px1, py0, py1);

  // Data.
  out += fmt::format("<g class=\"data\" clip-path=\"url(#{}-clip)\">", xml_escape(id));
  for (int i = 0; i < int(series.size()); ++i) {
    const Series& s = series[std::size_t(i)];
    series_svg(out, s, s.style_index >= 0 ? s.style_index : i, line_width, to_px);
  }
  out += "</g>";
  if (n_points == 0)
    out += fmt::format(
        "<text x=\"{}\" y=\"{}\" font-size=\"{}\" text-anchor=\"middle\" fill=\"#666666\">{}</text>",
        num((px0 + px1) / 2), num((py0 + py1) / 2), kLabelFont, xml_escape(empty_message));

  legend_svg(out, *this, L, H, px0, px1, py0);
  out += "</svg>";
  return out;
}

}  // namespace compasscal::report
