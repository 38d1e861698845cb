#pragma once
// The calibration file as one typed record (docs/formats.md, "Calibration file"): what `calibrate` writes,
// read back whole. Every reader of a calibration file (evaluate and its error budget, report, diff, the
// station) takes the record, never the file's text or its keys.

#include "compasscal/calibration/calibration.hpp"
#include "compasscal/evaluation/error_budget.hpp"

#include <map>
#include <optional>
#include <string>
#include <vector>

namespace compasscal::io {

struct CalibrationRecord {
  /// The method, its status, the compass, the parameter vector with its covariance, the quality, the method's
  /// own report (the registry's type for the method's name), the assumptions and notes. The message and the
  /// hint are not in the file: empty when read.
  CalibrationResult result;
  std::map<std::string, std::string> source;  ///< provenance: the session's file and how it was read
  /// The file has the calibration's entries (a "quality" object); false for a compass file (a simulated
  /// truth, a hand-written compass), whose record holds the compass alone.
  bool has_quality = false;
};

/// The calibration file's text (calibration_to_json of the result and its source).
std::string to_json(const CalibrationRecord& record);

/// Reads a calibration file, of any version compasscal wrote, or a compass file. Entries a version did not
/// write take their defaults (a file without "quality.parameters" gets the error-separation method's
/// independent standard errors as its covariance; without "status", ok). Throws InputError naming the file
/// and the JSON path for text that is not JSON, a compass that is not valid, an uncertainty that is not a
/// finite number >= 0, a parameter vector whose parts disagree or whose covariance is not one, and a
/// "quality.joint.soft_iron" that is not true or false; other entries of the wrong type are read as absent.
/// Keys the compass schema does not know are named in `warnings` (compass_from_json).
CalibrationRecord calibration_record_from_json(const std::string& text, const std::string& source,
                                               std::vector<std::string>* warnings = nullptr);

/// The uncertainties the record reports; nullopt for a compass file.
std::optional<CalibrationUncertainty> uncertainty_of(const CalibrationRecord& record);

/// Whether the record's T was fitted as a general 3x3 matrix (the joint method with soft iron), so that its
/// split into sensitivities and axes is not the sensor's own.
bool fitted_general_T(const CalibrationRecord& record);

}  // namespace compasscal::io
