#include "compasscal/sim/plan.hpp"

#include "compasscal/core/model.hpp"

#include <fmt/format.h>

#include <cmath>
#include <iterator>
#include <utility>

namespace compasscal {

namespace {
constexpr double kMaxEvalHeadings = 360.0;

int steps_of(double step_deg) {
  return int(std::lround(360.0 / step_deg));
}

/// One row of the designed table: the mounting and the encoders (x, y, z), deg.
struct DesignedRow {
  const char* mounting;
  double x, y, z;
};

// designed_mounting_positions(): printed by augment_design (see plan.hpp), sorted. Do not edit by hand:
// DesignedMountingPositions.AreTheDOptimalAugmentation recomputes it.
constexpr DesignedRow kDesigned[] = {
    {"z180", 90, 0, 45},    {"z180", -135, -90, 90}, {"z180", -90, -90, 90},  {"z180", 135, -90, 90},
    {"z180", -90, 0, 90},   {"z180", 45, 0, 90},     {"z180", 90, 0, 90},     {"z180", 135, 0, 90},
    {"z180", 180, 0, 90},   {"z180", -135, 90, 90},  {"z180", 90, 90, 90},    {"z180", -135, 0, 135},
    {"z180", 135, 0, 135},  {"z180", -135, 0, 225},  {"z180", 135, 0, 225},   {"z180", -135, -90, 270},
    {"z180", 90, -90, 270}, {"z180", 135, -90, 270}, {"z180", -135, 0, 270},  {"z180", -90, 0, 270},
    {"z180", 90, 0, 270},   {"z180", -90, 90, 270},  {"z180", 90, 90, 270},   {"z180", -90, 30, 315},
    {"z180", 180, 30, 315}, {"x180", 90, 0, 0},      {"x180", -45, -90, 90},  {"x180", 0, -90, 90},
    {"x180", 180, -90, 90}, {"x180", 0, 90, 90},     {"x180", 180, 90, 90},   {"x180", 45, 90, 135},
    {"x180", 90, 0, 180},   {"x180", -45, 30, 180},  {"x180", 90, 30, 180},   {"x180", -90, 0, 225},
    {"x180", 45, 0, 225},   {"x180", -90, 30, 225},  {"x180", -45, 90, 225},  {"x180", -45, -90, 270},
    {"x180", 0, -90, 270},  {"x180", 45, -90, 270},  {"x180", 135, -90, 270}, {"x180", 180, -90, 270},
    {"x180", -90, 0, 270},  {"x180", 0, 90, 270},    {"x180", 180, 90, 270},  {"x180", -90, 0, 315},
};

int designed_count(const PlanOptions& o) {
  return o.mounting_sweeps || !has_designed_mountings(o.mountings) ? 0 : int(std::size(kDesigned));
}

}  // namespace

PlanOptions one_mounting_protocol() {
  PlanOptions o;
  o.mountings = {"0"};
  o.repeats = 5;
  return o;
}

std::vector<PlanPosition> designed_mounting_positions() {
  std::vector<PlanPosition> v;
  for (const DesignedRow& r : kDesigned) v.push_back({0, kPhaseDesign, Vec3(r.x, r.y, r.z), r.mounting});
  return v;
}

bool has_designed_mountings(const std::vector<std::string>& mountings) {
  return mountings == std::vector<std::string>{"0", "z180", "x180"};
}

bool PlanOptions::validate(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  auto divides_360 = [](double step) {
    if (!(step > 0.0) || step > 120.0) return false;
    const double n = 360.0 / step;
    return std::abs(n - std::round(n)) < 1e-9;
  };
  // The position counts are compared as doubles before any is rounded to an integer: a step of 1e-17 deg
  // would overflow one (and 1e-16 ask for 3.6e18 positions).
  if (std::isfinite(sweep_step_deg) && sweep_step_deg > 0.0 &&
      3.0 * (360.0 / sweep_step_deg) + 6.0 > 60.0 + 1e-9)
    return fail("sweep step too small: the calibration would need more than 60 positions");
  if (!divides_360(sweep_step_deg) || 360.0 / sweep_step_deg < 6.0 - 1e-9)
    return fail(
        "sweep step must divide 360 deg into at least 6 positions (a sweep needs 6 for its harmonic fit)");
  if (std::isfinite(eval_step_deg) && eval_step_deg > 0.0 && 360.0 / eval_step_deg > kMaxEvalHeadings + 1e-9)
    return fail("evaluation step too small: at most 360 headings per attitude (a step of 1 deg)");
  if (!divides_360(eval_step_deg))
    return fail("evaluation step must divide 360 deg into at least 3 positions");
  const int first = 3 * steps_of(sweep_step_deg) + 6;
  if (first > kMaxFirstMountingPositions)
    return fail(fmt::format("sweep step too small: the calibration would need more than {} positions",
                            kMaxFirstMountingPositions));
  if (repeats < 1 || repeats > kMaxRepeats)
    return fail(fmt::format("repeats must be 1 to {} readings per position", kMaxRepeats));
  if (mountings.empty() || mountings.front() != "0")
    return fail("the mountings must start with 0 (the case as first fixed: the sweeps, accel and eval)");
  std::vector<Mat3> turns;
  for (const std::string& m : mountings) {
    const auto turn = mounting_turn(m);
    if (!turn)
      return fail(
          fmt::format("'{}' is not a mounting (turns of the case in its fixture in multiples of 90 deg "
                      "about its axes, e.g. z180, x180)",
                      m));
    for (std::size_t k = 0; k < turns.size(); ++k)
      if ((turns[k] - *turn).cwiseAbs().maxCoeff() < 1e-12)
        return fail(fmt::format("mounting '{}' is the same turn as '{}'", m, mountings[k]));
    turns.push_back(*turn);
  }
  if (mountings.size() > 1) {
    const bool sweeps = designed_count(*this) == 0;
    if (sweeps && (!divides_360(mounting_sweep_step_deg) || steps_of(mounting_sweep_step_deg) < 4))
      return fail("mounting sweep step must divide 360 deg into at least 4 positions");
    const int total = first + (sweeps ? int(mountings.size() - 1) * 2 * steps_of(mounting_sweep_step_deg)
                                      : designed_count(*this));
    if (total > kMaxCalibrationPositions)
      return fail(
          fmt::format("{} mountings would need {} calibration positions (at most {}): fewer "
                      "mountings or a larger mounting sweep step",
                      mountings.size(), total, kMaxCalibrationPositions));
  }
  return true;
}

Plan default_plan(const PlanOptions& o) {
  Plan plan;
  int pos = 0;
  auto add = [&](const char* phase, double x, double y, double z, const std::string& mounting = "0") {
    plan.positions.push_back({++pos, phase, Vec3(x, y, z), mounting});
  };
  const int n = steps_of(o.sweep_step_deg);
  for (int k = 0; k < n; ++k) add(kPhaseSweepZ, 0.0, 0.0, k * o.sweep_step_deg);
  // Angles beyond 180 deg are written as negative encoder readings: the platform turns through +-180 deg.
  auto signed_angle = [](double a) { return a > 180.0 ? a - 360.0 : a; };
  for (int k = 0; k < n; ++k)
    add(kPhaseSweepY, 0.0, signed_angle(k * o.sweep_step_deg), o.sweep_y_azimuth_deg);
  for (int k = 0; k < n; ++k)
    add(kPhaseSweepX, signed_angle(k * o.sweep_step_deg), 0.0, o.sweep_x_azimuth_deg);
  const std::pair<double, double> six[] = {{0, 0}, {180, 0}, {0, 90}, {0, -90}, {90, 0}, {-90, 0}};
  for (auto [x, y] : six) add(kPhaseAccel, x, y, 0.0);
  // The case turned in its fixture: the designed positions (z180, then x180), or a pitch and a roll sweep
  // each; they tie the turned case's attitude to mounting 0's and so the fixture's mount to the sensors'
  // axes.
  if (designed_count(o) > 0)
    for (const DesignedRow& r : kDesigned) add(kPhaseDesign, r.x, r.y, r.z, r.mounting);
  for (std::size_t m = 1; m < o.mountings.size() && designed_count(o) == 0; ++m) {
    const int k_max = steps_of(o.mounting_sweep_step_deg);
    for (int k = 0; k < k_max; ++k)
      add(kPhaseMountingSweepY, 0.0, signed_angle(k * o.mounting_sweep_step_deg), o.sweep_y_azimuth_deg,
          o.mountings[m]);
    for (int k = 0; k < k_max; ++k)
      add(kPhaseMountingSweepX, signed_angle(k * o.mounting_sweep_step_deg), 0.0, o.sweep_x_azimuth_deg,
          o.mountings[m]);
  }
  if (o.evaluation) {
    std::vector<std::pair<double, double>> attitudes;  // (pitch, roll)
    if (o.eval_full_grid) {
      for (double p : {0.0, 30.0, -30.0, 60.0, -60.0})
        for (double r : {0.0, 30.0, -30.0, 60.0, -60.0}) attitudes.emplace_back(p, r);
    } else {
      attitudes = {{0, 0},   {30, 30},  {30, -30}, {-30, 30}, {-30, -30},
                   {60, 60}, {60, -60}, {-60, 60}, {-60, -60}};
    }
    const int m = int(std::lround(360.0 / o.eval_step_deg));
    for (auto [p, r] : attitudes)
      for (int k = 0; k < m; ++k) add(kPhaseEval, r, p, k * o.eval_step_deg);
  }
  plan.metadata["format"] = "compasscal-plan/1";
  plan.metadata["protocol"] = o.mountings.size() > 1 ? "mountings" : "error-separation";
  plan.metadata["repeats"] = std::to_string(o.repeats);
  return plan;
}

int calibration_position_count(const Plan& plan) {
  int n = 0;
  for (const auto& p : plan.positions) n += p.phase != kPhaseEval;
  return n;
}

}  // namespace compasscal
