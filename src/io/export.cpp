#include "compasscal/io/export.hpp"

#include "compasscal/core/heading.hpp"
#include "compasscal/io/errors.hpp"
#include "compasscal/version.hpp"

#include <fmt/format.h>
#include <Eigen/SVD>

#include <cmath>
#include <utility>

namespace compasscal::io {

namespace {

/// C = S^-1 Mo^-1 Mk^-1: h_b = C (raw - b)  (M3, paper eq. 11).
Mat3 correction_matrix(const MagnetometerModel& m) {
  return (m.axes * m.soft_iron).inverse() * m.sensitivity_lsb_per_unit.cwiseInverse().asDiagonal();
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

std::string json_string(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      out += fmt::format("\\u{:04x}", int(c));
    } else {
      out += c;
    }
  }
  return out + "\"";
}

double require_positive(const std::optional<double>& v, const char* what, const char* why) {
  if (!v) throw InputError(fmt::format("{} is needed: {}", what, why));
  if (!(std::isfinite(*v) && *v > 0.0))
    throw InputError(fmt::format("{} must be a finite number > 0, not {}", what, *v));
  return *v;
}

/// The comment lines every firmware export starts with: assumptions, then what is lost.
std::string firmware_notes(const Compass& cal, const SymmetricCorrection& s, const ExportOptions& o,
                           const char* prefix, const char* frame_note) {
  std::string t;
  auto line = [&](const std::string& text) { t += fmt::format("{} {}\n", prefix, text); };
  line(fmt::format(
      "Assumed: the driver reports {} gauss per raw LSB ({} LSB per gauss), the same on the three "
      "axes;",
      num(s.gauss_per_lsb), num(*o.lsb_per_gauss)));
  line(fmt::format("  1 {} (the calibration's field unit) = {} gauss;", cal.field.unit,
                   num(s.gauss_per_unit)));
  line(fmt::format("  {}", frame_note));
  line(fmt::format(
      "Lost: the rotation part of compasscal's correction, {:.4f} deg, which a symmetric matrix cannot",
      s.rotation_lost_deg));
  line(fmt::format(
      "  hold (sensor-axis misalignment): it costs {:.4f} deg of heading at most, {:.4f} deg rms, over",
      s.heading_error_max_deg, s.heading_error_rms_deg));
  line(fmt::format("  360 headings at level (D = {} deg, I = {} deg).", num(cal.field.declination_deg),
                   num(cal.field.inclination_deg)));
  line(
      "Not exported: the accelerometer's calibration (compasscal's A, A0), which these parameters do not "
      "hold;");
  line("  use the C header or the JSON export for it.");
  return t;
}

}  // namespace

std::optional<ExportFormat> export_format_from_string(const std::string& name) {
  if (name == "ardupilot") return ExportFormat::kArduPilot;
  if (name == "px4") return ExportFormat::kPx4;
  if (name == "c-header") return ExportFormat::kCHeader;
  if (name == "json") return ExportFormat::kJson;
  return std::nullopt;
}

SymmetricCorrection symmetric_correction(const Compass& cal, double lsb_per_gauss, double gauss_per_unit) {
  SymmetricCorrection s;
  s.gauss_per_lsb = 1.0 / lsb_per_gauss;
  s.gauss_per_unit = gauss_per_unit;
  const Mat3 C = correction_matrix(cal.mag);
  // Polar decomposition C = U P from the SVD C = W Sigma V^T: U = W V^T, P = V Sigma V^T.
  const Eigen::JacobiSVD<Mat3> svd(C, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Mat3 U = svd.matrixU() * svd.matrixV().transpose();
  Mat3 P = svd.matrixV() * svd.singularValues().asDiagonal() * svd.matrixV().transpose();
  P = 0.5 * (P + P.transpose());  // symmetric to the last bit
  s.rotation_lost = U;
  s.rotation_lost_deg = rad2deg(Eigen::AngleAxisd(U).angle());
  s.matrix = (gauss_per_unit / s.gauss_per_lsb) * P;
  s.offset_gauss = s.gauss_per_lsb * cal.mag.bias_lsb;
  // The firmware's field is U^T h_b; at level (R_l_b = Rz(psi)) compare its heading with the true one.
  const Vec3 H_l = cal.field.H_l();
  double sum2 = 0.0;
  for (int k = 0; k < 360; ++k) {
    const Vec3 h_b = Rz(deg2rad(double(k))).transpose() * H_l;
    const double e = wrap_deg_180(
        rad2deg(magnetic_heading_rad(U.transpose() * h_b, Tilt{}) - magnetic_heading_rad(h_b, Tilt{})));
    s.heading_error_max_deg = std::max(s.heading_error_max_deg, std::fabs(e));
    sum2 += e * e;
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
      "the local field's magnitude in gauss is needed: the calibration's field unit is '{}', not a physical "
      "unit",
      cal.field.unit));
}

std::string export_calibration(const Compass& cal, ExportFormat format, const ExportOptions& o) {
  const std::string header_note = fmt::format("from the calibration {} by compasscal {}", o.source, kVersion);
  const Mat3 C = correction_matrix(cal.mag);
  const Vec3& b = cal.mag.bias_lsb;
  if (format == ExportFormat::kArduPilot || format == ExportFormat::kPx4) {
    const double lsb_per_gauss =
        require_positive(o.lsb_per_gauss, "the driver's scale in LSB per gauss",
                         "the autopilots correct a field their driver has already scaled to gauss");
    if (C.determinant() <= 0.0)
      throw InputError("the calibration's sensor axes are left-handed: no symmetric matrix can correct them");
    const SymmetricCorrection s = symmetric_correction(cal, lsb_per_gauss, gauss_per_field_unit(cal, o));
    const Mat3& M = s.matrix;
    std::string t;
    if (format == ExportFormat::kArduPilot) {
      const Vec3 ofs = -1000.0 * s.offset_gauss;  // mG, added by ArduPilot
      t += fmt::format("# ArduPilot compass parameters {}.\n", header_note);
      t += "# ArduPilot corrects the field in milligauss, in the board frame, as (AP_Compass_Backend)\n";
      t += "#   corrected = [[DIA_X, ODI_X, ODI_Y], [ODI_X, DIA_Y, ODI_Z], [ODI_Y, ODI_Z, DIA_Z]] * "
           "(COMPASS_SCALE * (field + OFS))\n";
      t +=
          "# OFS = -b * 1000 / lsb_per_gauss: ArduPilot adds its offsets, compasscal subtracts its bias b.\n";
      t +=
          firmware_notes(cal, s, o, "#",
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
    const Vec3& off = s.offset_gauss;  // gauss, subtracted by PX4
    t += fmt::format("# PX4 magnetometer parameters {}, for the nsh or MAVLink console.\n", header_note);
    t += "# PX4 corrects the field in gauss, in the sensor frame, as (calibration::Magnetometer::Correct)\n";
    t += "#   corrected = R(CAL_MAG0_ROT) * [[XSCALE, XODIAG, YODIAG], [XODIAG, YSCALE, ZODIAG], "
         "[YODIAG, ZODIAG, ZSCALE]] * (field - OFF)\n";
    t += "# OFF = b / lsb_per_gauss: PX4 subtracts its offsets, as compasscal subtracts its bias b.\n";
    t +=
        firmware_notes(cal, s, o, "#",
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
  if (format == ExportFormat::kCHeader) {
    std::string t;
    t += fmt::format("/* compasscal correction {}.\n", header_note);
    t += " * Magnetometer (docs/model.md M3, paper eq. 11): h_b = COMPASSCAL_MAG_MATRIX * (raw - "
         "COMPASSCAL_MAG_BIAS_LSB),\n";
    t += fmt::format(" *   raw in LSB, h_b in {} in the body frame (x forward, y right, z down).\n",
                     cal.field.unit);
    t += " * Accelerometer (M4, paper eq. 12): f_b = COMPASSCAL_ACC_MATRIX * raw + COMPASSCAL_ACC_OFFSET_G, "
         "in g.\n";
    t += " * Define COMPASSCAL_REAL (default float) before including to compute in another type. */\n";
    t += "#ifndef COMPASSCAL_CORRECTION_H\n#define COMPASSCAL_CORRECTION_H\n\n";
    t += "#ifndef COMPASSCAL_REAL\n#define COMPASSCAL_REAL float\n#endif\n\n";
    t += fmt::format("static const COMPASSCAL_REAL COMPASSCAL_MAG_BIAS_LSB[3] = {};\n", vec_c(b));
    t += fmt::format("static const COMPASSCAL_REAL COMPASSCAL_MAG_MATRIX[3][3] = {};\n", mat_c(C));
    t += fmt::format("static const COMPASSCAL_REAL COMPASSCAL_ACC_MATRIX[3][3] = {};\n",
                     mat_c(cal.acc.matrix));
    t += fmt::format("static const COMPASSCAL_REAL COMPASSCAL_ACC_OFFSET_G[3] = {};\n\n",
                     vec_c(cal.acc.offset_g));
    t += "/* h_b from a raw magnetometer output. */\n"
         "static inline void compasscal_correct_mag(const COMPASSCAL_REAL raw[3], COMPASSCAL_REAL h_b[3]) {\n"
         "  const COMPASSCAL_REAL d[3] = {raw[0] - COMPASSCAL_MAG_BIAS_LSB[0], raw[1] - "
         "COMPASSCAL_MAG_BIAS_LSB[1],\n"
         "                                raw[2] - COMPASSCAL_MAG_BIAS_LSB[2]};\n"
         "  int i;\n"
         "  for (i = 0; i < 3; ++i)\n"
         "    h_b[i] = COMPASSCAL_MAG_MATRIX[i][0] * d[0] + COMPASSCAL_MAG_MATRIX[i][1] * d[1] +\n"
         "             COMPASSCAL_MAG_MATRIX[i][2] * d[2];\n"
         "}\n\n"
         "/* f_b (g) from a raw accelerometer output. */\n"
         "static inline void compasscal_correct_acc(const COMPASSCAL_REAL raw[3], COMPASSCAL_REAL f_b[3]) {\n"
         "  int i;\n"
         "  for (i = 0; i < 3; ++i)\n"
         "    f_b[i] = COMPASSCAL_ACC_MATRIX[i][0] * raw[0] + COMPASSCAL_ACC_MATRIX[i][1] * raw[1] +\n"
         "             COMPASSCAL_ACC_MATRIX[i][2] * raw[2] + COMPASSCAL_ACC_OFFSET_G[i];\n"
         "}\n\n"
         "#endif /* COMPASSCAL_CORRECTION_H */\n";
    return t;
  }
  std::string t = "{\n";
  t += "  \"format\": \"compasscal-correction/1\",\n";
  t += fmt::format("  \"source\": {},\n", json_string(o.source));
  t += "  \"magnetometer\": {\n";
  t += "    \"equation\": \"h_b = matrix * (raw - offset_lsb)\",\n";
  t += fmt::format("    \"unit\": {},\n", json_string(cal.field.unit));
  t += fmt::format("    \"matrix\": {},\n", mat_json(C));
  t += fmt::format("    \"offset_lsb\": {}\n  }},\n", vec_json(b));
  t += "  \"accelerometer\": {\n";
  t += "    \"equation\": \"f_b = matrix * raw + offset_g\",\n";
  t += fmt::format("    \"matrix\": {},\n", mat_json(cal.acc.matrix));
  t += fmt::format("    \"offset_g\": {}\n  }}\n}}\n", vec_json(cal.acc.offset_g));
  return t;
}

}  // namespace compasscal::io
