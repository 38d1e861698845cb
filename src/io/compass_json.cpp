#include "compasscal/io/compass_json.hpp"

#include "compasscal/io/errors.hpp"
#include "compasscal/io/files.hpp"
#include "json_input.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <Eigen/SVD>

#include <cmath>
#include <map>
#include <set>

namespace compasscal::io {

using nlohmann::json;

namespace {

/// The limits a compass file's numbers are checked against (docs/formats.md, "Limits").
constexpr double kMinSensitivity = 1e-6;  // LSB per field unit
constexpr double kMaxSensitivity = 1e12;
constexpr double kMaxCondition = 1e6;  // of the axes, soft-iron and accelerometer matrices

/// Reads typed values out of a JSON document, naming the JSON path of every problem.
class Reader {
 public:
  explicit Reader(std::string source) : source_(std::move(source)) {}

  [[noreturn]] void fail(const std::string& path, const std::string& problem) const {
    throw InputError::at_path(source_, path, problem);
  }

  const json& object(const json& parent, const std::string& key, const std::string& path,
                     bool required) const {
    static const json kNull;
    if (!parent.contains(key)) {
      if (required) fail(path, "missing");
      return kNull;
    }
    const json& v = parent.at(key);
    if (!v.is_object()) fail(path, "expected an object");
    return v;
  }

  double number(const json& v, const std::string& path) const {
    if (!v.is_number()) fail(path, fmt::format("expected a number, got {}", describe_json(v)));
    const double x = v.get<double>();
    if (!std::isfinite(x)) fail(path, "not a finite number");
    return x;
  }

  /// A matrix the model inverts: finite, not singular and with a 2-norm condition number of at most
  /// kMaxCondition, so that its inverse does not amplify rounding into the result.
  void invertible(const Mat3& m, const std::string& path) const {
    const Eigen::JacobiSVD<Mat3> svd(m);
    const Vec3 sv = svd.singularValues();
    if (!(std::isnormal(sv[2]) && sv[0] / sv[2] <= kMaxCondition))
      fail(path, fmt::format("singular or nearly so (condition number {:.3g}, at most {:g} accepted)",
                             sv[2] > 0 ? sv[0] / sv[2] : INFINITY, kMaxCondition));
  }

  double number_or(const json& parent, const std::string& key, const std::string& path,
                   double fallback) const {
    if (parent.is_null() || !parent.contains(key)) return fallback;
    return number(parent.at(key), path);
  }

  template <int N>
  Eigen::Matrix<double, N, 1> vec(const json& v, const std::string& path) const {
    if (!v.is_array() || v.size() != N)
      fail(path, fmt::format("expected an array of {} numbers, got {}", N,
                             v.is_array() ? fmt::format("{} elements", v.size()) : describe_json(v)));
    Eigen::Matrix<double, N, 1> out;
    for (int i = 0; i < N; ++i) out[i] = number(v[i], fmt::format("{}[{}]", path, i));
    return out;
  }

  Vec3 vec3(const json& parent, const std::string& key, const std::string& path) const {
    if (!parent.contains(key)) fail(path, "missing");
    return vec<3>(parent.at(key), path);
  }

  Mat3 mat3(const json& v, const std::string& path) const {
    if (!v.is_array() || v.size() != 3)
      fail(path, fmt::format("expected an array of 3 rows, got {}",
                             v.is_array() ? fmt::format("{} elements", v.size()) : describe_json(v)));
    Mat3 m;
    for (int i = 0; i < 3; ++i) m.row(i) = vec<3>(v[i], fmt::format("{}[{}]", path, i)).transpose();
    return m;
  }

 private:
  std::string source_;
};

json to_json(const Vec3& v) {
  return json::array({v.x(), v.y(), v.z()});
}
json to_json(const Mat3& m) {
  json a = json::array();
  for (int i = 0; i < 3; ++i) a.push_back(to_json(Vec3(m.row(i).transpose())));
  return a;
}

/// The keys each object of the schema knows; calibration files add the top-level ones after "platform".
void unknown_keys(const json& doc, const std::string& source, std::vector<std::string>* warnings) {
  static const std::map<std::string, std::set<std::string>> kKnown = {
      {"",
       {"format", "name", "magnetometer", "accelerometer", "field", "platform", "method", "axis_angles_deg",
        "status", "quality", "assumptions", "notes", "source"}},
      {"magnetometer",
       {"bias_lsb", "sensitivity_lsb_per_unit", "axes", "soft_iron", "noise_lsb", "resolution_lsb",
        "saturation_lsb"}},
      {"accelerometer", {"matrix", "offset_g", "noise_lsb", "resolution_lsb", "saturation_lsb"}},
      {"field", {"declination_deg", "inclination_deg", "magnitude", "unit"}},
      {"platform",
       {"base_tilt_deg", "axis_nonperpendicularity_deg", "mount_deg", "encoder_resolution_deg",
        "setting_error_deg", "remount_std_deg"}},
      {"platform.axis_nonperpendicularity_deg", {"yz", "xz", "xy"}}};
  for (const auto& [path, known] : kKnown) {
    const json* obj = &doc;
    std::size_t start = 0;
    while (obj && start < path.size()) {
      const std::size_t dot = path.find('.', start);
      const std::string key = path.substr(start, dot == std::string::npos ? std::string::npos : dot - start);
      obj = obj->is_object() && obj->contains(key) ? &(*obj)[key] : nullptr;
      start = dot == std::string::npos ? path.size() : dot + 1;
    }
    if (!obj || !obj->is_object()) continue;
    for (auto it = obj->begin(); it != obj->end(); ++it)
      if (!known.count(it.key()))
        warnings->push_back(
            fmt::format("{}: {}{}: unknown key, ignored", source, path.empty() ? "" : path + ".", it.key()));
  }
}

/// The platform's errors from its object `p`.
void read_platform(const Reader& rd, const json& p, PlatformModel* platform) {
  if (p.contains("base_tilt_deg")) {
    const Eigen::Vector2d t = rd.vec<2>(p["base_tilt_deg"], "platform.base_tilt_deg");
    platform->base_tilt_x_deg = t.x();
    platform->base_tilt_y_deg = t.y();
  }
  const json& np =
      rd.object(p, "axis_nonperpendicularity_deg", "platform.axis_nonperpendicularity_deg", false);
  if (!np.is_null()) {
    platform->nonperp_yz_deg = rd.number_or(np, "yz", "platform.axis_nonperpendicularity_deg.yz", 0.0);
    platform->nonperp_xz_deg = rd.number_or(np, "xz", "platform.axis_nonperpendicularity_deg.xz", 0.0);
    platform->nonperp_xy_deg = rd.number_or(np, "xy", "platform.axis_nonperpendicularity_deg.xy", 0.0);
  }
  if (p.contains("mount_deg")) platform->mount_deg = rd.vec<3>(p["mount_deg"], "platform.mount_deg");
  platform->encoder_resolution_deg =
      rd.number_or(p, "encoder_resolution_deg", "platform.encoder_resolution_deg", 0.0);
  platform->setting_error_deg = rd.number_or(p, "setting_error_deg", "platform.setting_error_deg", 0.0);
  platform->remount_std_deg = rd.number_or(p, "remount_std_deg", "platform.remount_std_deg", 0.0);
  if (platform->encoder_resolution_deg < 0 || platform->setting_error_deg < 0)
    rd.fail("platform", "encoder_resolution_deg and setting_error_deg must not be negative");
  if (platform->remount_std_deg < 0) rd.fail("platform.remount_std_deg", "must not be negative");
}

}  // namespace

Compass compass_from_json(const std::string& text, const std::string& source,
                          std::vector<std::string>* warnings) {
  const json doc = parse_json_input(text, source);
  Reader rd(source);
  if (!doc.is_object()) rd.fail("$", "expected a JSON object");
  if (warnings) unknown_keys(doc, source, warnings);
  if (!doc.contains("format")) rd.fail("format", fmt::format("missing (expected \"{}\")", kCompassFormat));
  if (!doc["format"].is_string() || doc["format"].get<std::string>() != kCompassFormat)
    rd.fail("format",
            fmt::format("unknown format {} (expected \"{}\")", describe_json(doc["format"]), kCompassFormat));

  Compass c;
  if (doc.contains("name") && doc["name"].is_string()) c.name = doc["name"].get<std::string>();

  const json& m = rd.object(doc, "magnetometer", "magnetometer", true);
  c.mag.bias_lsb = rd.vec3(m, "bias_lsb", "magnetometer.bias_lsb");
  c.mag.sensitivity_lsb_per_unit =
      rd.vec3(m, "sensitivity_lsb_per_unit", "magnetometer.sensitivity_lsb_per_unit");
  for (int i = 0; i < 3; ++i) {
    // Divided by: a normal number (a subnormal one such as 1e-320 overflows its reciprocal) of a physical
    // size.
    const double k = std::abs(c.mag.sensitivity_lsb_per_unit[i]);
    if (!(std::isnormal(k) && k >= kMinSensitivity && k <= kMaxSensitivity))
      rd.fail(fmt::format("magnetometer.sensitivity_lsb_per_unit[{}]", i),
              fmt::format("must be between {:g} and {:g} in magnitude, not {:g}", kMinSensitivity,
                          kMaxSensitivity, c.mag.sensitivity_lsb_per_unit[i]));
  }
  if (!m.contains("axes")) rd.fail("magnetometer.axes", "missing");
  c.mag.axes = rd.mat3(m["axes"], "magnetometer.axes");
  for (int i = 0; i < 3; ++i) {
    const double n = c.mag.axes.row(i).norm();
    if (std::abs(n - 1.0) > 1e-6)
      rd.fail(fmt::format("magnetometer.axes[{}]", i),
              fmt::format("a sensor axis must be a unit vector, this row has norm {:.9f}", n));
  }
  if (std::abs(c.mag.axes.determinant()) < 1e-6)
    rd.fail("magnetometer.axes", "the three sensor axes are coplanar");
  rd.invertible(c.mag.axes, "magnetometer.axes");
  if (m.contains("soft_iron")) c.mag.soft_iron = rd.mat3(m["soft_iron"], "magnetometer.soft_iron");
  rd.invertible(c.mag.soft_iron, "magnetometer.soft_iron");
  c.mag.noise_lsb = rd.number_or(m, "noise_lsb", "magnetometer.noise_lsb", 0.0);
  c.mag.resolution_lsb = rd.number_or(m, "resolution_lsb", "magnetometer.resolution_lsb", 0.0);
  c.mag.saturation_lsb = rd.number_or(m, "saturation_lsb", "magnetometer.saturation_lsb", 0.0);
  if (c.mag.noise_lsb < 0 || c.mag.resolution_lsb < 0 || c.mag.saturation_lsb < 0)
    rd.fail("magnetometer", "noise_lsb, resolution_lsb and saturation_lsb must not be negative");

  const json& a = rd.object(doc, "accelerometer", "accelerometer", false);
  if (!a.is_null()) {
    if (!a.contains("matrix")) rd.fail("accelerometer.matrix", "missing");
    c.acc.matrix = rd.mat3(a["matrix"], "accelerometer.matrix");
    rd.invertible(c.acc.matrix, "accelerometer.matrix");
    c.acc.offset_g = rd.vec3(a, "offset_g", "accelerometer.offset_g");
    c.acc.noise_lsb = rd.number_or(a, "noise_lsb", "accelerometer.noise_lsb", 0.0);
    c.acc.resolution_lsb = rd.number_or(a, "resolution_lsb", "accelerometer.resolution_lsb", 0.0);
    c.acc.saturation_lsb = rd.number_or(a, "saturation_lsb", "accelerometer.saturation_lsb", 0.0);
    if (c.acc.noise_lsb < 0 || c.acc.resolution_lsb < 0 || c.acc.saturation_lsb < 0)
      rd.fail("accelerometer", "noise_lsb, resolution_lsb and saturation_lsb must not be negative");
  }

  const json& f = rd.object(doc, "field", "field", false);
  if (!f.is_null()) {
    c.field.declination_deg = rd.number_or(f, "declination_deg", "field.declination_deg", 0.0);
    c.field.inclination_deg = rd.number_or(f, "inclination_deg", "field.inclination_deg", 0.0);
    c.field.magnitude = rd.number_or(f, "magnitude", "field.magnitude", 1.0);
    if (std::abs(c.field.inclination_deg) > 90.0)
      rd.fail("field.inclination_deg", "must be within [-90, 90]");
    if (!(std::isnormal(c.field.magnitude) && c.field.magnitude > 0.0 && c.field.magnitude <= 1e9))
      rd.fail("field.magnitude", "must be a positive number of at most 1e9 (and not subnormal)");
    if (std::abs(c.field.declination_deg) > 360.0)
      rd.fail("field.declination_deg", "must be within [-360, 360]");
    if (f.contains("unit")) {
      if (!f["unit"].is_string()) rd.fail("field.unit", "expected a string");
      c.field.unit = f["unit"].get<std::string>();
    }
  }

  const json& p = rd.object(doc, "platform", "platform", false);
  if (!p.is_null()) read_platform(rd, p, &c.platform);
  return c;
}

Compass read_compass(const std::string& path_or_name, std::vector<std::string>* warnings) {
  if (auto c = builtin_compass(path_or_name)) return *c;
  return compass_from_json(read_text(path_or_name), display_name(path_or_name), warnings);
}

std::string compass_to_json(const Compass& c, const std::string& extra_json) {
  json doc;
  doc["format"] = kCompassFormat;
  if (!c.name.empty()) doc["name"] = c.name;
  json& m = doc["magnetometer"];
  m["bias_lsb"] = to_json(c.mag.bias_lsb);
  m["sensitivity_lsb_per_unit"] = to_json(c.mag.sensitivity_lsb_per_unit);
  m["axes"] = to_json(c.mag.axes);
  m["soft_iron"] = to_json(c.mag.soft_iron);
  m["noise_lsb"] = c.mag.noise_lsb;
  m["resolution_lsb"] = c.mag.resolution_lsb;
  m["saturation_lsb"] = c.mag.saturation_lsb;
  json& a = doc["accelerometer"];
  a["matrix"] = to_json(c.acc.matrix);
  a["offset_g"] = to_json(c.acc.offset_g);
  a["noise_lsb"] = c.acc.noise_lsb;
  a["resolution_lsb"] = c.acc.resolution_lsb;
  a["saturation_lsb"] = c.acc.saturation_lsb;
  doc["field"] = {{"declination_deg", c.field.declination_deg},
                  {"inclination_deg", c.field.inclination_deg},
                  {"magnitude", c.field.magnitude},
                  {"unit", c.field.unit}};
  if (!c.platform.is_perfect() || c.platform.encoder_resolution_deg > 0 || c.platform.setting_error_deg > 0 ||
      c.platform.remount_std_deg > 0) {
    json& p = doc["platform"];
    p["base_tilt_deg"] = json::array({c.platform.base_tilt_x_deg, c.platform.base_tilt_y_deg});
    p["axis_nonperpendicularity_deg"] = {{"yz", c.platform.nonperp_yz_deg},
                                         {"xz", c.platform.nonperp_xz_deg},
                                         {"xy", c.platform.nonperp_xy_deg}};
    p["mount_deg"] = to_json(c.platform.mount_deg);
    p["encoder_resolution_deg"] = c.platform.encoder_resolution_deg;
    p["setting_error_deg"] = c.platform.setting_error_deg;
    // Only when set, so that the files of compasses without it are written as before the key existed.
    if (c.platform.remount_std_deg > 0) p["remount_std_deg"] = c.platform.remount_std_deg;
  }
  const json extra = json::parse(extra_json);
  for (auto it = extra.begin(); it != extra.end(); ++it) doc[it.key()] = it.value();
  return dump_json(doc, 2) + "\n";
}

}  // namespace compasscal::io
