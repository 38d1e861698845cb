// The station's live page (--view), read by headless Chromium while a station runs: served on 127.0.0.1
// only, updated by server-sent events. Skipped when /usr/bin/chromium is not installed.

#include "support/background.hpp"
#include "support/cli.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <string>

namespace compasscal {
namespace {

using test::Background;
using test::run_cli;
using test::ScratchDir;
using test::slurp;

constexpr const char* kChromium = "/usr/bin/chromium";

TEST(StationView, ChromiumSeesTheStationsProgressByServerSentEvents) {
  if (!std::filesystem::exists(kChromium)) GTEST_SKIP() << kChromium << " is not installed";
  ScratchDir dir;
  ASSERT_EQ(run_cli("plan --positions 12 --eval-step 90 --repeats 5 --out plan.csv", dir).code, 0);
  Background sim("simulate --station --compass paper --listen tcp:127.0.0.1:0 --speed 50", dir, "sim.err");
  const std::string port = sim.line();
  Background st("station --plan plan.csv --from " + port + " --platform line --out v --view", dir, "st.err");
  const std::string first = st.line();
  ASSERT_TRUE(first.starts_with("view: http://127.0.0.1:")) << first << slurp(dir.file("st.err"));
  const std::string url = first.substr(6);
  const std::string cmd = "cd '" + dir.path().string() + "' && HOME='" + dir.path().string() +
                          "' timeout 60 " + kChromium +
                          " --headless --no-sandbox --disable-gpu --disable-quic --no-first-run "
                          "--disable-background-networking --disable-component-update --disable-sync "
                          "--user-data-dir='" +
                          dir.file("profile") + "' --virtual-time-budget=5000 --dump-dom '" + url + "' >'" +
                          dir.file("dom.html") + "' 2>'" + dir.file("dom.err") + "' </dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << slurp(dir.file("dom.err"));
  const std::string dom = slurp(dir.file("dom.html"));
  // Chromium's virtual time stands still while the event stream is open, so the page is dumped when the
  // station ends its run and closes the stream: by then the script has shown every event it sent.
  EXPECT_NE(dom.find("<td id=\"progress\">"), std::string::npos) << dom;
  EXPECT_NE(dom.find(" of 48</td>"), std::string::npos) << dom;
  EXPECT_NE(dom.find("the line protocol (GOTO/AT) on tcp:127.0.0.1:"), std::string::npos) << dom;
  EXPECT_EQ(dom.find("connecting…"), std::string::npos) << dom;
  EXPECT_NE(dom.find("48 of 48"), std::string::npos) << dom;
  st.wait();  // (the calibration of this small quantised session is not what this test is about)
}

}  // namespace
}  // namespace compasscal
