#include "compasscal/core/ensure.hpp"

#include <cstdarg>
#include <cstdio>
#include <cstdlib>

namespace compasscal::detail {

void ensure_failed(const char* file, int line, const char* condition, const char* format, ...) {
  std::fprintf(stderr, "compasscal: %s:%d: precondition failed: %s: ", file, line, condition);
  va_list args;
  va_start(args, format);
  std::vfprintf(stderr, format, args);
  va_end(args);
  std::fputc('\n', stderr);
  std::fflush(stderr);
  std::abort();
}

}  // namespace compasscal::detail
