#include "commands.hpp"

#include "compasscal/calibration/methods.hpp"
#include "compasscal/io/calibration_json.hpp"
#include "compasscal/io/compass_json.hpp"
#include "compasscal/io/csv.hpp"
#include "compasscal/io/errors.hpp"
#include "compasscal/io/files.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <cstdio>
#include <memory>

namespace compasscal::cli {

namespace {
/// The magnetometer's unit as the session names it ("# mag_unit:" or --mag-unit), else LSB.
std::string mag_unit_of(const Session& s) {
  const auto it = s.metadata.find("mag_unit");
  return it == s.metadata.end() || it->second.empty() ? std::string("LSB") : it->second;
}

/// The methods' options that the command line takes as names (the library's enums), parsed at the edge.
struct MethodNames {
  std::string loss, platform_errors, align, at_rest;
  explicit MethodNames(const MethodOptions& m)
      : loss(to_string(m.joint.loss)),
        platform_errors(to_string(m.joint.platform_errors)),
        at_rest(to_string(m.handheld.at_rest)) {}
  /// Into `m`. The options' checks let through only the names these parse, but for --platform-errors (a
  /// list), whose unknown names are bad input.
  void parse_into(MethodOptions* m) const {
    m->joint.loss = loss_from_string(loss).value();
    std::string error;
    const std::optional<PlatformErrorChoice> p = platform_errors_from_string(platform_errors, &error);
    if (!p) throw io::InputError("calibrate: " + error);
    m->joint.platform_errors = *p;
    if (!align.empty()) m->handheld.align = handheld_align_from_string(align).value();
    m->handheld.at_rest = at_rest_from_string(at_rest).value();
  }
};
}  // namespace

std::map<std::string, std::string> calibration_source(const Session& s, const std::string& path,
                                                      const SessionInput& input) {
  std::map<std::string, std::string> source{{"session", path}};
  for (const char* k : {"generator", "compass", "seed", "repeats"})
    if (auto it = s.metadata.find(k); it != s.metadata.end())
      source[std::string("session_") + k] = it->second;
  input.describe(source);
  if (auto it = s.metadata.find("mag_unit"); it != s.metadata.end()) source["session_mag_unit"] = it->second;
  return source;
}

void add_calibrate(CLI::App& app) {
  struct Opts {
    std::string session;
    std::string method = "error-separation";
    std::string out = "-";
    std::string platform;
    MethodOptions methods;
    MethodNames names{methods};
    SessionInput input;
    LogThinningOptions thinning;
  };
  auto o = std::make_shared<Opts>();
  CLI::App* sub =
      app.add_subcommand("calibrate", "Calibrate the compass from a session, writing a calibration file");
  sub->add_option("session", o->session, "Session file (CSV), or - for standard input")->required();
  sub->add_option("--method", o->method, "Calibration method")
      ->capture_default_str()
      ->check(CLI::IsMember(calibration_methods()));
  sub->add_option("--out", o->out, "Calibration file (JSON), or - for standard output")
      ->capture_default_str();
  sub->add_option("--platform", o->platform,
                  "Compass file whose 'platform' object describes the platform's known imperfections");
  sub->add_option("--mag-saturation", o->methods.error_separation.mag_saturation_lsb,
                  "Magnetometer saturation level, LSB (default: the session's mag_saturation_lsb metadata)")
      ->check(kFiniteNonNegative);
  sub->add_option("--acc-saturation", o->methods.error_separation.acc_saturation_lsb,
                  "Accelerometer saturation level, LSB (default: the session's acc_saturation_lsb metadata)")
      ->check(kFiniteNonNegative);
  sub->add_flag("--soft-iron", o->methods.joint.soft_iron,
                "joint: fit T as a general 3x3 matrix (soft iron fixed to the body; its split into "
                "sensitivities and axes is then not separable)");
  sub->add_option("--platform-errors", o->names.platform_errors,
                  "joint: the platform errors to estimate: auto (those the session determines), none, or a "
                  "comma list of base_tilt_x, base_tilt_y, nonperp_yz, nonperp_xz, nonperp_xy, mount_x, "
                  "mount_y, mount_z")
      ->capture_default_str();
  sub->add_option("--loss", o->names.loss,
                  fmt::format("joint: robust loss on each position ({})", fmt::join(loss_names(), ", ")))
      ->capture_default_str()
      ->check(CLI::IsMember(loss_names()));
  sub->add_option("--reference-std", o->methods.joint.reference_std_deg,
                  "joint on reference attitudes (a session with ref_heading_deg,... or ref_qw,... and no "
                  "encoders): the reference's attitude noise, 1 sigma per axis, deg")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 10.0));
  sub->add_option("--align", o->names.align,
                  "sphere, ellipsoid, ellipsoid-ml, auto: rotate the magnetometer into the accelerometer's "
                  "frame from the constant field-gravity angle (accel), or not (none); default: accel when "
                  "the session has accelerometer columns and its attitudes vary enough")
      ->check(CLI::IsMember({"accel", "none"}));
  sub->add_option("--at-rest", o->names.at_rest,
                  "sphere, ellipsoid, ellipsoid-ml, auto: which readings may be at rest (the accelerometer "
                  "measures gravity alone): segments (those in static segments of 10 or more readings, and "
                  "the poses), readings (any with |f| within 0.02 g of 1 g), auto (segments where they hold "
                  "12 readings or more)")
      ->capture_default_str()
      ->check(CLI::IsMember({"auto", "segments", "readings"}));
  sub->add_option("--acc-calibration", o->methods.handheld.acc_calibration,
                  "sphere, ellipsoid, ellipsoid-ml, auto: calibrate the accelerometer from the poses or the "
                  "readings at rest (auto), or use it as given (given: already in g, or in m/s^2 read with "
                  "--acc-unit m/s2; heading then relative to its axes)")
      ->capture_default_str()
      ->check(CLI::IsMember({"auto", "given"}));
  sub->add_option(
         "--max-readings", o->thinning.max_readings,
         "sphere, ellipsoid, ellipsoid-ml, auto: the most readings of a hand-held log held in memory; "
         "a longer log is thinned (readings in motion in blocks, static segments to their first "
         "readings and one per 0.5 s; poses and the largest readings whole), 0: no limit")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  add_session_input_options(sub, o->input);
  sub->callback([o] {
    if (!o->platform.empty()) o->methods.error_separation.platform = load_compass(o->platform).platform;
    o->names.parse_into(&o->methods);
    std::string error;
    const std::unique_ptr<Calibrator> calibrator = make_calibrator(o->method, o->methods, &error);
    if (!calibrator) throw io::InputError("calibrate: " + error);
    LogThinningSummary thinned;
    const Session s = o->input.read_thinned(o->session, o->thinning, &thinned);
    CalibrationResult r = calibrator->calibrate(s);
    if (thinned.thinned()) r.notes.push_back(thinned.describe(o->thinning));
    // Exit 2 for options the method cannot take (bad input), 1 for data that cannot determine it.
    if (r.status == CalibrationStatus::kBadOptions) throw io::InputError(r.message);
    if (!r.ok()) throw CommandFailure(r.message);
    std::map<std::string, std::string> source = calibration_source(s, o->session, o->input);
    if (const HandheldReport* h = report_of<HandheldReport>(r); h && h->accel_protocol == "given")
      source["session_acc_given"] = "true";
    if (thinned.thinned()) {
      source["session_readings"] = std::to_string(thinned.log_readings);
      source["readings_held"] = std::to_string(thinned.held_readings);
    }
    io::write_text_atomically(o->out, io::calibration_to_json(r, source));
    if (o->out == "-")
      note("{}", io::calibration_summary(r, mag_unit_of(s)));
    else
      io::write_standard_output(io::calibration_summary(r, mag_unit_of(s)) +
                                fmt::format("wrote {}\n", o->out));
  });
}

}  // namespace compasscal::cli
