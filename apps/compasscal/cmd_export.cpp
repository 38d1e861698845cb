// compasscal export: a calibration as ArduPilot or PX4 parameters, a C header or a JSON correction
// (include/compasscal/io/export.hpp, docs/formats.md "Exports").

#include "commands.hpp"

#include "compasscal/io/errors.hpp"
#include "compasscal/io/export.hpp"
#include "compasscal/io/files.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <cmath>
#include <memory>
#include <string>
#include <vector>

namespace compasscal::cli {

void add_export(CLI::App& app) {
  struct Opts {
    std::string cal;
    std::string format;
    std::string out = "-";
    double lsb_per_gauss = 0.0;
    double field_gauss = 0.0;
    double max_heading_cost_deg = io::kDefaultMaxHeadingCostDeg;
    double offs_max_mg = io::kArduPilotOffsMaxDefaultMg;
  };
  auto o = std::make_shared<Opts>();
  CLI::App* sub =
      app.add_subcommand("export", "A calibration as ArduPilot or PX4 parameters, a C header or JSON");
  sub->add_option("--cal", o->cal, "Calibration (compass file, JSON), or a built-in compass")->required();
  const std::vector<std::string>& formats = io::export_format_names();
  sub->add_option(
         "--format", o->format,
         fmt::format("{} or {}", fmt::join(formats.begin(), formats.end() - 1, ", "), formats.back()))
      ->required()
      ->check(CLI::IsMember(formats));
  sub->add_option("--out", o->out, "Output file, or - for standard output")->capture_default_str();
  CLI::Option* lsb = sub->add_option("--lsb-per-gauss", o->lsb_per_gauss,
                                     "ardupilot, px4: the firmware driver's scale, raw LSB per gauss");
  lsb->check(kFinitePositive);
  CLI::Option* field = sub->add_option(
      "--field-gauss", o->field_gauss,
      "ardupilot, px4: the local field's magnitude in gauss (needed for a calibration in He)");
  field->check(kFinitePositive);
  sub->add_option(
         "--max-heading-cost", o->max_heading_cost_deg,
         "ardupilot, px4: the most heading (deg, at level) the rotation these formats cannot hold may "
         "cost; a calibration that costs more is refused")
      ->capture_default_str()
      ->check(kFiniteNonNegative);
  sub->add_option("--offs-max", o->offs_max_mg,
                  "ardupilot: the vehicle's COMPASS_OFFS_MAX (mG), for the warning on larger offsets")
      ->capture_default_str()
      ->check(kFinitePositive);
  sub->callback([o, lsb, field] {
    const Compass cal = load_compass(o->cal);
    io::ExportOptions options;
    if (lsb->count() > 0) options.lsb_per_gauss = o->lsb_per_gauss;
    if (field->count() > 0) options.field_gauss = o->field_gauss;
    options.source = o->cal;
    options.max_heading_cost_deg = o->max_heading_cost_deg;
    options.ardupilot_offs_max_mg = o->offs_max_mg;
    const io::ExportFormat format = *io::export_format_from_string(o->format);
    if (format == io::ExportFormat::kArduPilot || format == io::ExportFormat::kPx4) {
      if (!options.lsb_per_gauss)
        throw io::InputError(
            fmt::format("--lsb-per-gauss is required for --format {}: the autopilots correct a "
                        "field their driver has already scaled to gauss",
                        o->format));
      try {
        io::gauss_per_field_unit(cal, options);
      } catch (const io::InputError& e) {
        throw io::InputError(
            fmt::format("--field-gauss is required for --format {}: {}", o->format, e.what()));
      }
    }
    std::vector<std::string> notes;
    std::string text;
    try {
      text = io::export_calibration(cal, format, options, &notes);
    } catch (const io::HeadingCostError& e) {
      throw io::InputError(
          fmt::format("{} (--max-heading-cost {:.0f} would allow it)", e.what(), std::ceil(e.cost_deg)));
    }
    io::write_text_atomically(o->out, text);
    for (const std::string& n : notes) note("compasscal: export: {}\n", n);
  });
}

}  // namespace compasscal::cli
