#include "handheld_checks.hpp"

#include "checks.hpp"
#include "compasscal/core/ensure.hpp"
#include "compasscal/core/rotation.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <limits>
#include <numeric>

namespace compasscal {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// ---- the geodesic partition -------------------------------------------------------------------------------

/// The 80 cell centres (unit vectors) and, for each, its neighbours (cells sharing an edge or a corner's
/// close surroundings: centres closer than 1.5 x the smallest centre spacing).
struct Geodesic {
  std::vector<Vec3> centres;
  std::vector<std::vector<int>> neighbours;
};

const Geodesic& geodesic() {
  static const Geodesic g = [] {
    const double p = (1.0 + std::sqrt(5.0)) / 2.0;
    std::vector<Vec3> v;
    for (const double a : {-1.0, 1.0})
      for (const double b : {-p, p}) {
        v.emplace_back(0.0, a, b);
        v.emplace_back(a, b, 0.0);
        v.emplace_back(b, 0.0, a);
      }
    // Faces: triples of vertices at the edge length (2) from each other.
    Geodesic out;
    auto edge = [&](int i, int j) { return std::abs((v[i] - v[j]).norm() - 2.0) < 1e-9; };
    for (int i = 0; i < 12; ++i)
      for (int j = i + 1; j < 12; ++j)
        for (int k = j + 1; k < 12; ++k) {
          if (!edge(i, j) || !edge(j, k) || !edge(i, k)) continue;
          const Vec3 a = v[i].normalized(), b = v[j].normalized(), c = v[k].normalized();
          const Vec3 ab = (a + b).normalized(), bc = (b + c).normalized(), ca = (c + a).normalized();
          for (const std::array<Vec3, 3>& t :
               {std::array<Vec3, 3>{a, ab, ca}, std::array<Vec3, 3>{ab, b, bc},
                std::array<Vec3, 3>{ca, bc, c}, std::array<Vec3, 3>{ab, bc, ca}})
            out.centres.push_back((t[0] + t[1] + t[2]).normalized());
        }
    double min_angle = M_PI;
    for (std::size_t i = 0; i < out.centres.size(); ++i)
      for (std::size_t j = i + 1; j < out.centres.size(); ++j)
        min_angle = std::min(min_angle, std::acos(std::clamp(out.centres[i].dot(out.centres[j]), -1.0, 1.0)));
    out.neighbours.resize(out.centres.size());
    for (std::size_t i = 0; i < out.centres.size(); ++i)
      for (std::size_t j = 0; j < out.centres.size(); ++j)
        if (i != j && std::acos(std::clamp(out.centres[i].dot(out.centres[j]), -1.0, 1.0)) < 1.5 * min_angle)
          out.neighbours[i].push_back(int(j));
    return out;
  }();
  return g;
}

/// The cube map of the unit sphere, kCubeBins x kCubeBins bins on each face (the largest |component| names
/// the face, the other two over it the bin), and for each bin the cells that can be the nearest to a
/// direction in it: c with angle(c, c0) <= min over c' of angle(c', c0) + 2 rho (c0 the bin's centre
/// direction, rho its angular radius, the largest angle to a corner), so that no other cell can be (triangle
/// inequality).
constexpr int kCubeBins = 16;

int cube_bin(const Vec3& u) {
  int k = 0;
  u.cwiseAbs().maxCoeff(&k);
  const double z = std::abs(u[k]);
  const auto cell = [z](double x) {
    return std::clamp(int((x / z + 1.0) * 0.5 * kCubeBins), 0, kCubeBins - 1);
  };
  const int face = 2 * k + (u[k] < 0 ? 1 : 0);
  return (face * kCubeBins + cell(u[(k + 1) % 3])) * kCubeBins + cell(u[(k + 2) % 3]);
}

/// The candidates of every bin, `width` per bin (a bin with fewer repeats its first), contiguous: those of
/// bin i are cells[i * width] .. cells[i * width + width - 1]. A fixed count makes the search of a bin free
/// of data-dependent branches (a log's directions are in no order a branch predictor could learn).
struct CubeCandidates {
  std::size_t width = 0;
  std::vector<std::uint8_t> cells;
};

const CubeCandidates& cube_candidates() {
  static const CubeCandidates flat = [] {
    const auto& c = geodesic().centres;
    std::vector<std::vector<int>> out(std::size_t(6 * kCubeBins * kCubeBins));
    for (int face = 0; face < 6; ++face)
      for (int i = 0; i < kCubeBins; ++i)
        for (int j = 0; j < kCubeBins; ++j) {
          const int k = face / 2;
          const double sign = face % 2 ? -1.0 : 1.0;
          auto point = [&](double a, double b) {
            Vec3 v = Vec3::Zero();
            v[k] = sign;
            v[(k + 1) % 3] = 2.0 * a / kCubeBins - 1.0;
            v[(k + 2) % 3] = 2.0 * b / kCubeBins - 1.0;
            return Vec3(v.normalized());
          };
          const Vec3 c0 = point(i + 0.5, j + 0.5);
          double rho = 0.0;
          for (const double a : {0.0, 1.0})
            for (const double b : {0.0, 1.0})
              rho = std::max(rho, std::acos(std::clamp(c0.dot(point(i + a, j + b)), -1.0, 1.0)));
          std::vector<double> angle(c.size());
          for (std::size_t m = 0; m < c.size(); ++m)
            angle[m] = std::acos(std::clamp(c[m].dot(c0), -1.0, 1.0));
          const double nearest = *std::min_element(angle.begin(), angle.end());
          std::vector<int>& bin = out[std::size_t((face * kCubeBins + i) * kCubeBins + j)];
          for (std::size_t m = 0; m < c.size(); ++m)
            if (angle[m] <= nearest + 2.0 * rho * 1.01 + 1e-9) bin.push_back(int(m));
        }
    COMPASSCAL_ENSURE(c.size() <= std::size_t(std::numeric_limits<std::uint8_t>::max()) + 1,
                      "coverage: %zu cells, more than a byte can index", c.size());
    CubeCandidates f;
    for (const std::vector<int>& bin : out) f.width = std::max(f.width, bin.size());
    for (const std::vector<int>& bin : out)
      for (std::size_t k = 0; k < f.width; ++k) f.cells.push_back(std::uint8_t(bin[k < bin.size() ? k : 0]));
    return f;
  }();
  return flat;
}

/// The cell whose centre is nearest to the unit vector u (the first of equals): the largest dot product over
/// the candidates of u's cube-map bin, which is that over all 80 cells.
int nearest_cell(const Vec3& u) {
  const auto& c = geodesic().centres;
  int best = 0;
  double best_dot = -2.0;
  const CubeCandidates& cc = cube_candidates();
  const std::uint8_t* cell = cc.cells.data() + std::size_t(cube_bin(u)) * cc.width;
  for (std::size_t k = 0; k < cc.width; ++k) {
    const double d = c[cell[k]].dot(u);
    const bool better = d > best_dot;
    best_dot = better ? d : best_dot;
    best = better ? cell[k] : best;
  }
  return best;
}

// ---- robust statistics ------------------------------------------------------------------------------------

double median_of(std::vector<double> x) {
  if (x.empty()) return kNaN;
  const std::size_t m = x.size() / 2;
  std::nth_element(x.begin(), x.begin() + std::ptrdiff_t(m), x.end());
  const double hi = x[m];
  if (x.size() % 2) return hi;
  return 0.5 * (hi + *std::max_element(x.begin(), x.begin() + std::ptrdiff_t(m)));
}

double quantile_of(std::vector<double> x, double q) {
  if (x.empty()) return kNaN;
  const auto k = std::size_t(q * double(x.size() - 1));
  std::nth_element(x.begin(), x.begin() + std::ptrdiff_t(k), x.end());
  return x[k];
}

ReadingSegment segment_of(const Session& s, std::size_t first, std::size_t last) {
  ReadingSegment g;
  g.first = first;
  g.last = last;
  g.line_first = s.readings[first].line;
  g.line_last = s.readings[last].line;
  g.t_first_s = s.has_time ? s.readings[first].t_s : kNaN;
  g.t_last_s = s.has_time ? s.readings[last].t_s : kNaN;
  return g;
}

/// The robust figures of `x` (NaN entries ignored) and its segments of outliers, worst first.
SpreadCheck spread_of(const Session& s, const std::vector<double>& x, const SpreadLimits& limits) {
  SpreadCheck c;
  std::vector<double> finite;
  for (const double v : x)
    if (std::isfinite(v)) finite.push_back(v);
  if (finite.size() < 2) return c;
  c.median = median_of(finite);
  std::vector<double> dev;
  for (const double v : finite) dev.push_back(std::abs(v - c.median));
  c.robust_std = 1.4826 * median_of(dev);
  const double mean = std::accumulate(finite.begin(), finite.end(), 0.0) / double(finite.size());
  double ss = 0.0;
  for (const double v : finite) ss += (v - mean) * (v - mean);
  c.std = std::sqrt(ss / double(finite.size() - 1));
  // A noise-free session has no spread at all: any departure is then an outlier.
  const double sigma = std::max(c.robust_std, 1e-12 * std::max(1.0, std::abs(c.median)));
  struct Run {
    std::size_t first, last;
    double excess;
  };
  std::vector<Run> runs;
  std::size_t last_out = 0;
  bool open = false;
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (!std::isfinite(x[i])) continue;
    const double z = std::abs(x[i] - c.median) / sigma;
    if (z <= limits.k_sigma) continue;
    ++c.outliers;
    if (open && i - last_out <= limits.max_gap + 1) {
      runs.back().last = i;
      runs.back().excess += z - limits.k_sigma;
    } else {
      runs.push_back({i, i, z - limits.k_sigma});
    }
    open = true;
    last_out = i;
  }
  std::stable_sort(runs.begin(), runs.end(), [](const Run& a, const Run& b) { return a.excess > b.excess; });
  for (const Run& r : runs)
    if (r.last - r.first + 1 >= limits.min_segment) c.segments.push_back(segment_of(s, r.first, r.last));
  return c;
}

/// The largest relative departure of |v_i| from `median` over a segment.
double relative_departure(const std::vector<Vec3>& v, const ReadingSegment& g, double median) {
  double worst = 0.0;
  for (std::size_t i = g.first; i <= g.last; ++i)
    worst = std::max(worst, std::abs(v[i].norm() / median - 1.0));
  return worst;
}

CheckFinding disturbed(const char* parameter, std::size_t line, std::string message) {
  CheckFinding f;
  f.status = CalibrationStatus::kDisturbed;
  f.hint.parameter = parameter;
  f.hint.line = line;
  f.message = std::move(message);
  return f;
}

std::vector<double> norms(const std::vector<Vec3>& v) {
  std::vector<double> n;
  n.reserve(v.size());
  for (const Vec3& x : v) n.push_back(x.norm());
  return n;
}

}  // namespace

// ---- coverage ---------------------------------------------------------------------------------------------

std::string direction_advice(const Vec3& direction_b, DirectionKind kind) {
  const Vec3 d = direction_b.normalized();
  int a = 0;
  d.cwiseAbs().maxCoeff(&a);
  const bool positive = d[a] > 0;
  if (kind == DirectionKind::kDown) {
    // The attitude with this down direction (C8 with f_b = -d): pitch = atan2(-d_x, |d_yz|), roll =
    // atan2(d_y, d_z).
    const double pitch = rad2deg(std::atan2(-d.x(), std::hypot(d.y(), d.z())));
    const double roll = rad2deg(std::atan2(d.y(), d.z()));
    static const char* words[3][2] = {{"turn it nose up", "turn it nose down"},
                                      {"roll it onto its left side", "roll it onto its right side"},
                                      {"turn it upside down (resting on its back)", "hold it level"}};
    auto whole = [](double x) { return std::abs(x) < 0.5 ? 0.0 : x; };  // no "-0"
    if (a == 2 && positive) {
      // Near level the words say the tilt too, so that they agree with the numbers: "hold it level" only
      // within 10 deg of level, else "hold it tilted nose down 19 deg" (pitch > 0 nose up, roll > 0 right
      // side down, C8).
      std::string tilt;
      if (std::abs(pitch) >= 10)
        tilt += fmt::format("nose {} {:.0f} deg", pitch > 0 ? "up" : "down", std::abs(pitch));
      if (std::abs(roll) >= 10)
        tilt += fmt::format("{}{} side down {:.0f} deg", tilt.empty() ? "" : " and ",
                            roll > 0 ? "right" : "left", std::abs(roll));
      return fmt::format("{} (pitch {:+.0f} deg, roll {:+.0f} deg)",
                         tilt.empty() ? std::string("hold it level") : "hold it tilted " + tilt, whole(pitch),
                         whole(roll));
    }
    return fmt::format("{} (pitch {:+.0f} deg, roll {:+.0f} deg)", words[a][positive ? 1 : 0], whole(pitch),
                       whole(roll));
  }
  static const char* parts[3][2] = {
      {"its tail", "its nose"}, {"its left side", "its right side"}, {"its top", "its bottom"}};
  // The second largest component, when it is a good part of the direction.
  int b = (a + 1) % 3, c = (a + 2) % 3;
  if (std::abs(d[c]) > std::abs(d[b])) std::swap(b, c);
  const std::string also =
      std::abs(d[b]) > 0.38 ? fmt::format(" (and partly {})", parts[b][d[b] > 0 ? 1 : 0]) : std::string();
  return fmt::format("point {}{} along the field (toward magnetic north, tilted down by the dip angle)",
                     parts[a][positive ? 1 : 0], also);
}

const std::vector<Vec3>& coverage_cell_centres() {
  return geodesic().centres;
}

int coverage_cell(const Vec3& u) {
  return nearest_cell(u);
}

DirectionCoverage direction_coverage(const std::vector<Vec3>& directions_b, DirectionKind kind,
                                     const CoverageOptions& options) {
  const Geodesic& g = geodesic();
  DirectionCoverage out;
  out.cells = int(g.centres.size());
  std::vector<int> count(g.centres.size(), 0);
  for (const Vec3& v : directions_b) {
    const double n = v.norm();
    if (!(n > 0) || !std::isfinite(n)) continue;
    ++count[std::size_t(nearest_cell(v / n))];
  }
  std::vector<bool> empty(count.size());
  for (std::size_t i = 0; i < count.size(); ++i) {
    empty[i] = count[i] < options.min_per_cell;
    out.cells_hit += !empty[i];
  }
  out.score = double(out.cells_hit) / double(out.cells);
  // Regions: connected components of the empty cells.
  std::vector<bool> seen(count.size(), false);
  for (std::size_t i = 0; i < count.size(); ++i) {
    if (!empty[i] || seen[i]) continue;
    MissingRegion r;
    Vec3 sum = Vec3::Zero();
    std::vector<std::size_t> stack{i};
    seen[i] = true;
    while (!stack.empty()) {
      const std::size_t k = stack.back();
      stack.pop_back();
      sum += g.centres[k];
      ++r.cells;
      for (const int n : g.neighbours[k])
        if (empty[std::size_t(n)] && !seen[std::size_t(n)])
          seen[std::size_t(n)] = true, stack.push_back(std::size_t(n));
    }
    // A region wrapping round the sphere (everything missing) has no mean direction: take its first cell.
    r.direction_b = sum.norm() > 1e-6 ? Vec3(sum.normalized()) : g.centres[i];
    r.advice = direction_advice(r.direction_b, kind);
    out.missing.push_back(std::move(r));
  }
  std::stable_sort(out.missing.begin(), out.missing.end(),
                   [](const MissingRegion& a, const MissingRegion& b) { return a.cells > b.cells; });
  return out;
}

std::optional<CheckFinding> coverage_finding(const DirectionCoverage& coverage, DirectionKind kind,
                                             const CoverageOptions& options) {
  if (coverage.score >= options.required_score) return std::nullopt;
  CheckFinding f;
  f.status = CalibrationStatus::kInsufficientData;
  f.hint.parameter = kind == DirectionKind::kDown ? "coverage_down" : "coverage_field";
  std::string advice;
  for (std::size_t i = 0; i < coverage.missing.size() && i < options.max_advice; ++i)
    advice += fmt::format("{}{} ({} of {} cells)", i ? "; " : "", coverage.missing[i].advice,
                          coverage.missing[i].cells, coverage.cells);
  f.message = fmt::format(
      "the {} covers {} of {} directions ({:.0f} %, at least {:.0f} % needed): {}",
      kind == DirectionKind::kDown ? "accelerometer's direction of gravity" : "field's direction in the case",
      coverage.cells_hit, coverage.cells, 100.0 * coverage.score, 100.0 * options.required_score,
      advice.empty() ? "turn it through more attitudes" : "to fill the gaps, " + advice);
  return f;
}

// ---- too few samples --------------------------------------------------------------------------------------

std::optional<CheckFinding> too_few_samples(std::size_t samples, int parameters, const std::string& model,
                                            const SampleCountLimits& limits) {
  const auto need =
      std::size_t(std::max(double(parameters + 1), std::ceil(limits.per_parameter * parameters)));
  if (samples >= need) return std::nullopt;
  CheckFinding f;
  f.status = CalibrationStatus::kInsufficientData;
  f.message = fmt::format(
      "{} readings for the {} model's {} parameters: at least {} are needed ({:g} per parameter), so that "
      "the "
      "residuals can measure the noise and the parameters' uncertainty",
      samples, model, parameters, need, limits.per_parameter);
  return f;
}

// ---- segments and spreads ---------------------------------------------------------------------------------

std::string ReadingSegment::where() const {
  std::string lines;
  if (line_first > 0) lines = fmt::format("lines {}-{}", line_first, line_last);
  if (std::isfinite(t_first_s))
    return fmt::format("between t = {:.1f} s and {:.1f} s{}", t_first_s, t_last_s,
                       lines.empty() ? "" : " (" + lines + ")");
  if (!lines.empty()) return "on " + lines;
  return fmt::format("at readings {}-{}", first + 1, last + 1);
}

SpreadCheck field_magnitude_check(const Session& session, const std::vector<Vec3>& h_b,
                                  const SpreadLimits& limits) {
  SpreadCheck c = spread_of(session, norms(h_b), limits);
  if (!(c.median > 0)) return c;
  const double rel = c.robust_std / c.median;
  if (rel > limits.max_relative_spread) {
    c.finding = disturbed("field_magnitude", 0,
                          fmt::format("the calibrated field magnitude varies by {:.1f} % (robust standard "
                                      "deviation; at most {:.1f} % fits "
                                      "a constant field): the model does not hold, or the field is disturbed "
                                      "throughout (iron nearby, a "
                                      "moving magnet); move away from iron and record again",
                                      100.0 * rel, 100.0 * limits.max_relative_spread));
  } else if (!c.segments.empty()) {
    const ReadingSegment& w = c.segments.front();
    c.finding = disturbed(
        "field_magnitude", w.line_first,
        fmt::format(
            "a moving disturbance {}: the field magnitude departs from its median by up to {:.1f} % over {} "
            "readings ({} readings in all beyond {:g} robust standard deviations, in {} segment{}); keep "
            "magnets "
            "and iron away while recording, or leave those readings out",
            w.where(), 100.0 * relative_departure(h_b, w, c.median), w.count(), c.outliers, limits.k_sigma,
            c.segments.size(), c.segments.size() == 1 ? "" : "s"));
  }
  return c;
}

std::vector<double> dip_angles_deg(const std::vector<Vec3>& h_b, const std::vector<Vec3>& f_b) {
  std::vector<double> dip(h_b.size(), kNaN);
  for (std::size_t i = 0; i < h_b.size() && i < f_b.size(); ++i) {
    const double n = h_b[i].norm() * f_b[i].norm();
    if (n > 0 && std::isfinite(n))
      dip[i] = rad2deg(std::asin(std::clamp(-h_b[i].dot(f_b[i]) / n, -1.0, 1.0)));
  }
  return dip;
}

SpreadCheck dip_check(const Session& session, const std::vector<Vec3>& h_b, const std::vector<Vec3>& f_b,
                      const SpreadLimits& limits, double acc_motion_fraction) {
  SpreadCheck c = spread_of(session, dip_angles_deg(h_b, f_b), limits);
  if (c.robust_std > limits.max_dip_spread_deg) {
    c.finding = disturbed("dip", 0,
                          fmt::format("the angle between the field and gravity varies by {:.2f} deg (robust "
                                      "standard deviation; at most "
                                      "{:g} deg is noise): the two triads are not aligned (fit their "
                                      "rotation), the accelerometer moves "
                                      "through the session, or the field is disturbed throughout",
                                      c.robust_std, limits.max_dip_spread_deg));
  } else if (!c.segments.empty()) {
    const ReadingSegment& w = c.segments.front();
    const double f_med = median_of(norms(f_b)), h_med = median_of(norms(h_b));
    const double f_dep = f_med > 0 ? relative_departure(f_b, w, f_med) : 0.0;
    const double h_dep = h_med > 0 ? relative_departure(h_b, w, h_med) : 0.0;
    double dip_worst = 0.0;
    const std::vector<double> dip = dip_angles_deg(h_b, f_b);
    for (std::size_t i = w.first; i <= w.last; ++i)
      if (std::isfinite(dip[i])) dip_worst = std::max(dip_worst, std::abs(dip[i] - c.median));
    std::string cause;
    if (f_dep > acc_motion_fraction)
      cause = fmt::format(
          "the accelerometer is moving there (its magnitude is off its median by up to {:.1f} %), so it "
          "does not give gravity: hold the case still at each attitude, or leave those readings out",
          100.0 * f_dep);
    else if (h_dep > acc_motion_fraction)
      cause =
          fmt::format("the field magnitude is off its median by up to {:.1f} % there: a magnetic disturbance",
                      100.0 * h_dep);
    else
      cause =
          "neither the acceleration nor the field magnitude changes there: a disturbance that turns the "
          "field, or an accelerometer under a steady acceleration (a turn, a vehicle)";
    c.finding =
        disturbed("dip", w.line_first,
                  fmt::format("the dip angle departs from its median ({:.2f} deg) by up to {:.2f} deg {} ({} "
                              "readings): {}",
                              c.median, dip_worst, w.where(), w.count(), cause));
  }
  return c;
}

// ---- saturation -------------------------------------------------------------------------------------------

std::optional<CheckFinding> saturation_finding(const Session& session, double mag_saturation_lsb,
                                               double acc_saturation_lsb) {
  const SaturationLevels levels = saturation_levels(session, mag_saturation_lsb, acc_saturation_lsb);
  const double mag_sat = levels.mag, acc_sat = levels.acc;
  for (const Reading& r : session.readings)
    for (int i = 0; i < 3; ++i)
      for (const bool acc : {false, true}) {
        if (acc && !session.has_acc) continue;
        const double sat = acc ? acc_sat : mag_sat;
        const double v = acc ? r.acc[i] : r.mag[i];
        if (!(sat > 0) || std::abs(v) < sat) continue;
        CheckFinding f;
        f.status = CalibrationStatus::kSaturated;
        f.hint.line = r.line;
        f.hint.parameter = fmt::format("{}_{}", acc ? "acc" : "mag", char('x' + i));
        f.message = fmt::format(
            "{}_{} = {:g} reaches the saturation level ({:g}) on line {}: the {} is saturated there and its "
            "output says nothing of the {}; record with a range that does not clip",
            acc ? "acc" : "mag", char('x' + i), v, sat, r.line, acc ? "accelerometer" : "magnetometer",
            acc ? "acceleration" : "field");
        return f;
      }
  if (auto m = find_clipped_readings(session, mag_sat, acc_sat)) {
    CheckFinding f;
    f.status = CalibrationStatus::kSaturated;
    f.message = *m;
    return f;
  }
  return std::nullopt;
}

// ---- static segments --------------------------------------------------------------------------------------

double estimate_noise(const Session& session, bool acc) {
  std::vector<double> d;
  const auto& r = session.readings;
  for (std::size_t k = 1; k < r.size(); ++k)
    for (int i = 0; i < 3; ++i)
      d.push_back(std::abs((acc ? r[k].acc[i] - r[k - 1].acc[i] : r[k].mag[i] - r[k - 1].mag[i])));
  if (d.size() < 9) return 0.0;
  // Quantised readings make many differences exactly 0: then the median (0.6745 sqrt 2 sigma) instead.
  const double q25 = quantile_of(d, 0.25);
  if (q25 > 0) return q25 / (0.3186 * std::sqrt(2.0));
  return quantile_of(d, 0.5) / (0.6745 * std::sqrt(2.0));
}

std::vector<StaticSegment> static_segments(const Session& session, const StaticOptions& options) {
  std::vector<StaticSegment> out;
  if (!session.has_acc || session.readings.empty()) return out;
  const double acc_noise = options.acc_noise > 0 ? options.acc_noise : estimate_noise(session, true);
  const double acc_band = options.k_noise * acc_noise;
  const double mag_band = options.k_noise * options.mag_noise;  // 0: no condition
  const auto& r = session.readings;
  const std::size_t n = r.size();
  std::size_t i = 0;
  while (i < n) {
    Vec3 alo = r[i].acc, ahi = r[i].acc, mlo = r[i].mag, mhi = r[i].mag;
    std::size_t j = i + 1;
    for (; j < n; ++j) {
      if (session.has_time && r[j].t_s - r[j - 1].t_s > options.max_gap_s) break;
      const Vec3 alo2 = alo.cwiseMin(r[j].acc), ahi2 = ahi.cwiseMax(r[j].acc);
      const Vec3 mlo2 = mlo.cwiseMin(r[j].mag), mhi2 = mhi.cwiseMax(r[j].mag);
      if ((ahi2 - alo2).maxCoeff() > acc_band) break;
      if (mag_band > 0 && (mhi2 - mlo2).maxCoeff() > mag_band) break;
      alo = alo2, ahi = ahi2, mlo = mlo2, mhi = mhi2;
    }
    // [i, j) is the longest run from i within the bands.
    if (j - i < options.min_samples) {
      ++i;
      continue;
    }
    StaticSegment s;
    s.span = segment_of(session, i, j - 1);
    for (std::size_t k = i; k < j; ++k) s.mean_acc += r[k].acc, s.mean_mag += r[k].mag;
    s.mean_acc /= double(j - i);
    s.mean_mag /= double(j - i);
    s.acc_range = ahi - alo;
    s.pose = r[i].pose;
    for (std::size_t k = i; k < j && !s.pose.empty(); ++k)
      if (r[k].pose != s.pose) s.pose.clear();
    out.push_back(std::move(s));
    i = j;
  }
  return out;
}

}  // namespace compasscal
