#pragma once
// The CSV dialect's line rules (docs/formats.md, "CSV files in general"), shared by the whole-file parser
// (csv.cpp) and the streaming reader (csv_stream.cpp). Internal to the io layer.

#include <string_view>

namespace compasscal::io::detail {

/// A field or line without its leading spaces and tabs and its trailing spaces, tabs and '\r'.
inline std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

}  // namespace compasscal::io::detail
