#pragma once
// The one check of preconditions, in every build type (as Sophus's SOPHUS_ENSURE): a broken precondition is
// a programming error (docs/architecture.md, "Three kinds of failure"), never bad data or bad input.
//
//   COMPASSCAL_ENSURE(mag_raw.size() == out.size(), "%zu readings, %zu outputs", mag_raw.size(), out.size());
//
// On failure it prints the file, the line, the condition and the printf-formatted message to standard
// error and aborts.

namespace compasscal::detail {

[[noreturn]] void ensure_failed(const char* file, int line, const char* condition, const char* format, ...)
    __attribute__((format(printf, 4, 5)));

}  // namespace compasscal::detail

#define COMPASSCAL_ENSURE(condition, ...)                                               \
  do {                                                                                  \
    if (!(condition)) [[unlikely]]                                                      \
      ::compasscal::detail::ensure_failed(__FILE__, __LINE__, #condition, __VA_ARGS__); \
  } while (false)
