#include "checks.hpp"

#include "handheld_checks.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <set>
#include <vector>

namespace compasscal {

SaturationLevels saturation_levels(const Session& session, double mag_given, double acc_given) {
  auto level = [&](double given, const char* key) {
    if (given > 0) return given;
    const auto it = session.metadata.find(key);
    if (it == session.metadata.end()) return 0.0;
    char* end = nullptr;
    const double v = std::strtod(it->second.c_str(), &end);
    return end && *end == '\0' && std::isfinite(v) && v > 0 ? v : 0.0;
  };
  return {level(mag_given, "mag_saturation_lsb"), level(acc_given, "acc_saturation_lsb")};
}

namespace {

/// The clipped end of one column, if any: the value at the end and the readings and positions there.
std::optional<std::string> clipped_column(const Session& s, const char* column, bool acc,
                                          const DataCheckLimits& limits) {
  const std::size_t n = s.readings.size();
  const std::size_t min_count =
      std::max<std::size_t>(5, std::size_t(std::ceil(limits.clipped_min_fraction * double(n))));
  const int axis = column[4] - 'x';
  auto value = [&](const Reading& r) { return acc ? r.acc[axis] : r.mag[axis]; };
  double lo = INFINITY, hi = -INFINITY;
  for (const Reading& r : s.readings) lo = std::min(lo, value(r)), hi = std::max(hi, value(r));
  if (!(hi > lo)) return std::nullopt;  // a constant axis: another check's business
  // Two readings are of one attitude where the other axes agree within 8 sigma of the noise (the noise from
  // successive differences, as for static segments), or to a millionth of the range for noise-free readings.
  // The noise estimate is of readings of one attitude in a row; where every reading is another attitude it is
  // the motion's, so the tolerance is at most 2 % of the column's range.
  const double tolerance = std::clamp(8.0 * estimate_noise(s, acc), 1e-6 * (hi - lo), 0.02 * (hi - lo));
  for (const double end : {hi, lo}) {
    std::size_t count = 0;
    // A clipped axis is pinned while the case takes different attitudes: the readings at the end fall in
    // several attitudes, told apart by the sensor's other two axes differing by more than its noise allows
    // (a pose held still repeats the end with only noise on the others: one attitude, not a ceiling).
    std::vector<std::array<double, 2>> attitudes;
    std::size_t first_line = 0;
    for (const Reading& r : s.readings)
      if (value(r) == end) {
        ++count;
        if (first_line == 0) first_line = r.line;
        if (int(attitudes.size()) >= limits.clipped_min_positions) continue;  // enough to tell
        const Vec3& v = acc ? r.acc : r.mag;
        const std::array<double, 2> o = {v[(axis + 1) % 3], v[(axis + 2) % 3]};
        const bool known =
            std::any_of(attitudes.begin(), attitudes.end(), [&](const std::array<double, 2>& a) {
              return std::abs(a[0] - o[0]) <= tolerance && std::abs(a[1] - o[1]) <= tolerance;
            });
        if (!known) attitudes.push_back(o);
      }
    const std::vector<std::array<double, 2>>& positions = attitudes;
    if (count >= min_count && int(positions.size()) >= limits.clipped_min_positions)
      return fmt::format(
          "{} readings (in {}{} different attitudes) sit exactly at {} = {:g} LSB, the {} value of that "
          "column (first on "
          "line {}): the sensor clipped them (saturated), and a clipped reading says nothing of the field; "
          "give the level with the session's '# {}_saturation_lsb:' line or --{}-saturation so that the "
          "readings are checked against it, or record the session with a range that does not clip",
          count, int(positions.size()) >= limits.clipped_min_positions ? "at least " : "", positions.size(),
          column, end, end == hi ? "largest" : "smallest", first_line, acc ? "acc" : "mag",
          acc ? "acc" : "mag");
  }
  return std::nullopt;
}

}  // namespace

std::optional<std::string> find_clipped_readings(const Session& session, double mag_saturation_lsb,
                                                 double acc_saturation_lsb, const DataCheckLimits& limits) {
  if (!(mag_saturation_lsb > 0))
    for (const char* c : {"mag_x", "mag_y", "mag_z"})
      if (auto m = clipped_column(session, c, false, limits)) return m;
  if (session.has_acc && !(acc_saturation_lsb > 0))
    for (const char* c : {"acc_x", "acc_y", "acc_z"})
      if (auto m = clipped_column(session, c, true, limits)) return m;
  return std::nullopt;
}

std::optional<std::string> undetermined_declination(double declination_deg, double declination_std_deg,
                                                    double inclination_deg, const DataCheckLimits& limits) {
  if (90.0 - std::abs(inclination_deg) < limits.min_inclination_margin_deg ||
      !(declination_std_deg <= limits.max_declination_std_deg))
    return fmt::format(
        "the declination is undetermined: the field's inclination is {:.2f} deg, so its horizontal part is "
        "{:.3g} of its magnitude, and D = {:.1f} deg comes out with a 1-sigma uncertainty of {:.1f} deg "
        "(at most {:g} deg accepted); a compass cannot find north in a field this close to vertical",
        inclination_deg, std::cos(inclination_deg * M_PI / 180.0), declination_deg, declination_std_deg,
        limits.max_declination_std_deg);
  return std::nullopt;
}

std::optional<std::string> few_repeats_note(double dof) {
  if (dof > 0.0 && dof < 3.0)
    return fmt::format(
        "the noise is estimated from {:g} degree{} of freedom ({}): it may be off by a factor of 2 or more, "
        "and so are the uncertainties built on it; read each position 3-5 times",
        dof, dof == 1.0 ? "" : "s", dof == 1.0 ? "a single pair of repeats" : "very few repeats");
  return std::nullopt;
}

}  // namespace compasscal
