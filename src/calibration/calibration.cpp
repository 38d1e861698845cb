#include "compasscal/calibration/calibration.hpp"

#include "compasscal/calibration/method_report.hpp"
#include "enum_names.hpp"

#include <algorithm>
#include <cmath>

namespace compasscal {

namespace {
constexpr detail::EnumNames<HeadingFrame, 3> kHeadingFrameNames{
    {{HeadingFrame::kCase, "case"},
     {HeadingFrame::kAccelerometerAxes, "accelerometer-axes"},
     {HeadingFrame::kMagnetometer, "magnetometer"}}};
}  // namespace

const char* to_string(HeadingFrame frame) {
  return detail::name_of(kHeadingFrameNames, frame);
}

std::optional<HeadingFrame> heading_frame_from_string(const std::string& name, std::string* error) {
  return detail::parse_name(kHeadingFrameNames, name, "heading frame", error);
}

const char* to_string(CalibrationStatus status) {
  switch (status) {
    case CalibrationStatus::kOk:
      return "ok";
    case CalibrationStatus::kBadOptions:
      return "bad_options";
    case CalibrationStatus::kInsufficientData:
      return "insufficient_data";
    case CalibrationStatus::kSaturated:
      return "saturated";
    case CalibrationStatus::kDisturbed:
      return "disturbed";
    case CalibrationStatus::kNotIdentifiable:
      return "not_identifiable";
    case CalibrationStatus::kNotConverged:
      return "not_converged";
  }
  return "?";
}

MethodReportBox::MethodReportBox() noexcept = default;
MethodReportBox::MethodReportBox(const MethodReportBox& other)
    : report_(other.report_ ? std::make_unique<MethodReport>(*other.report_) : nullptr) {}
MethodReportBox::MethodReportBox(MethodReportBox&& other) noexcept = default;
MethodReportBox& MethodReportBox::operator=(const MethodReportBox& other) {
  if (this != &other) report_ = other.report_ ? std::make_unique<MethodReport>(*other.report_) : nullptr;
  return *this;
}
MethodReportBox& MethodReportBox::operator=(MethodReportBox&& other) noexcept = default;
MethodReportBox::~MethodReportBox() = default;

MethodReport& MethodReportBox::operator*() {
  if (!report_) report_ = std::make_unique<MethodReport>();
  return *report_;
}
const MethodReport& MethodReportBox::operator*() const {
  static const MethodReport kNone;
  return report_ ? *report_ : kNone;
}

SweepSummary summarise(const SweepReport& s) {
  SweepSummary out;
  out.turning_axis = s.sweep.turning_axis;
  out.fixed_enc_deg = s.sweep.fixed_enc_deg;
  out.fixed_enc_deg[s.sweep.turning_axis] = 0.0;
  out.phases = s.sweep.phases;
  out.positions = int(s.sweep.members.size());
  for (std::size_t i = 0; i < 3; ++i)
    out.axes[i] = {s.axes[i].max_angle_deg(), s.axes[i].amplitude(), s.axes[i].c0, s.axes[i].residual_std};
  return out;
}

int ParameterVector::index(const std::string& name) const {
  for (int i = 0; i < size(); ++i)
    if (names[std::size_t(i)] == name) return i;
  return -1;
}

double ParameterVector::std_dev(int i) const {
  if (i < 0 || i >= covariance.rows()) return 0.0;
  return std::sqrt(std::max(0.0, covariance(i, i)));
}

AxisUncertainty axis_uncertainty(const ParameterVector& p, const Mat3& T, int i) {
  AxisUncertainty a;
  a.gain = T.row(i).norm();
  if (p.covariance.rows() < kCoreParameterCount || a.gain <= 0.0) return a;
  const Vec3 u = T.row(i).transpose() / a.gain;
  const Mat3 C = p.covariance.block<3, 3>(kParamMagT + 3 * i, kParamMagT + 3 * i);
  const Mat3 Pu = (Mat3::Identity() - u * u.transpose()) / a.gain;
  a.gain_std = std::sqrt(std::max(0.0, double(u.transpose() * C * u)));
  a.direction_std_deg = rad2deg(std::sqrt(std::max(0.0, (Pu * C * Pu.transpose()).trace())));
  return a;
}

ParameterVector core_parameters(const MagnetometerModel& mag, const AccelerometerModel& acc,
                                const Field& field) {
  static const char* kRow[] = {"x", "y", "z"};
  ParameterVector p;
  p.value.resize(kCoreParameterCount);
  const Mat3 T = mag.matrix();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      p.names.push_back(std::string("mag_T_") + kRow[i] + kRow[j]);
      p.units.push_back("LSB/" + field.unit);
      p.value[kParamMagT + 3 * i + j] = T(i, j);
    }
  for (int i = 0; i < 3; ++i) {
    p.names.push_back(std::string("mag_b_") + kRow[i]);
    p.units.push_back("LSB");
    p.value[kParamMagB + i] = mag.bias_lsb[i];
  }
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      p.names.push_back(std::string("acc_A_") + kRow[i] + kRow[j]);
      p.units.push_back("g/LSB");
      p.value[kParamAccA + 3 * i + j] = acc.matrix(i, j);
    }
  for (int i = 0; i < 3; ++i) {
    p.names.push_back(std::string("acc_A0_") + kRow[i]);
    p.units.push_back("g");
    p.value[kParamAccA0 + i] = acc.offset_g[i];
  }
  p.names.push_back("field_D");
  p.units.push_back("deg");
  p.value[kParamD] = field.declination_deg;
  p.names.push_back("field_I");
  p.units.push_back("deg");
  p.value[kParamI] = field.inclination_deg;
  p.covariance = Eigen::MatrixXd::Zero(kCoreParameterCount, kCoreParameterCount);
  return p;
}

}  // namespace compasscal
