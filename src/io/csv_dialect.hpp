#pragma once
// The CSV dialect's line rules (docs/formats.md, "CSV files in general"), shared by the whole-file parser
// (csv.cpp) and the streaming reader (csv_stream.cpp). Internal to the io layer.

#include "compasscal/io/errors.hpp"

#include <fmt/format.h>

#include <string>
#include <string_view>

namespace compasscal::io::detail {

/// A field or line without its leading spaces and tabs and its trailing spaces, tabs and '\r'.
inline std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

/// The UTF-8 byte-order mark, skipped once at the very start of a file.
inline constexpr std::string_view kByteOrderMark = "\xEF\xBB\xBF";

/// Refuses a byte-order mark anywhere but at the start of the file (a second one, or one before a later
/// line), naming its line and column, so that every reader gives the same message.
inline void refuse_byte_order_mark(std::string_view line, const std::string& source, std::size_t line_no) {
  if (const std::size_t at = line.find(kByteOrderMark); at != std::string_view::npos)
    throw InputError::at_line(source, line_no,
                              fmt::format("a byte-order mark (U+FEFF) at column {}: only one is allowed, at "
                                          "the very start of the file",
                                          at + 1));
}

/// Refuses a line that is not text: a byte that is not UTF-8 (as the whole-file reader does) or a NUL byte.
inline void refuse_non_text(std::string_view line, const std::string& source, std::size_t line_no) {
  if (const std::size_t bad = invalid_utf8_offset(line); bad != std::string_view::npos)
    throw InputError::at_line(source, line_no,
                              fmt::format("byte 0x{:02X} at column {} is not UTF-8 (text files are UTF-8)",
                                          static_cast<unsigned char>(line[bad]), bad + 1));
  if (line.find('\0') != std::string_view::npos)
    throw InputError::at_line(source, line_no, "binary data (a NUL byte) in a text file");
}

}  // namespace compasscal::io::detail
