#pragma once
// Multi-position accelerometer calibration (paper section 4, eq. 12-13): the twelve parameters of
// f_b = A * raw + A0 (docs/model.md, M4; A in g per LSB, A0 in g) by linear least squares against the
// specific force the platform's attitude implies at each static position.
//
// Reference (the accelerometer measures specific force): at rest f_b = R_l_b^T * (0, 0, -1) g, i.e. -1 g on
// z_b when the case is level (z down). For each body axis j the row [A_j, A0_j] solves, over all positions,
//   [raw^T 1] * [A_j^T; A0_j] = f_ref_j          (one linear least-squares problem per axis, same design).
// The paper uses six positions (each body axis up and down); any static positions whose reference specific
// forces span all three body directions determine the twelve parameters, and more positions only help.
//
// Assumptions:
//  - every position is static: the only specific force is gravity's reaction (no acceleration, no vibration);
//  - the attitude R_l_b of each position is known from the platform (its encoders and kinematic model) and is
//    taken as exact: errors are in the raw outputs only (ordinary, not total, least squares);
//  - |f| = 1 g at every position (eq. 13): the result is in units of the local gravity;
//  - the model is linear (no clipping, no temperature or cross-axis nonlinearity) and its noise is white with
//    one standard deviation per body axis; positions are weighted equally whatever their number of readings.

#include "compasscal/core/model.hpp"

#include <string>
#include <vector>

namespace compasscal {

/// One static platform position: the mean raw accelerometer output and the attitude the platform reports.
struct StaticPosition {
  Vec3 acc_raw_mean = Vec3::Zero();  ///< LSB, mean of `readings` readings
  Mat3 R_l_b = Mat3::Identity();     ///< attitude of the case (v_l = R_l_b * v_b), from the platform
  std::string phase;                 ///< plan phase, e.g. "accel" (kPhaseAccel)
  int readings = 1;                  ///< readings averaged into acc_raw_mean
  int position = 0;                  ///< position number, for messages
};

struct AccelCalibrationResult {
  bool ok = false;
  std::string message;             ///< why the calibration was refused; empty when ok
  AccelerometerModel model;        ///< matrix and offset_g filled; noise/resolution/saturation left 0
  int positions_used = 0;          ///< all static positions used
  int accel_phase_positions = 0;   ///< of which in the phase "accel"
  double residual_rms_g = 0;       ///< RMS over all positions and axes of the components of f_fit - f_ref, g
  Mat3 matrix_std = Mat3::Zero();  ///< standard errors of A (OLS covariance s_j^2 (D^T D)^-1 per body axis j)
  Vec3 offset_std_g = Vec3::Zero();  ///< standard errors of A0, g
};

/// Fits A and A0 of paper eq. 12 to the static positions (see the file comment for the model and
/// assumptions). Refuses (ok = false) when there are fewer than 6 positions, an input is not finite or a
/// position has no readings, or the design [raw 1] has rank < 4: the reference specific forces (or the raw
/// outputs) do not vary along some body direction, e.g. all positions level or a body axis never turned up
/// and down. The refusal message then names the phase that supplies the missing information (the "accel"
/// phase).
AccelCalibrationResult calibrate_accelerometer(const std::vector<StaticPosition>& positions);

}  // namespace compasscal
