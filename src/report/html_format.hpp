#pragma once
// The report's text: numbers as the page prints them, HTML pieces, and the named precisions and labels that
// every figure and table shares.

#include "compasscal/core/forward_model.hpp"
#include "compasscal/io/csv.hpp"
#include "svg_plot.hpp"

#include <fmt/format.h>

#include <cmath>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace compasscal::report::detail {

inline constexpr const char* kAxisName[] = {"x_m", "y_m", "z_m"};
inline constexpr const char* kAxisHtml[] = {"x<sub>m</sub>", "y<sub>m</sub>", "z<sub>m</sub>"};
inline constexpr const char* kBodyHtml[] = {"x<sub>b</sub>", "y<sub>b</sub>", "z<sub>b</sub>"};
inline constexpr const char* kStageLabel[kStageCount] = {"raw (no correction)", "bias removed",
                                                         "bias and scale removed", "all corrected (eq. 11)"};
inline constexpr const char* kDash = "\u2014";  // shown for a value that is not available

// Decimals of the printed numbers.
inline constexpr int kDegDecimals = 3;        // heading, pitch and roll errors; D and I in prose
inline constexpr int kDegFineDecimals = 4;    // against the truth; the field and the axis angles
inline constexpr int kLsbDecimals = 3;        // sensitivities, biases, residuals in tables (LSB)
inline constexpr int kLsbCoarseDecimals = 2;  // residual RMS in a caption (LSB)
inline constexpr int kAmplitudeDecimals = 1;  // sweep amplitudes (LSB)
inline constexpr int kRatioDecimals = 2;  // errors in units of their standard error; repeat spread / noise
inline constexpr int kChi2Decimals = 3;
inline constexpr int kStdDigits = 2;  // significant digits of a standard error printed with `general`
inline constexpr int kResidualGDigits = 3;
inline constexpr int kCorrelationDecimals = 3;
inline constexpr int kWeightDecimals = 3;  // the robust loss's weight of an outlier
inline constexpr int kSecondsDecimals = 2;

inline std::string esc(std::string_view s) {
  return xml_escape(s);
}

/// Fixed-point text; never "-0.000"; a dash for a non-finite value.
inline std::string fixed(double v, int decimals) {
  if (!std::isfinite(v)) return kDash;
  std::string s = fmt::format("{:.{}f}", v, decimals);
  if (s.front() == '-' && s.find_first_not_of("-0.") == std::string::npos) s.erase(0, 1);
  return s;
}
/// General text with `digits` significant digits.
inline std::string general(double v, int digits = 6) {
  if (!std::isfinite(v)) return kDash;
  if (v == 0.0) return "0";
  return fmt::format("{:.{}g}", v, digits);
}
/// "value ± std", or the value alone when the std is not available.
inline std::string with_std(double v, std::optional<double> s, int decimals, int std_decimals = -1) {
  if (!s) return fixed(v, decimals);
  return fixed(v, decimals) + " \u00b1 " + fixed(*s, std_decimals < 0 ? decimals : std_decimals);
}
/// with_std in general text, the std with kStdDigits.
inline std::string with_std_general(double v, std::optional<double> s) {
  if (!s) return general(v);
  return general(v) + " \u00b1 " + general(*s, kStdDigits);
}
/// A fixed-point value, or a dash when there is none.
inline std::string fixed_or_dash(std::optional<double> v, int decimals) {
  return v ? fixed(*v, decimals) : std::string(kDash);
}
/// A count (rounded to the nearest integer), or a dash when there is none.
inline std::string count_or_dash(std::optional<double> v) {
  return v ? fmt::format("{}", std::llround(*v)) : std::string(kDash);
}
/// An angle as a short label: "30", "-30", "2.5".
inline std::string angle_label(double deg) {
  const double r = std::round(deg * 100.0) / 100.0;
  return fmt::format("{}", r == 0.0 ? 0.0 : r);
}
inline std::string attitude_label(double pitch_deg, double roll_deg) {
  return fmt::format("pitch {}\u00b0, roll {}\u00b0", angle_label(pitch_deg), angle_label(roll_deg));
}
inline std::string csv_num(double v) {
  return io::format_number(v);
}
/// A text field for CSV: the project's dialect has no quoting, so commas and line breaks are replaced.
inline std::string csv_text(std::string s) {
  for (char& c : s)
    if (c == ',' || c == '\n' || c == '\r') c = ';';
  return s;
}

/// A piece of the page being written.
struct Html {
  std::string s;
  Html& operator<<(std::string_view t) {
    s += t;
    return *this;
  }
};

/// A table cell holding a number (right-aligned).
inline std::string num_td(const std::string& v) {
  return "<td class=\"num\">" + v + "</td>";
}
inline std::string td(const std::string& v) {
  return "<td>" + v + "</td>";
}

}  // namespace compasscal::report::detail
