// The tests' own helpers: the tolerance assertions fail on a figure that drifted by 10 x either way (a guard
// that cannot fail is no guard), and the HTML reader finds elements, tables, cells and numbers.

#include "support/html.hpp"
#include "support/tolerance.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

namespace compasscal {
namespace {

TEST(Tolerance, ATenfoldDriftEitherWayFails) {
  constexpr double kMeasured = 0.61, kFactor = 1.3, kTenfold = 10.0;
  EXPECT_TRUE(test::within_factor(kMeasured, kMeasured, kFactor));
  EXPECT_TRUE(test::within_factor(kMeasured * 1.29, kMeasured, kFactor));
  EXPECT_TRUE(test::within_factor(kMeasured / 1.29, kMeasured, kFactor));
  EXPECT_FALSE(test::within_factor(kMeasured * kTenfold, kMeasured, kFactor));
  EXPECT_FALSE(test::within_factor(kMeasured / kTenfold, kMeasured, kFactor));
  EXPECT_FALSE(test::within_factor(0.0, kMeasured, kFactor));
  EXPECT_FALSE(test::within_factor(std::nan(""), kMeasured, kFactor));
  EXPECT_TRUE(test::at_most_factor(kMeasured / kTenfold, kMeasured, kFactor));
  EXPECT_FALSE(test::at_most_factor(kMeasured * kTenfold, kMeasured, kFactor));
  EXPECT_TRUE(test::within_of(0.95, 0.953, 0.03));
  EXPECT_FALSE(test::within_of(0.0953, 0.953, 0.03));
  const std::string message = test::within_factor(kMeasured * kTenfold, kMeasured, kFactor).message();
  EXPECT_NE(message.find("0.61"), std::string::npos) << message;
}

TEST(HtmlReader, FindsSectionsTablesCellsAndNumbers) {
  namespace html = test::html;
  const auto page = html::parse(
      "<!DOCTYPE html><html><head><meta charset=\"utf-8\"><style>td > b { x: 1 }</style></head><body>"
      "<section id=\"s\"><h2>A &amp; B</h2><p>Text <code>x</code>, &lt;y&gt;.</p>"
      "<table><caption>Field (deg)</caption><thead><tr><th>quantity</th><th class=\"num\">value</th></tr>"
      "</thead><tbody><tr><td>declination D</td><td class=\"num\">2.6952 \u00b1 0.0126</td></tr>"
      "<tr><td>count</td><td>252 / 31</td></tr><tr><td>tiny</td><td>-2.5e-07</td></tr></tbody></table>"
      "<figure id=\"figure-1\"><svg viewBox='0 0 1 1'><g class=\"legend x\"></g></svg><br></figure>"
      "</section></body></html>");
  const html::Element* s = html::by_id(*page, "s");
  ASSERT_NE(s, nullptr);
  EXPECT_EQ(s->tag, "section");
  EXPECT_EQ(html::text(*html::by_tag(*s, "h2")[0]), "A & B");
  EXPECT_EQ(html::text(*html::by_tag(*s, "p")[0]), "Text x, <y>.");
  const html::Table t = html::table(*page, "Field");
  EXPECT_EQ(t.caption, "Field (deg)");
  EXPECT_EQ(t.cell("declination D", "value"), "2.6952 \u00b1 0.0126");
  EXPECT_EQ(html::numbers(t.cell("declination D", "value")), (std::vector<double>{2.6952, 0.0126}));
  EXPECT_EQ(html::numbers(t.cell("count", "value")), (std::vector<double>{252, 31}));
  EXPECT_EQ(html::numbers(t.cell("tiny", "value")), (std::vector<double>{-2.5e-07}));
  EXPECT_EQ(t.cell("missing", "value"), "");
  EXPECT_TRUE(html::table(*page, "Nothing").rows.empty());
  const html::Element* fig = html::by_id(*page, "figure-1");
  ASSERT_NE(fig, nullptr);
  EXPECT_EQ(html::by_tag(*fig, "svg").size(), 1u);
  EXPECT_EQ(html::by_tag(*fig, "svg")[0]->attribute("viewBox"), "0 0 1 1");
  EXPECT_EQ(html::find_all(*fig, [](const html::Element& e) { return e.has_class("legend"); }).size(), 1u);
  EXPECT_LE(std::abs(2.6952 - 2.69524), html::half_unit(4));
  EXPECT_GT(std::abs(2.6952 - 2.6954), html::half_unit(4));
}

}  // namespace
}  // namespace compasscal
