// io/files: the output-file rules (docs/formats.md, "Output files") at the library level.

#include "compasscal/io/files.hpp"
#include "compasscal/io/errors.hpp"

#include "support/cli.hpp"

#include <gtest/gtest.h>

#include <filesystem>

namespace compasscal {
namespace {

namespace fs = std::filesystem;
using test::ScratchDir;
using test::slurp;

TEST(Files, ASetIsRefusedWholeWhenOneTargetIsADirectory) {
  ScratchDir dir;
  fs::create_directory(dir.path() / "b.txt");
  EXPECT_THROW(io::write_files_atomically(dir.path().string(), {{"a.txt", "A"}, {"b.txt", "B"}}),
               io::InputError);
  EXPECT_FALSE(fs::exists(dir.path() / "a.txt"));
  EXPECT_EQ(dir.count(), 1u);
}

TEST(Files, ASetIsWrittenIntoANewFolder) {
  ScratchDir dir;
  io::write_files_atomically(dir.file("new/sub"), {{"a.txt", "A"}, {"b.txt", "B"}});
  EXPECT_EQ(slurp(dir.file("new/sub/a.txt")), "A");
  EXPECT_EQ(slurp(dir.file("new/sub/b.txt")), "B");
}

TEST(Files, AnEmptyNameIsBadInput) {
  EXPECT_THROW(io::write_text_atomically("", "x"), io::InputError);
}

TEST(Files, TextIsQuotedShortAndEscaped) {
  EXPECT_EQ(io::excerpt("a\nb\xFF"), "'a\\nb\\xFF'");
  const std::string cut = io::excerpt(std::string(1000, 'x'));
  EXPECT_LT(cut.size(), 120u);
  EXPECT_NE(cut.find("1000 bytes in all"), std::string::npos);
  EXPECT_EQ(io::printable("plain/name.csv"), "plain/name.csv");
  EXPECT_EQ(io::printable("a\nb"), "'a\\nb'");
}

TEST(Files, Utf8IsCheckedStrictly) {
  EXPECT_EQ(io::invalid_utf8_offset("h\xC3\xA9llo"), std::string::npos);
  EXPECT_EQ(io::invalid_utf8_offset("ab\xFF"), 2u);
  EXPECT_EQ(io::invalid_utf8_offset("\xC0\xAF"), 0u);          // overlong
  EXPECT_EQ(io::invalid_utf8_offset("\xED\xA0\x80"), 0u);      // a surrogate
  EXPECT_EQ(io::invalid_utf8_offset("\xF4\x90\x80\x80"), 0u);  // beyond U+10FFFF
  EXPECT_EQ(io::invalid_utf8_offset("x\xE2\x82"), 1u);         // cut short
}

}  // namespace
}  // namespace compasscal
