#include "compasscal/io/errors.hpp"

#include <fmt/format.h>

namespace compasscal::io {

InputError InputError::at_line(const std::string& file, std::size_t line, const std::string& problem) {
  return InputError(line > 0 ? fmt::format("{}:{}: {}", file, line, problem)
                             : fmt::format("{}: {}", file, problem));
}

InputError InputError::at_path(const std::string& file, const std::string& json_path,
                               const std::string& problem) {
  return InputError(fmt::format("{}: {}: {}", file, json_path, problem));
}

}  // namespace compasscal::io

namespace compasscal::io {

namespace {

/// The length of the well-formed UTF-8 sequence starting at s[i], or 0.
std::size_t utf8_length(std::string_view s, std::size_t i) {
  const auto b = [&](std::size_t k) { return static_cast<unsigned char>(s[k]); };
  const unsigned char c = b(i);
  if (c < 0x80) return 1;
  std::size_t n = 0;
  unsigned char lo = 0x80, hi = 0xBF;
  if (c >= 0xC2 && c <= 0xDF) {
    n = 2;
  } else if (c >= 0xE0 && c <= 0xEF) {
    n = 3;
    if (c == 0xE0) lo = 0xA0;  // no overlong forms
    if (c == 0xED) hi = 0x9F;  // no surrogates
  } else if (c >= 0xF0 && c <= 0xF4) {
    n = 4;
    if (c == 0xF0) lo = 0x90;
    if (c == 0xF4) hi = 0x8F;  // nothing beyond U+10FFFF
  } else {
    return 0;
  }
  if (i + n > s.size()) return 0;
  if (b(i + 1) < lo || b(i + 1) > hi) return 0;
  for (std::size_t k = 2; k < n; ++k)
    if (b(i + k) < 0x80 || b(i + k) > 0xBF) return 0;
  return n;
}

}  // namespace

std::size_t invalid_utf8_offset(std::string_view text) {
  for (std::size_t i = 0; i < text.size();) {
    const std::size_t n = utf8_length(text, i);
    if (n == 0) return i;
    i += n;
  }
  return std::string_view::npos;
}

std::string printable(std::string_view name) {
  bool clean = name.size() <= 256 && invalid_utf8_offset(name) == std::string_view::npos;
  for (const char c : name) clean = clean && static_cast<unsigned char>(c) >= 0x20 && c != 0x7F;
  return clean ? std::string(name) : excerpt(name, 256);
}

std::string escaped(std::string_view text) {
  const std::string quoted = excerpt(text, text.size());
  return quoted.substr(1, quoted.size() - 2);
}

std::string excerpt(std::string_view text, std::size_t max_bytes) {
  std::string out = "'";
  std::size_t i = 0;
  while (i < text.size() && i < max_bytes) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    const std::size_t n = utf8_length(text, i);
    if (c == '\n') {
      out += "\\n";
    } else if (c == '\r') {
      out += "\\r";
    } else if (c == '\t') {
      out += "\\t";
    } else if (n == 0 || c < 0x20 || c == 0x7F) {
      out += fmt::format("\\x{:02X}", c);
    } else {
      if (i + n > max_bytes) break;
      out.append(text.substr(i, n));
      i += n;
      continue;
    }
    ++i;
  }
  out += "'";
  if (i < text.size()) out += fmt::format(" (cut; {} bytes in all)", text.size());
  return out;
}

}  // namespace compasscal::io
