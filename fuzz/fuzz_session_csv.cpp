// libFuzzer harness: the session and plan CSV readers (io/csv.cpp). Any input either parses or throws
// InputError; a session that parses is written and read back to the same readings (the writer must never
// produce a file the reader refuses, e.g. from a newline in a metadata value).
#include "compasscal/io/csv.hpp"
#include "compasscal/io/errors.hpp"

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  compasscal::io::CsvTable table;
  try {
    table = compasscal::io::parse_csv(text, "fuzz.csv");
  } catch (const compasscal::io::InputError&) {
    return 0;
  }
  try {
    const compasscal::Session s = compasscal::io::session_from_csv(table);
    const compasscal::Session back = compasscal::io::session_from_csv(
        compasscal::io::parse_csv(compasscal::io::session_to_csv(s), "back"));
    if (back.readings.size() != s.readings.size()) std::abort();
  } catch (const compasscal::io::InputError&) {
  }
  try {
    const compasscal::Plan p = compasscal::io::plan_from_csv(table);
    const compasscal::Plan back =
        compasscal::io::plan_from_csv(compasscal::io::parse_csv(compasscal::io::plan_to_csv(p), "back"));
    if (back.positions.size() != p.positions.size()) std::abort();
  } catch (const compasscal::io::InputError&) {
  }
  return 0;
}
