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
/// The warnings of one file, the first kMaxWarnings of them, then how many more there were: a file with
/// 200,000 unknown keys must not flood standard error.
constexpr std::size_t kMaxWarnings = 20;
void print_warnings(const std::vector<std::string>& warnings) {
  for (std::size_t i = 0; i < warnings.size() && i < kMaxWarnings; ++i)
    note("compasscal: warning: {}\n", warnings[i]);
  if (warnings.size() > kMaxWarnings)
    note("compasscal: warning: ... and {} more warnings like these, not shown\n",
         warnings.size() - kMaxWarnings);
}

/// Before a command reads anything: every file named by one of its options or arguments but --out is
/// declared an input, and neither --out nor standard output may be one of them, however it is named
/// (io::refuse_output_that_is_an_input; docs/formats.md "Output files"). Outputs a command adds beside --out
/// (report's CSV files, demo's set) meet the same check when they are written.
void refuse_outputs_that_are_inputs(const CLI::App& app) {
  for (const CLI::App* sub : app.get_subcommands()) {
    std::vector<std::string> inputs, outputs;
    for (const CLI::Option* opt : sub->get_options()) {
      if (opt->get_type_size() == 0) continue;  // a flag names no file
      std::vector<std::string> values = opt->results();
      if (values.empty() && !opt->get_default_str().empty()) values = {opt->get_default_str()};
      auto& into = opt->get_name() == "--out" ? outputs : inputs;
      into.insert(into.end(), values.begin(), values.end());
    }
    outputs.push_back("-");  // every command may write to standard output: never onto an input either
    io::declare_inputs(inputs);
    for (const std::string& out : outputs) io::refuse_output_that_is_an_input(out);
  }
}

/// Number options take decimal text only, as --seed always did: "0x10" is not 16, for every integer and
/// floating-point option (a check put first, so that its message is the one given).
bool is_decimal(const std::string& v, bool integer, bool negative_allowed) {
  std::size_t i = 0;
  if (i < v.size() && (v[i] == '-' || v[i] == '+')) {
    if (v[i] == '-' && !negative_allowed) return false;
    ++i;
  }
  const auto digits = [&] {
    const std::size_t start = i;
    while (i < v.size() && v[i] >= '0' && v[i] <= '9') ++i;
    return i - start;
  };
  std::size_t n = digits();
  if (integer) return n > 0 && i == v.size();
  if (i < v.size() && v[i] == '.') {
    ++i;
    n += digits();
  }
  if (n == 0) return false;
  if (i < v.size() && (v[i] == 'e' || v[i] == 'E')) {
    ++i;
    if (i < v.size() && (v[i] == '-' || v[i] == '+')) ++i;
    if (digits() == 0) return false;
  }
  return i == v.size();
}

void require_decimal_numbers(CLI::App& app) {
  for (CLI::App* sub : app.get_subcommands({}))
    for (CLI::Option* opt : sub->get_options()) {
      const std::string type = opt->get_type_name();
      const bool uint = type.starts_with("UINT"), sint = type.starts_with("INT"),
                 real = type.starts_with("FLOAT");
      if (!uint && !sint && !real) continue;
      opt->transform(CLI::Validator(
          [uint, sint](std::string& v) {
            if (is_decimal(v, uint || sint, !uint)) return std::string();
            return fmt::format("must be a {} written in decimal digits, not {}",
                               uint   ? "whole number >= 0"
                               : sint ? "whole number"
                                      : "number",
                               io::excerpt(v));
          },
          ""));
    }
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

io::CalibrationRecord load_record_text(const std::string& text, const std::string& path) {
  std::vector<std::string> warnings;
  io::CalibrationRecord r = io::calibration_record_from_json(text, io::display_name(path), &warnings);
  print_warnings(warnings);
  return r;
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
  compasscal::cli::add_station(app);
  compasscal::cli::add_batch(app);
  compasscal::cli::require_decimal_numbers(app);
}

int compasscal::cli::run(int argc, char** argv) {
  CLI::App app{"compasscal: calibrate a tilt-compensated magnetic compass and tell how good the result is"};
  add_commands(app);
  app.parse_complete_callback([&app] { refuse_outputs_that_are_inputs(app); });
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
  } catch (const compasscal::cli::ExitCode& e) {
    note("compasscal: {}\n", e.what());
    return e.code();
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
