#pragma once
// The subcommands of the compasscal tool, one file each (cmd_<name>.cpp). Each registers itself on the app;
// its callback throws io::InputError for bad input (exit 2) and CommandFailure when a computation fails (exit 1).

#include "compasscal/compare.hpp"
#include "compasscal/session.hpp"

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
void add_evaluate(CLI::App& app);
void add_diff(CLI::App& app);

/// Throws io::InputError unless the session has platform and accelerometer columns.
void require_platform_session(const Session& s, const std::string& path);
std::string diff_to_json(const CalibrationDiff& d);
std::string diff_table(const CalibrationDiff& d);
void add_response(CLI::App& app);
void add_report(CLI::App& app);

}  // namespace compasscal::cli
