#include "compasscal/io/columns.hpp"

#include "compasscal/io/errors.hpp"
#include "csv_dialect.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <string_view>

namespace compasscal::io {

const std::vector<std::string>& ColumnMapping::known_names() {
  static const std::vector<std::string> names = {
      "mag_x",         "mag_y",        "mag_z",    "acc_x",    "acc_y",  "acc_z",
      "gyr_x",         "gyr_y",        "gyr_z",    "position", "phase",  "enc_x_deg",
      "enc_y_deg",     "enc_z_deg",    "mounting", "t_s",      "pose",   "ref_heading_deg",
      "ref_pitch_deg", "ref_roll_deg", "ref_qw",   "ref_qx",   "ref_qy", "ref_qz"};
  return names;
}

ColumnMapping ColumnMapping::parse(const std::string& spec) {
  ColumnMapping m;
  const std::string_view all = detail::trim(spec);
  if (all.empty()) return m;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = all.find(',', start);
    const std::string_view entry =
        all.substr(start, comma == std::string_view::npos ? all.npos : comma - start);
    const std::size_t eq = entry.find('=');
    const std::string name(detail::trim(entry.substr(0, eq == std::string_view::npos ? 0 : eq)));
    const std::string column(eq == std::string_view::npos ? "" : detail::trim(entry.substr(eq + 1)));
    if (eq == std::string_view::npos || name.empty() || column.empty())
      throw InputError(fmt::format("'{}' is not NAME=COLUMN", entry));
    const auto& known = known_names();
    if (std::find(known.begin(), known.end(), name) == known.end())
      throw InputError(
          fmt::format("'{}' is not a column compasscal reads (one of {})", name, fmt::join(known, ", ")));
    for (const auto& [n, c] : m.entries_) {
      if (n == name) throw InputError(fmt::format("'{}' is mapped twice", name));
      if (c == column) throw InputError(fmt::format("column '{}' is mapped twice", column));
    }
    m.entries_.emplace_back(name, column);
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  return m;
}

void ColumnMapping::rename(std::vector<std::string>& header, const std::string& source,
                           std::size_t header_line) const {
  std::vector<std::size_t> at;
  for (const auto& [name, column] : entries_) {
    const auto it = std::find(header.begin(), header.end(), column);
    if (it == header.end())
      throw InputError::at_line(source, header_line,
                                fmt::format("no column '{}' (mapped to '{}')", column, name));
    if (name != column && std::find(header.begin(), header.end(), name) != header.end())
      throw InputError::at_line(
          source, header_line,
          fmt::format("'{}' is mapped to '{}', but the file has a column '{}' too", column, name, name));
    at.push_back(std::size_t(it - header.begin()));
  }
  for (std::size_t k = 0; k < at.size(); ++k) header[at[k]] = entries_[k].first;
}

namespace {

/// A column name folded for comparison: lower case, without '_', '.', '-', ' ' and a trailing unit in
/// brackets ("Mag_X [uT]" -> "magx").
std::string fold(std::string_view name) {
  std::string out;
  for (const char c : name) {
    if (c == '[' || c == '(') break;
    if (c == '_' || c == '.' || c == '-' || c == ' ') continue;
    out += char(c >= 'A' && c <= 'Z' ? c - 'A' + 'a' : c);
  }
  return out;
}

/// The header's column whose folded name is one of `stems` followed by `axis`, or "".
std::string find_alias(const std::vector<std::string>& header, const std::vector<std::string>& stems,
                       char axis) {
  for (const std::string& stem : stems)
    for (const auto& h : header)
      if (fold(h) == stem + axis) return h;
  return "";
}

}  // namespace

std::string suggest_mapping(const std::vector<std::string>& header) {
  static const std::vector<std::string> mag_stems = {"mag", "m", "magnetometer", "magnetic", "compass",
                                                     "h",   "b"};
  static const std::vector<std::string> acc_stems = {"acc",          "a", "accel", "accelerometer",
                                                     "acceleration", "f"};
  std::vector<std::string> mag, acc;
  for (const char axis : {'x', 'y', 'z'}) {
    mag.push_back(find_alias(header, mag_stems, axis));
    acc.push_back(find_alias(header, acc_stems, axis));
  }
  if (std::find(mag.begin(), mag.end(), "") != mag.end()) return "";
  std::string out = fmt::format("mag_x={},mag_y={},mag_z={}", mag[0], mag[1], mag[2]);
  if (std::find(acc.begin(), acc.end(), "") == acc.end())
    out += fmt::format(",acc_x={},acc_y={},acc_z={}", acc[0], acc[1], acc[2]);
  return out;
}

}  // namespace compasscal::io
