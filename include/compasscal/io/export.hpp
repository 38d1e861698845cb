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
#include "compasscal/io/errors.hpp"

#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace compasscal::io {

enum class ExportFormat { kArduPilot, kPx4, kCHeader, kJson };
/// The formats' names, "ardupilot", "px4", "c-header", "json": the one list the command line takes.
const std::vector<std::string>& export_format_names();
const char* to_string(ExportFormat format);
/// The format of a name in export_format_names(); nullopt for another name.
std::optional<ExportFormat> export_format_from_string(const std::string& name);

/// The heading cost (deg, at most over headings at level) of what a firmware format cannot hold, the
/// triad's rotation, above which an export is refused unless the user allows more: a triad misaligned by a
/// few degrees (the built-in `rough` compass: 2.8 deg) costs that much, a sign error or a half turn ~180.
inline constexpr double kDefaultMaxHeadingCostDeg = 5.0;
/// ArduPilot's COMPASS_OFFS_MAX default (mG): its calibrator and its arming check refuse larger offsets.
inline constexpr double kArduPilotOffsMaxDefaultMg = 1800.0;

struct ExportOptions {
  /// The firmware driver's scale, raw LSB per gauss (ardupilot, px4): required there.
  std::optional<double> lsb_per_gauss;
  /// The local field's magnitude in gauss: sets the gauss per field unit as field_gauss / field.magnitude.
  /// Required when the calibration's field unit is not a physical one (He, the default).
  std::optional<double> field_gauss;
  std::string source;  ///< the calibration's name in the comments
  /// ardupilot, px4: refuse when the rotation they cannot hold costs more heading than this (deg).
  double max_heading_cost_deg = kDefaultMaxHeadingCostDeg;
  /// ardupilot: the vehicle's COMPASS_OFFS_MAX (mG), for the warning on offsets beyond it.
  double ardupilot_offs_max_mg = kArduPilotOffsMaxDefaultMg;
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
  /// True when the calibration's field is within 1 deg of vertical, where heading is undefined: the two
  /// heading figures are then those of a horizontal field (I = 0) with the calibration's declination.
  bool heading_cost_in_horizontal_field = false;
};

/// C = S^-1 Mo^-1 Mk^-1 (M3, paper eq. 11), computed without a determinant and with the soft-iron matrix
/// scaled by a power of two first, so that any calibration compasscal reads (soft_iron = 1e200 I or
/// 1e-103 I) gives its inverse to double precision; elements beyond a double come out infinite or zero,
/// which every export refuses.
Mat3 correction_matrix(const MagnetometerModel& mag);

/// The symmetric correction for a driver of `lsb_per_gauss` and `gauss_per_unit`, scale-safe as
/// correction_matrix(). Preconditions: both > 0, and the calibration's C has a positive determinant (a
/// right-handed triad).
SymmetricCorrection symmetric_correction(const Compass& cal, double lsb_per_gauss, double gauss_per_unit);

/// Gauss per field unit from the options and the calibration's field (see ExportOptions::field_gauss; "G",
/// "gauss", "mG", "uT", "nT" and "T" are known units). Throws InputError naming the quantity that is needed.
double gauss_per_field_unit(const Compass& cal, const ExportOptions& options);

/// `text` (a name, a unit, a path, a note) as it may stand in `format`'s comments or strings, by that
/// format's rules: ardupilot and px4, inside a '#' comment that runs to the end of its line (one line of
/// printable UTF-8: control characters, line and paragraph separators, C1 controls and bytes that are not
/// UTF-8 escaped as \xNN or \uNNNN, a backslash as \\); c-header, inside a /* */ comment (the same, and
/// no "*/", "/*" or "??" and no backslash that could end a line: \x5C); json, a whole string literal with
/// its quotes (bytes that are not UTF-8 become U+FFFD).
std::string export_text(std::string_view text, ExportFormat format);

/// What an export refuses because the heading its format would lose is above the allowed cost.
class HeadingCostError : public InputError {
 public:
  HeadingCostError(const std::string& message, double cost_deg) : InputError(message), cost_deg(cost_deg) {}
  double cost_deg;
};

/// The export's text. Throws InputError naming the parameter and its limit when the format cannot hold a
/// value (beyond float for the firmware formats and the C header, beyond a double for JSON; digits lost in
/// float arithmetic; diagonals ArduPilot reads as zero), HeadingCostError when the rotation a firmware
/// format cannot hold costs more than options.max_heading_cost_deg, InputError when a quantity the format
/// needs is missing or invalid. `notes`, when given, receives what the user should hear on standard error:
/// the heading cost of the firmware formats, and every value outside the firmware's accepted range
/// (ArduPilot's calibrator: diagonals 0.2 to 5, off-diagonals below 1, offsets within COMPASS_OFFS_MAX;
/// PX4's CAL_MAGn_xSCALE range 0.1 to 3).
std::string export_calibration(const Compass& cal, ExportFormat format, const ExportOptions& options,
                               std::vector<std::string>* notes = nullptr);

}  // namespace compasscal::io
