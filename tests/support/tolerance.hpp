#pragma once
// Assertions that a figure a test prints stays near what it measured when the test was written, so that a
// drift shows (docs/development.md, "Tests that guard their figures"). A figure is compared with its measured
// value within a named factor, both ways unless a change one way can only be an improvement that needs no
// explanation:
//
//   constexpr double kMeasuredLevelRatio = 32.3;  // measured 2026-12-21
//   EXPECT_TRUE(test::within_factor(level_ratio, kMeasuredLevelRatio, kSeedScatter)) << "level ratio";
//
// The factor says how far the figure may move without the code changing: its scatter over other seeds (a
// different draw of the noise), measured and written beside the constant.

#include <gtest/gtest.h>

#include <cmath>
#include <sstream>
#include <string>

namespace compasscal::test {

/// `value` within `factor` (> 1) of `measured`, either way: measured / factor <= value <= measured * factor.
/// For a positive measured figure.
inline ::testing::AssertionResult within_factor(double value, double measured, double factor) {
  const double lo = measured / factor, hi = measured * factor;
  if (std::isfinite(value) && value >= lo && value <= hi) return ::testing::AssertionSuccess();
  std::ostringstream out;
  out << value << " is not within " << factor << " x of the measured " << measured << " (" << lo << " .. "
      << hi << ")";
  return ::testing::AssertionFailure() << out.str();
}

/// `value` at most `factor` (> 1) times `measured`: for a figure that may fall without explanation (a fit
/// that got better), not rise.
inline ::testing::AssertionResult at_most_factor(double value, double measured, double factor) {
  const double hi = measured * factor;
  if (std::isfinite(value) && value <= hi) return ::testing::AssertionSuccess();
  std::ostringstream out;
  out << value << " exceeds " << factor << " x the measured " << measured << " (" << hi << ")";
  return ::testing::AssertionFailure() << out.str();
}

/// `value` within `tolerance` of `measured` (absolute): for a figure near a target, such as a fraction.
inline ::testing::AssertionResult within_of(double value, double measured, double tolerance) {
  if (std::isfinite(value) && std::abs(value - measured) <= tolerance) return ::testing::AssertionSuccess();
  std::ostringstream out;
  out << value << " is not within " << tolerance << " of the measured " << measured;
  return ::testing::AssertionFailure() << out.str();
}

}  // namespace compasscal::test
