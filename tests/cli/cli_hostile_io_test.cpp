// The tool under the hostile cases of issue 18: an output that is an input, text and numbers in exports, an
// export that turns heading, exit codes and messages, signals, byte-order marks, Latin-1, "-0", slow input.
// Each case gives the promised exit code (docs/formats.md, "Writing files, and exit codes") and leaves the
// inputs and the folder as they were.

#include "support/cli.hpp"
#include "support/text.hpp"

#include "compasscal/io/compass_json.hpp"
#include "compasscal/io/csv.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"

#include <gtest/gtest.h>

#include <poll.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

namespace compasscal::test {
namespace {

namespace fs = std::filesystem;

const std::string kCli = COMPASSCAL_CLI;

/// A folder with a session (s.csv), its calibration (c.json) and a copy of each to compare with.
struct Inputs {
  ScratchDir dir;
  std::string session, cal;
  Inputs() {
    session = io::session_to_csv(simulate(paper_compass(), default_plan(), {1, 7}));
    cal = io::compass_to_json(paper_compass());
    dir.write("s.csv", session);
    dir.write("c.json", cal);
    fs::create_directory(dir.path() / "sub");
  }
  void expect_unchanged() const {
    EXPECT_EQ(slurp(dir.file("s.csv")), session);
    EXPECT_EQ(slurp(dir.file("c.json")), cal);
  }
};

// ---- 1. an output that is an input -----------------------------------------------------------------------

TEST(CliOutputIsInput, EveryCommandRefusesBeforeReadingHoweverTheOutputIsNamed) {
  Inputs in;
  fs::create_hard_link(in.dir.path() / "s.csv", in.dir.path() / "hard.csv");
  fs::create_symlink("c.json", in.dir.path() / "link.json");
  // Every command that reads a file and writes one, with its output named as one of its inputs: directly,
  // through "..", a hard link or a symbolic link.
  const std::vector<std::string> cases = {
      "apply --cal c.json s.csv --out s.csv",
      "apply --cal c.json s.csv --out sub/../s.csv",
      "apply --cal c.json s.csv --out hard.csv",
      "apply --cal c.json s.csv --out c.json",
      "apply --cal c.json s.csv --out link.json",
      "calibrate s.csv --out s.csv",
      "calibrate hard.csv --out s.csv",
      "simulate --compass c.json --out link.json",
      "simulate --compass c.json --plan s.csv --out s.csv",
      "export --cal c.json --format json --out c.json",
      "export --cal link.json --format c-header --out sub/../c.json",
      "report --cal c.json s.csv --out c.json",
      "plan --compass c.json --positions 20 --out link.json",
  };
  for (const std::string& c : cases) {
    const CliResult r = run_cli(c, in.dir);
    EXPECT_EQ(r.code, 2) << c << "\n" << r.err;
    EXPECT_TRUE(contains(r.err, "is the same file as the input")) << c << "\n" << r.err;
    in.expect_unchanged();
  }
  // Standard output redirected onto the input is caught too (`apply s.csv >> s.csv` would never end).
  EXPECT_EQ(shell("'" + kCli + "' apply --cal c.json s.csv >> s.csv 2>/dev/null", in.dir), 2);
  EXPECT_EQ(shell("'" + kCli + "' evaluate --cal c.json s.csv >> c.json 2>/dev/null", in.dir), 2);
  in.expect_unchanged();
  // Another file is written as before.
  EXPECT_EQ(run_cli("apply --cal c.json s.csv --out h.csv", in.dir).code, 0);
}

// ---- 6. exit codes and messages --------------------------------------------------------------------------

TEST(CliExitCodes, AnOutputThatCannotBeWrittenIsBadInputForApplyToo) {
  Inputs in;
  const CliResult full = run_cli("apply --cal c.json s.csv --out /dev/full", in.dir);
  EXPECT_EQ(full.code, 2) << full.err;
  EXPECT_TRUE(contains(full.err, "/dev/full: write failed: No space left on device")) << full.err;
  // A file-size limit with SIGXFSZ ignored: the write fails (EFBIG), exit 2, nothing left.
  const int rc = shell(
      "trap '' XFSZ; ulimit -f 4; '" + kCli + "' apply --cal c.json s.csv --out o.csv 2>err.txt", in.dir);
  EXPECT_EQ(rc, 2) << slurp(in.dir.file("err.txt"));
  EXPECT_TRUE(contains(slurp(in.dir.file("err.txt")), "o.csv: write failed: File too large"));
  EXPECT_FALSE(fs::exists(in.dir.path() / "o.csv"));
}

TEST(CliExitCodes, NumberOptionsAreDecimalAndTheirMessagesShort) {
  ScratchDir dir;
  dir.write("c.json", io::compass_to_json(paper_compass()));
  for (const char* v : {"0", "-1", "inf", "abc", "1e999"}) {
    const CliResult r = run_cli(std::string("export --cal c.json --format px4 --lsb-per-gauss ") + v, dir);
    EXPECT_EQ(r.code, 2) << v;
    EXPECT_LT(r.err.size(), 200u) << r.err;
    EXPECT_FALSE(contains(r.err, "out of range") && std::string(v) == "abc") << r.err;
  }
  EXPECT_TRUE(contains(run_cli("export --cal c.json --format px4 --lsb-per-gauss abc", dir).err,
                       "must be a number written in decimal digits, not 'abc'"));
  for (const char* c : {"apply --cal c.json --precision 0x3 -", "plan --positions 0x10", "plan --step 0x1p4",
                        "simulate --repeats 0x5"}) {
    const CliResult r = run_cli(c, dir);
    EXPECT_EQ(r.code, 2) << c;
    EXPECT_TRUE(contains(r.err, "written in decimal digits")) << c << "\n" << r.err;
  }
  EXPECT_EQ(run_cli("plan --positions 16 --out p.csv", dir).code, 0);  // decimal still works
}

TEST(CliExitCodes, UnknownKeysAreNamedAtMostTwentyTimes) {
  ScratchDir dir;
  std::string keys;
  for (int i = 0; i < 200000; ++i) keys += "\"k" + std::to_string(i) + "\": 0, ";
  dir.write("c.json", "{" + keys + io::compass_to_json(paper_compass()).substr(1));
  const CliResult r = run_cli("export --cal c.json --format json", dir);
  EXPECT_EQ(r.code, 0) << r.err.substr(0, 500);
  EXPECT_LT(r.err.size(), 3000u);
  EXPECT_TRUE(contains(r.err, "... and 199980 more warnings like these")) << r.err.substr(0, 3000);
}

TEST(CliExitCodes, ReportRefusesAMissingFolderAndDemoLeavesNoneOnFailure) {
  Inputs in;
  const CliResult r = run_cli("report --cal c.json s.csv --out a/b/c/r.html", in.dir);
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_FALSE(fs::exists(in.dir.path() / "a"));
  // demo makes its folder, but not its parents, and removes it again when the set cannot be written: with
  // a file-size limit, both when the write fails (SIGXFSZ ignored) and when the signal ends the run.
  EXPECT_EQ(run_cli("demo --out x/d", in.dir).code, 2);
  EXPECT_FALSE(fs::exists(in.dir.path() / "x"));
  EXPECT_EQ(shell("trap '' XFSZ; ulimit -f 16; '" + kCli + "' demo --out d >/dev/null 2>&1", in.dir), 2);
  EXPECT_FALSE(fs::exists(in.dir.path() / "d"));
  EXPECT_EQ(shell("ulimit -c 0; ulimit -f 16; '" + kCli + "' demo --out d >/dev/null 2>&1", in.dir),
            128 + SIGXFSZ);
  EXPECT_FALSE(fs::exists(in.dir.path() / "d"));
}

// ---- 7. byte-order marks, Latin-1, -0, slow input, parser messages ------------------------------

TEST(CliSmallLeaks, ASecondByteOrderMarkGetsOneMessageFromEveryReader) {
  Inputs in;
  in.dir.write("bom.csv", "\xEF\xBB\xBF\xEF\xBB\xBF# a comment\n" + in.session);
  const CliResult a = run_cli("apply --cal c.json bom.csv", in.dir);
  const CliResult c = run_cli("calibrate bom.csv --out cal.json", in.dir);
  EXPECT_EQ(a.code, 2);
  EXPECT_EQ(c.code, 2);
  const std::string expected = "bom.csv:1: a byte-order mark (U+FEFF) at column 1: only one is allowed";
  EXPECT_TRUE(contains(a.err, expected)) << a.err;
  EXPECT_TRUE(contains(c.err, expected)) << c.err;
  // One mark at the start is still skipped.
  in.dir.write("one.csv", "\xEF\xBB\xBF" + in.session);
  EXPECT_EQ(run_cli("apply --cal c.json one.csv --out h.csv", in.dir).code, 0);
}

TEST(CliSmallLeaks, ALatin1BytePassedThroughIsRefusedOrSkipped) {
  ScratchDir dir;
  dir.write("c.json", io::compass_to_json(paper_compass()));
  dir.write("l.csv", "note,mag_x,mag_y,mag_z\ncaf\xE9,100,0,0\nok,0,100,0\n");
  const CliResult r = run_cli("apply --cal c.json --assume-level l.csv --out h.csv", dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_TRUE(contains(r.err, "l.csv:2: byte 0xE9 at column 4 is not UTF-8")) << r.err;
  EXPECT_FALSE(fs::exists(dir.path() / "h.csv"));
  const CliResult s = run_cli("apply --cal c.json --assume-level l.csv --out h.csv --skip-bad", dir);
  EXPECT_EQ(s.code, 0) << s.err;
  // What apply writes, compasscal reads.
  EXPECT_NO_THROW(io::parse_csv(slurp(dir.file("h.csv")), "h.csv"));
  EXPECT_FALSE(contains(slurp(dir.file("h.csv")), "caf"));
}

TEST(CliSmallLeaks, NoAngleIsWrittenAsMinusZero) {
  // k = 1, b = 0, level: mag (1, 0, 0) is heading exactly 0 (atan2 of -0 before), pitch and roll 0.
  ScratchDir dir;
  dir.write("c.json", R"({"format": "compasscal/1", "magnetometer": {"bias_lsb": [0, 0, 0],
      "sensitivity_lsb_per_unit": [1, 1, 1], "axes": [[1, 0, 0], [0, 1, 0], [0, 0, 1]]}})");
  dir.write("z.csv", "mag_x,mag_y,mag_z,acc_x,acc_y,acc_z\n1,0,0,0,0,-1\n1,-0,0,-0,0,-1\n");
  for (const char* p : {"", " --precision 3"}) {
    const CliResult r = run_cli(std::string("apply --cal c.json z.csv") + p, dir);
    EXPECT_EQ(r.code, 0) << r.err;
    EXPECT_FALSE(contains(r.out, "-0")) << r.out;
  }
}

TEST(CliSmallLeaks, RowsGoOutAsTheyArriveOnASlowPipe) {
  // The header and two rows are written to apply's standard input, which stays open: both rows must come
  // out before anything more arrives (they waited for the next read before).
  ScratchDir dir;
  dir.write("c.json", io::compass_to_json(paper_compass()));
  int to_child[2], from_child[2];
  ASSERT_EQ(::pipe(to_child), 0);
  ASSERT_EQ(::pipe(from_child), 0);
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    ::dup2(to_child[0], 0);
    ::dup2(from_child[1], 1);
    ::close(to_child[1]);
    ::close(from_child[0]);
    ::chdir(dir.path().c_str());
    ::execl(kCli.c_str(), kCli.c_str(), "apply", "--cal", "c.json", "--assume-level", "-",
            static_cast<char*>(nullptr));
    ::_exit(127);
  }
  ::close(to_child[0]);
  ::close(from_child[1]);
  const std::string head = "mag_x,mag_y,mag_z\n3000,0,0\n0,3000,0\n";
  ASSERT_EQ(::write(to_child[1], head.data(), head.size()), ssize_t(head.size()));
  std::string out;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (std::count(out.begin(), out.end(), '\n') < 3 && std::chrono::steady_clock::now() < deadline) {
    pollfd p{from_child[0], POLLIN, 0};
    if (::poll(&p, 1, 100) > 0) {
      char buf[4096];
      const ssize_t n = ::read(from_child[0], buf, sizeof buf);
      if (n <= 0) break;
      out.append(buf, std::size_t(n));
    }
  }
  EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 3) << out;  // header and two rows, stdin still open
  ::close(to_child[1]);
  int status = 0;
  ::waitpid(pid, &status, 0);
  ::close(from_child[0]);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
}

TEST(CliSmallLeaks, AParserMessageEscapesTheBytesItQuotes) {
  ScratchDir dir;
  dir.write("c.json", "{\"format\": \xE9}");
  const CliResult r = run_cli("export --cal c.json --format json", dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_TRUE(contains(r.err, "\\xE9")) << r.err;
  EXPECT_FALSE(contains(r.err, "\xE9")) << r.err;
}

// ---- 2-4. exports from the command line ------------------------------------------------------------------

TEST(CliExport, AHostileUnitAndFileNameAreEscapedInEveryFormat) {
  ScratchDir dir;
  Compass c = paper_compass();
  c.field.unit = "uT */\n#error x\n/*\nparam set SYS_AUTOSTART 4001\nCOMPASS_USE,0";
  dir.write("c.json", io::compass_to_json(c));
  for (const char* f : {"ardupilot", "px4", "c-header", "json"}) {
    const CliResult r = run_cli(std::string("export --cal c.json --lsb-per-gauss 6500 --field-gauss 0.5 "
                                            "--format ") +
                                    f,
                                dir);
    ASSERT_EQ(r.code, 0) << r.err;
    for (const char* live : {"\nparam set SYS_AUTOSTART", "\nCOMPASS_USE,0", "\n#error", "*/\n#error"})
      EXPECT_FALSE(contains(r.out, live)) << f << ":\n" << r.out;
  }
}

TEST(CliExport, ATurnIsRefusedUnlessAllowedAndTheCostIsSaidEitherWay) {
  ScratchDir dir;
  Compass c = paper_compass();
  c.mag.sensitivity_lsb_per_unit.x() *= -1.0;
  c.mag.sensitivity_lsb_per_unit.y() *= -1.0;
  dir.write("c.json", io::compass_to_json(c));
  const std::string base = "export --cal c.json --format ardupilot --lsb-per-gauss 6500 --field-gauss 0.5";
  const CliResult refused = run_cli(base + " --out p.param", dir);
  EXPECT_EQ(refused.code, 2);
  EXPECT_TRUE(contains(refused.err, "deg of heading at most")) << refused.err;
  EXPECT_TRUE(contains(refused.err, "--max-heading-cost 180 would allow it")) << refused.err;
  EXPECT_FALSE(fs::exists(dir.path() / "p.param"));
  const CliResult allowed = run_cli(base + " --max-heading-cost 180 --out p.param", dir);
  EXPECT_EQ(allowed.code, 0) << allowed.err;
  EXPECT_TRUE(contains(allowed.err, "compasscal: export: ArduPilot's parameters cannot hold the rotation"))
      << allowed.err;
  // The paper's own compass: its small cost is said too.
  dir.write("p.json", io::compass_to_json(paper_compass()));
  const CliResult paper =
      run_cli("export --cal p.json --format px4 --lsb-per-gauss 6500 --field-gauss 0.5 --out x.txt", dir);
  EXPECT_EQ(paper.code, 0) << paper.err;
  EXPECT_TRUE(contains(paper.err, "deg of heading at most")) << paper.err;
}

TEST(CliExport, NumbersAFirmwareCannotHoldAreRefusedNamingTheParameter) {
  ScratchDir dir;
  Compass c = paper_compass();
  c.mag.soft_iron = 1e200 * Mat3::Identity();
  dir.write("c.json", io::compass_to_json(c));
  for (const char* f : {"ardupilot", "px4", "c-header"}) {
    const CliResult r = run_cli(std::string("export --cal c.json --lsb-per-gauss 6500 --field-gauss 0.5 "
                                            "--out o.txt --format ") +
                                    f,
                                dir);
    EXPECT_EQ(r.code, 2) << f;
    EXPECT_TRUE(contains(r.err, "c.json: cannot export: ")) << r.err;
    EXPECT_TRUE(contains(r.err, "float")) << r.err;
    EXPECT_FALSE(fs::exists(dir.path() / "o.txt"));
  }
  const CliResult json = run_cli("export --cal c.json --format json", dir);
  EXPECT_EQ(json.code, 0) << json.err;
  EXPECT_FALSE(contains(json.out, "nan")) << json.out;
  EXPECT_FALSE(contains(json.out, "inf")) << json.out;
}

}  // namespace
}  // namespace compasscal::test
