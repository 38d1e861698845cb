// compasscal: calibration of tilt-compensated magnetic compasses. See README.md and docs/.

#include "commands.hpp"

#include "compasscal/io/compass_json.hpp"
#include "compasscal/io/errors.hpp"
#include "compasscal/io/files.hpp"
#include "compasscal/version.hpp"

#include <fmt/format.h>
#include <glog/logging.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <exception>
#include <iostream>

namespace compasscal::cli {

void diagnose(const std::string& text) noexcept {
  // fputs, not fmt::print: fmt throws when the write fails, and a throw from a catch handler in main ends in
  // std::terminate (exit 134 on a full standard error).
  std::fputs(text.c_str(), stderr);
  std::fflush(stderr);
  std::clearerr(stderr);
}

namespace {
void print_warnings(const std::vector<std::string>& warnings) {
  for (const auto& w : warnings) note("compasscal: warning: {}\n", w);
}

/// Standard output is buffered: a full device shows only when it is flushed. A run whose output did not all
/// arrive fails (exit 1), whatever it computed.
[[maybe_unused]] int finish(int code) {  // unused in the option fuzzer (COMPASSCAL_NO_MAIN)
  std::cout.flush();
  const bool failed = !std::cout || std::fflush(stdout) != 0 || std::ferror(stdout);
  if (!failed || code != 0) return code;  // a failed run has already said why
  const int err = errno;
  diagnose(fmt::format("compasscal: error: cannot write to standard output: {}\n",
                       err ? std::strerror(err) : "write failed"));
  return code == 0 ? 1 : code;
}
}  // namespace

Compass load_compass(const std::string& path_or_name) {
  std::vector<std::string> warnings;
  Compass c = io::read_compass(path_or_name, &warnings);
  print_warnings(warnings);
  return c;
}

Compass load_compass_text(const std::string& text, const std::string& path) {
  std::vector<std::string> warnings;
  Compass c = io::compass_from_json(text, io::display_name(path), &warnings);
  print_warnings(warnings);
  return c;
}

}  // namespace compasscal::cli

#ifndef COMPASSCAL_NO_MAIN  // the option-parsing fuzzer (fuzz/fuzz_options.cpp) has a main of its own
int main(int argc, char** argv) {
  // Ceres logs through glog. What it would log (a rank-deficient covariance, say) the library reports in
  // words of its own, so glog is initialised (no "Logging before InitGoogleLogging()" line) to write no log
  // files and nothing below a fatal error.
  FLAGS_logtostderr = true;
  FLAGS_minloglevel = google::GLOG_FATAL;
  google::InitGoogleLogging(argv[0]);
  return compasscal::cli::finish(compasscal::cli::run(argc, argv));
}
#endif

void compasscal::cli::add_commands(CLI::App& app) {
  app.set_version_flag("--version", std::string("compasscal ") + compasscal::kVersion);
  app.require_subcommand(1);
  app.fallthrough(false);
  compasscal::cli::add_plan(app);
  compasscal::cli::add_simulate(app);
  compasscal::cli::add_apply(app);
  compasscal::cli::add_export(app);
  compasscal::cli::add_calibrate(app);
  compasscal::cli::add_evaluate(app);
  compasscal::cli::add_diff(app);
  compasscal::cli::add_demo(app);
  compasscal::cli::add_response(app);
  compasscal::cli::add_report(app);
  compasscal::cli::add_compare(app);
}

int compasscal::cli::run(int argc, char** argv) {
  CLI::App app{"compasscal: calibrate a tilt-compensated magnetic compass and tell how good the result is"};
  add_commands(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return 2;
  } catch (const compasscal::io::InputError& e) {
    note("compasscal: error: {}\n", e.what());
    return 2;
  } catch (const compasscal::cli::CommandFailure& e) {
    note("compasscal: {}\n", e.what());
    return 1;
  } catch (const std::bad_alloc&) {
    note("compasscal: failed: out of memory\n");
    return 1;
  } catch (const std::exception& e) {
    note("compasscal: failed: {}\n", e.what());
    return 1;
  }
  return 0;
}
