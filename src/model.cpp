#include "compasscal/model.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>

namespace compasscal {

Vec3 Field::H_l() const {
  const double D = deg2rad(declination_deg);
  const double I = deg2rad(inclination_deg);
  return magnitude * Vec3(std::cos(I) * std::cos(D), std::cos(I) * std::sin(D), std::sin(I));
}

const char* to_string(MagStage stage) {
  switch (stage) {
    case MagStage::kRaw: return "raw";
    case MagStage::kBias: return "bias";
    case MagStage::kBiasScale: return "bias_scale";
    case MagStage::kAll: return "all";
  }
  return "?";
}

std::optional<MagStage> mag_stage_from_string(const std::string& name) {
  for (MagStage s : kAllMagStages)
    if (name == to_string(s)) return s;
  return std::nullopt;
}

Vec3 MagnetometerModel::distort(const Vec3& h_b) const {
  return sensitivity_lsb_per_unit.asDiagonal() * (axes * (soft_iron * h_b)) + bias_lsb;
}

Vec3 MagnetometerModel::correct(const Vec3& raw, MagStage stage) const {
  if (stage == MagStage::kRaw) return raw;
  Vec3 h = raw - bias_lsb;
  if (stage == MagStage::kBias) return h;
  h = h.cwiseQuotient(sensitivity_lsb_per_unit);
  if (stage == MagStage::kBiasScale) return h;
  return (axes * soft_iron).partialPivLu().solve(h);
}

Vec3 AccelerometerModel::raw_from_specific_force(const Vec3& f_b) const {
  return matrix.partialPivLu().solve(f_b - offset_g);
}

bool PlatformModel::is_perfect() const {
  return base_tilt_x_deg == 0 && base_tilt_y_deg == 0 && nonperp_yz_deg == 0 && nonperp_xz_deg == 0 &&
         nonperp_xy_deg == 0 && mount_deg.isZero(0.0);
}

Mat3 nominal_R_l_b(const Vec3& enc_deg) {
  return R_l_b_from_euler(deg2rad(enc_deg.z()), deg2rad(enc_deg.y()), deg2rad(enc_deg.x()));
}

Mat3 PlatformModel::R_l_b(const Vec3& enc_deg) const {
  if (is_perfect()) return nominal_R_l_b(enc_deg);
  const Mat3 R_base = Ry(deg2rad(base_tilt_y_deg)) * Rx(deg2rad(base_tilt_x_deg));
  const Vec3 a_y = Vec3(0.0, 1.0, std::tan(deg2rad(nonperp_yz_deg))).normalized();
  const Vec3 a_x =
      Vec3(1.0, std::tan(deg2rad(nonperp_xy_deg)), std::tan(deg2rad(nonperp_xz_deg))).normalized();
  const Mat3 R_mount = R_l_b_from_euler(deg2rad(mount_deg.z()), deg2rad(mount_deg.y()), deg2rad(mount_deg.x()));
  return R_base * Rz(deg2rad(enc_deg.z())) * Eigen::AngleAxisd(deg2rad(enc_deg.y()), a_y).toRotationMatrix() *
         Eigen::AngleAxisd(deg2rad(enc_deg.x()), a_x).toRotationMatrix() * R_mount;
}

Mat3 axes_from_angles_deg(const Mat3& angles_deg) {
  Mat3 axes;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) axes(i, j) = std::cos(deg2rad(angles_deg(i, j)));
    axes.row(i).normalize();
  }
  return axes;
}

Mat3 angles_deg_from_axes(const Mat3& axes) {
  Mat3 a;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) a(i, j) = rad2deg(std::acos(std::clamp(axes(i, j), -1.0, 1.0)));
  return a;
}

Compass paper_compass() {
  Compass c;
  c.name = "paper";
  // Table 1: angles between the sensor axes (rows x_m, y_m, z_m) and the body axes (columns x_b, y_b, z_b).
  Mat3 table1;
  table1 << 1.6206, 89.4385, 89.7364,  //
      91.4727, 0.0, 89.4442,           //
      90.5271, 90.0458, 0.0;
  c.mag.axes = axes_from_angles_deg(table1);
  // Table 3.
  c.mag.sensitivity_lsb_per_unit = Vec3(3269.025, 3164.3724, 3201.5393);
  c.mag.bias_lsb = Vec3(423.2436, -480.5164, 301.2213);
  // Table 2's residuals (1.8, 4.9, 0.8 LSB) suggest one to a few LSB of noise on ~3200 LSB/He.
  c.mag.noise_lsb = 2.0;
  c.mag.resolution_lsb = 1.0;
  c.mag.saturation_lsb = 32767.0;
  // Table 4 maps raw LSB to mg (paper-notes); compasscal's accelerometer model is in g.
  Mat3 A;
  A << 0.9505, -0.0403, 0.0062,  //
      0.0073, 0.9537, -0.0005,   //
      -0.0046, 0.0001, 0.9644;
  c.acc.matrix = A / 1000.0;
  c.acc.offset_g = Vec3(-8.0802, 18.4789, 16.8812) / 1000.0;
  c.acc.noise_lsb = 1.0;
  c.acc.resolution_lsb = 1.0;
  c.acc.saturation_lsb = 32767.0;
  c.field.declination_deg = 2.7;
  c.field.inclination_deg = 44.1;
  c.field.magnitude = 1.0;
  c.field.unit = "He";
  // Section 2: axes mutually perpendicular to better than 0.05 deg, encoders of 0.0001 deg; x_p-y_p levelled.
  c.platform.base_tilt_x_deg = 0.005;
  c.platform.base_tilt_y_deg = -0.008;
  c.platform.nonperp_yz_deg = 0.03;
  c.platform.nonperp_xz_deg = -0.02;
  c.platform.nonperp_xy_deg = 0.04;
  c.platform.mount_deg = Vec3(0.01, -0.015, 0.02);
  c.platform.encoder_resolution_deg = 0.0001;
  c.platform.setting_error_deg = 0.0;
  return c;
}

}  // namespace compasscal
