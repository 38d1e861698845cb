#include "commands.hpp"

#include "compasscal/error_budget.hpp"
#include "compasscal/evaluation.hpp"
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

void add_report(CLI::App& app) {
  struct Opts {
    std::string cal, session, truth, out;
    double platform_std_deg = 0.03;
  };
  auto o = std::make_shared<Opts>();
  CLI::App* sub = app.add_subcommand(
      "report", "Write a self-contained HTML report of a calibration on a session, with each figure's data as CSV");
  sub->add_option("--cal", o->cal, "Calibration (compass file, JSON)")->required();
  sub->add_option("session", o->session, "Platform session (CSV), or - for standard input")->required();
  sub->add_option("--truth", o->truth, "The simulated truth (compass file) as the reference instead of the platform");
  sub->add_option("--out", o->out,
                  "Report file (HTML); the figures' data are written beside it as <stem>_<figure>.csv")
      ->required();
  sub->add_option("--platform-std", o->platform_std_deg,
                  "1-sigma attitude error of the platform for the error budget, deg")
      ->capture_default_str();
  sub->callback([o] {
    namespace fs = std::filesystem;
    if (o->out == "-" || o->out.empty() || fs::path(o->out).filename().empty())
      throw io::InputError(fmt::format("report: --out '{}': must name a file (the figures' CSV files are written "
                                       "beside it)",
                                       o->out));
    const Compass cal = io::read_compass(o->cal);
    const std::string cal_text = builtin_compass(o->cal) ? std::string() : io::read_text(o->cal);
    std::optional<Compass> truth;
    if (!o->truth.empty()) truth = io::read_compass(o->truth);
    const Session s = io::read_session(o->session);
    require_platform_session(s, o->session);
    EvaluationOptions eo;
    eo.truth = truth ? &*truth : nullptr;
    eo.eval_phase_only = true;
    const Evaluation ev = evaluate(cal, s, eo);
    if (ev.positions.empty()) throw CommandFailure(fmt::format("{}: no positions to evaluate", o->session));
    std::optional<ErrorBudget> budget;
    if (auto u = cal_text.empty() ? std::nullopt : io::uncertainty_from_calibration_json(cal_text, o->cal)) {
      u->platform_std_deg = o->platform_std_deg;
      budget = predict_error_budget(cal, *u, ev, !truth);
    }

    report::ReportInput in;
    in.cal = &cal;
    in.cal_json = cal_text;
    in.cal_source = o->cal;
    in.session_source = io::display_name(o->session);
    in.truth_source = o->truth;
    in.session = &s;
    in.evaluation = &ev;
    in.truth = truth ? &*truth : nullptr;
    in.budget = budget ? &*budget : nullptr;
    const fs::path out(o->out);
    const report::ReportFiles files = report::make_report(in, out.stem().string());

    // Every content is ready: write each file to a temporary name beside its target, and rename them all into
    // place only when all were written, so a failed run leaves no report and no partial set of CSVs.
    const fs::path dir = out.parent_path().empty() ? fs::path(".") : out.parent_path();
    std::vector<std::pair<std::string, std::string>> all = files.csv;
    all.emplace_back(out.filename().string(), files.html);
    std::error_code ec;
    fs::create_directories(dir, ec);
    std::vector<std::pair<fs::path, fs::path>> staged;  // (temporary, target)
    try {
      for (const auto& [name, content] : all) {
        const fs::path target = dir / name;
        const fs::path tmp = dir / fmt::format(".{}.report-tmp", name);
        io::write_text_atomically(tmp.string(), content);
        staged.emplace_back(tmp, target);
      }
      for (const auto& [tmp, target] : staged) {
        fs::rename(tmp, target, ec);
        if (ec) throw std::runtime_error(fmt::format("{}: cannot rename into place: {}", target.string(), ec.message()));
      }
    } catch (...) {
      for (const auto& [tmp, target] : staged) fs::remove(tmp, ec);
      throw;
    }
    fmt::print(stderr, "wrote {} and {} CSV files beside it\n", o->out, files.csv.size());
  });
}

}  // namespace compasscal::cli
