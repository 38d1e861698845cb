#pragma once
// A calibration in the forms other software reads (`compasscal export`, docs/formats.md "Exports"):
// ArduPilot's COMPASS_* and PX4's CAL_MAG0_* parameters, a C header, and a JSON correction.
//
// compasscal's correction (docs/model.md M3, paper eq. 11) is h_b = C (raw - b) with C = S^-1 Mo^-1 Mk^-1,
// raw and b in LSB, h_b in the field unit in the body frame. The autopilots instead correct a field that
// their driver has already scaled to physical units, with a symmetric matrix:
//   ArduPilot (AP_Compass_Backend::correct_field): corrected_mG = M (field_mG + OFS), M = [[DIA_X, ODI_X,
//     ODI_Y], [ODI_X, DIA_Y, ODI_Z], [ODI_Y, ODI_Z, DIA_Z]], field and OFS in milligauss;
//   PX4 (calibration::Magnetometer::Correct): corrected_G = R_rot (M (field_G - OFF)), M = [[XSCALE,
//     XODIAG, YODIAG], [XODIAG, YSCALE, ZODIAG], [YODIAG, ZODIAG, ZSCALE]], field and OFF in gauss.
// With the driver's field = g_lsb * raw (g_lsb gauss per LSB, 1 / --lsb-per-gauss) and g_unit gauss per
// field unit, matching both sides for every raw gives
//   M = (g_unit / g_lsb) C,   OFF = g_lsb b (gauss; PX4 subtracts it),   OFS = -1000 g_lsb b (mG; ArduPilot
//   adds it).
// M must be symmetric, C in general is not (the sensor axes' misalignment is a rotation): with the polar
// decomposition C = U P (U a rotation, P symmetric positive definite) the exported matrix is the P part, and
// the firmware's field is U^T times the true one. The heading this costs is evaluated over headings at level.

#include "compasscal/core/model.hpp"

#include <optional>
#include <string>

namespace compasscal::io {

enum class ExportFormat { kArduPilot, kPx4, kCHeader, kJson };
/// "ardupilot", "px4", "c-header", "json"; nullopt for another name.
std::optional<ExportFormat> export_format_from_string(const std::string& name);

struct ExportOptions {
  /// The firmware driver's scale, raw LSB per gauss (ardupilot, px4): required there.
  std::optional<double> lsb_per_gauss;
  /// The local field's magnitude in gauss: sets the gauss per field unit as field_gauss / field.magnitude.
  /// Required when the calibration's field unit is not a physical one (He, the default).
  std::optional<double> field_gauss;
  std::string source;  ///< the calibration's name in the comments
};

/// The correction in the autopilots' symmetric form (PX4's units: gauss), and what it loses.
struct SymmetricCorrection {
  double gauss_per_lsb = 0.0;             ///< g_lsb
  double gauss_per_unit = 0.0;            ///< g_unit
  Mat3 matrix = Mat3::Identity();         ///< M = (g_unit / g_lsb) P, dimensionless, symmetric
  Vec3 offset_gauss = Vec3::Zero();       ///< OFF = g_lsb b
  Mat3 rotation_lost = Mat3::Identity();  ///< U of C = U P: the firmware's field is U^T h_b
  double rotation_lost_deg = 0.0;         ///< U's angle
  double heading_error_max_deg = 0.0;     ///< over 360 headings at level, in the calibration's field
  double heading_error_rms_deg = 0.0;
};

/// The symmetric correction for a driver of `lsb_per_gauss` and `gauss_per_unit`. Preconditions: both > 0,
/// and the calibration's C has a positive determinant (a right-handed triad).
SymmetricCorrection symmetric_correction(const Compass& cal, double lsb_per_gauss, double gauss_per_unit);

/// Gauss per field unit from the options and the calibration's field (see ExportOptions::field_gauss; "G",
/// "gauss", "mG", "uT", "nT" and "T" are known units). Throws InputError naming the quantity that is needed.
double gauss_per_field_unit(const Compass& cal, const ExportOptions& options);

/// The export's text. Throws InputError naming the quantity when one the format needs is missing or invalid.
std::string export_calibration(const Compass& cal, ExportFormat format, const ExportOptions& options);

}  // namespace compasscal::io
