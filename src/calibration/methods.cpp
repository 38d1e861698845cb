#include "compasscal/calibration/methods.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

namespace compasscal {

std::vector<std::string> calibration_methods() {
  return {"error-separation", "joint", "sphere", "ellipsoid", "ellipsoid-ml", "auto"};
}

std::unique_ptr<Calibrator> make_calibrator(const std::string& method, const MethodOptions& options,
                                            std::string* error) {
  if (method == "error-separation") {
    if (!options.error_separation.validate(error)) return nullptr;
    return std::make_unique<ErrorSeparationCalibrator>(options.error_separation);
  }
  if (method == "joint") {
    JointOptions o = options.joint;
    o.start = options.error_separation;
    if (!o.validate(error)) return nullptr;
    return std::make_unique<JointCalibrator>(std::move(o));
  }
  if (const std::optional<HandheldModel> model = handheld_model_from_string(method)) {
    HandheldCalibrationOptions o = options.handheld;
    o.model = *model;
    // K5: the saturation levels given once for every method
    if (!(o.mag_saturation_lsb > 0)) o.mag_saturation_lsb = options.error_separation.mag_saturation_lsb;
    if (!(o.acc_saturation_lsb > 0)) o.acc_saturation_lsb = options.error_separation.acc_saturation_lsb;
    if (!o.validate(error)) return nullptr;
    return std::make_unique<HandheldCalibrator>(std::move(o));
  }
  if (error)
    *error = fmt::format("unknown method '{}' (known: {})", method, fmt::join(calibration_methods(), ", "));
  return nullptr;
}

}  // namespace compasscal
