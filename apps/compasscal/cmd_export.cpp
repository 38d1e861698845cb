// compasscal export: a calibration as ArduPilot or PX4 parameters, a C header or a JSON correction
// (include/compasscal/io/export.hpp, docs/formats.md "Exports").

#include "commands.hpp"

#include "compasscal/io/errors.hpp"
#include "compasscal/io/export.hpp"
#include "compasscal/io/files.hpp"

#include <fmt/format.h>

#include <memory>

namespace compasscal::cli {

void add_export(CLI::App& app) {
  struct Opts {
    std::string cal;
    std::string format;
    std::string out = "-";
    double lsb_per_gauss = 0.0;
    double field_gauss = 0.0;
  };
  auto o = std::make_shared<Opts>();
  CLI::App* sub =
      app.add_subcommand("export", "A calibration as ArduPilot or PX4 parameters, a C header or JSON");
  sub->add_option("--cal", o->cal, "Calibration (compass file, JSON), or a built-in compass")->required();
  sub->add_option("--format", o->format, "ardupilot, px4, c-header or json")
      ->required()
      ->check(CLI::IsMember({"ardupilot", "px4", "c-header", "json"}));
  sub->add_option("--out", o->out, "Output file, or - for standard output")->capture_default_str();
  CLI::Option* lsb = sub->add_option("--lsb-per-gauss", o->lsb_per_gauss,
                                     "ardupilot, px4: the firmware driver's scale, raw LSB per gauss");
  lsb->check(CLI::PositiveNumber);
  CLI::Option* field = sub->add_option(
      "--field-gauss", o->field_gauss,
      "ardupilot, px4: the local field's magnitude in gauss (needed for a calibration in He)");
  field->check(CLI::PositiveNumber);
  sub->callback([o, lsb, field] {
    const Compass cal = load_compass(o->cal);
    io::ExportOptions options;
    if (lsb->count() > 0) options.lsb_per_gauss = o->lsb_per_gauss;
    if (field->count() > 0) options.field_gauss = o->field_gauss;
    options.source = o->cal;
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
    io::write_text_atomically(o->out, io::export_calibration(cal, format, options));
  });
}

}  // namespace compasscal::cli
