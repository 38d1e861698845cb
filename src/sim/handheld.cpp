#include "compasscal/sim/handheld.hpp"

#include "sensor_noise.hpp"

#include <fmt/format.h>

#include <cmath>
#include <stdexcept>

namespace compasscal {

using sim_detail::read_sensor;
using sim_detail::StandardNormal;

bool HandheldOptions::validate(std::string* error) const {
  auto fail = [error](std::string m) {
    if (error) *error = std::move(m);
    return false;
  };
  if (samples < 0) return fail("samples must be 0 or more");
  if (pose_readings < 0) return fail("pose readings must be 0 or more");
  if (samples == 0 && pose_readings == 0) return fail("no readings: neither free samples nor poses");
  if (!(std::abs(surface_tilt_deg) <= 45.0)) return fail("the surface tilt must be within 45 deg of level");
  if (!(pose_placement_deg >= 0.0 && pose_placement_deg <= 10.0))
    return fail("the pose placement error must be between 0 and 10 deg");
  // Below 10 deg the rejection sampling of free orientations keeps fewer than 1 in 130 draws.
  if (!(coverage_deg >= 10.0 && coverage_deg <= 180.0))
    return fail("the coverage must be between 10 and 180 deg");
  if (!(disturbed_fraction >= 0.0 && disturbed_fraction <= 1.0))
    return fail("the disturbed fraction must be between 0 and 1");
  if (!(disturbance >= 0.0 && disturbance <= 10.0)) return fail("the disturbance must be between 0 and 10");
  if (!(motion_g >= 0.0 && motion_g <= 10.0)) return fail("the motion must be between 0 and 10 g");
  if (rest_readings < 1) return fail("the readings per free orientation must be 1 or more");
  if (turn_readings < 0) return fail("the readings per turn must be 0 or more");
  if (double(samples) * (double(rest_readings) + double(turn_readings)) > 1e8)
    return fail("more than 10^8 free readings (samples x (rest readings + turn readings))");
  if (!(rate_hz > 0.0 && std::isfinite(rate_hz))) return fail("the rate must be a positive number");
  return true;
}

namespace {

Vec3 unit_vector(StandardNormal& n) {
  Vec3 u;
  do {
    u = Vec3(n(), n(), n());
  } while (u.norm() < 1e-9);
  return u.normalized();
}

/// Uniform on SO(3): the rotation of a uniformly random unit quaternion (a normalised 4-D normal vector).
Mat3 random_rotation(StandardNormal& n) {
  Eigen::Vector4d q;
  do {
    q = Eigen::Vector4d(n(), n(), n(), n());
  } while (q.norm() < 1e-9);
  q.normalize();
  return Eigen::Quaterniond(q[0], q[1], q[2], q[3]).toRotationMatrix();
}

}  // namespace

HandheldSession simulate_handheld(const Compass& truth, const HandheldOptions& o) {
  std::string error;
  if (!o.validate(&error)) throw std::invalid_argument(error);
  StandardNormal n(o.seed);
  HandheldSession out;
  Session& s = out.session;
  s.has_platform = false;
  s.has_acc = true;
  s.has_time = true;
  s.has_pose = o.pose_readings > 0;
  sim_detail::add_session_metadata(s, truth, o.seed, "simulate --handheld");
  s.metadata["protocol"] = "handheld";

  const Vec3 H_l = truth.field.H_l();
  const Vec3 g_l(0.0, 0.0, -1.0);  // specific force at rest, in g
  // The surface, drawn first so that it does not depend on the number of free samples.
  const double surface_azimuth = 2.0 * kPi * n.uniform();
  const Mat3 R_surface = rotation_about(Vec3(std::cos(surface_azimuth), std::sin(surface_azimuth), 0.0),
                                        deg2rad(o.surface_tilt_deg));
  int position = 0;
  auto add = [&](const Mat3& R_l_b, const Vec3& h_l, const Vec3& f_l, const char* phase, const char* pose) {
    Reading r;
    r.position = position;
    r.phase = phase;
    r.pose = pose;
    r.t_s = double(s.readings.size()) / o.rate_hz;
    r.mag = read_sensor(truth.mag.distort(R_l_b.transpose() * h_l), truth.mag.noise_lsb,
                        truth.mag.resolution_lsb, truth.mag.saturation_lsb, n);
    r.acc = read_sensor(truth.acc.raw_from_specific_force(R_l_b.transpose() * f_l), truth.acc.noise_lsb,
                        truth.acc.resolution_lsb, truth.acc.saturation_lsb, n);
    s.readings.push_back(std::move(r));
    out.attitudes.push_back(R_l_b);
  };

  const double cos_coverage = std::cos(deg2rad(o.coverage_deg));
  auto moving = [&]() {
    Vec3 f_l = g_l;
    if (o.motion_g > 0.0) f_l += o.motion_g * Vec3(n(), n(), n());
    return f_l;
  };
  Mat3 R_previous = Mat3::Identity();
  for (int i = 0; i < o.samples; ++i) {
    Mat3 R;
    do {
      R = random_rotation(n);
    } while (o.coverage_deg < 180.0 && R(2, 2) < cos_coverage);  // (R e_z)_z = cos(angle of z_b from down)
    if (i > 0 && o.turn_readings > 0) {
      const Eigen::Quaterniond q0(R_previous), q1(R);
      for (int k = 1; k <= o.turn_readings; ++k) {
        const Mat3 Rt = q0.slerp(double(k) / (o.turn_readings + 1), q1).toRotationMatrix();
        ++position;
        add(Rt, H_l, moving(), kPhaseTurn, "");
      }
    }
    R_previous = R;
    Vec3 h_l = H_l;
    if (o.disturbed_fraction > 0.0 && n.uniform() < o.disturbed_fraction)
      h_l += o.disturbance * H_l.norm() * unit_vector(n);
    ++position;
    if (o.rest_readings == 1) {
      add(R, h_l, moving(), kPhaseHandheld, "");  // a snapshot in the hand
    } else {
      for (int j = 0; j < o.rest_readings; ++j) add(R, h_l, g_l, kPhaseHandheld, "");
    }
  }
  if (o.pose_readings > 0) {
    const int placements = o.pose_twice ? 2 : 1;
    std::vector<double> yaw(6);
    for (int k = 0; k < placements; ++k)
      for (int p = 0; p < 6; ++p) {
        if (k == 0) yaw[std::size_t(p)] = 2.0 * kPi * n.uniform();
        const double ex = deg2rad(o.pose_placement_deg) * n(), ey = deg2rad(o.pose_placement_deg) * n();
        const Mat3 R =
            R_surface * Rz(yaw[std::size_t(p)] + k * kPi) * Ry(ey) * Rx(ex) * pose_attitude(kPoseNames[p]);
        ++position;
        for (int j = 0; j < o.pose_readings; ++j) add(R, H_l, g_l, kPhasePose, kPoseNames[p]);
      }
  }
  return out;
}

}  // namespace compasscal
