#include "compasscal/io/export.hpp"

#include "compasscal/core/heading.hpp"
#include "compasscal/io/errors.hpp"
#include "compasscal/io/files.hpp"
#include "compasscal/version.hpp"

#include <fmt/format.h>
#include <Eigen/SVD>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <utility>

namespace compasscal::io {

namespace {

constexpr double kFloatMax = std::numeric_limits<float>::max();
constexpr double kFloatMinNormal = std::numeric_limits<float>::min();
constexpr double kFloatEps = std::numeric_limits<float>::epsilon();
constexpr double kDoubleMinNormal = std::numeric_limits<double>::min();
/// The corrected field, computed in the format's arithmetic, must keep at least this relative precision
/// (about 0.006 deg of heading): a bias far larger than the field's output leaves fewer bits for the field.
constexpr double kMaxRelativeError = 1e-4;
/// Within this of +-90 deg the field has no horizontal part to take a heading from.
constexpr double kVerticalFieldDeg = 1.0;

Mat3 ldexp_all(Mat3 m, int e) {
  for (int i = 0; i < 9; ++i) m(i) = std::ldexp(m(i), e);
  return m;
}

/// The power of two that brings max |m| near 1 (0 for a zero or non-finite matrix).
int scale_exponent(const Mat3& m) {
  const double a = m.cwiseAbs().maxCoeff();
  return a > 0.0 && std::isfinite(a) ? std::ilogb(a) : 0;
}

std::string num(double x) {
  return fmt::format("{}", x);
}

std::string vec_c(const Vec3& v) {
  return fmt::format("{{{}, {}, {}}}", num(v.x()), num(v.y()), num(v.z()));
}

std::string mat_c(const Mat3& m) {
  return fmt::format("{{{}, {}, {}}}", vec_c(m.row(0)), vec_c(m.row(1)), vec_c(m.row(2)));
}

std::string vec_json(const Vec3& v) {
  return fmt::format("[{}, {}, {}]", num(v.x()), num(v.y()), num(v.z()));
}

std::string mat_json(const Mat3& m) {
  return fmt::format("[{}, {}, {}]", vec_json(m.row(0)), vec_json(m.row(1)), vec_json(m.row(2)));
}

/// The length of the well-formed UTF-8 sequence at s[i], or 0 (as invalid_utf8_offset judges it).
std::size_t utf8_at(std::string_view s, std::size_t i) {
  const std::size_t bad = invalid_utf8_offset(s.substr(i, std::min<std::size_t>(4, s.size() - i)));
  const unsigned char c = static_cast<unsigned char>(s[i]);
  const std::size_t n = c < 0x80 ? 1 : c < 0xE0 ? 2 : c < 0xF0 ? 3 : 4;
  return bad != std::string_view::npos && bad < n ? 0 : n;
}

/// One line of printable UTF-8 for a comment: every byte or character that could end a line, control a
/// terminal or is not UTF-8 escaped. `backslash` is how a backslash itself is written.
std::string one_line(std::string_view s, std::string_view backslash) {
  std::string out;
  for (std::size_t i = 0; i < s.size();) {
    const unsigned char c = static_cast<unsigned char>(s[i]);
    const std::size_t n = utf8_at(s, i);
    if (n == 0 || c < 0x20 || c == 0x7F) {
      out += c == '\n' ? "\\n" : c == '\r' ? "\\r" : c == '\t' ? "\\t" : fmt::format("\\x{:02X}", c);
      ++i;
      continue;
    }
    if (c == '\\') {
      out += backslash;
      ++i;
      continue;
    }
    if (n > 1) {
      // C1 controls (U+0080..U+009F, NEL among them) and the line and paragraph separators (U+2028, U+2029)
      // end a line for some readers (Python's str.splitlines, Unicode-aware editors).
      const std::string_view ch = s.substr(i, n);
      const bool c1 = n == 2 && c == 0xC2 && static_cast<unsigned char>(ch[1]) < 0xA0;
      const bool separator = ch == "\u2028" || ch == "\u2029";
      if (c1 || separator) {
        const unsigned cp = c1 ? static_cast<unsigned char>(ch[1]) : (ch == "\u2028" ? 0x2028u : 0x2029u);
        out += fmt::format("\\u{:04X}", cp);
      } else {
        out += ch;
      }
      i += n;
      continue;
    }
    out += static_cast<char>(c);
    ++i;
  }
  return out;
}

/// Inside a C block comment: one line (a backslash as \x5C, so that none can splice two lines), and a
/// backslash put between the two characters of "*/", "/*" and "??" (the trigraph prefix of C89).
std::string c_comment_text(std::string_view s) {
  const std::string line = one_line(s, "\\x5C");
  std::string out;
  for (const char c : line) {
    const char prev = out.empty() ? '\0' : out.back();
    if ((prev == '*' && c == '/') || (prev == '/' && c == '*') || (prev == '?' && c == '?')) out += '\\';
    out += c;
  }
  return out;
}

double require_positive(const std::optional<double>& v, const char* what, const char* why) {
  if (!v) throw InputError(fmt::format("{} is needed: {}", what, why));
  if (!(std::isfinite(*v) && *v > 0.0))
    throw InputError(fmt::format("{} must be a finite number > 0, not {}", what, *v));
  return *v;
}

/// The numbers a format holds: float (the firmware parameters, the C header's default COMPASSCAL_REAL) or
/// double (JSON). Each check names the parameter and the limit.
struct NumberLimits {
  bool is_float = true;
  std::string source;
  const char* type() const { return is_float ? "float" : "double"; }
  /// A limit as the type writes it (1.1754944e-38, not the double 1.1754943508222875e-38).
  std::string text(double x) const { return is_float ? fmt::format("{}", float(x)) : num(x); }
  double max() const { return is_float ? kFloatMax : std::numeric_limits<double>::max(); }
  double min_normal() const { return is_float ? kFloatMinNormal : kDoubleMinNormal; }
  double eps() const { return is_float ? kFloatEps : std::numeric_limits<double>::epsilon(); }

  [[noreturn]] void refuse(const std::string& problem) const {
    throw InputError(fmt::format("{}: cannot export: {}", source, problem));
  }
  /// Every element finite and within the type's range, and the block's scale (its largest element, or
  /// `scale` when that is larger: the field an offset is added to) a normal number unless all are zero, so
  /// that no element that matters loses its digits.
  template <typename V>
  void check(const std::string& name, const V& v, double scale = 0.0) const {
    double largest = 0.0;
    for (Eigen::Index i = 0; i < v.size(); ++i) {
      const double x = v(i);
      if (!(std::fabs(x) <= max()))
        refuse(fmt::format("{} would be {}, beyond the range of a {} (largest {})", name, num(x), type(),
                           text(max())));
      largest = std::max(largest, std::fabs(x));
    }
    if (largest > 0.0 && std::max(largest, scale) < min_normal())
      refuse(
          fmt::format("{} would be at most {} in magnitude, below the smallest normal {} ({}): its digits "
                      "would be lost",
                      name, num(largest), type(), text(min_normal())));
  }
};

/// The correction computed in the format's arithmetic (M3: raw = T h + b, h = C (raw - b)): the field and
/// the raw output within the type's range with room for the sums (a term of 1e-4 of the field still a
/// normal number, the raw output at most 1/16 of the largest), and the bias not so large against the
/// field's output that the corrected field keeps less than 1e-4 of itself.
void check_arithmetic(const NumberLimits& lim, const Compass& cal, const Mat3& C) {
  const double M = cal.field.magnitude;
  const int e = scale_exponent(C);
  const Eigen::JacobiSVD<Mat3> svd(ldexp_all(C, -e));
  const double c_max = std::ldexp(svd.singularValues()(0), e);
  const double c_min = std::ldexp(svd.singularValues()(2), e);
  const double b = cal.mag.bias_lsb.stableNorm();
  const double raw = b + M / c_min;  // the largest raw output the field can give, LSB
  const double lo = lim.min_normal() / kMaxRelativeError, hi = lim.max() / 16.0;
  if (!(M >= lo && M <= hi))
    lim.refuse(
        fmt::format("the field's magnitude, {} {}, is outside [{}, {}], the range in which {} "
                    "arithmetic keeps the corrected field's digits",
                    num(M), excerpt(cal.field.unit), lim.text(lo), lim.text(hi), lim.type()));
  if (!(raw <= hi))
    lim.refuse(
        fmt::format("the raw output reaches {} LSB, beyond {}, the range in which {} arithmetic keeps "
                    "its digits",
                    num(raw), num(hi), lim.type()));
  const double relative = lim.eps() * c_max * (raw + b) / M;
  if (!(relative <= kMaxRelativeError))
    lim.refuse(
        fmt::format("in {} arithmetic the corrected field would keep only {:.2g} of its size (at most {} is "
                    "accepted): the bias, {} LSB, is too large against the field's output, at least {} LSB",
                    lim.type(), relative, kMaxRelativeError, num(b), num(M / c_max)));
}

/// The comment lines every firmware export starts with: assumptions, then what is lost.
std::string firmware_notes(const Compass& cal, const SymmetricCorrection& s, const ExportOptions& o,
                           ExportFormat format, const char* frame_note) {
  std::string t;
  auto line = [&](const std::string& text) { t += fmt::format("# {}\n", text); };
  line(fmt::format(
      "Assumed: the driver reports {} gauss per raw LSB ({} LSB per gauss), the same on the three "
      "axes;",
      num(s.gauss_per_lsb), num(*o.lsb_per_gauss)));
  line(fmt::format("  1 {} (the calibration's field unit) = {} gauss;", export_text(cal.field.unit, format),
                   num(s.gauss_per_unit)));
  line(fmt::format("  {}", frame_note));
  line(fmt::format(
      "Lost: the rotation part of compasscal's correction, {:.4f} deg, which a symmetric matrix cannot",
      s.rotation_lost_deg));
  line(fmt::format(
      "  hold (sensor-axis misalignment): it costs {:.4f} deg of heading at most, {:.4f} deg rms, over",
      s.heading_error_max_deg, s.heading_error_rms_deg));
  if (s.heading_cost_in_horizontal_field)
    line(fmt::format(
        "  360 headings at level in a horizontal field (D = {} deg; the calibration's field, I = {} "
        "deg, has no heading).",
        num(cal.field.declination_deg), num(cal.field.inclination_deg)));
  else
    line(fmt::format("  360 headings at level (D = {} deg, I = {} deg).", num(cal.field.declination_deg),
                     num(cal.field.inclination_deg)));
  line(
      "Not exported: the accelerometer's calibration (compasscal's A, A0), which these parameters do not "
      "hold;");
  line("  use the C header or the JSON export for it.");
  return t;
}

/// A firmware parameter outside the range its firmware accepts: a note on standard error.
void range_note(std::vector<std::string>* notes, const std::string& name, double x, double lo, double hi,
                const std::string& whose) {
  if (notes != nullptr && !(x >= lo && x <= hi))
    notes->push_back(fmt::format("{} = {:.6g} is outside {} to {}, {}", name, x, num(lo), num(hi), whose));
}

}  // namespace

Mat3 correction_matrix(const MagnetometerModel& m) {
  const int e = scale_exponent(m.soft_iron);
  const Mat3 T = m.sensitivity_lsb_per_unit.asDiagonal() * m.axes * ldexp_all(m.soft_iron, -e);
  return ldexp_all(Mat3(T.partialPivLu().inverse()), -e);
}

std::string export_text(std::string_view text, ExportFormat format) {
  switch (format) {
    case ExportFormat::kArduPilot:  // Mission Planner and MAVProxy: '#' to the end of the line
    case ExportFormat::kPx4:        // nsh: '#' to the end of the line
      return one_line(text, "\\\\");
    case ExportFormat::kCHeader:
      return c_comment_text(text);
    case ExportFormat::kJson:
      return nlohmann::json(std::string(text)).dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  }
  return {};
}

namespace {
constexpr std::array<std::pair<ExportFormat, const char*>, 4> kExportFormatNames{
    {{ExportFormat::kArduPilot, "ardupilot"},
     {ExportFormat::kPx4, "px4"},
     {ExportFormat::kCHeader, "c-header"},
     {ExportFormat::kJson, "json"}}};
}  // namespace

const std::vector<std::string>& export_format_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> v;
    for (const auto& entry : kExportFormatNames) v.emplace_back(entry.second);
    return v;
  }();
  return names;
}

const char* to_string(ExportFormat format) {
  for (const auto& [f, name] : kExportFormatNames)
    if (f == format) return name;
  return "unknown";
}

std::optional<ExportFormat> export_format_from_string(const std::string& name) {
  for (const auto& [f, n] : kExportFormatNames)
    if (name == n) return f;
  return std::nullopt;
}

SymmetricCorrection symmetric_correction(const Compass& cal, double lsb_per_gauss, double gauss_per_unit) {
  SymmetricCorrection s;
  s.gauss_per_lsb = 1.0 / lsb_per_gauss;
  s.gauss_per_unit = gauss_per_unit;
  const Mat3 C = correction_matrix(cal.mag);
  // Polar decomposition C = U P from the SVD C = W Sigma V^T: U = W V^T, P = V Sigma V^T, on C scaled by a
  // power of two (exact), so that no step leaves the range of a double.
  const int e = scale_exponent(C);
  const Eigen::JacobiSVD<Mat3> svd(ldexp_all(C, -e), Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Mat3 U = svd.matrixU() * svd.matrixV().transpose();
  Mat3 P = svd.matrixV() * svd.singularValues().asDiagonal() * svd.matrixV().transpose();
  P = 0.5 * (P + P.transpose());  // symmetric to the last bit
  s.rotation_lost = U;
  s.rotation_lost_deg = rad2deg(Eigen::AngleAxisd(U).angle());
  // M = (g_unit / g_lsb) P = g_unit lsb_per_gauss 2^e P_scaled: the factor is applied in two steps.
  s.matrix = ldexp_all((gauss_per_unit * lsb_per_gauss) * P, e);
  s.offset_gauss = s.gauss_per_lsb * cal.mag.bias_lsb;
  // The firmware's field is U^T h_b; at level (R_l_b = Rz(psi)) compare its heading with the true one. A
  // field within 1 deg of vertical has no heading: the cost is then that of a horizontal field.
  Field field = cal.field;
  s.heading_cost_in_horizontal_field = std::fabs(field.inclination_deg) > 90.0 - kVerticalFieldDeg;
  if (s.heading_cost_in_horizontal_field) field.inclination_deg = 0.0;
  field.magnitude = 1.0;
  const Vec3 H_l = field.H_l();
  double sum2 = 0.0;
  for (int k = 0; k < 360; ++k) {
    const Vec3 h_b = Rz(deg2rad(double(k))).transpose() * H_l;
    const double err = wrap_deg_180(
        rad2deg(magnetic_heading_rad(U.transpose() * h_b, Tilt{}) - magnetic_heading_rad(h_b, Tilt{})));
    s.heading_error_max_deg = std::max(s.heading_error_max_deg, std::fabs(err));
    sum2 += err * err;
  }
  s.heading_error_rms_deg = std::sqrt(sum2 / 360.0);
  return s;
}

double gauss_per_field_unit(const Compass& cal, const ExportOptions& o) {
  if (o.field_gauss)
    return require_positive(o.field_gauss, "the field's magnitude in gauss", "") / cal.field.magnitude;
  static const std::pair<const char*, double> kUnits[] = {{"G", 1.0},   {"gauss", 1.0}, {"mG", 1e-3},
                                                          {"uT", 1e-2}, {"nT", 1e-5},   {"T", 1e4}};
  for (const auto& [name, gauss] : kUnits)
    if (cal.field.unit == name) return gauss;
  throw InputError(fmt::format(
      "the local field's magnitude in gauss is needed: the calibration's field unit is {}, not a physical "
      "unit",
      excerpt(cal.field.unit)));
}

namespace {

/// The C header's and the JSON correction's matrices and offsets checked against the format's numbers, and
/// the correction computed in its arithmetic.
void check_correction_numbers(const NumberLimits& lim, const Compass& cal, ExportFormat format,
                              const Mat3& C) {
  const Vec3& b = cal.mag.bias_lsb;
  const char* const names[2][4] = {
      {"COMPASSCAL_MAG_MATRIX", "COMPASSCAL_MAG_BIAS_LSB", "COMPASSCAL_ACC_MATRIX",
       "COMPASSCAL_ACC_OFFSET_G"},
      {"magnetometer.matrix", "magnetometer.offset_lsb", "accelerometer.matrix", "accelerometer.offset_g"}};
  const auto& n = names[format == ExportFormat::kJson ? 1 : 0];
  lim.check(n[0], C.reshaped());
  lim.check(n[1], b, cal.field.magnitude / C.reshaped().stableNorm());  // beside the field's output, LSB
  lim.check(n[2], cal.acc.matrix.reshaped());
  lim.check(n[3], cal.acc.offset_g, 1.0);  // beside 1 g
  check_arithmetic(lim, cal, C);
}

/// ArduPilot's COMPASS_ parameters from the symmetric correction s.
std::string ardupilot_parameters(const Compass& cal, const SymmetricCorrection& s, const ExportOptions& o,
                                 const NumberLimits& lim, const Mat3& C, const std::string& header_note,
                                 std::vector<std::string>* notes) {
  const ExportFormat format = ExportFormat::kArduPilot;
  const Mat3& M = s.matrix;
  const double field_gauss = s.gauss_per_unit * cal.field.magnitude;
  std::string t;
  const Vec3 ofs = -1000.0 * s.offset_gauss;  // mG, added by ArduPilot
  const Vec3 dia = M.diagonal(), odi(M(0, 1), M(0, 2), M(1, 2));
  lim.check("COMPASS_OFS_X..Z", ofs, 1000.0 * field_gauss);
  lim.check("COMPASS_DIA_X..Z and COMPASS_ODI_X..Z", M.reshaped());
  check_arithmetic(lim, cal, C);
  // AP_Compass_Backend::correct_field takes diagonals that are all zero (below FLT_EPSILON each,
  // AP_Math's is_zero) as 1: the correction would silently be none.
  if (dia.cwiseAbs().maxCoeff() < kFloatEps)
    lim.refuse(
        fmt::format("COMPASS_DIA_X..Z would be at most {}, below FLT_EPSILON ({}), which ArduPilot "
                    "reads as no diagonals and replaces by 1",
                    num(dia.cwiseAbs().maxCoeff()), num(kFloatEps)));
  range_note(notes, "the field's magnitude (mG)", 1000.0 * field_gauss, 150.0, 950.0,
             "the field strengths ArduPilot's calibrator accepts (FIELD_RADIUS_MIN..MAX)");
  const char* const xyz[3] = {"X", "Y", "Z"};
  const std::string calibrator = "the range ArduPilot's own calibrator accepts (CompassCalibrator)";
  for (int i = 0; i < 3; ++i) {
    range_note(notes, fmt::format("COMPASS_DIA_{}", xyz[i]), dia[i], 0.2, 5.0, calibrator);
    range_note(notes, fmt::format("COMPASS_ODI_{}", xyz[i]), odi[i], -1.0, 1.0, calibrator);
    range_note(
        notes, fmt::format("COMPASS_OFS_{}", xyz[i]), ofs[i], -o.ardupilot_offs_max_mg,
        o.ardupilot_offs_max_mg,
        "COMPASS_OFFS_MAX, beyond which ArduPilot's calibrator and its arming check refuse the offsets");
  }
  t += fmt::format("# ArduPilot compass parameters {}.\n", header_note);
  t += "# ArduPilot corrects the field in milligauss, in the board frame, as (AP_Compass_Backend)\n";
  t += "#   corrected = [[DIA_X, ODI_X, ODI_Y], [ODI_X, DIA_Y, ODI_Z], [ODI_Y, ODI_Z, DIA_Z]] * "
       "(COMPASS_SCALE * (field + OFS))\n";
  t += "# OFS = -b * 1000 / lsb_per_gauss: ArduPilot adds its offsets, compasscal subtracts its bias b.\n";
  t += firmware_notes(cal, s, o, format,
                      "the session's mag_x..z are the field as ArduPilot sees it after COMPASS_ORIENT = 0 "
                      "and AHRS_ORIENTATION = 0 (body x forward, y right, z down).");
  t += fmt::format("COMPASS_OFS_X,{}\nCOMPASS_OFS_Y,{}\nCOMPASS_OFS_Z,{}\n", num(ofs.x()), num(ofs.y()),
                   num(ofs.z()));
  t += fmt::format("COMPASS_DIA_X,{}\nCOMPASS_DIA_Y,{}\nCOMPASS_DIA_Z,{}\n", num(M(0, 0)), num(M(1, 1)),
                   num(M(2, 2)));
  t += fmt::format("COMPASS_ODI_X,{}\nCOMPASS_ODI_Y,{}\nCOMPASS_ODI_Z,{}\n", num(M(0, 1)), num(M(0, 2)),
                   num(M(1, 2)));
  t += "COMPASS_SCALE,1\n";
  return t;
}

/// PX4's CAL_MAG0_ parameters from the symmetric correction s.
std::string px4_parameters(const Compass& cal, const SymmetricCorrection& s, const ExportOptions& o,
                           const NumberLimits& lim, const Mat3& C, const std::string& header_note,
                           std::vector<std::string>* notes) {
  const ExportFormat format = ExportFormat::kPx4;
  const Mat3& M = s.matrix;
  const double field_gauss = s.gauss_per_unit * cal.field.magnitude;
  std::string t;
  const Vec3& off = s.offset_gauss;  // gauss, subtracted by PX4
  lim.check("CAL_MAG0_XOFF..ZOFF", off, field_gauss);
  lim.check("CAL_MAG0_xSCALE and CAL_MAG0_xODIAG", M.reshaped());
  check_arithmetic(lim, cal, C);
  for (int i = 0; i < 3; ++i)
    range_note(notes, fmt::format("CAL_MAG0_{}SCALE", "XYZ"[i]), M(i, i), 0.1, 3.0,
               "the range of PX4's parameter definition (CAL_MAGn_xSCALE)");
  t += fmt::format("# PX4 magnetometer parameters {}, for the nsh or MAVLink console.\n", header_note);
  t += "# PX4 corrects the field in gauss, in the sensor frame, as (calibration::Magnetometer::Correct)\n";
  t += "#   corrected = R(CAL_MAG0_ROT) * [[XSCALE, XODIAG, YODIAG], [XODIAG, YSCALE, ZODIAG], "
       "[YODIAG, ZODIAG, ZSCALE]] * (field - OFF)\n";
  t += "# OFF = b / lsb_per_gauss: PX4 subtracts its offsets, as compasscal subtracts its bias b.\n";
  t += firmware_notes(cal, s, o, format,
                      "the session's mag_x..z are the sensor's axes as the PX4 driver reports them, aligned "
                      "with the body (CAL_MAG0_ROT 0 for an external magnetometer; an internal one follows "
                      "SENS_BOARD_ROT, which must then be 0).");
  t += fmt::format("param set CAL_MAG0_XOFF {}\nparam set CAL_MAG0_YOFF {}\nparam set CAL_MAG0_ZOFF {}\n",
                   num(off.x()), num(off.y()), num(off.z()));
  t += fmt::format(
      "param set CAL_MAG0_XSCALE {}\nparam set CAL_MAG0_YSCALE {}\nparam set CAL_MAG0_ZSCALE {}\n",
      num(M(0, 0)), num(M(1, 1)), num(M(2, 2)));
  t += fmt::format(
      "param set CAL_MAG0_XODIAG {}\nparam set CAL_MAG0_YODIAG {}\nparam set CAL_MAG0_ZODIAG {}\n",
      num(M(0, 1)), num(M(0, 2)), num(M(1, 2)));
  t += "param set CAL_MAG0_ROT 0\n";
  return t;
}

/// An autopilot's parameters: the symmetric correction its firmware can hold, refused where the rotation it
/// cannot hold costs more heading than allowed.
std::string autopilot_parameters(const Compass& cal, ExportFormat format, const ExportOptions& o,
                                 const NumberLimits& lim, const Mat3& C, const std::string& header_note,
                                 std::vector<std::string>* notes) {
  const double lsb_per_gauss =
      require_positive(o.lsb_per_gauss, "the driver's scale in LSB per gauss",
                       "the autopilots correct a field their driver has already scaled to gauss");
  lim.check("compasscal's correction matrix", C.reshaped());
  if (ldexp_all(C, -scale_exponent(C)).determinant() <= 0.0)
    throw InputError(fmt::format(
        "{}: the calibration's sensor axes are left-handed (det C < 0): no symmetric matrix can correct "
        "them",
        lim.source));
  const SymmetricCorrection s = symmetric_correction(cal, lsb_per_gauss, gauss_per_field_unit(cal, o));
  const std::string cost = fmt::format(
      "{} cannot hold the rotation part of the correction ({:.2f} deg): it costs {:.2f} deg of heading at "
      "most, {:.2f} deg rms, at level{}",
      format == ExportFormat::kArduPilot ? "ArduPilot's parameters" : "PX4's parameters", s.rotation_lost_deg,
      s.heading_error_max_deg, s.heading_error_rms_deg,
      s.heading_cost_in_horizontal_field
          ? fmt::format(" in a horizontal field (the calibration's, I = {} deg, gives no heading)",
                        num(cal.field.inclination_deg))
          : std::string());
  if (!(s.heading_error_max_deg <= o.max_heading_cost_deg))
    throw HeadingCostError(fmt::format("{}: cannot export: {}, more than the {} deg allowed", lim.source,
                                       cost, num(o.max_heading_cost_deg)),
                           s.heading_error_max_deg);
  if (notes != nullptr) notes->push_back(cost);
  return format == ExportFormat::kArduPilot ? ardupilot_parameters(cal, s, o, lim, C, header_note, notes)
                                            : px4_parameters(cal, s, o, lim, C, header_note, notes);
}

/// The C header: the correction's constants and two functions that apply it.
std::string c_header(const Compass& cal, const Mat3& C, const std::string& header_note) {
  const ExportFormat format = ExportFormat::kCHeader;
  const Vec3& b = cal.mag.bias_lsb;
  std::string t;
  t += fmt::format("/* compasscal correction {}.\n", header_note);
  t += " * Magnetometer (docs/model.md M3, paper eq. 11): h_b = COMPASSCAL_MAG_MATRIX * (raw - "
       "COMPASSCAL_MAG_BIAS_LSB),\n";
  t += fmt::format(" *   raw in LSB, h_b in {} in the body frame (x forward, y right, z down).\n",
                   export_text(cal.field.unit, format));
  t += " * Accelerometer (M4, paper eq. 12): f_b = COMPASSCAL_ACC_MATRIX * raw + COMPASSCAL_ACC_OFFSET_G, "
       "in g.\n";
  t += " * Define COMPASSCAL_REAL (default float) before including to compute in another type. */\n";
  t += "#ifndef COMPASSCAL_CORRECTION_H\n#define COMPASSCAL_CORRECTION_H\n\n";
  t += "#ifndef COMPASSCAL_REAL\n#define COMPASSCAL_REAL float\n#endif\n\n";
  // C89 has no inline (and no aggregate initialiser that is not constant): C99's inline, GCC's __inline__
  // in C89 mode, else plain static functions.
  t += "#ifndef COMPASSCAL_INLINE\n"
       "#if defined(__STDC_VERSION__) && __STDC_VERSION__ >= 199901L\n#define COMPASSCAL_INLINE inline\n"
       "#elif defined(__GNUC__)\n#define COMPASSCAL_INLINE __inline__\n"
       "#else\n#define COMPASSCAL_INLINE\n#endif\n#endif\n\n";
  t += fmt::format("static const COMPASSCAL_REAL COMPASSCAL_MAG_BIAS_LSB[3] = {};\n", vec_c(b));
  t += fmt::format("static const COMPASSCAL_REAL COMPASSCAL_MAG_MATRIX[3][3] = {};\n", mat_c(C));
  t += fmt::format("static const COMPASSCAL_REAL COMPASSCAL_ACC_MATRIX[3][3] = {};\n", mat_c(cal.acc.matrix));
  t += fmt::format("static const COMPASSCAL_REAL COMPASSCAL_ACC_OFFSET_G[3] = {};\n\n",
                   vec_c(cal.acc.offset_g));
  t += "/* h_b from a raw magnetometer output. */\n"
       "static COMPASSCAL_INLINE void compasscal_correct_mag(const COMPASSCAL_REAL raw[3], "
       "COMPASSCAL_REAL h_b[3]) {\n"
       "  COMPASSCAL_REAL d[3];\n"
       "  int i;\n"
       "  for (i = 0; i < 3; ++i) d[i] = raw[i] - COMPASSCAL_MAG_BIAS_LSB[i];\n"
       "  for (i = 0; i < 3; ++i)\n"
       "    h_b[i] = COMPASSCAL_MAG_MATRIX[i][0] * d[0] + COMPASSCAL_MAG_MATRIX[i][1] * d[1] +\n"
       "             COMPASSCAL_MAG_MATRIX[i][2] * d[2];\n"
       "}\n\n"
       "/* f_b (g) from a raw accelerometer output. */\n"
       "static COMPASSCAL_INLINE void compasscal_correct_acc(const COMPASSCAL_REAL raw[3], "
       "COMPASSCAL_REAL f_b[3]) {\n"
       "  int i;\n"
       "  for (i = 0; i < 3; ++i)\n"
       "    f_b[i] = COMPASSCAL_ACC_MATRIX[i][0] * raw[0] + COMPASSCAL_ACC_MATRIX[i][1] * raw[1] +\n"
       "             COMPASSCAL_ACC_MATRIX[i][2] * raw[2] + COMPASSCAL_ACC_OFFSET_G[i];\n"
       "}\n\n"
       "#endif /* COMPASSCAL_CORRECTION_H */\n";
  return t;
}

/// The JSON correction (compasscal-correction/1).
std::string json_correction(const Compass& cal, const Mat3& C, const ExportOptions& o) {
  const ExportFormat format = ExportFormat::kJson;
  const Vec3& b = cal.mag.bias_lsb;
  std::string t = "{\n";
  t += "  \"format\": \"compasscal-correction/1\",\n";
  t += fmt::format("  \"source\": {},\n", export_text(o.source, format));
  t += "  \"magnetometer\": {\n";
  t += "    \"equation\": \"h_b = matrix * (raw - offset_lsb)\",\n";
  t += fmt::format("    \"unit\": {},\n", export_text(cal.field.unit, format));
  t += fmt::format("    \"matrix\": {},\n", mat_json(C));
  t += fmt::format("    \"offset_lsb\": {}\n  }},\n", vec_json(b));
  t += "  \"accelerometer\": {\n";
  t += "    \"equation\": \"f_b = matrix * raw + offset_g\",\n";
  t += fmt::format("    \"matrix\": {},\n", mat_json(cal.acc.matrix));
  t += fmt::format("    \"offset_g\": {}\n  }}\n}}\n", vec_json(cal.acc.offset_g));
  return t;
}

}  // namespace

std::string export_calibration(const Compass& cal, ExportFormat format, const ExportOptions& o,
                               std::vector<std::string>* notes) {
  const std::string header_note =
      fmt::format("from the calibration {} by compasscal {}", export_text(o.source, format), kVersion);
  const Mat3 C = correction_matrix(cal.mag);
  NumberLimits lim;
  lim.is_float = format != ExportFormat::kJson;
  lim.source = printable(display_name(o.source));
  if (format == ExportFormat::kJson || format == ExportFormat::kCHeader)
    check_correction_numbers(lim, cal, format, C);
  if (format == ExportFormat::kArduPilot || format == ExportFormat::kPx4)
    return autopilot_parameters(cal, format, o, lim, C, header_note, notes);
  if (format == ExportFormat::kCHeader) return c_header(cal, C, header_note);
  return json_correction(cal, C, o);
}

}  // namespace compasscal::io
