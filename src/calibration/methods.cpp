#include "compasscal/calibration/methods.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <stdexcept>

namespace compasscal {

namespace {

std::unique_ptr<Calibrator> make_error_separation(const MethodOptions& options, std::string* error) {
  if (!options.error_separation.validate(error)) return nullptr;
  return std::make_unique<ErrorSeparationCalibrator>(options.error_separation);
}

std::unique_ptr<Calibrator> make_joint(const MethodOptions& options, std::string* error) {
  JointOptions o = options.joint;
  o.start = options.error_separation;
  if (!o.validate(error)) return nullptr;
  return std::make_unique<JointCalibrator>(std::move(o));
}

/// The factory of the hand-held method with that model.
auto make_handheld(HandheldModel model) {
  return [model](const MethodOptions& options, std::string* error) -> std::unique_ptr<Calibrator> {
    HandheldCalibrationOptions o = options.handheld;
    o.model = model;
    // K5: the saturation levels given once for every method
    if (!(o.mag_saturation_lsb > 0)) o.mag_saturation_lsb = options.error_separation.mag_saturation_lsb;
    if (!(o.acc_saturation_lsb > 0)) o.acc_saturation_lsb = options.error_separation.acc_saturation_lsb;
    if (!o.validate(error)) return nullptr;
    return std::make_unique<HandheldCalibrator>(std::move(o));
  };
}

/// The registry: one line a method.
std::vector<MethodInfo>& registry() {
  static std::vector<MethodInfo> methods = {
      {"error-separation", SessionKind::kPlatform, make_error_separation, ErrorSeparationReport{}},
      {"joint", SessionKind::kPlatform, make_joint, JointReport{}},
      {"sphere", SessionKind::kHandheld, make_handheld(HandheldModel::kSphere), HandheldReport{}},
      {"ellipsoid", SessionKind::kHandheld, make_handheld(HandheldModel::kEllipsoid), HandheldReport{}},
      {"ellipsoid-ml", SessionKind::kHandheld, make_handheld(HandheldModel::kEllipsoidMl), HandheldReport{}},
      {"auto", SessionKind::kHandheld, make_handheld(HandheldModel::kAuto), HandheldReport{}},
  };
  return methods;
}

}  // namespace

const char* to_string(SessionKind kind) {
  switch (kind) {
    case SessionKind::kPlatform:
      return "platform";
    case SessionKind::kHandheld:
      return "handheld";
  }
  return "?";
}

const std::vector<MethodInfo>& method_registry() {
  return registry();
}

void register_method(MethodInfo info) {
  if (info.name.empty()) throw std::invalid_argument("register_method: a method needs a name");
  if (find_method(info.name))
    throw std::invalid_argument(fmt::format("register_method: '{}' is already a method", info.name));
  if (!info.make) throw std::invalid_argument(fmt::format("register_method: '{}' has no factory", info.name));
  registry().push_back(std::move(info));
}

const MethodInfo* find_method(const std::string& name) {
  for (const MethodInfo& m : registry())
    if (m.name == name) return &m;
  return nullptr;
}

std::vector<std::string> calibration_methods() {
  std::vector<std::string> names;
  for (const MethodInfo& m : registry()) names.push_back(m.name);
  return names;
}

std::unique_ptr<Calibrator> make_calibrator(const std::string& method, const MethodOptions& options,
                                            std::string* error) {
  if (const MethodInfo* m = find_method(method)) return m->make(options, error);
  if (error)
    *error = fmt::format("unknown method '{}' (known: {})", method, fmt::join(calibration_methods(), ", "));
  return nullptr;
}

}  // namespace compasscal
