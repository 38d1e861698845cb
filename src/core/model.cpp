#include "compasscal/core/model.hpp"

#include <algorithm>
#include <cmath>

namespace compasscal {

Vec3 Field::H_l() const {
  return magnitude * field_direction(deg2rad(declination_deg), deg2rad(inclination_deg));
}

const char* to_string(MagStage stage) {
  switch (stage) {
    case MagStage::kRaw:
      return "raw";
    case MagStage::kBias:
      return "bias";
    case MagStage::kBiasScale:
      return "bias_scale";
    case MagStage::kAll:
      return "all";
  }
  return "?";
}

std::optional<MagStage> mag_stage_from_string(const std::string& name) {
  for (MagStage s : kAllMagStages)
    if (name == to_string(s)) return s;
  return std::nullopt;
}

Vec3 MagnetometerModel::distort(const Vec3& h_b) const {
  return magnetometer_output<double>(matrix(), bias_lsb, h_b);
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
  return accelerometer_output<double>(matrix, offset_g, f_b);
}

bool PlatformModel::is_perfect() const {
  return base_tilt_x_deg == 0 && base_tilt_y_deg == 0 && nonperp_yz_deg == 0 && nonperp_xz_deg == 0 &&
         nonperp_xy_deg == 0 && mount_deg.isZero(0.0);
}

Mat3 nominal_R_l_b(const Vec3& enc_deg) {
  return R_l_b_from_euler(deg2rad(enc_deg.z()), deg2rad(enc_deg.y()), deg2rad(enc_deg.x()));
}

PlatformModel::Split PlatformModel::split(int axis, const Vec3& enc_deg) const {
  const Mat3 R_base = Ry(deg2rad(base_tilt_y_deg)) * Rx(deg2rad(base_tilt_x_deg));
  const Vec3 a_y = Vec3(0.0, 1.0, std::tan(deg2rad(nonperp_yz_deg))).normalized();
  const Vec3 a_x =
      Vec3(1.0, std::tan(deg2rad(nonperp_xy_deg)), std::tan(deg2rad(nonperp_xz_deg))).normalized();
  const Mat3 R_mount =
      R_l_b_from_euler(deg2rad(mount_deg.z()), deg2rad(mount_deg.y()), deg2rad(mount_deg.x()));
  const Mat3 Rz_ = Rz(deg2rad(enc_deg.z()));
  const Mat3 Ry_ = Eigen::AngleAxisd(deg2rad(enc_deg.y()), a_y).toRotationMatrix();
  const Mat3 Rx_ = Eigen::AngleAxisd(deg2rad(enc_deg.x()), a_x).toRotationMatrix();
  switch (axis) {
    case 0:
      return {R_base * Rz_ * Ry_, a_x, R_mount};
    case 1:
      return {R_base * Rz_, a_y, Rx_ * R_mount};
    default:
      return {R_base, Vec3::UnitZ(), Ry_ * Rx_ * R_mount};
  }
}

Mat3 PlatformModel::R_l_b(const Vec3& enc_deg, const Mat3& turn) const {
  if (is_perfect()) return nominal_R_l_b(enc_deg) * turn;
  const std::array<double, kPlatformErrorCount> e = errors_rad();
  return platform_attitude<double>(enc_deg, e.data(), turn);
}

std::array<double, kPlatformErrorCount> PlatformModel::errors_rad() const {
  std::array<double, kPlatformErrorCount> e{};
  e[kBaseTiltX] = deg2rad(base_tilt_x_deg);
  e[kBaseTiltY] = deg2rad(base_tilt_y_deg);
  e[kNonperpYZ] = deg2rad(nonperp_yz_deg);
  e[kNonperpXZ] = deg2rad(nonperp_xz_deg);
  e[kNonperpXY] = deg2rad(nonperp_xy_deg);
  for (int i = 0; i < 3; ++i) e[kMountX + i] = deg2rad(mount_deg[i]);
  return e;
}

void PlatformModel::set_errors_rad(const std::array<double, kPlatformErrorCount>& e) {
  base_tilt_x_deg = rad2deg(e[kBaseTiltX]);
  base_tilt_y_deg = rad2deg(e[kBaseTiltY]);
  nonperp_yz_deg = rad2deg(e[kNonperpYZ]);
  nonperp_xz_deg = rad2deg(e[kNonperpXZ]);
  nonperp_xy_deg = rad2deg(e[kNonperpXY]);
  for (int i = 0; i < 3; ++i) mount_deg[i] = rad2deg(e[kMountX + i]);
}

std::optional<Mat3> mounting_turn(const std::string& name) {
  if (is_first_mounting(name)) return Mat3::Identity();
  Mat3 R = Mat3::Identity();
  std::size_t i = 0;
  while (i < name.size()) {
    const char axis = name[i++];
    if (axis != 'x' && axis != 'y' && axis != 'z') return std::nullopt;
    std::size_t j = i;
    while (j < name.size() && j - i < 4 && name[j] >= '0' && name[j] <= '9') ++j;
    if (j == i || (j < name.size() && name[j] >= '0' && name[j] <= '9')) return std::nullopt;
    const int deg = std::stoi(name.substr(i, j - i));
    if (deg % 90 != 0 || deg <= 0 || deg >= 360) return std::nullopt;
    const double a = deg2rad(double(deg));
    Mat3 turn = axis == 'x' ? Rx(a) : axis == 'y' ? Ry(a) : Rz(a);
    // Multiples of 90 deg: round to the exact integer matrix.
    turn = turn.array().round().matrix();
    R = R * turn;
    i = j;
  }
  return R;
}

Eigen::MatrixX3d field_on_sensor_axes(const Mat3& axes, const Vec3& H_l, const std::vector<Mat3>& R_l_b) {
  Eigen::MatrixX3d H(Eigen::Index(R_l_b.size()), 3);
  for (std::size_t p = 0; p < R_l_b.size(); ++p)
    H.row(Eigen::Index(p)) = (axes * (R_l_b[p].transpose() * H_l)).transpose();
  return H;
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

namespace {

Compass high_dip_compass() {
  Compass c = paper_compass();
  c.name = "high-dip";
  Mat3 angles;
  angles << 0.9, 89.2, 90.6,  //
      90.4, 1.1, 89.5,        //
      89.3, 90.8, 0.7;
  c.mag.axes = axes_from_angles_deg(angles);
  c.mag.sensitivity_lsb_per_unit = Vec3(2950.0, 3080.0, 3010.0);
  c.mag.bias_lsb = Vec3(-250.0, 610.0, -140.0);
  c.mag.noise_lsb = 1.5;
  c.field.declination_deg = -12.5;
  c.field.inclination_deg = 65.0;
  Mat3 A;
  A << 1.0021, 0.0102, -0.0071,  //
      -0.0055, 0.9874, 0.0043,   //
      0.0089, -0.0031, 1.0118;
  c.acc.matrix = A / 1024.0;
  c.acc.offset_g = Vec3(0.021, -0.013, 0.034);
  c.platform.nonperp_yz_deg = -0.04;
  c.platform.nonperp_xz_deg = 0.03;
  c.platform.nonperp_xy_deg = -0.02;
  c.platform.base_tilt_x_deg = -0.006;
  c.platform.base_tilt_y_deg = 0.004;
  c.platform.mount_deg = Vec3(-0.012, 0.01, -0.015);
  return c;
}

Compass rough_compass() {
  Compass c = paper_compass();
  c.name = "rough";
  Mat3 angles;
  angles << 2.5, 87.6, 91.2,  //
      93.0, 3.1, 88.7,        //
      91.8, 88.9, 2.2;
  c.mag.axes = axes_from_angles_deg(angles);
  c.mag.sensitivity_lsb_per_unit = Vec3(1450.0, 1580.0, 1500.0);
  c.mag.bias_lsb = Vec3(1210.0, -860.0, 430.0);
  c.mag.noise_lsb = 1.0;
  c.field.declination_deg = 35.0;
  c.field.inclination_deg = 20.0;
  Mat3 A;
  A << 0.981, 0.021, -0.013,  //
      -0.017, 1.024, 0.009,   //
      0.012, -0.008, 0.993;
  c.acc.matrix = A / 512.0;
  c.acc.offset_g = Vec3(-0.045, 0.062, 0.028);
  c.acc.noise_lsb = 0.5;
  return c;
}

Compass soft_iron_compass() {
  Compass c = paper_compass();
  c.name = "soft-iron";
  // Soft iron fixed to the body: a symmetric matrix with 1-2 % off the diagonal (a steel part near the
  // sensor).
  c.mag.soft_iron << 1.000, 0.015, -0.012,  //
      0.015, 0.990, 0.018,                  //
      -0.012, 0.018, 1.008;
  return c;
}

}  // namespace

std::optional<Compass> builtin_compass(const std::string& name) {
  if (name == "paper") return paper_compass();
  if (name == "high-dip") return high_dip_compass();
  if (name == "rough") return rough_compass();
  if (name == "soft-iron") return soft_iron_compass();
  return std::nullopt;
}

std::vector<std::string> builtin_compass_names() {
  return {"paper", "high-dip", "rough", "soft-iron"};
}

}  // namespace compasscal
