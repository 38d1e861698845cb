#pragma once
// Errors of the I/O edge: every message names the file, the line (or JSON path) and the problem.

#include <cstddef>
#include <stdexcept>
#include <string>
#include <string_view>

namespace compasscal::io {

/// Bad input: a malformed file, a missing column, a non-number, NaN or inf, a wrong-length array, an unknown
/// format. what() is "FILE:LINE: problem" or "FILE: JSON.path: problem"; the CLI exits 2 on it.
class InputError : public std::runtime_error {
 public:
  explicit InputError(const std::string& message) : std::runtime_error(message) {}
  static InputError at_line(const std::string& file, std::size_t line, const std::string& problem);
  static InputError at_path(const std::string& file, const std::string& json_path,
                            const std::string& problem);
};

/// The longest text a message quotes from an input, in bytes.
inline constexpr std::size_t kMaxQuoted = 64;

/// `text` as a message quotes it: in single quotes, control characters and bytes that are not UTF-8 escaped
/// (\n, \xFF), cut after `max_bytes` with the total size noted, so that a huge or binary field never floods a
/// message.
std::string excerpt(std::string_view text, std::size_t max_bytes = kMaxQuoted);

/// `text` whole, with control characters and bytes that are not UTF-8 escaped as excerpt() does, not quoted
/// and not cut: for a message from a library (a parser's) that quotes input.
std::string escaped(std::string_view text);

/// A file name as a message shows it: as it is when it is printable UTF-8 of at most 256 bytes, else
/// excerpt() (a newline or a stray byte in a name must not break the message's line).
std::string printable(std::string_view name);

/// The offset of the first byte of `text` that is not well-formed UTF-8 (RFC 3629: no overlong forms, no
/// surrogates, nothing beyond U+10FFFF), or std::string_view::npos when all of it is.
std::size_t invalid_utf8_offset(std::string_view text);

}  // namespace compasscal::io
