#pragma once
// The calibration file: the compass file schema (compass_json.hpp) with "method", "axis_angles_deg" (the
// paper's Table 1 form), "quality", "assumptions", "notes" and "source" added (docs/formats.md).

#include "compasscal/calibration/calibration.hpp"
#include "compasscal/evaluation/error_budget.hpp"

#include <map>
#include <optional>
#include <string>

namespace compasscal::io {

/// The calibration file's text. `source` is written as the "source" object (e.g. session file name).
std::string calibration_to_json(const CalibrationResult& result,
                                const std::map<std::string, std::string>& source);

/// The uncertainties a calibration file reports in its "quality" object (absent entries are 0); nullopt when
/// it has none (e.g. a truth file). `source` names the file in messages. Throws InputError for text that is
/// not JSON.
std::optional<CalibrationUncertainty> uncertainty_from_calibration_json(const std::string& text,
                                                                        const std::string& source);

/// Whether a calibration file's T was fitted as a general 3x3 matrix (its "quality.joint.soft_iron": the
/// joint method with soft iron), so that its split into sensitivities and axes is not the sensor's own.
/// False for a file without it (a compass file, another method). Throws InputError for text that is not
/// JSON.
bool fitted_general_T(const std::string& text, const std::string& source);

/// The short human summary printed by `compasscal calibrate`.
/// `mag_unit`: the unit of the session's magnetometer columns ("LSB" when not given); numbers are printed
/// with as many decimals as their standard errors carry.
std::string calibration_summary(const CalibrationResult& result, const std::string& mag_unit = "LSB");

}  // namespace compasscal::io
