#include "compasscal/station/batch.hpp"

#include "compasscal/io/csv.hpp"
#include "compasscal/io/errors.hpp"
#include "compasscal/io/files.hpp"
#include "compasscal/station/verdict.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>

namespace compasscal::station {

namespace {
const char* kWatched[] = {"base_tilt_x", "base_tilt_y", "nonperp_yz", "nonperp_xz", "nonperp_xy"};
const char* kFigures[] = {"heading_max_level_deg", "heading_max_tilted60_deg", "calibration_own_max_deg",
                          "mag_noise_lsb", "acc_noise_lsb"};
}  // namespace

BatchLog read_batch_log(const std::string& path) {
  const io::CsvTable t = io::parse_csv(io::read_text(path), io::display_name(path));
  BatchLog log;
  log.source = t.source;
  log.header = t.header;
  for (const char* c : {"unit", "verdict"})
    if (t.column(c) < 0)
      throw io::InputError::at_line(t.source, t.header_line,
                                    fmt::format("missing column '{}' (not a station's batch log)", c));
  for (std::size_t r = 0; r < t.rows.size(); ++r) {
    std::map<std::string, std::string> row;
    for (std::size_t c = 0; c < t.header.size(); ++c) {
      const std::string& name = t.header[c];
      if (name != "unit" && name != "time" && name != "verdict" && name != "failures" &&
          !t.rows[r][c].empty())
        io::parse_number(t, r, int(c));  // a number, else the error names the line and column
      row[name] = t.rows[r][c];
    }
    if (const std::string& v = row.at("verdict"); v != "pass" && v != "fail")
      throw io::InputError::at_line(t.source, t.lines[r],
                                    fmt::format("verdict {}: expected pass or fail", io::excerpt(v)));
    log.rows.push_back(std::move(row));
  }
  return log;
}

Trend fit_trend(const std::vector<double>& v, const std::vector<double>& sd) {
  Trend t;
  t.n = int(v.size());
  t.value_deg = v;
  t.std_deg = sd;
  double S = 0, Sx = 0, Sy = 0, Sxx = 0, Sxy = 0;
  for (int k = 0; k < t.n; ++k) {
    const double w = 1.0 / (sd[std::size_t(k)] * sd[std::size_t(k)]);
    S += w;
    Sx += w * k;
    Sy += w * v[std::size_t(k)];
    Sxx += w * k * k;
    Sxy += w * k * v[std::size_t(k)];
  }
  const double D = S * Sxx - Sx * Sx;
  t.slope_deg_per_unit = (S * Sxy - Sx * Sy) / D;
  t.intercept_deg = (Sxx * Sy - Sx * Sxy) / D;
  t.slope_se = std::sqrt(S / D);
  t.z = t.slope_deg_per_unit / t.slope_se;
  const double mean = Sy / S;
  double chi2 = 0;
  for (int k = 0; k < t.n; ++k) chi2 += std::pow((v[std::size_t(k)] - mean) / sd[std::size_t(k)], 2);
  t.chi2_dof_constant = t.n > 1 ? chi2 / (t.n - 1) : 0.0;
  return t;
}

BatchSummary summarise_batch(const BatchLog& log, const BatchOptions& o) {
  BatchSummary s;
  s.units = int(log.rows.size());
  s.z_alarm = o.z_alarm;
  for (const auto& row : log.rows) {
    const bool pass = row.at("verdict") == "pass";
    (pass ? s.passed : s.failed) += 1;
    if (auto it = row.find("failures"); it != row.end() && !it->second.empty()) {
      std::string f = it->second;
      std::size_t start = 0;
      while (start <= f.size()) {
        const std::size_t semi = f.find("; ", start);
        const std::string name =
            f.substr(start, semi == std::string::npos ? std::string::npos : semi - start);
        if (!name.empty()) ++s.failures_by_figure[name];
        if (semi == std::string::npos) break;
        start = semi + 2;
      }
    }
  }
  for (const char* name : kFigures) {
    std::vector<double> v;
    for (const auto& row : log.rows)
      if (auto it = row.find(name); it != row.end() && !it->second.empty())
        v.push_back(std::stod(it->second));
    if (v.empty()) continue;
    FigureSummary f;
    f.name = name;
    f.n = int(v.size());
    std::sort(v.begin(), v.end());
    f.min = v.front();
    f.max = v.back();
    f.median = v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
    for (double x : v) f.mean += x / double(v.size());
    for (double x : v) f.std += (x - f.mean) * (x - f.mean);
    f.std = v.size() > 1 ? std::sqrt(f.std / double(v.size() - 1)) : 0.0;
    s.figures.push_back(f);
  }
  for (const char* e : kWatched) {
    const std::string vc = fmt::format("platform_{}_deg", e), sc = fmt::format("platform_{}_std_deg", e);
    std::vector<double> v, sd;
    for (const auto& row : log.rows) {
      const auto a = row.find(vc), b = row.find(sc);
      if (a == row.end() || b == row.end() || a->second.empty() || b->second.empty()) continue;
      const double sdv = std::stod(b->second);
      if (!(sdv > 0.0)) continue;  // held on that unit
      v.push_back(std::stod(a->second));
      sd.push_back(sdv);
    }
    if (int(v.size()) < std::max(2, o.min_units)) continue;
    Trend t = fit_trend(v, sd);
    t.error = e;
    t.alarm = std::abs(t.z) > o.z_alarm;
    for (int n = o.min_units; n <= t.n; ++n) {
      const Trend part = fit_trend(std::vector<double>(v.begin(), v.begin() + n),
                                   std::vector<double>(sd.begin(), sd.begin() + n));
      if (std::abs(part.z) > o.z_alarm) {
        t.first_alarm_units = n;
        break;
      }
    }
    s.trends.push_back(std::move(t));
  }
  return s;
}

std::string batch_text(const BatchSummary& s) {
  std::string out = fmt::format("batch: {} units, {} pass, {} fail\n", s.units, s.passed, s.failed);
  for (const auto& [name, n] : s.failures_by_figure)
    out += fmt::format("  failed on {}: {} units\n", name, n);
  out += fmt::format("{:<26} {:>4} {:>10} {:>10} {:>10} {:>10} {:>10}\n", "figure", "n", "min", "median",
                     "max", "mean", "std");
  for (const FigureSummary& f : s.figures)
    out += fmt::format("{:<26} {:>4} {:>10.4g} {:>10.4g} {:>10.4g} {:>10.4g} {:>10.4g}\n", f.name, f.n, f.min,
                       f.median, f.max, f.mean, f.std);
  out += fmt::format("platform trend (alarm above {} standard errors of the slope):\n", s.z_alarm);
  for (const Trend& t : s.trends)
    out += fmt::format(
        "  {:<12} n {:>3}  slope {:+.5f} deg/unit +- {:.5f} (z {:+.1f}), chi2/dof of a constant "
        "{:.2f}: {}\n",
        t.error, t.n, t.slope_deg_per_unit, t.slope_se, t.z, t.chi2_dof_constant,
        t.alarm ? fmt::format("DRIFT (seen after {} units)", t.first_alarm_units) : "steady");
  if (s.trends.empty()) out += "  (no unit estimated the platform's errors)\n";
  return out;
}

std::string batch_json(const BatchSummary& s) {
  nlohmann::ordered_json j;
  j["format"] = "compasscal-batch/1";
  j["units"] = s.units;
  j["passed"] = s.passed;
  j["failed"] = s.failed;
  j["failures_by_figure"] = s.failures_by_figure;
  j["z_alarm"] = s.z_alarm;
  for (const FigureSummary& f : s.figures)
    j["figures"][f.name] = {{"n", f.n},     {"min", f.min},   {"median", f.median},
                            {"max", f.max}, {"mean", f.mean}, {"std", f.std}};
  j["trends"] = nlohmann::ordered_json::array();
  for (const Trend& t : s.trends)
    j["trends"].push_back({{"error", t.error},
                           {"n", t.n},
                           {"slope_deg_per_unit", t.slope_deg_per_unit},
                           {"slope_se", t.slope_se},
                           {"z", t.z},
                           {"chi2_dof_constant", t.chi2_dof_constant},
                           {"alarm", t.alarm},
                           {"first_alarm_units", t.first_alarm_units}});
  return j.dump(2) + "\n";
}

std::string batch_html(const BatchLog& log, const BatchSummary& s) {
  std::string body;
  for (const Trend& t : s.trends) {
    const double W = 640, H = 240, L = 70, R = 10, T = 20, B = 30;
    double lo = 1e300, hi = -1e300;
    for (int k = 0; k < t.n; ++k) {
      lo = std::min(lo, t.value_deg[std::size_t(k)] - t.std_deg[std::size_t(k)]);
      hi = std::max(hi, t.value_deg[std::size_t(k)] + t.std_deg[std::size_t(k)]);
    }
    if (hi - lo < 1e-9) hi = lo + 1e-9;
    auto X = [&](double k) { return L + (W - L - R) * (t.n > 1 ? k / (t.n - 1) : 0.5); };
    auto Y = [&](double v) { return T + (H - T - B) * (hi - v) / (hi - lo); };
    std::string svg = fmt::format("<svg width='{}' height='{}' viewBox='0 0 {} {}' role='img'>", W, H, W, H);
    svg += fmt::format("<rect x='{}' y='{}' width='{}' height='{}' fill='none' stroke='#888'/>", L, T,
                       W - L - R, H - T - B);
    svg += fmt::format(
        "<text x='4' y='{}' font-size='11'>{:.4f}°</text><text x='4' y='{}' font-size='11'>{:.4f}°"
        "</text>",
        T + 10, hi, H - B, lo);
    svg += fmt::format("<text x='{}' y='{}' font-size='11'>unit 1 … {}</text>", L, H - 8, t.n);
    for (int k = 0; k < t.n; ++k) {
      const double v = t.value_deg[std::size_t(k)], e = t.std_deg[std::size_t(k)];
      svg += fmt::format(
          "<line x1='{0:.1f}' x2='{0:.1f}' y1='{1:.1f}' y2='{2:.1f}' stroke='#47a'/>"
          "<circle cx='{0:.1f}' cy='{3:.1f}' r='2.5' fill='#247'/>",
          X(k), Y(v - e), Y(v + e), Y(v));
    }
    svg += fmt::format("<line x1='{:.1f}' x2='{:.1f}' y1='{:.1f}' y2='{:.1f}' stroke='{}' stroke-width='2'/>",
                       X(0), X(t.n - 1), Y(t.intercept_deg),
                       Y(t.intercept_deg + t.slope_deg_per_unit * (t.n - 1)), t.alarm ? "#c22" : "#2a2");
    svg += "</svg>";
    body += fmt::format("<h2>{}: {}</h2><p>slope {:+.5f}°/unit ± {:.5f} (z {:+.1f}){}</p>{}", t.error,
                        t.alarm ? "drift" : "steady", t.slope_deg_per_unit, t.slope_se, t.z,
                        t.alarm ? fmt::format(", seen after {} units", t.first_alarm_units) : "", svg);
  }
  std::string text = batch_text(s);
  std::string esc;
  for (char c : text) esc += c == '<' ? "&lt;" : c == '&' ? "&amp;" : std::string(1, c);
  return fmt::format(
      "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>compasscal batch {}</title>"
      "<style>body{{font-family:system-ui,sans-serif;margin:2em}}pre{{background:#f4f4f4;padding:.5em}}"
      "</style></head><body><h1>Batch {}</h1><pre>{}</pre>{}</body></html>\n",
      log.source, log.source, esc, body);
}

}  // namespace compasscal::station
