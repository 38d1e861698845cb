#include "compasscal/calibration/robust_loss.hpp"

#include "enum_names.hpp"
#include "loss_function.hpp"

#include <ceres/loss_function.h>

namespace compasscal {

namespace {
constexpr detail::EnumNames<Loss, 3> kLossNames{
    {{Loss::kHuber, "huber"}, {Loss::kCauchy, "cauchy"}, {Loss::kNone, "none"}}};
}  // namespace

const std::vector<std::string>& loss_names() {
  static const std::vector<std::string> names = detail::names_of(kLossNames);
  return names;
}

const char* to_string(Loss loss) {
  return detail::name_of(kLossNames, loss);
}

std::optional<Loss> loss_from_string(const std::string& name, std::string* error) {
  return detail::parse_name(kLossNames, name, "loss", error);
}

ceres::LossFunction* make_ceres_loss(Loss loss, double scale) {
  switch (loss) {
    case Loss::kHuber:
      return new ceres::HuberLoss(scale);
    case Loss::kCauchy:
      return new ceres::CauchyLoss(scale);
    case Loss::kNone:
      break;
  }
  return nullptr;
}

}  // namespace compasscal
