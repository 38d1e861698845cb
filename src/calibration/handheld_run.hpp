#pragma once
// Internal to the hand-held methods: the calibration as a run of named steps (docs/method-handheld.md).

#include "compasscal/calibration/handheld.hpp"

namespace compasscal::handheld_detail {

CalibrationResult run_handheld(const HandheldCalibrationOptions& options, const Session& session);

}  // namespace compasscal::handheld_detail
