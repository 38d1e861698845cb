#pragma once
// Errors of the I/O edge: every message names the file, the line (or JSON path) and the problem.

#include <cstddef>
#include <stdexcept>
#include <string>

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

}  // namespace compasscal::io
