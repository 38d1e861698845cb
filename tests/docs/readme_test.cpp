// The README shows what the code does: its C++ example is the marked part of examples/headings/main.cpp, and
// its demo excerpt is printed, line for line, by `compasscal demo`.
#include "support/cli.hpp"
#include "support/text.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <string>
#include <vector>

namespace compasscal {
namespace {

std::vector<std::string> source_lines(const std::string& relative) {
  return test::lines_of(test::slurp(std::filesystem::path(COMPASSCAL_SOURCE_DIR) / relative));
}

/// The lines of the fenced block that follows the line starting with `marker` (empty when there is none).
std::vector<std::string> fenced_block_after(const std::vector<std::string>& lines,
                                            const std::string& marker) {
  auto it =
      std::find_if(lines.begin(), lines.end(), [&](const std::string& l) { return l.starts_with(marker); });
  if (it == lines.end() || ++it == lines.end() || !it->starts_with("```")) return {};
  std::vector<std::string> block;
  for (++it; it != lines.end() && !it->starts_with("```"); ++it) block.push_back(*it);
  return block;
}

TEST(Readme, CppExampleIsTheHeadingsExample) {
  const std::vector<std::string> readme = fenced_block_after(source_lines("README.md"), "<!-- cpp-example:");
  ASSERT_FALSE(readme.empty()) << "README.md has no C++ block after <!-- cpp-example: ... -->";
  const std::vector<std::string> example = source_lines("examples/headings/main.cpp");
  const auto begin = std::find(example.begin(), example.end(), "  // README: begin");
  const auto end = std::find(example.begin(), example.end(), "  // README: end");
  ASSERT_TRUE(begin != example.end() && end != example.end() && begin < end);
  std::vector<std::string> expected;
  for (auto it = begin + 1; it != end; ++it) expected.push_back(it->starts_with("  ") ? it->substr(2) : *it);
  EXPECT_EQ(readme, expected) << "copy the lines between the README markers of examples/headings/main.cpp, "
                                 "two spaces of indentation removed, into README.md";
}

TEST(Readme, DemoExcerptIsWhatTheDemoPrints) {
  const std::vector<std::string> excerpt = fenced_block_after(source_lines("README.md"), "<!-- demo-excerpt");
  ASSERT_GE(excerpt.size(), 3u) << "README.md has no demo excerpt after <!-- demo-excerpt ... -->";
  test::ScratchDir dir;
  const test::CliResult r = test::run_cli("demo --out demo", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const std::vector<std::string> printed = test::lines_of(r.out);
  const auto at = std::search(printed.begin(), printed.end(), excerpt.begin(), excerpt.end());
  EXPECT_TRUE(at != printed.end()) << "the README's demo excerpt is not what `compasscal demo` prints now; "
                                      "it prints:\n"
                                   << r.out;
}

}  // namespace
}  // namespace compasscal
