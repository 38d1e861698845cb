// `compasscal report` run as a user would (tests/support/cli.hpp): the page and its five CSV files written
// beside it, bad input refused with exit 2 and nothing written; then the page rendered in headless Chromium
// (Debian's `chromium`): it must load without console messages, produce a screenshot, and its DOM must hold
// the five figures with their captions. Skipped when /usr/bin/chromium is not installed.

#include "support/cli.hpp"

#include "compasscal/io/csv.hpp"
#include "compasscal/sim/plan.hpp"
#include "compasscal/sim/simulator.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "support/html.hpp"
#include "support/text.hpp"

#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <string>

namespace compasscal {
namespace {

namespace fs = std::filesystem;
using test::CliResult;
using test::run_cli;
using test::ScratchDir;
using test::slurp;

constexpr const char* kChromium = "/usr/bin/chromium";
constexpr const char* kFigures[] = {"response", "heading_stages", "heading_attitudes", "pitch_roll",
                                    "deviation"};

using test::contains;

namespace html = test::html;

/// Whether the page links to `target`.
bool links_to(const html::Element& page, const std::string& target) {
  for (const html::Element* a : html::by_tag(page, "a"))
    if (a->attribute("href") == target) return true;
  return false;
}

/// A simulated session of the paper's compass and its calibration, made with the tool in `dir`.
void make_inputs(const ScratchDir& dir) {
  const CliResult sim = run_cli("simulate --compass paper --seed 3 --repeats 3 --out s.csv", dir);
  ASSERT_EQ(sim.code, 0) << sim.err;
  const CliResult cal = run_cli("calibrate s.csv --out cal.json", dir);
  ASSERT_EQ(cal.code, 0) << cal.err;
}

TEST(ReportCli, WritesThePageAndOneCsvPerFigureBesideIt) {
  ScratchDir dir;
  make_inputs(dir);
  fs::create_directory(dir.path() / "out");  // report, like every command, makes no folder (issue 18)
  const CliResult r = run_cli("report --cal cal.json s.csv --truth paper --out out/run.html", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(contains(r.err, "out/run.html"));
  const std::string text = slurp(dir.file("out/run.html"));
  EXPECT_EQ(text.rfind("<!DOCTYPE html>", 0), 0u);
  const auto page = html::parse(text);
  EXPECT_EQ(html::by_tag(*page, "figure").size(), 5u);
  for (const char* f : kFigures) {
    const std::string name = fmt::format("run_{}.csv", f);
    EXPECT_TRUE(fs::exists(dir.file("out/" + name))) << name;
    EXPECT_TRUE(links_to(*page, name)) << name;
  }
  // Nothing else: no temporary files left behind.
  std::size_t n = 0;
  for (const auto& e : fs::directory_iterator(dir.file("out"))) {
    EXPECT_NE(e.path().filename().string().front(), '.') << e.path();
    ++n;
  }
  EXPECT_EQ(n, 6u);
  // The response CSV reads back into `compasscal response`.
  const CliResult resp = run_cli("response out/run_response.csv", dir);
  EXPECT_EQ(resp.code, 0) << resp.err;
}

TEST(ReportCli, WorksAgainstThePlatformAndWithABuiltInCalibration) {
  ScratchDir dir;
  make_inputs(dir);
  const CliResult a = run_cli("report --cal cal.json s.csv --out a.html", dir);
  ASSERT_EQ(a.code, 0) << a.err;
  EXPECT_TRUE(contains(slurp(dir.file("a.html")), "the platform: heading enc"));
  const CliResult b = run_cli("report --cal paper s.csv --out b.html", dir);
  ASSERT_EQ(b.code, 0) << b.err;
  EXPECT_TRUE(contains(slurp(dir.file("b.html")), "No error budget"));
}

TEST(ReportCli, BadInputExitsTwoAndWritesNothing) {
  ScratchDir dir;
  make_inputs(dir);
  // A platform-free session, and one without accelerometer columns.
  Session s = io::session_from_csv(io::parse_csv(slurp(dir.file("s.csv")), "s.csv"));
  Session no_acc = s;
  no_acc.has_acc = false;
  dir.write("no_acc.csv", io::session_to_csv(no_acc));
  dir.write("free.csv", "mag_x,mag_y,mag_z,acc_x,acc_y,acc_z\n2780,-410,2507,0,0,-1000\n");
  dir.write("broken.json", "{\"format\": \"compasscal/1\"");
  struct Case {
    std::string args, message;
  };
  const Case cases[] = {
      {"report --cal cal.json free.csv --out r.html", "free.csv: no platform columns"},
      {"report --cal cal.json no_acc.csv --out r.html", "no_acc.csv: no accelerometer columns"},
      {"report --cal broken.json s.csv --out r.html", "broken.json"},
      {"report --cal missing.json s.csv --out r.html", "missing.json"},
      {"report --cal cal.json missing.csv --out r.html", "missing.csv"},
      {"report --cal cal.json s.csv --truth broken.json --out r.html", "broken.json"},
      {"report --cal cal.json s.csv --out -", "must name a file"},
  };
  const std::size_t before = dir.count();
  for (const Case& c : cases) {
    SCOPED_TRACE(c.args);
    const CliResult r = run_cli(c.args, dir);
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_TRUE(contains(r.err, c.message)) << r.err;
    EXPECT_FALSE(fs::exists(dir.file("r.html")));
    EXPECT_EQ(dir.count(), before);
  }
  const CliResult usage = run_cli("report --cal cal.json s.csv", dir);  // --out is required
  EXPECT_EQ(usage.code, 2);
}

// ---- rendering in headless Chromium
// -----------------------------------------------------------------------------

/// Width and height of a PNG from its IHDR chunk; (0, 0) when it is not a PNG.
std::pair<std::uint32_t, std::uint32_t> png_size(const std::string& png) {
  if (png.size() < 24 || png.compare(0, 8, "\x89PNG\r\n\x1a\n") != 0) return {0, 0};
  auto be32 = [&](std::size_t at) {
    return std::uint32_t(std::uint8_t(png[at])) << 24 | std::uint32_t(std::uint8_t(png[at + 1])) << 16 |
           std::uint32_t(std::uint8_t(png[at + 2])) << 8 | std::uint32_t(std::uint8_t(png[at + 3]));
  };
  return {be32(16), be32(20)};
}

/// Runs headless Chromium on `url` with `mode` (--screenshot=... or --dump-dom), a fresh profile and HOME, no
/// network services; standard output and error go to files in `dir`. Returns the exit code.
int run_chromium(const ScratchDir& dir, const std::string& profile, const std::string& mode,
                 const std::string& url, const std::string& out_file, const std::string& err_file) {
  fs::create_directories(dir.file(profile));
  const std::string cmd = fmt::format(
      "cd '{0}' && HOME='{0}' timeout 180 {1} --headless --no-sandbox --disable-gpu --disable-quic "
      "--no-first-run "
      "--disable-background-networking --disable-component-update --disable-sync --user-data-dir='{2}' "
      "--enable-logging=stderr --v=0 {3} --window-size=1280,4000 '{4}' >'{5}' 2>'{6}' </dev/null",
      dir.path().string(), kChromium, dir.file(profile), mode, url, out_file, err_file);
  const int status = std::system(cmd.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

TEST(ReportRender, RendersInHeadlessChromiumWithoutErrors) {
  if (!fs::exists(kChromium)) GTEST_SKIP() << kChromium << " is not installed (apt-get install chromium)";
  ScratchDir dir;
  make_inputs(dir);
  const CliResult r = run_cli("report --cal cal.json s.csv --truth paper --out report.html", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string url = "file://" + dir.file("report.html");

  const std::string png = dir.file("report.png");
  const int shot = run_chromium(dir, "profile-1", "--screenshot='" + png + "'", url, dir.file("shot.out"),
                                dir.file("shot.err"));
  EXPECT_EQ(shot, 0) << slurp(dir.file("shot.err"));
  ASSERT_TRUE(fs::exists(png)) << slurp(dir.file("shot.err"));
  EXPECT_GT(fs::file_size(png), 20000u);
  const auto [w, h] = png_size(slurp(png));
  EXPECT_EQ(w, 1280u);
  EXPECT_EQ(h, 4000u);

  const int dump =
      run_chromium(dir, "profile-2", "--dump-dom", url, dir.file("dom.html"), dir.file("dom.err"));
  EXPECT_EQ(dump, 0) << slurp(dir.file("dom.err"));
  const std::string dom = slurp(dir.file("dom.html"));
  const std::string log = slurp(dir.file("shot.err")) + slurp(dir.file("dom.err"));
  // The page writes nothing to the console (no script, no failed resource).
  EXPECT_FALSE(contains(log, ":CONSOLE")) << log;
  const auto page = html::parse(dom);
  EXPECT_EQ(html::by_tag(*page, "figure").size(), 5u);
  EXPECT_EQ(html::by_tag(*page, "svg").size(), 7u);
  const auto captions = html::by_tag(*page, "figcaption");
  ASSERT_EQ(captions.size(), 5u);
  const char* kCaptions[] = {"Response of each magnetometer axis", "Heading error of the compass held level",
                             "one series per attitude", "Pitch (upper) and roll (lower) errors",
                             "Deviation card of the fully corrected compass"};
  for (std::size_t k = 0; k < captions.size(); ++k) {
    const std::string caption = html::text(*captions[k]);
    EXPECT_EQ(caption.rfind(fmt::format("Figure {}.", k + 1), 0), 0u) << caption;
    EXPECT_TRUE(contains(caption, kCaptions[k])) << caption;
  }
  const std::string text = html::text(*page);
  EXPECT_TRUE(contains(text, "Against the simulated truth"));
  ASSERT_NE(html::by_id(*page, "provenance"), nullptr);
  EXPECT_TRUE(contains(html::text(*html::by_id(*page, "provenance")), "Provenance"));
}

}  // namespace
}  // namespace compasscal
