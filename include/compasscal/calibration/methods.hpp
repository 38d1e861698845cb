#pragma once
// The calibration methods by name: one registry of MethodInfo (its name, the session it calibrates on, its
// factory and the type of its own report) that the CLI's checks, the method study and the demo read
// (docs/architecture.md, "Adding a method").

#include "compasscal/calibration/calibration.hpp"
#include "compasscal/calibration/error_separation.hpp"
#include "compasscal/calibration/handheld.hpp"
#include "compasscal/calibration/joint.hpp"
#include "compasscal/calibration/method_report.hpp"

#include <functional>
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

/// What session a method calibrates on.
enum class SessionKind {
  kPlatform,  ///< a platform protocol with encoder angles (or reference attitudes)
  kHandheld,  ///< a hand-held log
};
const char* to_string(SessionKind kind);

/// One calibration method.
struct MethodInfo {
  std::string name;
  SessionKind session = SessionKind::kPlatform;
  /// The method with its options, or nullptr with *error set (invalid options).
  std::function<std::unique_ptr<Calibrator>(const MethodOptions& options, std::string* error)> make;
  /// An empty report of the type the method's results carry (std::monostate: none of its own); the reader
  /// of a calibration file reads that report's entries for a file of this method.
  MethodReport report;
};

/// Every method, the built-in ones first, in the order the CLI lists them.
const std::vector<MethodInfo>& method_registry();

/// Adds a method to the registry (an extension, a test's method). Throws std::invalid_argument for an empty
/// or known name or no factory. Not thread-safe: register before calibrating.
void register_method(MethodInfo info);

/// The method of that name, or nullptr.
const MethodInfo* find_method(const std::string& name);

/// Names of the methods make_calibrator knows (the registry's, in its order).
std::vector<std::string> calibration_methods();

/// The method of that name with its options, or nullptr with *error set (an unknown name or invalid options).
std::unique_ptr<Calibrator> make_calibrator(const std::string& method, const MethodOptions& options,
                                            std::string* error);

}  // namespace compasscal
