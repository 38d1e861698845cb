// The tool under hostile input and faults, one test per defect class at least, with the reproducers of
// docs/hostile-input.md: every case gives the promised exit code (2 bad input, 1 refused or output failed)
// and a message naming the cause, and leaves no file behind or changed.

#include "support/cli.hpp"
#include "support/text.hpp"

#include "compasscal/io/compass_json.hpp"
#include "compasscal/io/csv.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <filesystem>
#include <string>
#include <thread>

namespace compasscal::test {
namespace {

namespace fs = std::filesystem;

std::string session_csv(const Compass& c, std::uint64_t seed = 7, int repeats = 1) {
  return io::session_to_csv(simulate(c, default_plan(), {repeats, seed}));
}

const std::string kCli = COMPASSCAL_CLI;

/// Entries of the folder whose name starts with '.', other than the captured .stdout/.stderr: temporaries.
std::size_t hidden_files(const fs::path& dir) {
  std::size_t n = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string name = e.path().filename().string();
    if (name.starts_with('.') && name != ".stdout" && name != ".stderr") ++n;
  }
  return n;
}

// ---- 1. output files -------------------------------------------------------------------------------------

TEST(CliHostileOutput, ADeviceIsWrittenThroughNotReplaced) {
  // The reproducer is `plan --out /dev/null` as root. Root could replace the machine's /dev/null if
  // the tool regressed, so as root the test writes to a null device of its own (mknod c 1 3) in its folder;
  // anyone else cannot replace /dev/null (no write permission on /dev) and writes to it.
  ScratchDir dir;
  std::string device = "/dev/null";
  if (::geteuid() == 0) {
    device = dir.file("null");
    if (::mknod(device.c_str(), S_IFCHR | 0666, ::makedev(1, 3)) != 0)
      GTEST_SKIP() << "root without the right to make a device node (mknod): not replacing /dev/null";
  }
  struct stat before {};
  if (::stat(device.c_str(), &before) != 0 || !S_ISCHR(before.st_mode))
    GTEST_SKIP() << device << " is not a character device on this machine (something replaced it before)";
  const CliResult r = run_cli("plan --out '" + device + "'", dir);
  EXPECT_EQ(r.code, 0) << r.err;
  struct stat st {};
  ASSERT_EQ(::stat(device.c_str(), &st), 0);
  EXPECT_TRUE(S_ISCHR(st.st_mode)) << device << " was replaced";
  EXPECT_EQ(st.st_rdev, before.st_rdev);
  EXPECT_EQ(hidden_files(dir.path()), 0u);
}

TEST(CliHostileOutput, AFifoIsWrittenThroughNotReplaced) {
  ScratchDir dir;
  ASSERT_EQ(::mkfifo(dir.file("f").c_str(), 0644), 0);
  const int rc = shell("(cat f > got &) ; '" + kCli + "' plan --out f 2>/dev/null; sleep 0.2", dir);
  EXPECT_EQ(rc, 0);
  struct stat st {};
  ASSERT_EQ(::lstat(dir.file("f").c_str(), &st), 0);
  EXPECT_TRUE(S_ISFIFO(st.st_mode)) << "the FIFO was replaced";
  EXPECT_TRUE(contains(slurp(dir.file("got")), "position,phase"));
}

TEST(CliHostileOutput, ASymbolicLinkIsFollowedAndKept) {
  ScratchDir dir;
  fs::create_symlink("target.csv", dir.path() / "link.csv");
  const CliResult r = run_cli("plan --out link.csv", dir);
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(fs::is_symlink(dir.path() / "link.csv"));
  EXPECT_TRUE(contains(slurp(dir.file("target.csv")), "position,phase"));
}

TEST(CliHostileOutput, AReplacedFileKeepsItsMode) {
  ScratchDir dir;
  dir.write("p.csv", "old");
  fs::permissions(dir.path() / "p.csv", fs::perms::owner_read | fs::perms::owner_write);
  const CliResult r = run_cli("plan --out p.csv", dir);
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(fs::status(dir.path() / "p.csv").permissions() & fs::perms::all,
            fs::perms::owner_read | fs::perms::owner_write);
}

TEST(CliHostileOutput, AReadOnlyFileIsRefusedAndKept) {
  ScratchDir dir;
  dir.write("p.csv", "old");
  fs::permissions(dir.path() / "p.csv", fs::perms::owner_read | fs::perms::group_read);
  const CliResult r = run_cli("plan --out p.csv", dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_TRUE(contains(r.err, "p.csv: is read-only")) << r.err;
  EXPECT_EQ(slurp(dir.file("p.csv")), "old");
  EXPECT_EQ(hidden_files(dir.path()), 0u);
}

TEST(CliHostileOutput, AMissingOutputFolderIsBadInput) {
  ScratchDir dir;
  const CliResult r = run_cli("plan --out nowhere/p.csv", dir);
  EXPECT_EQ(r.code, 2) << "an output the user named that cannot be used is bad input";
  EXPECT_TRUE(contains(r.err, "nowhere/p.csv: cannot write into its folder")) << r.err;
}

TEST(CliHostileOutput, ANameNearTheFileSystemLimitWorks) {
  ScratchDir dir;
  const std::string name(250, 'a');
  const CliResult r = run_cli("plan --out " + name, dir);
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(fs::exists(dir.path() / name));
}

TEST(CliHostileOutput, ATemporaryIsRemovedOnSigterm) {
  // A demo run is stopped while it computes or writes; whenever the signal lands, no temporary stays.
  for (int delay_ms : {150, 400, 700}) {
    ScratchDir dir;
    const pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      ::chdir(dir.path().c_str());
      ::freopen("/dev/null", "w", stdout);
      ::execl(kCli.c_str(), kCli.c_str(), "demo", "--out", "d", static_cast<char*>(nullptr));
      ::_exit(127);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms));
    ::kill(pid, SIGTERM);
    int status = 0;
    ::waitpid(pid, &status, 0);
    if (fs::exists(dir.path() / "d")) {
      EXPECT_EQ(hidden_files(dir.path() / "d"), 0u) << delay_ms << " ms";
    }
  }
}

TEST(CliHostileOutput, ATemporaryIsRemovedOnEachSignalWhileWriting) {
  // apply streams a large session into its temporary; the signal is sent only once the temporary is seen,
  // so each case really interrupts a write (the run above may end before it writes anything). Every signal
  // that ends a process by default (issue 18: SIGQUIT, SIGUSR1, SIGALRM, SIGXFSZ left the temporary).
  ScratchDir dir;
  dir.write("c.json", io::compass_to_json(paper_compass()));
  dir.write("big.csv", session_csv(paper_compass(), 7, 1500));
  for (int sig : {SIGINT, SIGTERM, SIGHUP, SIGQUIT, SIGUSR1, SIGUSR2, SIGALRM, SIGXFSZ, SIGPIPE, SIGRTMIN}) {
    const pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      ::chdir(dir.path().c_str());
      const struct rlimit no_core { 0, 0 };
      ::setrlimit(RLIMIT_CORE, &no_core);  // SIGQUIT and SIGXFSZ would dump one
      ::signal(sig, SIG_DFL);              // a shell's background job would have SIGINT ignored
      ::execl(kCli.c_str(), kCli.c_str(), "apply", "--cal", "c.json", "big.csv", "--out", "out.csv",
              static_cast<char*>(nullptr));
      ::_exit(127);
    }
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    bool seen = false;
    int status = 0;
    while (!seen && std::chrono::steady_clock::now() < deadline && ::waitpid(pid, &status, WNOHANG) == 0) {
      seen = hidden_files(dir.path()) > 0;
      if (!seen) std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
    ASSERT_TRUE(seen) << "signal " << sig << ": no temporary seen while apply ran";
    ::kill(pid, sig);
    ::waitpid(pid, &status, 0);
    EXPECT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == sig) << "signal " << sig;
    EXPECT_EQ(hidden_files(dir.path()), 0u) << "signal " << sig;
    EXPECT_FALSE(fs::exists(dir.path() / "out.csv")) << "signal " << sig;
  }
}

TEST(CliHostileOutput, ReportOntoADirectoryWritesNothing) {
  ScratchDir dir;
  dir.write("c.json", io::compass_to_json(paper_compass()));
  dir.write("s.csv", session_csv(paper_compass()));
  fs::create_directory(dir.path() / "out.html");
  const CliResult r = run_cli("report --cal c.json s.csv --out out.html", dir);
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_TRUE(contains(r.err, "is a directory")) << r.err;
  for (const auto& e : fs::directory_iterator(dir.path()))
    EXPECT_FALSE(e.path().extension() == ".csv" && e.path().filename() != "s.csv") << e.path();
}

TEST(CliHostileOutput, ConcurrentDemosLeaveOneConsistentSet) {
  ScratchDir dir;
  const int rc = shell("('" + kCli + "' demo --out d --seed 1 >/dev/null 2>&1 & '" + kCli +
                           "' demo --out d --seed 2 >/dev/null 2>&1 & wait)",
                       dir);
  EXPECT_EQ(rc, 0);
  const std::string cal = slurp(dir.file("d/calibration.json"));
  const std::string session = slurp(dir.file("d/session.csv"));
  const bool seed1 = contains(session, "# seed: 1\n"), seed2 = contains(session, "# seed: 2\n");
  ASSERT_TRUE(seed1 != seed2) << "session.csv from neither or both";
  EXPECT_TRUE(contains(cal, seed1 ? "\"session_seed\": \"1\"" : "\"session_seed\": \"2\"")) << "mixed set";
  EXPECT_EQ(hidden_files(dir.path() / "d"), 0u);
}

// ---- 2. deep JSON, long fields
// -----------------------------------------------------------------------------

TEST(CliHostileJson, DeepNestingIsRefusedWithoutACrash) {
  ScratchDir dir;
  dir.write("deep.json", "{\"format\": " + std::string(50000, '[') + std::string(50000, ']') + "}");
  const CliResult r = run_cli("simulate --compass deep.json --out s.csv", dir);
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_TRUE(contains(r.err, "deep.json: format[0][0]")) << r.err;
  EXPECT_TRUE(contains(r.err, "nested deeper than 32 levels")) << r.err;
  EXPECT_LT(r.err.size(), 400u);
  EXPECT_FALSE(fs::exists(dir.path() / "s.csv"));
}

TEST(CliHostileJson, AHugeBadValueIsNotEchoedWhole) {
  ScratchDir dir;
  dir.write("big.json", "{\"format\": \"" + std::string(1000000, 'x') + "\"}");
  const CliResult r = run_cli("simulate --compass big.json", dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_LT(r.err.size(), 400u) << r.err.substr(0, 400);
}

TEST(CliHostileJson, AHugeBadCsvFieldIsNotEchoedWhole) {
  ScratchDir dir;
  std::string csv = session_csv(paper_compass());
  const std::size_t at = csv.find('\n', csv.find("position,")) + 1;
  csv.insert(at, std::string(2000000, '9') + "x");
  dir.write("s.csv", csv);
  const CliResult r = run_cli("calibrate s.csv", dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_LT(r.err.size(), 400u) << r.err.substr(0, 400);
  // Sessions are read line by line (io::SessionStreamReader): a line past the reader's block is refused as
  // such, naming it, before its field is looked at.
  EXPECT_TRUE(contains(r.err, "s.csv:9: a line longer than 1048576 bytes")) << r.err.substr(0, 400);
}

TEST(CliHostileJson, DuplicateKeysAreRefusedNamingTheKey) {
  ScratchDir dir;
  std::string json = io::compass_to_json(paper_compass());
  json.insert(json.find("\"bias_lsb\""), "\"noise_lsb\": 3,\n");
  dir.write("dup.json", json);
  const CliResult r = run_cli("simulate --compass dup.json", dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_TRUE(contains(r.err, "dup.json: magnetometer: key 'noise_lsb' appears twice")) << r.err;
}

// ---- 3. values -----------------------------------------------------------------------------------------

TEST(CliHostileValues, ASubnormalSensitivityIsRefused) {
  ScratchDir dir;
  Compass c = paper_compass();
  std::string json = io::compass_to_json(c);
  const std::string key = "\"sensitivity_lsb_per_unit\": [\n      ";
  const std::size_t at = json.find(key) + key.size();
  json.replace(at, json.find(',', at) - at, "1e-320");
  dir.write("c.json", json);
  dir.write("s.csv", session_csv(paper_compass()));
  const CliResult r = run_cli("apply --cal c.json s.csv --out o.csv", dir);
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_TRUE(contains(r.err, "magnetometer.sensitivity_lsb_per_unit[0]: must be between")) << r.err;
  EXPECT_FALSE(fs::exists(dir.path() / "o.csv"));
}

TEST(CliHostileValues, TinyPlanStepsAreRefused) {
  ScratchDir dir;
  for (const char* step : {"1e-17", "1e-16", "0", "nan", "-3"}) {
    const CliResult r = run_cli(std::string("plan --out p.csv --step ") + step, dir);
    EXPECT_EQ(r.code, 2) << step;
    EXPECT_FALSE(fs::exists(dir.path() / "p.csv")) << step;
  }
  const CliResult r = run_cli("plan --out p.csv --eval-step 1e-16", dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_TRUE(contains(r.err, "evaluation step too small")) << r.err;
}

TEST(CliHostileValues, NanSaturationAndNegativeSeedAreRefused) {
  ScratchDir dir;
  dir.write("s.csv", session_csv(paper_compass()));
  CliResult r = run_cli("calibrate s.csv --mag-saturation nan --out c.json", dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_TRUE(contains(r.err, "--mag-saturation")) << r.err;
  r = run_cli("simulate --compass paper --seed -1 --out x.csv", dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_TRUE(contains(r.err, "--seed")) << r.err;
  r = run_cli("demo --seed -1 --out d", dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_FALSE(fs::exists(dir.path() / "x.csv"));
  EXPECT_FALSE(fs::exists(dir.path() / "c.json"));
}

// ---- 4. silent garbage ---------------------------------------------------------------------------------

TEST(CliHostileGarbage, AVerticalFieldIsRefused) {
  ScratchDir dir;
  Compass c = paper_compass();
  c.field.inclination_deg = 90.0;
  dir.write("s.csv", session_csv(c, 3, 3));
  const CliResult r = run_cli("calibrate s.csv --out c.json", dir);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(contains(r.err, "the declination is undetermined")) << r.err;
  EXPECT_FALSE(fs::exists(dir.path() / "c.json"));
}

TEST(CliHostileGarbage, ClippedReadingsWithoutSaturationMetadataAreRefused) {
  ScratchDir dir;
  Compass c = paper_compass();
  c.mag.saturation_lsb = 0.0;
  Session s = simulate(c, default_plan(), {3, 5});
  // Clip the largest mag_x readings to one ceiling, as a sensor at its range does; no metadata line says so.
  std::vector<double> xs;
  for (const auto& rd : s.readings) xs.push_back(rd.mag.x());
  std::sort(xs.begin(), xs.end());
  const double ceiling = xs[xs.size() - 40];
  for (auto& rd : s.readings) rd.mag.x() = std::min(rd.mag.x(), ceiling);
  s.metadata.erase("mag_saturation_lsb");
  dir.write("s.csv", io::session_to_csv(s));
  const CliResult r = run_cli("calibrate s.csv --out c.json", dir);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(contains(r.err, "sit exactly at mag_x")) << r.err;
  EXPECT_TRUE(contains(r.err, "clipped")) << r.err;
}

TEST(CliHostileGarbage, NoiseFromOnePairOfRepeatsIsNoted) {
  ScratchDir dir;
  Session s = simulate(paper_compass(), default_plan(), {1, 5});
  Reading again = s.readings.front();
  again.mag.x() += 1.0;
  s.readings.insert(s.readings.begin() + 1, again);
  dir.write("s.csv", io::session_to_csv(s));
  const CliResult r = run_cli("calibrate s.csv --out c.json", dir);
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(contains(r.out, "a single pair of repeats")) << r.out;
}

TEST(CliHostileGarbage, RefusalsNameTheRealCause) {
  ScratchDir dir;
  // Sweeps about y and x only: the missing one is the vertical turn, not a horizontal one.
  Session s = simulate(paper_compass(), default_plan(), {2, 5});
  std::erase_if(s.readings, [](const Reading& r) { return r.phase == "sweep_z"; });
  dir.write("xy.csv", io::session_to_csv(s));
  CliResult r = run_cli("calibrate xy.csv --out c.json", dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_FALSE(contains(r.err, "only about the vertical")) << r.err;
  EXPECT_FALSE(contains(r.err, "add a turn about a horizontal")) << r.err;
  // An all-zero magnetometer sees no field: that is the cause, not the sweeps.
  s = simulate(paper_compass(), default_plan(), {2, 5});
  for (auto& rd : s.readings) rd.mag.setZero();
  dir.write("zero.csv", io::session_to_csv(s));
  r = run_cli("calibrate zero.csv --out c.json", dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_TRUE(contains(r.err, "sees no field")) << r.err;
  EXPECT_FALSE(contains(r.err, "horizontal")) << r.err;
}

// ---- 5. text -------------------------------------------------------------------------------------------

TEST(CliHostileText, ANonUtf8PhaseIsBadInputNamingTheLine) {
  ScratchDir dir;
  std::string csv = session_csv(paper_compass());
  const std::size_t at = csv.find("sweep_z");
  csv.replace(at, 7, "sweep_\xFF");
  dir.write("s.csv", csv);
  const std::size_t line = 1 + std::size_t(std::count(csv.begin(), csv.begin() + std::ptrdiff_t(at), '\n'));
  const CliResult r = run_cli("calibrate s.csv --out c.json", dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_TRUE(contains(r.err, "s.csv:" + std::to_string(line) + ": byte 0xFF")) << r.err;
  EXPECT_FALSE(contains(r.err, "json.exception"));
}

TEST(CliHostileText, ANonUtf8FileNameIsWrittenSafely) {
  ScratchDir dir;
  dir.write("s\xFF.csv", session_csv(paper_compass(), 7, 3));
  const int rc =
      shell("'" + kCli + "' calibrate \"$(printf 's\\377.csv')\" --out c.json >/dev/null 2>&1", dir);
  EXPECT_EQ(rc, 0);
  EXPECT_TRUE(nlohmann::json::accept(slurp(dir.file("c.json"))));
}

TEST(CliHostileText, ANewlineInACompassFileNameGivesAReadableSession) {
  ScratchDir dir;
  dir.write("a\nb.json", io::compass_to_json(paper_compass()));
  const int rc =
      shell("'" + kCli + "' simulate --compass \"$(printf 'a\\nb.json')\" --out s.csv 2>/dev/null", dir);
  ASSERT_EQ(rc, 0);
  EXPECT_NO_THROW((void)io::read_session(dir.file("s.csv")));
  EXPECT_TRUE(contains(slurp(dir.file("s.csv")), "# compass: a\\nb.json\n"));
}

// ---- 6. streams ----------------------------------------------------------------------------------------

TEST(CliHostileStreams, AFullStandardOutputFails) {
  ScratchDir dir;
  dir.write("c.json", io::compass_to_json(paper_compass()));
  dir.write("s.csv", session_csv(paper_compass()));
  for (const char* args :
       {"evaluate --cal c.json s.csv", "diff c.json c.json", "apply --cal c.json s.csv", "plan"}) {
    const int rc = shell("'" + kCli + "' " + args + " >/dev/full 2>err.txt", dir);
    EXPECT_EQ(rc, 1) << args;
    EXPECT_TRUE(contains(slurp(dir.file("err.txt")), "cannot write to standard output")) << args;
  }
}

TEST(CliHostileStreams, AFullStandardErrorDoesNotAbort) {
  ScratchDir dir;
  dir.write("bad.csv", "position,mag_x\n");
  EXPECT_EQ(shell("'" + kCli + "' calibrate bad.csv 2>/dev/full", dir), 2);
  dir.write("s.csv", session_csv(paper_compass(), 7, 3));
  EXPECT_EQ(shell("'" + kCli + "' plan --out p.csv 2>/dev/full", dir), 0);
}

}  // namespace
}  // namespace compasscal::test
