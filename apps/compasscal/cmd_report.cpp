#include "commands.hpp"

#include "compasscal/evaluation/error_budget.hpp"
#include "compasscal/evaluation/evaluation.hpp"
#include "compasscal/io/calibration_json.hpp"
#include "compasscal/io/compass_json.hpp"
#include "compasscal/io/csv.hpp"
#include "compasscal/io/errors.hpp"
#include "compasscal/io/files.hpp"
#include "compasscal/report/html_report.hpp"

#include <fmt/format.h>

#include <filesystem>
#include <memory>
#include <optional>
#include <stdexcept>
#include <system_error>
#include <vector>

namespace compasscal::cli {

std::size_t write_report(const EvaluatedSession& e, const std::string& cal_path,
                         const std::string& session_path, const std::string& truth_path,
                         const std::string& out_path, const report::ReportVerdict* verdict) {
  namespace fs = std::filesystem;
  report::ReportInput in;
  in.verdict = verdict;
  in.cal = &e.cal;
  in.record = e.record ? &*e.record : nullptr;
  in.cal_source = cal_path;
  in.session_source = io::display_name(session_path);
  in.truth_source = truth_path;
  in.session = &e.session;
  in.evaluation = &e.ev;
  in.truth = e.truth ? &*e.truth : nullptr;
  in.budget = e.budget ? &*e.budget : nullptr;
  const fs::path out(out_path);
  const report::ReportFiles files = report::make_report(in, out.stem().string());
  // Every content is ready; all files are staged before any is renamed into place (write_files_atomically).
  std::vector<std::pair<std::string, std::string>> all = files.csv;
  all.emplace_back(out.filename().string(), files.html);
  io::write_files_atomically(out.parent_path().empty() ? "." : out.parent_path().string(), all);
  return files.csv.size();
}

void add_report(CLI::App& app) {
  struct Opts {
    std::string cal, session, truth, out;
    double platform_std_deg = 0.03;
    SessionInput input;
  };
  auto o = std::make_shared<Opts>();
  CLI::App* sub = app.add_subcommand(
      "report",
      "Write a self-contained HTML report of a calibration on a session, with each figure's data as CSV");
  sub->add_option("--cal", o->cal, "Calibration (compass file, JSON)")->required();
  sub->add_option("session", o->session, "Platform session (CSV), or - for standard input")->required();
  sub->add_option("--truth", o->truth,
                  "The simulated truth (compass file) as the reference instead of the platform");
  sub->add_option("--out", o->out,
                  "Report file (HTML); the figures' data are written beside it as <stem>_<figure>.csv")
      ->required();
  add_platform_std_option(sub, o->platform_std_deg);
  add_session_input_options(sub, o->input);
  sub->callback([o] {
    namespace fs = std::filesystem;
    if (o->out == "-" || o->out.empty() || fs::path(o->out).filename().empty())
      throw io::InputError(
          fmt::format("report: --out '{}': must name a file (the figures' CSV files are written "
                      "beside it)",
                      o->out));
    const EvaluatedSession e =
        load_and_evaluate(o->cal, o->session, o->truth, true, o->platform_std_deg, o->input);
    const std::size_t n_csv = write_report(e, o->cal, o->session, o->truth, o->out);
    note("wrote {} and {} CSV files beside it\n", o->out, n_csv);
  });
}

}  // namespace compasscal::cli
