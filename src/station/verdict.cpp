#include "compasscal/station/verdict.hpp"

#include "compasscal/core/forward_model.hpp"
#include "compasscal/io/csv.hpp"
#include "compasscal/io/errors.hpp"
#include "compasscal/io/files.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <map>

namespace compasscal::station {

using io::InputError;

namespace {
const char* kLimitKeys[] = {"heading_max_level_deg", "heading_max_tilted60_deg", "calibration_own_max_deg",
                            "mag_noise_max_lsb", "acc_noise_max_lsb"};
const char* kFigureOf[] = {"heading_max_level_deg", "heading_max_tilted60_deg", "calibration_own_max_deg",
                           "mag_noise_lsb", "acc_noise_lsb"};
}  // namespace

Specification read_specification(const std::string& path) {
  const std::string text = io::read_text(path);
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {  // a syntax error, or a number beyond a double's range
    throw InputError(fmt::format("{}: not valid JSON: {}", path, e.what()));
  }
  if (!j.is_object()) throw InputError(fmt::format("{}: expected a JSON object", path));
  if (!j.contains("format") || j["format"] != "compasscal-spec/1")
    throw InputError(fmt::format("{}: format: expected \"compasscal-spec/1\"", path));
  Specification s;
  std::optional<double>* slot[] = {&s.heading_max_level_deg, &s.heading_max_tilted60_deg,
                                   &s.calibration_own_max_deg, &s.mag_noise_max_lsb, &s.acc_noise_max_lsb};
  int n = 0;
  for (const auto& [k, v] : j.items()) {
    if (k == "format" || k == "name") continue;
    int i = 0;
    while (i < 5 && k != kLimitKeys[i]) ++i;
    if (i == 5)
      throw InputError(
          fmt::format("{}: {}: unknown key (the limits are heading_max_level_deg, "
                      "heading_max_tilted60_deg, calibration_own_max_deg, mag_noise_max_lsb, "
                      "acc_noise_max_lsb)",
                      path, k));
    if (!v.is_number() || !std::isfinite(v.get<double>()) || v.get<double>() <= 0.0)
      throw InputError(fmt::format("{}: {}: expected a positive number", path, k));
    *slot[i] = v.get<double>();
    ++n;
  }
  if (n == 0)
    throw InputError(fmt::format("{}: no limits (give at least one of {}, ...)", path, kLimitKeys[0]));
  return s;
}

UnitFigures unit_figures(const Compass& cal, const CalibrationUncertainty& u, const Evaluation& ev,
                         const ErrorBudget& budget, int readings, int positions) {
  UnitFigures f;
  const int all = int(MagStage::kAll);
  auto tilted60 = [](double p, double r) {
    return std::abs(std::abs(p) - 60.0) < 0.5 || std::abs(std::abs(r) - 60.0) < 0.5;
  };
  double level_max = 0, level_u = 0, t60_max = 0, t60_u = 0, own_max = 0;
  for (std::size_t i = 0; i < ev.attitudes.size(); ++i) {
    const AttitudeGroup& a = ev.attitudes[i];
    const BudgetRow* row = i < budget.rows.size() ? &budget.rows[i] : nullptr;
    const double pred = row ? row->predicted_rms_deg : 0.0;
    if (a.is_level()) {
      level_max = std::max(level_max, a.heading[all].max);
      level_u = std::max(level_u, pred);
    }
    if (tilted60(a.pitch_deg, a.roll_deg) || a.is_level()) {
      t60_max = std::max(t60_max, a.heading[all].max);
      t60_u = std::max(t60_u, pred);
    }
    if (row && row->predicted_rms_deg > 0.0) {
      // The calibration's own share: every group but the readings' noise, scaled as the expected maximum.
      double own_sq = 0.0;
      for (int g = 0; g < kBudgetGroupCount; ++g)
        if (g != int(BudgetGroup::kMagNoise) && g != int(BudgetGroup::kAccNoise))
          own_sq += row->group_rms_deg[std::size_t(g)] * row->group_rms_deg[std::size_t(g)];
      own_max = std::max(own_max, row->predicted_max_deg * std::sqrt(own_sq) / row->predicted_rms_deg);
    }
  }
  const double dof = std::max(1, readings - positions);
  f.figures.push_back({"heading_max_level_deg", level_max, level_u, {}, true});
  f.figures.push_back({"heading_max_tilted60_deg", t60_max, t60_u, {}, true});
  // The own error is itself a prediction; its uncertainty is that of the covariance (about 1 / sqrt(2 dof)).
  f.figures.push_back({"calibration_own_max_deg", own_max, own_max / std::sqrt(2.0 * dof), {}, true});
  f.figures.push_back({"mag_noise_lsb", u.mag_noise_lsb, u.mag_noise_lsb / std::sqrt(2.0 * dof), {}, true});
  f.figures.push_back({"acc_noise_lsb", u.acc_noise_lsb, u.acc_noise_lsb / std::sqrt(2.0 * dof), {}, true});
  for (const char* name : kPlatformErrorNames) {
    PlatformEstimate p;
    p.name = name;
    const int i = u.parameters.index(std::string("platform_") + name);
    if (i >= 0) {
      p.value_deg = u.parameters.value[i];
      p.std_deg = u.parameters.std_dev(i);
      p.estimated = p.std_deg > 0.0;
    }
    f.platform.push_back(p);
  }
  (void)cal;
  return f;
}

Certificate judge(const std::string& unit, const std::string& time, const Specification& spec,
                  UnitFigures f) {
  Certificate c;
  c.unit = unit;
  c.time = time;
  const std::optional<double> limits[] = {spec.heading_max_level_deg, spec.heading_max_tilted60_deg,
                                          spec.calibration_own_max_deg, spec.mag_noise_max_lsb,
                                          spec.acc_noise_max_lsb};
  for (Figure& fig : f.figures)
    for (int i = 0; i < 5; ++i)
      if (fig.name == kFigureOf[i] && limits[i]) {
        fig.limit = limits[i];
        fig.pass = fig.value <= *limits[i];
        if (!fig.pass) {
          c.pass = false;
          c.failures.push_back(
              fmt::format("{} {:.4g} > {:.4g} (+-{:.2g})", fig.name, fig.value, *limits[i], fig.uncertainty));
        }
      }
  c.figures = std::move(f);
  return c;
}

std::string certificate_json(const Certificate& c) {
  nlohmann::ordered_json j;
  j["format"] = "compasscal-certificate/1";
  j["unit"] = c.unit;
  j["time"] = c.time;
  j["verdict"] = c.pass ? "pass" : "fail";
  j["failures"] = c.failures;
  auto& figs = j["figures"];
  figs = nlohmann::ordered_json::object();
  for (const Figure& f : c.figures.figures) {
    nlohmann::ordered_json x;
    x["value"] = f.value;
    x["uncertainty"] = f.uncertainty;
    x["limit"] = f.limit ? nlohmann::ordered_json(*f.limit) : nlohmann::ordered_json(nullptr);
    x["pass"] = f.pass;
    figs[f.name] = x;
  }
  auto& pl = j["platform_errors_deg"];
  pl = nlohmann::ordered_json::object();
  for (const PlatformEstimate& p : c.figures.platform)
    pl[p.name] = {{"value", p.value_deg}, {"std", p.std_deg}, {"estimated", p.estimated}};
  return j.dump(2, ' ', false, nlohmann::ordered_json::error_handler_t::replace) + "\n";
}

std::string certificate_text(const Certificate& c) {
  std::string out = fmt::format("{} unit {} ({})\n", c.pass ? "PASS" : "FAIL", c.unit, c.time);
  for (const Figure& f : c.figures.figures)
    out += fmt::format("  {:<26} {:>9.4f} +- {:<8.4f} {}\n", f.name, f.value, f.uncertainty,
                       f.limit ? fmt::format("limit {:.4g}: {}", *f.limit, f.pass ? "pass" : "FAIL") : "");
  return out;
}

std::string batch_header() {
  std::string h = "unit,time,verdict,failures";
  for (const char* f : kFigureOf) h += fmt::format(",{},{}_std", f, f);
  for (const char* p : kPlatformErrorNames) h += fmt::format(",platform_{}_deg,platform_{}_std_deg", p, p);
  return h;
}

void append_batch_line(const std::string& path, const Certificate& c) {
  for (const std::string& s : {c.unit, c.time})
    if (s.find_first_of(",\n\r") != std::string::npos)
      throw InputError(
          fmt::format("{}: the unit '{}' has a comma or a line break, which the batch log cannot hold", path,
                      io::excerpt(s)));
  std::string failures;
  for (const std::string& f : c.failures)
    failures += (failures.empty() ? "" : "; ") + f.substr(0, f.find(' '));
  std::string line = fmt::format("{},{},{},{}", c.unit, c.time, c.pass ? "pass" : "fail", failures);
  for (const Figure& f : c.figures.figures)
    line += fmt::format(",{},{}", io::format_number(f.value), io::format_number(f.uncertainty));
  for (const PlatformEstimate& p : c.figures.platform)
    line += fmt::format(",{},{}", io::format_number(p.value_deg), io::format_number(p.std_deg));
  line += '\n';
  const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_APPEND | O_CLOEXEC, 0666);
  if (fd < 0) throw InputError(fmt::format("{}: cannot open the batch log: {}", path, std::strerror(errno)));
  ::flock(fd, LOCK_EX);  // several stations may share one log
  const off_t size = ::lseek(fd, 0, SEEK_END);
  std::string text;
  if (size == 0) {
    text = batch_header() + "\n";
  } else {
    std::string head(std::size_t(std::min<off_t>(size, 4096)), '\0');
    const ssize_t n = ::pread(fd, head.data(), head.size(), 0);
    head.resize(n > 0 ? std::size_t(n) : 0);
    head = head.substr(0, head.find('\n'));
    if (head != batch_header()) {
      ::close(fd);
      throw InputError(fmt::format("{}:1: not a batch log of this version (its header differs)", path));
    }
  }
  text += line;
  std::size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      const int e = errno;
      ::close(fd);
      throw InputError(fmt::format("{}: write failed: {}", path, std::strerror(e)));
    }
    done += std::size_t(n);
  }
  ::fsync(fd);
  ::close(fd);
}

}  // namespace compasscal::station
