// libFuzzer harness: the compass and calibration JSON readers (io/compass_json.cpp,
// io/calibration_record.cpp). Any input either parses or throws InputError; a compass that parses is written
// and read back, and so is a calibration record.
#include "compasscal/io/calibration_record.hpp"
#include "compasscal/io/compass_json.hpp"
#include "compasscal/io/errors.hpp"

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    std::vector<std::string> warnings;
    const compasscal::Compass c = compasscal::io::compass_from_json(text, "fuzz.json", &warnings);
    const compasscal::Compass back =
        compasscal::io::compass_from_json(compasscal::io::compass_to_json(c), "back");
    if (back.name.size() > c.name.size() * 3 + 3) std::abort();  // U+FFFD for each bad byte at most
  } catch (const compasscal::io::InputError&) {
  }
  try {
    const compasscal::io::CalibrationRecord record =
        compasscal::io::calibration_record_from_json(text, "fuzz.json");
    (void)compasscal::io::uncertainty_of(record);
    (void)compasscal::io::calibration_record_from_json(compasscal::io::to_json(record), "back");
  } catch (const compasscal::io::InputError&) {
  }
  return 0;
}
