#pragma once
// A small SVG line and scatter plot builder for the calibration report (report/html_report.hpp): a title, two
// labelled axes with "nice" 1-2-5 ticks and gridlines, series drawn as lines, markers or both in a
// colour-blind- safe palette (Okabe and Ito, 2008) with distinct marker shapes, and a legend placed beside or
// below the plot area so that it never covers data. The output is an <svg> element for inline use in HTML5
// (no xmlns attribute, which HTML does not need; add xmlns="http://www.w3.org/2000/svg" to save it as a file
// of its own).
//
// Depends on the standard library and fmt only; all text is escaped for XML.

#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace compasscal::report {

struct Point {
  double x = 0.0;
  double y = 0.0;
};

enum class SeriesStyle { kLine, kMarkers, kLineMarkers };

/// Marker shapes, in the order series are given them.
enum class Marker { kCircle, kSquare, kTriangleUp, kDiamond, kTriangleDown, kPlus, kCross, kStar, kPentagon };
inline constexpr int kMarkerCount = 9;
/// Colours of the palette (Okabe-Ito without its yellow, which is unreadable on white).
inline constexpr int kPaletteSize = 7;
/// The palette colour `index % kPaletteSize`, as "#rrggbb".
const char* palette_colour(int index);

struct Series {
  std::string name;           ///< legend text; a series with an empty name has no legend entry
  std::vector<Point> points;  ///< non-finite coordinates break a line and are not drawn
  SeriesStyle style = SeriesStyle::kLineMarkers;
  int style_index = -1;  ///< colour and marker; -1: the series' position in Plot::series
  bool dashed = false;   ///< lines only
};

struct Axis {
  std::string label;          ///< with the unit, e.g. "heading error (deg)"
  std::optional<double> min;  ///< fixed range; otherwise from the data, widened to whole ticks
  std::optional<double> max;
  std::optional<double> step;  ///< fixed tick step (e.g. 45 for headings); otherwise 1-2-5
  int target_ticks = 6;        ///< about this many intervals when the step is automatic
};

enum class LegendPlacement { kAuto, kRight, kBelow, kNone };

struct Plot {
  std::string id = "plot";  ///< prefix of the SVG's element ids; must be unique within an HTML page
  std::string title;
  Axis x, y;
  std::vector<Series> series;
  LegendPlacement legend =
      LegendPlacement::kAuto;             ///< kAuto: right if it leaves the plot wide enough, else below
  std::string empty_message = "no data";  ///< drawn in the plot area when no series has a point
  double line_width = 1.8;                ///< px; thinner keeps many crossing series apart
  /// Least left and right margins of the plot area, px. Panels stacked in one figure line their axes up when
  /// each is given the larger of their margins() on each side.
  double min_margin_left = 0.0, min_margin_right = 0.0;

  struct Margins {
    double left = 0.0, right = 0.0;
  };
  /// The margins to_svg() would use at this size: room for the y tick labels and axis label on the left, for
  /// the legend on the right when it goes there.
  Margins margins(int width, int height) const;

  /// The plot as an SVG element of the given size in pixels (it scales with its viewBox).
  std::string to_svg(int width, int height) const;
};

/// Sets min_margin_left and min_margin_right of every panel to the largest margins() among them, so that
/// panels drawn at about that size and stacked have their plot areas aligned.
void align_panels(std::vector<Plot*> panels, int width, int height);

/// Tick positions covering [lo, hi]: step = 1, 2 or 5 x 10^k (or `fixed_step`), first and last ticks at whole
/// multiples of the step at or beyond lo and hi. A degenerate range (lo == hi) is widened around its value.
struct Ticks {
  double lo = 0.0, hi = 1.0, step = 1.0;
  std::vector<double> values;
};
/// The smallest 1-2-5 x 10^k at least `raw_step` (> 0).
double nice_step(double raw_step);
Ticks nice_ticks(double lo, double hi, int target_intervals = 6,
                 std::optional<double> fixed_step = std::nullopt);
/// A tick label: as many decimals as the step needs, never "-0".
std::string format_tick(double value, double step);

/// Text escaped for XML character data and attribute values (& < > " ').
std::string xml_escape(std::string_view text);

}  // namespace compasscal::report
