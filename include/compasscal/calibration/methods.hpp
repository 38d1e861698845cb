#pragma once
// The calibration methods by name (house style 3: a factory by method name, each method with its Options).

#include "compasscal/calibration/calibration.hpp"
#include "compasscal/calibration/error_separation.hpp"
#include "compasscal/calibration/handheld.hpp"
#include "compasscal/calibration/joint.hpp"

#include <memory>
#include <string>
#include <vector>

namespace compasscal {

/// The options of every method; each method reads its own.
struct MethodOptions {
  ErrorSeparationOptions error_separation;
  JointOptions joint;                   ///< its `start` is filled from error_separation by make_calibrator
  HandheldCalibrationOptions handheld;  ///< its `model` is set from the method's name by make_calibrator
};

/// Names of the methods make_calibrator knows.
std::vector<std::string> calibration_methods();

/// The method of that name with its options, or nullptr with *error set (an unknown name or invalid options).
std::unique_ptr<Calibrator> make_calibrator(const std::string& method, const MethodOptions& options,
                                            std::string* error);

}  // namespace compasscal
