#pragma once
// A calibration method run by name, as the CLI makes it (make_calibrator).

#include "compasscal/calibration/methods.hpp"

#include <gtest/gtest.h>

#include <string>

namespace compasscal::test {

/// The method of that name with the hand-held methods' `align`, on the session.
inline CalibrationResult run_method(const std::string& method, const Session& s,
                                    const std::string& align = "default") {
  MethodOptions mo;
  mo.handheld.align = handheld_align_from_string(align).value();
  std::string error;
  const auto c = make_calibrator(method, mo, &error);
  EXPECT_TRUE(c) << error;
  if (!c) return {};
  return c->calibrate(s);
}

}  // namespace compasscal::test
