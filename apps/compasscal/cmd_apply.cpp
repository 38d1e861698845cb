#include "commands.hpp"

#include "compasscal/core/heading.hpp"
#include "compasscal/io/compass_json.hpp"
#include "compasscal/io/csv.hpp"
#include "compasscal/io/errors.hpp"
#include "compasscal/io/files.hpp"

#include <fmt/format.h>

#include <memory>

namespace compasscal::cli {

void add_apply(CLI::App& app) {
  struct Opts {
    std::string cal;
    std::string input = "-";
    std::string out = "-";
    std::string stage = "all";
    bool assume_level = false;
  };
  auto o = std::make_shared<Opts>();
  CLI::App* sub = app.add_subcommand("apply", "Heading, pitch and roll of every reading with a calibration");
  sub->add_option("--cal", o->cal, "Calibration (compass file, JSON), or 'paper'")->required();
  sub->add_option("input", o->input, "Session file (CSV), or - for standard input")->capture_default_str();
  sub->add_option("--out", o->out, "Output file (CSV), or - for standard output")->capture_default_str();
  sub->add_option("--stage", o->stage, "Magnetometer correction: raw, bias, bias_scale or all")
      ->capture_default_str()
      ->check(CLI::IsMember({"raw", "bias", "bias_scale", "all"}));
  sub->add_flag("--assume-level", o->assume_level,
                "For a session without accelerometer columns: take pitch = roll = 0");
  sub->callback([o] {
    const Compass cal = load_compass(o->cal);
    const Session s = io::read_session(o->input);
    if (!s.has_acc && !o->assume_level)
      throw io::InputError(
          fmt::format("{}: no accelerometer columns (acc_x, acc_y, acc_z): tilt cannot be "
                      "compensated; pass --assume-level for a compass held level",
                      io::display_name(o->input)));
    const MagStage stage = *mag_stage_from_string(o->stage);
    std::string out;
    out += s.has_platform ? "position,phase,heading_deg,pitch_deg,roll_deg\n"
                          : "heading_deg,pitch_deg,roll_deg\n";
    for (const Reading& r : s.readings) {
      const HeadingSolution h =
          s.has_acc ? solve_heading(cal, r.mag, r.acc, stage) : solve_heading_level(cal, r.mag, stage);
      if (s.has_platform) out += fmt::format("{},{},", r.position, r.phase);
      out += fmt::format("{},{},{}\n", io::format_number(h.heading_deg), io::format_number(h.pitch_deg),
                         io::format_number(h.roll_deg));
    }
    io::write_text_atomically(o->out, out);
  });
}

}  // namespace compasscal::cli
