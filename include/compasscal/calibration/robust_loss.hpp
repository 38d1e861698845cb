#pragma once
// The robust losses of the fits (the joint fit's, docs/method-joint.md; the hand-held ML fit's,
// docs/method-handheld.md HH10): which loss, and its names as options and files spell them. The loss acts on
// a squared residual s at a scale a, as Ceres's losses do: none rho = s; huber rho = s for s <= a^2, else
// 2 a sqrt(s) - a^2; cauchy rho = a^2 log(1 + s / a^2).

#include <optional>
#include <string>
#include <vector>

namespace compasscal {

enum class Loss { kNone, kHuber, kCauchy };

/// The names of the losses, "huber", "cauchy", "none": the one list that options, the command line and the
/// calibration file take.
const std::vector<std::string>& loss_names();
const char* to_string(Loss loss);
/// The loss of a name; nullopt for any other, with "loss 'x' is not one of huber, cauchy, none" in *error.
std::optional<Loss> loss_from_string(const std::string& name, std::string* error = nullptr);

}  // namespace compasscal
