// compasscal: calibration of tilt-compensated magnetic compasses. See README.md and docs/.

#include "commands.hpp"

#include "compasscal/io/compass_json.hpp"
#include "compasscal/io/errors.hpp"
#include "compasscal/io/files.hpp"
#include "compasscal/version.hpp"

#include <fmt/format.h>

#include <cstdio>
#include <exception>

namespace compasscal::cli {

namespace {
void print_warnings(const std::vector<std::string>& warnings) {
  for (const auto& w : warnings) fmt::print(stderr, "compasscal: warning: {}\n", w);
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

int main(int argc, char** argv) {
  CLI::App app{"compasscal: calibrate a tilt-compensated magnetic compass and tell how good the result is"};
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
    fmt::print(stderr, "compasscal: error: {}\n", e.what());
    return 2;
  } catch (const compasscal::cli::CommandFailure& e) {
    fmt::print(stderr, "compasscal: {}\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    fmt::print(stderr, "compasscal: failed: {}\n", e.what());
    return 1;
  }
  return 0;
}
