// libFuzzer harness: a calibration JSON through every export format (io/export.cpp, issue 18). An input the
// compass reader refuses is done; a calibration it accepts is exported in each format, and each export is
// either refused (InputError, with a message) or parsed back by its format's strict reader
// (tests/support/export_readback.hpp) and gives apply's corrected field on 16 readings of the calibration's
// own model within float32's precision; its text never carries a line or a comment end from the strings,
// and the C header's code does not depend on them. Anything else aborts.
#include "compasscal/io/compass_json.hpp"
#include "compasscal/io/errors.hpp"
#include "compasscal/io/export.hpp"

#include "support/export_readback.hpp"

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

namespace {

using compasscal::Compass;
namespace io = compasscal::io;
namespace test = compasscal::test;

[[noreturn]] void fail(const char* format, const std::string& what) {
  std::fprintf(stderr, "fuzz_export: %s: %s\n", format, what.c_str());
  std::abort();
}

void check_format(const Compass& cal, io::ExportFormat format, const char* name, const io::ExportOptions& o,
                  const std::vector<compasscal::Vec3>& raws) {
  std::string text;
  try {
    text = io::export_calibration(cal, format, o);
  } catch (const io::InputError& e) {
    if (std::string(e.what()).empty()) fail(name, "a refusal without a message");
    return;  // refused: a value the format cannot hold, or a turn it would lose
  }
  try {
    const test::RoundTrip r = test::round_trip(cal, format, o, text, raws);
    if (!(r.worst_ratio <= 1.0))
      fail(name, "round trip off by " + std::to_string(r.worst_ratio) + " tolerances (relative " +
                     std::to_string(r.worst_relative) + ")\n" + text);
    if (format == io::ExportFormat::kCHeader) {
      Compass plain = cal;
      plain.field.unit = "u";
      io::ExportOptions po = o;
      po.source = "s";
      if (test::c_code_without_comments(text) !=
          test::c_code_without_comments(io::export_calibration(plain, format, po)))
        fail(name, "the C header's code depends on the strings\n" + text);
    }
    if (format == io::ExportFormat::kJson && io::invalid_utf8_offset(cal.field.unit) == std::string::npos &&
        test::read_json(text).unit != cal.field.unit)
      fail(name, "the JSON export's unit differs from the calibration's");
  } catch (const test::ReadbackError& e) {
    fail(name, std::string(e.what()) + "\n" + text);
  } catch (const io::InputError& e) {
    fail(name, std::string("refused on the second look: ") + e.what());
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  Compass cal;
  try {
    cal = io::compass_from_json(text, "fuzz.json");
  } catch (const io::InputError&) {
    return 0;
  }
  io::ExportOptions o;
  o.field_gauss = 0.5;
  o.source = cal.name.empty() ? std::string("fuzz\n*/ COMPASS_USE,0.json") : cal.name;
  o.max_heading_cost_deg = 180.0;  // every turn exported, so that its round trip is checked too
  // A driver scale that makes the firmware's matrix near 1, as a real driver's does; when the calibration
  // is too odd for one, the firmware formats are left to refuse it.
  const double c_norm = io::correction_matrix(cal.mag).reshaped().stableNorm();
  const double scale = 1.0 / (0.5 / cal.field.magnitude * c_norm / std::sqrt(3.0));
  o.lsb_per_gauss = std::isfinite(scale) && scale > 0.0 ? scale : 1000.0;
  const auto raws = test::random_raw_readings(cal, 16, size);
  check_format(cal, io::ExportFormat::kArduPilot, "ardupilot", o, raws);
  check_format(cal, io::ExportFormat::kPx4, "px4", o, raws);
  check_format(cal, io::ExportFormat::kCHeader, "c-header", o, raws);
  check_format(cal, io::ExportFormat::kJson, "json", o, raws);
  return 0;
}
