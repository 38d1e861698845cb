#include "compasscal/sim/simulator.hpp"

#include "sensor_noise.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <optional>
#include <random>
#include <stdexcept>

namespace compasscal {

bool SimulationOptions::validate(std::string* error) const {
  if (repeats < 1) {
    if (error) *error = "repeats must be at least 1";
    return false;
  }
  return true;
}

using sim_detail::quantise;
using sim_detail::read_sensor;
using sim_detail::StandardNormal;

namespace {

/// R_reseat * turn for a mounting: the case's attitude in the fixture's frame.
Mat3 case_in_fixture(const Compass& truth, const std::string& mounting, std::uint64_t seed) {
  const std::optional<Mat3> turn = mounting_turn(mounting);
  if (!turn) throw std::invalid_argument(fmt::format("'{}' is not a mounting", mounting));
  if (is_first_mounting(mounting) || !(truth.platform.remount_std_deg > 0.0)) return *turn;
  const Vec3 e = remount_error_deg(truth, mounting, seed);
  return Mat3(Rz(deg2rad(e.z())) * Ry(deg2rad(e.y())) * Rx(deg2rad(e.x()))) * *turn;
}

}  // namespace

Vec3 remount_error_deg(const Compass& truth, const std::string& mounting, std::uint64_t seed) {
  if (is_first_mounting(mounting) || !(truth.platform.remount_std_deg > 0.0)) return Vec3::Zero();
  // FNV-1a of the name: a seed that does not depend on the standard library's std::hash.
  std::uint64_t h = 14695981039346656037ull;
  for (unsigned char c : mounting) h = (h ^ c) * 1099511628211ull;
  std::seed_seq seq{std::uint32_t(seed), std::uint32_t(seed >> 32), std::uint32_t(h), std::uint32_t(h >> 32)};
  std::mt19937_64 rng(seq);
  std::normal_distribution<double> n(0.0, 1.0);
  Vec3 e;
  for (int i = 0; i < 3; ++i) e[i] = truth.platform.remount_std_deg * n(rng);
  return e;
}

Mat3 true_R_l_b(const Compass& truth, const Vec3& enc_deg, const std::string& mounting, std::uint64_t seed) {
  return truth.platform.R_l_b(enc_deg, case_in_fixture(truth, mounting, seed));
}

Session simulate(const Compass& truth, const Plan& plan, const SimulationOptions& options) {
  StandardNormal n(options.seed);
  Session s;
  s.has_platform = true;
  s.has_acc = true;
  sim_detail::add_session_metadata(s, truth, options.seed, "simulate");
  s.metadata["repeats"] = std::to_string(options.repeats);
  const Vec3 H_l = truth.field.H_l();
  const Vec3 g_l(0.0, 0.0, -1.0);          // specific force at rest, in g
  std::map<std::string, Mat3> in_fixture;  // per mounting: R_reseat * turn
  for (const PlanPosition& p : plan.positions)
    if (!in_fixture.contains(p.mounting))
      in_fixture.emplace(p.mounting, case_in_fixture(truth, p.mounting, options.seed));
  for (const PlanPosition& p : plan.positions) {
    Vec3 enc_true = p.enc_deg;
    if (truth.platform.setting_error_deg > 0.0)
      for (int i = 0; i < 3; ++i) enc_true[i] += truth.platform.setting_error_deg * n();
    Vec3 enc_read;
    for (int i = 0; i < 3; ++i) enc_read[i] = quantise(enc_true[i], truth.platform.encoder_resolution_deg);
    const Mat3 R_l_b = truth.platform.R_l_b(enc_true, in_fixture.at(p.mounting));
    const Vec3 mag_ideal = truth.mag.distort(R_l_b.transpose() * H_l);
    const Vec3 acc_ideal = truth.acc.raw_from_specific_force(R_l_b.transpose() * g_l);
    for (int k = 0; k < options.repeats; ++k) {
      Reading r;
      r.position = p.position;
      r.phase = p.phase;
      r.mounting = is_first_mounting(p.mounting) ? "0" : p.mounting;
      r.enc_deg = enc_read;
      r.mag =
          read_sensor(mag_ideal, truth.mag.noise_lsb, truth.mag.resolution_lsb, truth.mag.saturation_lsb, n);
      r.acc =
          read_sensor(acc_ideal, truth.acc.noise_lsb, truth.acc.resolution_lsb, truth.acc.saturation_lsb, n);
      s.readings.push_back(std::move(r));
    }
  }
  return s;
}

}  // namespace compasscal
