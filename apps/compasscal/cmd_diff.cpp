#include "commands.hpp"

#include "compasscal/evaluation/compare.hpp"
#include "compasscal/io/compass_json.hpp"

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
  nlohmann::json doc = {{"groups", groups},
                        {"heading_error_deg", {{"max", d.heading_max_deg}, {"rms", d.heading_rms_deg}}},
                        {"largest", d.largest}};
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
    const CalibrationDiff d = compare_calibrations(load_compass(o->a), load_compass(o->b));
    fmt::print("{}", o->json ? diff_to_json(d) : diff_table(d));
  });
}

}  // namespace compasscal::cli
