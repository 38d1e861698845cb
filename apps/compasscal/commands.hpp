#pragma once
// The subcommands of the compasscal tool, one file each (cmd_<name>.cpp). Each registers itself on the app;
// its callback throws io::InputError for bad input (exit 2) and CommandFailure when a computation fails (exit 1).

#include <CLI/CLI.hpp>

#include <stdexcept>
#include <string>

namespace compasscal::cli {

/// A computation that could not be done (a refusal with its reason): exit code 1, nothing written.
class CommandFailure : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

void add_plan(CLI::App& app);
void add_simulate(CLI::App& app);
void add_apply(CLI::App& app);
void add_demo(CLI::App& app);
void add_calibrate(CLI::App& app);
void add_response(CLI::App& app);

}  // namespace compasscal::cli
