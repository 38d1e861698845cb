// The SVG plot builder (src/report/svg_plot.hpp): 1-2-5 ticks, tick labels, XML escaping, the
// legend present and outside the plot area, distinct series styles, and well-formed output (balanced tags,
// escaped text).

#include "report/svg_plot.hpp"

#include <gtest/gtest.h>

#include "support/html.hpp"
#include "support/text.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <regex>
#include <set>
#include <string>
#include <vector>

namespace compasscal::report {
namespace {

using compasscal::test::contains;
namespace html = compasscal::test::html;

/// The texts of the <text> elements of an SVG, entities decoded.
std::vector<std::string> texts(const html::Element& svg) {
  std::vector<std::string> out;
  for (const html::Element* t : html::by_tag(svg, "text")) out.push_back(html::text(*t));
  return out;
}

bool has(const std::vector<std::string>& v, const std::string& x) {
  return std::find(v.begin(), v.end(), x) != v.end();
}

/// Whether an element under `e` has the class `cls`.
bool has_class(const html::Element& e, const std::string& cls) {
  return !html::find_all(e, [&](const html::Element& n) { return n.has_class(cls); }).empty();
}

Plot simple_plot() {
  Plot p;
  p.id = "t";
  p.title = "Heading error <raw> & \"all\"";
  p.x.label = "heading (deg)";
  p.y.label = "error (deg)";
  p.series.push_back({"raw", {{0, 1.5}, {90, -2.0}, {180, 0.5}}, SeriesStyle::kLineMarkers, -1, false});
  p.series.push_back({"a < b", {{0, 0.1}, {90, 0.2}, {180, -0.1}}, SeriesStyle::kMarkers, -1, false});
  return p;
}

/// The x, y attributes of each element that has both, in the order they appear.
std::vector<std::pair<double, double>> text_positions(const std::string& svg) {
  std::vector<std::pair<double, double>> out;
  static const std::regex text(R"re(<text x="([-0-9.]+)" y="([-0-9.]+)")re");
  for (auto it = std::sregex_iterator(svg.begin(), svg.end(), text); it != std::sregex_iterator(); ++it)
    out.emplace_back(std::stod((*it)[1]), std::stod((*it)[2]));
  return out;
}

struct Frame {
  double x = 0, y = 0, w = 0, h = 0;
};
Frame plot_frame(const std::string& svg) {
  static const std::regex frame(
      R"re(<rect x="([-0-9.]+)" y="([-0-9.]+)" width="([-0-9.]+)" height="([-0-9.]+)" fill="none" stroke="#555555")re");
  std::smatch m;
  EXPECT_TRUE(std::regex_search(svg, m, frame));
  if (m.empty()) return {};
  return {std::stod(m[1]), std::stod(m[2]), std::stod(m[3]), std::stod(m[4])};
}

// ---- ticks
// ---------------------------------------------------------------------------------------------------------

TEST(NiceStep, IsTheSmallestOneTwoFiveAtLeastTheRawStep) {
  EXPECT_DOUBLE_EQ(nice_step(1.0), 1.0);
  EXPECT_DOUBLE_EQ(nice_step(1.1), 2.0);
  EXPECT_DOUBLE_EQ(nice_step(2.0), 2.0);
  EXPECT_DOUBLE_EQ(nice_step(2.5), 5.0);
  EXPECT_DOUBLE_EQ(nice_step(7.0), 10.0);
  EXPECT_DOUBLE_EQ(nice_step(0.3), 0.5);
  EXPECT_NEAR(nice_step(0.0012), 0.002, 1e-15);
  EXPECT_DOUBLE_EQ(nice_step(650.0), 1000.0);
}

TEST(NiceTicks, CoverTheRangeWithWholeStepsOfOneTwoOrFive) {
  const std::pair<double, double> ranges[] = {{-0.18, 0.21}, {0, 1},        {-3612, 3544}, {0.0012, 0.0091},
                                              {17, 23},      {-1e-3, 2e-4}, {-20, 20}};
  for (auto [lo, hi] : ranges) {
    SCOPED_TRACE(testing::Message() << lo << " .. " << hi);
    const Ticks t = nice_ticks(lo, hi, 6);
    EXPECT_LE(t.lo, lo);
    EXPECT_GE(t.hi, hi);
    const double mantissa = t.step / std::pow(10.0, std::floor(std::log10(t.step)));
    EXPECT_TRUE(std::abs(mantissa - 1) < 1e-9 || std::abs(mantissa - 2) < 1e-9 ||
                std::abs(mantissa - 5) < 1e-9)
        << "step " << t.step;
    ASSERT_GE(t.values.size(), 2u);
    EXPECT_LE(t.values.size(), 13u);
    EXPECT_NEAR(t.values.front(), t.lo, 1e-12 * std::max(1.0, std::abs(t.lo)));
    EXPECT_NEAR(t.values.back(), t.hi, 1e-12 * std::max(1.0, std::abs(t.hi)));
    for (std::size_t k = 1; k < t.values.size(); ++k)
      EXPECT_NEAR(t.values[k] - t.values[k - 1], t.step, 1e-9 * t.step);
    // Whole multiples of the step.
    for (double v : t.values) EXPECT_NEAR(v / t.step, std::round(v / t.step), 1e-6);
  }
}

TEST(NiceTicks, ExamplesOfTheReport) {
  const Ticks e = nice_ticks(-0.18, 0.21, 6);
  EXPECT_DOUBLE_EQ(e.step, 0.1);
  EXPECT_NEAR(e.lo, -0.2, 1e-12);
  EXPECT_NEAR(e.hi, 0.3, 1e-12);
  const Ticks lsb = nice_ticks(-3612, 3544, 6);
  EXPECT_DOUBLE_EQ(lsb.step, 2000.0);
  EXPECT_DOUBLE_EQ(lsb.lo, -4000.0);
  EXPECT_DOUBLE_EQ(lsb.hi, 4000.0);
}

TEST(NiceTicks, FixedStepForHeadings) {
  const Ticks t = nice_ticks(0, 360, 6, 45.0);
  EXPECT_DOUBLE_EQ(t.step, 45.0);
  ASSERT_EQ(t.values.size(), 9u);
  EXPECT_DOUBLE_EQ(t.values[2], 90.0);
  EXPECT_DOUBLE_EQ(t.values.back(), 360.0);
}

TEST(NiceTicks, DegenerateAndReversedRanges) {
  const Ticks zero = nice_ticks(0, 0);
  EXPECT_LT(zero.lo, 0.0);
  EXPECT_GT(zero.hi, 0.0);
  const Ticks flat = nice_ticks(3269, 3269);
  EXPECT_LT(flat.lo, 3269.0);
  EXPECT_GT(flat.hi, 3269.0);
  const Ticks rev = nice_ticks(5, -5);
  EXPECT_LE(rev.lo, -5.0);
  EXPECT_GE(rev.hi, 5.0);
  const Ticks bad = nice_ticks(std::numeric_limits<double>::quiet_NaN(), 1.0);
  EXPECT_TRUE(std::isfinite(bad.lo) && std::isfinite(bad.hi));
}

TEST(FormatTick, AsManyDecimalsAsTheStepAndNoNegativeZero) {
  EXPECT_EQ(format_tick(45, 45), "45");
  EXPECT_EQ(format_tick(-2000, 1000), "-2000");
  EXPECT_EQ(format_tick(0.1, 0.05), "0.10");
  EXPECT_EQ(format_tick(0.25, 0.05), "0.25");
  EXPECT_EQ(format_tick(-0.2, 0.1), "-0.2");
  EXPECT_EQ(format_tick(-1e-17, 0.1), "0.0");
  EXPECT_EQ(format_tick(0.002, 0.002), "0.002");
}

// ---- text
// ----------------------------------------------------------------------------------------------------------

TEST(XmlEscape, EscapesTheFiveSpecialCharacters) {
  EXPECT_EQ(xml_escape("a<b & \"c\" 'd'>"), "a&lt;b &amp; &quot;c&quot; &#39;d&#39;&gt;");
  EXPECT_EQ(xml_escape("pitch 30\u00b0, roll -30\u00b0"), "pitch 30\u00b0, roll -30\u00b0");  // UTF-8 kept
  EXPECT_EQ(xml_escape(std::string("a\x01"
                                   "b")),
            "a b");  // no control characters
}

// ---- the plot
// ------------------------------------------------------------------------------------------------------

TEST(Plot, IsWellFormedWithTitleLabelsAndLegend) {
  const std::string svg = simple_plot().to_svg(640, 400);
  EXPECT_EQ(test::markup_problem(svg, test::Markup::kXml), "");
  EXPECT_EQ(svg.rfind("<svg", 0), 0u);
  const auto doc = html::parse(svg);
  const auto roots = html::by_tag(*doc, "svg");
  ASSERT_EQ(roots.size(), 1u);
  EXPECT_EQ(roots[0]->attribute("viewBox"), "0 0 640 400");
  // The title, escaped in the markup and whole in the text; the axis labels, the legend and its entries.
  EXPECT_TRUE(contains(html::text(*doc), "Heading error <raw> & \"all\""));
  EXPECT_FALSE(contains(svg, "<raw>"));
  EXPECT_TRUE(html::by_tag(*doc, "raw").empty());
  const std::vector<std::string> t = texts(*doc);
  EXPECT_TRUE(has(t, "heading (deg)"));
  EXPECT_TRUE(has(t, "error (deg)"));
  EXPECT_TRUE(has_class(*doc, "legend"));
  EXPECT_TRUE(has(t, "raw"));
  EXPECT_TRUE(has(t, "a < b"));
  EXPECT_TRUE(html::by_tag(*doc, "script").empty());
  EXPECT_FALSE(contains(svg, "http"));
  // Tick labels of the automatic y axis: -2 among them, as a number.
  bool minus_two = false;
  for (const std::string& label : t) {
    const std::vector<double> n = html::numbers(label);
    minus_two |=
        n.size() == 1 && n[0] == -2.0 && label.find_first_not_of("-0123456789.") == std::string::npos;
  }
  EXPECT_TRUE(minus_two);
}

TEST(Plot, LegendNeverOverlapsThePlotArea) {
  for (LegendPlacement place : {LegendPlacement::kAuto, LegendPlacement::kRight, LegendPlacement::kBelow}) {
    for (int width : {320, 640, 980}) {
      Plot p = simple_plot();
      p.legend = place;
      for (int k = 0; k < 7; ++k)
        p.series.push_back({"pitch -60\u00b0, roll -60\u00b0 series " + std::to_string(k),
                            {{0, double(k)}, {360, -double(k)}},
                            SeriesStyle::kLine,
                            -1,
                            false});
      const std::string svg = p.to_svg(width, 420);
      ASSERT_EQ(test::markup_problem(svg, test::Markup::kXml), "");
      const Frame f = plot_frame(svg);
      const std::size_t legend = svg.find("class=\"legend\"");
      ASSERT_NE(legend, std::string::npos);
      for (auto [x, y] : text_positions(svg.substr(legend))) {
        SCOPED_TRACE(testing::Message() << "width " << width << " legend text at " << x << ", " << y);
        EXPECT_TRUE(x > f.x + f.w || y > f.y + f.h);
      }
    }
  }
}

TEST(Plot, NoLegendWhenAskedOrUnnamed) {
  Plot p = simple_plot();
  EXPECT_TRUE(has_class(*html::parse(p.to_svg(640, 400)), "legend"));  // so that the checks below can fail
  p.legend = LegendPlacement::kNone;
  EXPECT_FALSE(has_class(*html::parse(p.to_svg(640, 400)), "legend"));
  for (auto& s : p.series) s.name.clear();
  p.legend = LegendPlacement::kAuto;
  EXPECT_FALSE(has_class(*html::parse(p.to_svg(640, 400)), "legend"));
}

TEST(Plot, SeriesGetDistinctColourAndMarkerPairs) {
  std::set<std::string> colours;
  for (int i = 0; i < kPaletteSize; ++i) colours.insert(palette_colour(i));
  EXPECT_EQ(colours.size(), std::size_t(kPaletteSize));
  std::set<std::pair<int, int>> styles;
  for (int i = 0; i < 12; ++i) styles.insert({i % kPaletteSize, i % kMarkerCount});
  EXPECT_EQ(styles.size(), 12u);
  // Nine series (the paper's attitudes) are drawn with nine different looks.
  Plot p;
  for (int i = 0; i < 9; ++i) {
    std::string name = "s";  // appended, not "s" + to_string(i): GCC 12's -Wrestrict misfires on that inlined
    name += std::to_string(i);
    p.series.push_back({name, {{0, double(i)}, {1, double(i)}}, SeriesStyle::kMarkers, -1, false});
  }
  const std::string svg = p.to_svg(800, 400);
  EXPECT_EQ(test::markup_problem(svg, test::Markup::kXml), "");
  for (int i = 0; i < kPaletteSize; ++i) EXPECT_TRUE(contains(svg, palette_colour(i)));
  const auto doc = html::parse(svg);
  for (const char* marker : {"circle", "rect", "polygon"})
    EXPECT_FALSE(html::by_tag(*doc, marker).empty()) << marker;
}

TEST(Plot, NonFinitePointsAreSkippedAndBreakTheLine) {
  Plot p;
  p.series.push_back(
      {"gap", {{0, 0}, {1, 1}, {2, std::nan("")}, {3, 0}, {4, 1}}, SeriesStyle::kLine, -1, false});
  const std::string svg = p.to_svg(400, 300);
  EXPECT_EQ(test::markup_problem(svg, test::Markup::kXml), "");
  EXPECT_FALSE(contains(svg, "nan"));
  EXPECT_FALSE(contains(svg, "inf"));
  // Two sub-paths: one "M" to start, one after the gap.
  const auto doc = html::parse(svg);
  const auto series = html::find_all(*doc, [](const html::Element& e) { return e.has_class("series"); });
  ASSERT_FALSE(series.empty());
  const auto paths = html::by_tag(*series[0], "path");
  ASSERT_FALSE(paths.empty());
  const std::string d = paths[0]->attribute("d");
  EXPECT_EQ(std::count(d.begin(), d.end(), 'M'), 2) << d;
}

TEST(Plot, EmptyPlotSaysSoAndFixedRangesAreKept) {
  Plot p;
  p.x.min = 0;
  p.x.max = 360;
  p.x.step = 45;
  p.empty_message = "no level positions";
  const std::string svg = p.to_svg(500, 300);
  EXPECT_EQ(test::markup_problem(svg, test::Markup::kXml), "");
  const std::vector<std::string> t = texts(*html::parse(svg));
  EXPECT_TRUE(has(t, "no level positions"));
  EXPECT_TRUE(has(t, "360"));
  EXPECT_TRUE(has(t, "315"));
  EXPECT_FALSE(has(t, "405"));
}

TEST(Plot, AlignedPanelsShareTheirPlotArea) {
  Plot a = simple_plot(), b = simple_plot();
  b.series[0].points = {{0, 3000}, {1, -3000}};
  b.series[0].name = "a much longer legend entry than the others";
  EXPECT_NE(a.margins(800, 400).left, b.margins(800, 400).left);
  align_panels({&a, &b}, 800, 400);
  const Frame fa = plot_frame(a.to_svg(800, 400)), fb = plot_frame(b.to_svg(800, 400));
  EXPECT_DOUBLE_EQ(fa.x, fb.x);
  EXPECT_DOUBLE_EQ(fa.w, fb.w);
}

}  // namespace
}  // namespace compasscal::report
