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
