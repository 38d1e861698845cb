#pragma once
// A unit against its specification (docs/station.md, "Verdict"): the figures of a finished session's
// calibration and evaluation, each with its 1-sigma uncertainty, judged against the limits of a spec file,
// and the line the batch log (batch.csv) gets.
//
// The figures: the heading error at level and at +-60 deg (the largest over the eval positions of those
// attitudes, against the platform; its uncertainty the error budget's predicted RMS there, B1-B3), the
// calibration's own heading error (predicted by the budget without the readings' noise: the largest
// expected maximum over the eval attitudes), and the noise of one reading (the pooled spread of the repeats,
// with its standard error sigma / sqrt(2 dof)).

#include "compasscal/calibration/calibration.hpp"
#include "compasscal/evaluation/error_budget.hpp"
#include "compasscal/evaluation/evaluation.hpp"

#include <optional>
#include <string>
#include <vector>

namespace compasscal::station {

/// The limits a unit must meet; each optional, at least one given. File: {"format": "compasscal-spec/1",
/// "heading_max_level_deg": .., "heading_max_tilted60_deg": .., "calibration_own_max_deg": ..,
/// "mag_noise_max_lsb": .., "acc_noise_max_lsb": ..}.
struct Specification {
  std::optional<double> heading_max_level_deg, heading_max_tilted60_deg, calibration_own_max_deg;
  std::optional<double> mag_noise_max_lsb, acc_noise_max_lsb;
};
/// Reads a spec file. Throws io::InputError naming the file and key (unknown keys too: a misspelt limit must
/// not silently pass every unit).
Specification read_specification(const std::string& path);

struct Figure {
  std::string name;  ///< heading_max_level_deg, ...
  double value = 0.0, uncertainty = 0.0;
  std::optional<double> limit;
  bool pass = true;
};

/// The platform's own errors as the joint fit estimated them (deg; std 0 where held).
struct PlatformEstimate {
  std::string name;  ///< kPlatformErrorNames
  double value_deg = 0.0, std_deg = 0.0;
  bool estimated = false;
};

struct UnitFigures {
  std::vector<Figure> figures;
  std::vector<PlatformEstimate> platform;
};

/// The figures of a calibration (its parameter covariance, `u`) evaluated on its session.
UnitFigures unit_figures(const Compass& cal, const CalibrationUncertainty& u, const Evaluation& ev,
                         const ErrorBudget& budget, int readings, int positions);

struct Certificate {
  std::string unit;
  std::string time;  ///< UTC, ISO 8601
  bool pass = true;
  UnitFigures figures;
  std::vector<std::string> failures;  ///< "heading_max_level_deg 0.41 > 0.3 (+-0.02)"
};
Certificate judge(const std::string& unit, const std::string& time, const Specification& spec, UnitFigures f);
std::string certificate_json(const Certificate& c);
/// "PASS unit SN1: ..." with the figures, one line each.
std::string certificate_text(const Certificate& c);

/// The batch log's columns (docs/station.md, "Batch log").
std::string batch_header();
/// Appends the certificate's line to the batch log `path` (created with its header; an existing one must
/// have the same header), in one write and synced. Throws io::InputError.
void append_batch_line(const std::string& path, const Certificate& c);

}  // namespace compasscal::station
