#include "commands.hpp"

#include "compasscal/evaluation/calibration_diff.hpp"
#include "compasscal/io/calibration_json.hpp"
#include "compasscal/io/compass_json.hpp"
#include "compasscal/io/files.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <memory>

namespace compasscal::cli {

std::string diff_to_json(const CalibrationDiff& d) {
  nlohmann::json groups = nlohmann::json::array();
  for (const auto& g : d.groups)
    groups.push_back({{"group", g.group},
                      {"change", g.description},
                      {"size", g.size},
                      {"heading_error_deg", {{"max", g.heading_max_deg}, {"rms", g.heading_rms_deg}}}});
  nlohmann::json doc = {
      {"groups", groups},
      {"heading_error_deg", {{"max", d.heading_max_deg}, {"rms", d.heading_rms_deg}}},
      {"largest", d.largest},
      {"separable", d.separable},
      {"T_change",
       {{"relative_change_pct", d.T.relative_change_pct},
        {"common_scale_pct", d.T.common_scale_pct},
        {"rotation_deg", d.T.rotation_deg},
        {"rotation_axis_b", {d.T.rotation_axis_b.x(), d.T.rotation_axis_b.y(), d.T.rotation_axis_b.z()}},
        {"stretch_pct", d.T.stretch_pct}}}};
  if (!d.separable) doc["not_separable"] = d.not_separable;
  return doc.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
}

std::string diff_table(const CalibrationDiff& d) {
  std::string s =
      "What changed, error group by error group, and the heading error of the old calibration on the\n"
      "compass as it is now (that group alone; level and pitch/roll to +-60 deg, max / rms deg):\n";
  for (const auto& g : d.groups)
    s += fmt::format("  {:<14} {:7.3f} / {:6.3f}   {}\n", g.group, g.heading_max_deg, g.heading_rms_deg,
                     g.description);
  s += fmt::format("  {:<14} {:7.3f} / {:6.3f}   all groups together; the largest effect: {}\n", "all",
                   d.heading_max_deg, d.heading_rms_deg, d.largest);
  if (!d.separable) s += "Not separable: " + d.not_separable + ".\n";
  return s;
}

void add_diff(CLI::App& app) {
  struct Opts {
    std::string a, b;
    bool json = false;
  };
  auto o = std::make_shared<Opts>();
  CLI::App* sub =
      app.add_subcommand("diff", "What changed between two calibrations, and what it does to heading");
  sub->add_option("old", o->a, "The earlier calibration (compass file)")->required();
  sub->add_option("new", o->b, "The later calibration (compass file)")->required();
  sub->add_flag("--json", o->json, "Print JSON");
  sub->callback([o] {
    // A calibration's file says whether its T was fitted as a general matrix (its split then not the
    // sensor's).
    auto load = [](const std::string& path, bool* general_T) {
      if (auto builtin = builtin_compass(path)) return *builtin;
      const io::CalibrationRecord record = load_record_text(io::read_text(path), path);
      *general_T = io::fitted_general_T(record);
      return record.result.compass;
    };
    CompareOptions co;
    const Compass a = load(o->a, &co.a_general_T);
    const Compass b = load(o->b, &co.b_general_T);
    const CalibrationDiff d = compare_calibrations(a, b, co);
    fmt::print("{}", o->json ? diff_to_json(d) : diff_table(d));
  });
}

}  // namespace compasscal::cli
