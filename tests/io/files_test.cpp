// io/files: the output-file rules (docs/formats.md, "Output files") at the library level.

#include "compasscal/io/files.hpp"
#include "compasscal/io/errors.hpp"

#include "support/cli.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <csignal>
#include <filesystem>
#include <string>
#include <vector>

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

TEST(Files, ASetIsWrittenIntoANewFolderOnlyWhenAsked) {
  ScratchDir dir;
  io::write_files_atomically(dir.file("new"), {{"a.txt", "A"}, {"b.txt", "B"}}, io::NewFolder::kCreate);
  EXPECT_EQ(slurp(dir.file("new/a.txt")), "A");
  EXPECT_EQ(slurp(dir.file("new/b.txt")), "B");
  // A missing parent is refused even so, and without kCreate a missing folder is refused.
  EXPECT_THROW(io::write_files_atomically(dir.file("x/y"), {{"a.txt", "A"}}, io::NewFolder::kCreate),
               io::InputError);
  EXPECT_THROW(io::write_files_atomically(dir.file("z"), {{"a.txt", "A"}}), io::InputError);
  EXPECT_FALSE(fs::exists(dir.path() / "x"));
  EXPECT_FALSE(fs::exists(dir.path() / "z"));
}

TEST(Files, AFolderMadeForASetThatFailsIsRemoved) {
  ScratchDir dir;
  // The second file's name is a folder inside the new folder: not possible to make, so the set fails
  // after the folder was made.
  EXPECT_THROW(io::write_files_atomically(dir.file("new"), {{"a.txt", "A"}, {"sub/b.txt", "B"}},
                                          io::NewFolder::kCreate),
               io::InputError);
  EXPECT_FALSE(fs::exists(dir.path() / "new"));
}

TEST(Files, AnOutputThatIsAnInputIsRefusedHoweverItIsNamed) {
  ScratchDir dir;
  dir.write("in.csv", "original");
  fs::create_directory(dir.path() / "sub");
  fs::create_hard_link(dir.path() / "in.csv", dir.path() / "hard.csv");
  fs::create_symlink(dir.path() / "in.csv", dir.path() / "link.csv");
  io::declare_inputs({dir.file("in.csv"), "not-a-file-anywhere", "paper"});
  for (const std::string& name :
       {dir.file("in.csv"), dir.file("sub/../in.csv"), dir.file("hard.csv"), dir.file("link.csv")}) {
    EXPECT_THROW(io::write_text_atomically(name, "x"), io::InputError) << name;
    EXPECT_THROW(io::AtomicStreamWriter w(name), io::InputError) << name;
  }
  EXPECT_THROW(io::write_files_atomically(dir.path().string(), {{"ok.txt", "A"}, {"in.csv", "B"}}),
               io::InputError);
  EXPECT_FALSE(fs::exists(dir.path() / "ok.txt"));
  EXPECT_EQ(slurp(dir.file("in.csv")), "original");
  io::write_text_atomically(dir.file("other.csv"), "y");  // another file is written
  EXPECT_EQ(slurp(dir.file("other.csv")), "y");
  io::declare_inputs({});
  io::write_text_atomically(dir.file("in.csv"), "z");  // once no longer an input
  EXPECT_EQ(slurp(dir.file("in.csv")), "z");
}

TEST(Files, EverySignalThatEndsTheProcessButAFaultRemovesTemporaries) {
  const std::vector<int> s = io::temporary_signals();
  for (int sig : {SIGHUP, SIGINT, SIGQUIT, SIGTERM, SIGUSR1, SIGUSR2, SIGPIPE, SIGALRM, SIGXFSZ, SIGXCPU,
                  SIGVTALRM, SIGPROF, SIGRTMIN, SIGRTMAX})
    EXPECT_NE(std::find(s.begin(), s.end(), sig), s.end()) << sig;
  for (int sig : {SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT, SIGCHLD, SIGWINCH, SIGSTOP, SIGKILL})
    EXPECT_EQ(std::find(s.begin(), s.end(), sig), s.end()) << sig;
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
