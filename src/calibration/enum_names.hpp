#pragma once
// Internal to the calibration layer: an enum's names as one table, from which its to_string, its parse
// (with a message listing the names) and the list of names all come.

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <array>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace compasscal::detail {

template <class E, std::size_t N>
using EnumNames = std::array<std::pair<E, const char*>, N>;

template <class E, std::size_t N>
const char* name_of(const EnumNames<E, N>& names, E value) {
  for (const auto& [v, name] : names)
    if (v == value) return name;
  return "unknown";
}

template <class E, std::size_t N>
std::vector<std::string> names_of(const EnumNames<E, N>& names) {
  std::vector<std::string> out;
  for (const auto& entry : names) out.emplace_back(entry.second);
  return out;
}

/// The value named `name`; nullopt for any other name, with "<what> '<name>' is not one of a, b, c" in
/// *error.
template <class E, std::size_t N>
std::optional<E> parse_name(const EnumNames<E, N>& names, const std::string& name, const char* what,
                            std::string* error) {
  for (const auto& [v, n] : names)
    if (name == n) return v;
  if (error) *error = fmt::format("{} '{}' is not one of {}", what, name, fmt::join(names_of(names), ", "));
  return std::nullopt;
}

}  // namespace compasscal::detail
