#pragma once
// One interface for every calibration method (house style 3): Options with defaults and validate(); a factory
// by method name; calibrate(const Session&) returning the parameters plus a summary of what was done, what
// was assumed and how good it is. Data that cannot determine the parameters is an expected outcome: ok =
// false and a message that says what is missing and which phase of the protocol would supply it.

#include "compasscal/core/model.hpp"
#include "compasscal/core/session.hpp"

#include <array>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace compasscal {

/// The spread of the repeated readings at one position.
struct RepeatSpread {
  int position = 0;
  std::string phase;
  int repeats = 0;
  Vec3 mag_std_lsb = Vec3::Zero();  ///< sample standard deviation of the repeats, per axis
  Vec3 acc_std_lsb = Vec3::Zero();
};

/// What became of a calibration (as Ceres's Solver::Summary reports a solve): the CLI maps it to the exit
/// code (kBadOptions: 2, every other failure: 1), tests assert it.
enum class CalibrationStatus {
  kOk,                ///< a usable calibration
  kBadOptions,        ///< the method's options are invalid
  kInsufficientData,  ///< too few positions or readings, or a phase the method needs is missing
  kSaturated,         ///< a sensor output reached its saturation level
  kDisturbed,         ///< repeated readings disagree far beyond the noise, or a fit's misfit is too large
  kNotIdentifiable,  ///< the data cannot determine a parameter (a rank deficiency, an unobservable direction)
  kNotConverged,     ///< the solver stopped without converging (e.g. Ceres's NO_CONVERGENCE)
};
const char* to_string(CalibrationStatus status);

/// The refusal of a platform method for a session without encoder columns (every platform method says it
/// alike).
inline constexpr const char* kNeedsPlatformColumns =
    "the session has no platform columns (position, enc_x_deg, enc_y_deg, enc_z_deg): the method needs the "
    "platform's encoder angles at every reading";

/// Where a refusal points: the phase, position, source line and parameter concerned (empty / 0 when none).
struct StatusHint {
  std::string phase;
  int position = 0;
  std::size_t line = 0;
  std::string parameter;
};

/// The calibration parameter vector (docs/model.md P1): every estimated quantity under a documented name,
/// with its dense covariance. The first kCoreParameterCount entries are always present, in this order:
///   mag_T_<row><col>  (9, LSB per field unit)  T = Mk Mo S, rows x_m y_m z_m, columns x_b y_b z_b
///   mag_b_<axis>      (3, LSB)
///   acc_A_<row><col>  (9, g per LSB)
///   acc_A0_<axis>     (3, g)
///   field_D, field_I  (2, deg)
/// Methods append their own (the joint method the platform's errors, `platform_<name>` in deg). A parameter
/// a method held fixed has zero variance.
struct ParameterVector {
  std::vector<std::string> names;
  std::vector<std::string> units;
  Eigen::VectorXd value;
  Eigen::MatrixXd covariance;

  int size() const { return int(names.size()); }
  /// Index of a name, or -1.
  int index(const std::string& name) const;
  double std_dev(int i) const;
};
inline constexpr int kParamMagT = 0, kParamMagB = 9, kParamAccA = 12, kParamAccA0 = 21, kParamD = 24,
                     kParamI = 25, kCoreParameterCount = 26;
/// The core parameters of a compass (its magnetometer T and b, accelerometer A and A0, field D and I) with a
/// zero covariance.
ParameterVector core_parameters(const MagnetometerModel& mag, const AccelerometerModel& acc,
                                const Field& field);

/// One sensor axis's figures from the covariance of T's row i (T = the magnetometer's matrix): its gain
/// |T_i| with the standard error along the row, and the 1-sigma cone of the row's direction.
struct AxisUncertainty {
  double gain = 0.0, gain_std = 0.0;  ///< LSB per field unit
  double direction_std_deg = 0.0;
};
AxisUncertainty axis_uncertainty(const ParameterVector& p, const Mat3& T, int i);

/// What every method reports of its data.
struct CalibrationQuality {
  int positions_used = 0;  ///< static positions used for fitting (the evaluation phase never is)
  int readings_used = 0;
  int repeats_min = 0, repeats_max = 0;  ///< readings averaged per position
  double mag_noise_lsb = 0.0;            ///< pooled within-position standard deviation of one reading
  double acc_noise_lsb = 0.0;
  double worst_repeat_ratio = 0.0;  ///< largest per-position repeat std / the median one (per axis)
  int worst_repeat_position = 0;
  std::vector<RepeatSpread> repeats;
};

struct MethodReport;  // method_report.hpp

/// A method's own report held by value (a copy copies it); its type is complete where method_report.hpp is
/// included, so that the interface does not bring every method's types into every user of it. A new or
/// moved-from box holds std::monostate.
class MethodReportBox {
 public:
  MethodReportBox() noexcept;
  MethodReportBox(const MethodReportBox& other);
  MethodReportBox(MethodReportBox&& other) noexcept;
  MethodReportBox& operator=(const MethodReportBox& other);
  MethodReportBox& operator=(MethodReportBox&& other) noexcept;
  ~MethodReportBox();

  MethodReport& operator*();
  const MethodReport& operator*() const;
  MethodReport* operator->() { return &**this; }
  const MethodReport* operator->() const { return &**this; }

 private:
  std::unique_ptr<MethodReport> report_;  ///< nullptr: std::monostate
};

struct CalibrationResult {
  CalibrationStatus status = CalibrationStatus::kInsufficientData;
  StatusHint hint;
  std::string message;  ///< why it failed, or a one-line summary
  std::string method;
  Compass compass;             ///< the estimated parameters (field: D and I as estimated, magnitude 1 unit)
  ParameterVector parameters;  ///< every estimate with its covariance (empty when the method failed)
  CalibrationQuality quality;
  MethodReportBox report;  ///< the method's own report (method_report.hpp)
  std::vector<std::string> assumptions;
  std::vector<std::string> notes;  ///< what was done beyond the minimum (e.g. extra accelerometer positions)

  bool ok() const { return status == CalibrationStatus::kOk; }
};

/// Every calibration method.
class Calibrator {
 public:
  virtual ~Calibrator() = default;
  virtual std::string name() const = 0;
  virtual CalibrationResult calibrate(const Session& session) const = 0;
};

}  // namespace compasscal
