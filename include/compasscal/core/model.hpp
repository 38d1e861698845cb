#pragma once
// The forward models of compasscal: the field, the magnetometer and accelerometer error models, the rotation
// platform's kinematic chain and the compass that groups them. Every equation is numbered in docs/model.md.

#include "compasscal/core/forward_model.hpp"
#include "compasscal/core/rotation.hpp"

#include <array>

#include <optional>
#include <string>
#include <vector>

namespace compasscal {

/// The magnetic field in the level frame l (docs/model.md, M1):
/// H_l = magnitude * (cos I cos D, cos I sin D, sin I), D clockwise from the platform's azimuth zero seen
/// from above, I positive downward.
struct Field {
  double declination_deg = 0.0;
  double inclination_deg = 0.0;
  double magnitude = 1.0;
  std::string unit = "He";

  Vec3 H_l() const;
};

/// The stages of magnetometer correction whose effect on heading is judged alone (paper section 3.3 (d)).
enum class MagStage {
  kRaw,        ///< no correction: raw output taken as the field in b
  kBias,       ///< raw - b
  kBiasScale,  ///< Mk^-1 (raw - b)
  kAll,        ///< S^-1 Mo^-1 Mk^-1 (raw - b), paper eq. 11 (S = I in the paper)
};
inline constexpr MagStage kAllMagStages[] = {MagStage::kRaw, MagStage::kBias, MagStage::kBiasScale,
                                             MagStage::kAll};
const char* to_string(MagStage stage);
std::optional<MagStage> mag_stage_from_string(const std::string& name);

/// Magnetometer error model (docs/model.md, M3; paper eq. 4 with an optional soft-iron matrix):
/// raw = Mk * Mo * S * h_b + b + noise, then quantised to `resolution_lsb` and clipped at +-saturation_lsb.
/// Mk = diag(sensitivity_lsb_per_unit); the rows of Mo (`axes`) are the unit vectors of the sensor axes in b.
struct MagnetometerModel {
  Vec3 bias_lsb = Vec3::Zero();
  Vec3 sensitivity_lsb_per_unit = Vec3::Ones();
  Mat3 axes = Mat3::Identity();
  Mat3 soft_iron = Mat3::Identity();
  double noise_lsb = 0.0;       ///< standard deviation of white noise per reading; 0 = none
  double resolution_lsb = 0.0;  ///< quantisation step; 0 = none
  double saturation_lsb = 0.0;  ///< |raw| at which the output clips; 0 = never

  /// T = Mk Mo S: the whole linear part of the model (M3), LSB per field unit.
  Mat3 matrix() const { return sensitivity_lsb_per_unit.asDiagonal() * axes * soft_iron; }
  /// Noise-free, unquantised output for the field h_b (in field units, in b).
  Vec3 distort(const Vec3& h_b) const;
  /// The field in b recovered from an output at one stage of correction (kAll inverts distort()).
  Vec3 correct(const Vec3& raw, MagStage stage = MagStage::kAll) const;
};

/// Accelerometer error model (docs/model.md, M4; paper eq. 12 in g): f_b = A * raw + A0, raw in LSB.
/// At rest f_b = R_l_b^T (0, 0, -1) g: the accelerometer measures specific force.
struct AccelerometerModel {
  Mat3 matrix = Mat3::Identity();  ///< A, g per LSB
  Vec3 offset_g = Vec3::Zero();    ///< A0, g
  double noise_lsb = 0.0;
  double resolution_lsb = 0.0;
  double saturation_lsb = 0.0;

  /// Noise-free, unquantised raw output for the specific force f_b (g).
  Vec3 raw_from_specific_force(const Vec3& f_b) const;
  /// Calibrated specific force (g) from a raw output.
  Vec3 correct(const Vec3& raw) const { return matrix * raw + offset_g; }
};

/// The three-axis rotation platform (docs/model.md, M2). Encoders (x, y, z) in degrees; for a perfect
/// platform R_l_b = Rz(enc_z) Ry(enc_y) Rx(enc_x). Imperfections are small angles in degrees:
/// R_l_b = R_base * Rot(enc_z, a_z) * Rot(enc_y, a_y) * Rot(enc_x, a_x) * R_mount with
///   R_base = Ry(tilt_y) Rx(tilt_x) (base out of level),
///   a_z = e_z, a_y = unit(0, 1, tan nonperp_yz), a_x = unit(1, tan nonperp_xy, tan nonperp_xz)
///     (each axis in its parent stage, all stages coinciding at zero encoders),
///   R_mount = Rz(mount_z) Ry(mount_y) Rx(mount_x) (case mounted off on the roll stage).
struct PlatformModel {
  double base_tilt_x_deg = 0.0;
  double base_tilt_y_deg = 0.0;
  double nonperp_yz_deg = 0.0;  ///< the pitch axis is off perpendicular to the azimuth axis by this
  double nonperp_xz_deg = 0.0;  ///< the roll axis is tilted toward the azimuth axis by this
  double nonperp_xy_deg = 0.0;  ///< the roll axis is off perpendicular to the pitch axis by this
  Vec3 mount_deg = Vec3::Zero();
  double encoder_resolution_deg = 0.0;  ///< encoder reading quantisation; 0 = exact
  double setting_error_deg = 0.0;       ///< std. dev. of the operator's setting error; 0 = none
  /// Simulation only: std. dev. (per angle) of the case's re-seating error when it is turned in its fixture
  /// to a mounting other than 0, drawn once per mounting (remount_error_deg() in sim/simulator.hpp); 0 =
  /// none.
  double remount_std_deg = 0.0;

  bool is_perfect() const;
  /// Attitude of the case for the encoder angles (x, y, z) in degrees, the case in mounting 0 or turned in
  /// the fixture by `turn` (mounting_turn()).
  Mat3 R_l_b(const Vec3& enc_deg, const Mat3& turn = Mat3::Identity()) const;
  /// The imperfections as the parameter block of forward_model.hpp (PlatformError order, radians), and back.
  std::array<double, kPlatformErrorCount> errors_rad() const;
  void set_errors_rad(const std::array<double, kPlatformErrorCount>& e);

  /// The chain split about one encoder (0: x, 1: y, 2: z): R_l_b(enc) = P * Rot(enc[axis], a) * Q, with P the
  /// stages outside that axis, a its unit direction in the stage that carries it, Q the stages inside it
  /// (M2).
  struct Split {
    Mat3 P = Mat3::Identity();
    Vec3 a = Vec3::UnitZ();
    Mat3 Q = Mat3::Identity();
  };
  Split split(int axis, const Vec3& enc_deg) const;
};

/// R_l_b of a perfect platform (C5): Rz(enc_z) Ry(enc_y) Rx(enc_x).
Mat3 nominal_R_l_b(const Vec3& enc_deg);

/// The mounting of a session row (docs/formats.md, `mounting` column): "0" (or empty) is the case as first
/// fixed; any other name is the case's turn in the fixture relative to mounting 0, as a sequence of turns
/// about the case's own axes in multiples of 90 deg, applied left to right: "z180", "x180", "z90x180".
/// Returns R_fixture_case (identity for "0"), or nullopt for a name of another form.
std::optional<Mat3> mounting_turn(const std::string& name);
/// True for the first mounting ("0" or empty).
inline bool is_first_mounting(const std::string& name) {
  return name.empty() || name == "0";
}

/// A compass (its two sensor triads) together with the field and platform it is used in. The same type holds
/// a simulated compass's truth and a calibration result.
struct Compass {
  std::string name;
  MagnetometerModel mag;
  AccelerometerModel acc;
  Field field;
  PlatformModel platform;
};

/// Unit-row matrix of sensor axes from the Table 1 form: angles (deg) between each sensor axis (row) and the
/// body axes x_b, y_b, z_b (column). Each row of cosines is normalised (paper-notes: Table 1's rows are not
/// unit vectors).
Mat3 axes_from_angles_deg(const Mat3& angles_deg);
/// Table 1 form of a unit-row axis matrix: acos of each element, in degrees.
Mat3 angles_deg_from_axes(const Mat3& axes);

/// The true field component on each sensor axis (columns) at each attitude (rows), H_i = u_i^T R_l_b^T H_l
/// (docs/model.md M3, the axes u_i the rows of `axes`): error separation's step (c)
/// (docs/method-error-separation.md E5) and the report's response figure.
Eigen::MatrixX3d field_on_sensor_axes(const Mat3& axes, const Vec3& H_l, const std::vector<Mat3>& R_l_b);

/// The built-in compass of the paper: Tables 1, 3 and 4, D = 2.7 deg, I = 44.1 deg, the paper's noise and a
/// platform like the paper's (axes perpendicular to better than 0.05 deg, encoders of 0.0001 deg).
Compass paper_compass();

/// Built-in compasses by name: "paper" (above); "high-dip": other errors in a field of D = -12.5 deg,
/// I = 65 deg; "rough": a poorly made triad (axes off by up to 3 deg, 9 % sensitivity spread, large hard
/// iron) in a field of D = 35 deg, I = 20 deg; "soft-iron": the paper's compass with soft iron fixed to the
/// body, 1-2 % off the diagonal. nullopt for an unknown name.
std::optional<Compass> builtin_compass(const std::string& name);
std::vector<std::string> builtin_compass_names();

}  // namespace compasscal
