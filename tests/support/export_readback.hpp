#pragma once
// Exports parsed back by each format's own rules, and the corrected field each gives, computed as its
// reader computes it (float where the firmware or the C header computes in float): the round trips of
// tests/io/export_roundtrip_test.cpp and fuzz/fuzz_export.cpp (docs/hostile-input.md, issue 18).
//
// Every reader is strict: a line, a token or a character the format would read as something else than the
// export meant (a parameter injected through a comment, a comment closed early) throws ReadbackError.

#include "compasscal/core/model.hpp"
#include "compasscal/io/export.hpp"

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdlib>
#include <limits>
#include <map>
#include <random>
#include <set>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace compasscal::test {

class ReadbackError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

using Vec3f = Eigen::Vector3f;
using Mat3f = Eigen::Matrix3f;

/// The lines of `text` as the autopilots' tools split them: at '\n', at '\r' and at "\r\n" (Python's
/// universal newlines in MAVProxy, .NET's ReadLine in Mission Planner).
inline std::vector<std::string> split_lines(const std::string& text) {
  std::vector<std::string> lines;
  std::string cur;
  for (std::size_t i = 0; i < text.size(); ++i) {
    if (text[i] == '\n' || text[i] == '\r') {
      lines.push_back(cur);
      cur.clear();
      if (text[i] == '\r' && i + 1 < text.size() && text[i + 1] == '\n') ++i;
    } else {
      cur += text[i];
    }
  }
  if (!cur.empty()) lines.push_back(cur);
  return lines;
}

/// A number as the firmware's parameter loader converts it: to float (strtof), the whole token.
inline float parse_float(const std::string& token, const std::string& line) {
  char* end = nullptr;
  errno = 0;
  const float v = std::strtof(token.c_str(), &end);
  if (token.empty() || end != token.c_str() + token.size() || !std::isfinite(v))
    throw ReadbackError("not a float parameter value in the line: " + line);
  return v;
}

/// A comment line must hold nothing that ends or hides a line for some reader: no control character, no
/// C1 control, no line or paragraph separator (a stricter rule than the tools', so that no reader is fooled).
inline void check_comment_text(const std::string& line) {
  for (std::size_t i = 0; i < line.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(line[i]);
    const bool ctl = c < 0x20 || c == 0x7F;
    const bool c1 = c == 0xC2 && i + 1 < line.size() && static_cast<unsigned char>(line[i + 1]) < 0xA0;
    const bool sep = line.compare(i, 3, "\xE2\x80\xA8") == 0 || line.compare(i, 3, "\xE2\x80\xA9") == 0;
    if (ctl || c1 || sep)
      throw ReadbackError("a comment holds a line-breaking or control character: " + line);
  }
}

/// NAME -> value of the parameter lines, each of `names` exactly once and nothing else.
inline std::map<std::string, float> read_parameters(const std::string& text, bool px4,
                                                    const std::set<std::string>& names) {
  std::map<std::string, float> p;
  for (const std::string& line : split_lines(text)) {
    if (line.empty()) continue;
    if (line[0] == '#') {
      check_comment_text(line);
      continue;
    }
    std::string name, value;
    if (px4) {
      if (!line.starts_with("param set ")) throw ReadbackError("a PX4 line that is not 'param set': " + line);
      const std::string rest = line.substr(10);
      const std::size_t sp = rest.find(' ');
      if (sp == std::string::npos || rest.find(' ', sp + 1) != std::string::npos)
        throw ReadbackError("a PX4 line that is not 'param set NAME VALUE': " + line);
      name = rest.substr(0, sp);
      value = rest.substr(sp + 1);
    } else {
      const std::size_t comma = line.find(',');
      if (comma == std::string::npos || line.find(',', comma + 1) != std::string::npos)
        throw ReadbackError("an ArduPilot line that is not NAME,VALUE: " + line);
      name = line.substr(0, comma);
      value = line.substr(comma + 1);
    }
    if (!names.count(name)) throw ReadbackError("an unexpected parameter: " + line);
    if (!p.emplace(name, parse_float(value, line)).second) throw ReadbackError("a parameter twice: " + line);
  }
  if (p.size() != names.size()) throw ReadbackError("parameters missing from the export");
  return p;
}

inline std::map<std::string, float> read_ardupilot(const std::string& text) {
  return read_parameters(
      text, false,
      {"COMPASS_OFS_X", "COMPASS_OFS_Y", "COMPASS_OFS_Z", "COMPASS_DIA_X", "COMPASS_DIA_Y", "COMPASS_DIA_Z",
       "COMPASS_ODI_X", "COMPASS_ODI_Y", "COMPASS_ODI_Z", "COMPASS_SCALE"});
}

inline std::map<std::string, float> read_px4(const std::string& text) {
  return read_parameters(
      text, true,
      {"CAL_MAG0_XOFF", "CAL_MAG0_YOFF", "CAL_MAG0_ZOFF", "CAL_MAG0_XSCALE", "CAL_MAG0_YSCALE",
       "CAL_MAG0_ZSCALE", "CAL_MAG0_XODIAG", "CAL_MAG0_YODIAG", "CAL_MAG0_ZODIAG", "CAL_MAG0_ROT"});
}

/// The symmetric matrix of six parameters: diagonal d, off-diagonals (0,1), (0,2), (1,2).
inline Mat3f symmetric(float d0, float d1, float d2, float o01, float o02, float o12) {
  Mat3f m;
  m << d0, o01, o02, o01, d1, o12, o02, o12, d2;
  return m;
}

/// ArduPilot (AP_Compass_Backend::correct_field, in float): field_mG = raw * 1000 / lsb_per_gauss as the
/// driver scales it, corrected = M (SCALE (field + OFS)); all-zero diagonals are taken as 1 there.
inline Vec3f ardupilot_correct(const std::map<std::string, float>& p, const Vec3f& raw, float mg_per_lsb) {
  const Vec3f ofs(p.at("COMPASS_OFS_X"), p.at("COMPASS_OFS_Y"), p.at("COMPASS_OFS_Z"));
  Vec3f dia(p.at("COMPASS_DIA_X"), p.at("COMPASS_DIA_Y"), p.at("COMPASS_DIA_Z"));
  const float eps = std::numeric_limits<float>::epsilon();
  if (std::fabs(dia.x()) < eps && std::fabs(dia.y()) < eps && std::fabs(dia.z()) < eps) dia.setOnes();
  const Mat3f m = symmetric(dia.x(), dia.y(), dia.z(), p.at("COMPASS_ODI_X"), p.at("COMPASS_ODI_Y"),
                            p.at("COMPASS_ODI_Z"));
  const Vec3f field = raw * mg_per_lsb;
  return m * (p.at("COMPASS_SCALE") * (field + ofs));
}

/// PX4 (calibration::Magnetometer::Correct, in float, CAL_MAG0_ROT = 0): field_G = raw / lsb_per_gauss,
/// corrected = M (field - OFF).
inline Vec3f px4_correct(const std::map<std::string, float>& p, const Vec3f& raw, float gauss_per_lsb) {
  if (p.at("CAL_MAG0_ROT") != 0.0f) throw ReadbackError("CAL_MAG0_ROT is not 0");
  const Vec3f off(p.at("CAL_MAG0_XOFF"), p.at("CAL_MAG0_YOFF"), p.at("CAL_MAG0_ZOFF"));
  const Mat3f m = symmetric(p.at("CAL_MAG0_XSCALE"), p.at("CAL_MAG0_YSCALE"), p.at("CAL_MAG0_ZSCALE"),
                            p.at("CAL_MAG0_XODIAG"), p.at("CAL_MAG0_YODIAG"), p.at("CAL_MAG0_ZODIAG"));
  return m * (raw * gauss_per_lsb - off);
}

/// C source without its comments, by the C preprocessor's first phases: trigraphs would be replaced (none
/// may occur: two question marks in a row are refused), line splices removed, a block comment from "/*" to
/// the first "*/", a line comment to the end of the line; a comment that never ends throws.
inline std::string c_code_without_comments(const std::string& text) {
  if (text.find("?"
                "?") != std::string::npos)
    throw ReadbackError("a trigraph prefix in the C header");
  std::string spliced;
  for (std::size_t i = 0; i < text.size(); ++i) {
    if (text[i] == '\\' && i + 1 < text.size() && text[i + 1] == '\n') {
      ++i;
      continue;
    }
    spliced += text[i];
  }
  std::string out;
  for (std::size_t i = 0; i < spliced.size();) {
    if (spliced.compare(i, 2, "/*") == 0) {
      const std::size_t end = spliced.find("*/", i + 2);
      if (end == std::string::npos) throw ReadbackError("a C comment that does not end");
      out += ' ';
      i = end + 2;
    } else if (spliced.compare(i, 2, "//") == 0) {
      i = spliced.find('\n', i);
      if (i == std::string::npos) i = spliced.size();
    } else {
      out += spliced[i++];
    }
  }
  return out;
}

/// The C header's arrays, read from its code (comments removed) as a C compiler initialises a float array
/// from decimal literals (each converted to double, then to float).
struct CHeaderCorrection {
  Mat3f mag_matrix = Mat3f::Zero();
  Vec3f mag_bias_lsb = Vec3f::Zero();
  Mat3f acc_matrix = Mat3f::Zero();
  Vec3f acc_offset_g = Vec3f::Zero();
};

inline std::vector<float> c_array(const std::string& code, const std::string& name, std::size_t n) {
  const std::size_t at = code.find(name + "[");
  if (at == std::string::npos) throw ReadbackError("no array " + name + " in the C header");
  const std::size_t open = code.find('=', at), end = code.find(';', at);
  if (open == std::string::npos || end == std::string::npos) throw ReadbackError("a broken array " + name);
  std::vector<float> v;
  std::string token;
  for (std::size_t i = open + 1; i <= end; ++i) {
    const char c = code[i];
    if (c == '{' || c == '}' || c == ',' || c == ';' || c == ' ' || c == '\n') {
      if (!token.empty()) {
        char* stop = nullptr;
        const double d = std::strtod(token.c_str(), &stop);
        if (stop != token.c_str() + token.size())
          throw ReadbackError("not a number in " + name + ": " + token);
        v.push_back(static_cast<float>(d));
        token.clear();
      }
    } else {
      token += c;
    }
  }
  if (v.size() != n) throw ReadbackError("array " + name + " has the wrong number of elements");
  return v;
}

inline CHeaderCorrection read_c_header(const std::string& text) {
  const std::string code = c_code_without_comments(text);
  CHeaderCorrection c;
  const auto m = c_array(code, "COMPASSCAL_MAG_MATRIX", 9), b = c_array(code, "COMPASSCAL_MAG_BIAS_LSB", 3);
  const auto a = c_array(code, "COMPASSCAL_ACC_MATRIX", 9), a0 = c_array(code, "COMPASSCAL_ACC_OFFSET_G", 3);
  for (int i = 0; i < 9; ++i) {
    c.mag_matrix(i / 3, i % 3) = m[std::size_t(i)];
    c.acc_matrix(i / 3, i % 3) = a[std::size_t(i)];
  }
  for (int i = 0; i < 3; ++i) {
    c.mag_bias_lsb[i] = b[std::size_t(i)];
    c.acc_offset_g[i] = a0[std::size_t(i)];
  }
  return c;
}

/// compasscal_correct_mag in float, in the header's own order of operations.
inline Vec3f c_correct_mag(const CHeaderCorrection& c, const Vec3f& raw) {
  const Vec3f d = raw - c.mag_bias_lsb;
  Vec3f h;
  for (int i = 0; i < 3; ++i)
    h[i] = c.mag_matrix(i, 0) * d[0] + c.mag_matrix(i, 1) * d[1] + c.mag_matrix(i, 2) * d[2];
  return h;
}

/// The JSON correction, parsed strictly (nlohmann refuses text that is not UTF-8).
struct JsonCorrection {
  Mat3 matrix = Mat3::Zero();
  Vec3 offset_lsb = Vec3::Zero();
  std::string unit, source;
};

inline JsonCorrection read_json(const std::string& text) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    throw ReadbackError(std::string("the JSON export is not JSON: ") + e.what());
  }
  JsonCorrection c;
  try {
    if (j.at("format") != "compasscal-correction/1") throw ReadbackError("the JSON export's format");
    const auto& m = j.at("magnetometer");
    for (int r = 0; r < 3; ++r) {
      for (int k = 0; k < 3; ++k) c.matrix(r, k) = m.at("matrix").at(r).at(k).get<double>();
      c.offset_lsb[r] = m.at("offset_lsb").at(r).get<double>();
    }
    c.unit = m.at("unit").get<std::string>();
    c.source = j.at("source").get<std::string>();
  } catch (const nlohmann::json::exception& e) {
    throw ReadbackError(std::string("the JSON export's content: ") + e.what());
  }
  return c;
}

/// Random readings of the calibration's own model: raw = distort(h) for h in every direction, of 0.5 to
/// 1.5 times the field's magnitude, rounded to float (as the firmware and the C header hold them).
inline std::vector<Vec3> random_raw_readings(const Compass& cal, std::size_t n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> u(0.5, 1.5);
  std::vector<Vec3> raw;
  raw.reserve(n);
  while (raw.size() < n) {
    Vec3 d(g(rng), g(rng), g(rng));
    if (d.norm() < 1e-6) continue;
    const Vec3 h = d.normalized() * (u(rng) * cal.field.magnitude);
    const Vec3 r = cal.mag.distort(h);
    // Rounded to float where float holds it as a normal number (the formats that compute in float refuse
    // the others); kept in double else, for the JSON export.
    const double a = r.cwiseAbs().maxCoeff(), lo = std::numeric_limits<float>::min();
    const bool in_float = a <= std::numeric_limits<float>::max() && r.cwiseAbs().minCoeff() >= lo;
    raw.push_back(in_float ? r.cast<float>().cast<double>() : r);
  }
  return raw;
}

/// The largest error of a float computation of `matrix (raw -+ offset)` allowed: 16 float roundings of the
/// terms' sizes (the matrix, the raw reading and the offset in the reader's units).
inline double float_tolerance(double matrix_norm, double raw_norm, double offset_norm) {
  return 16.0 * std::numeric_limits<float>::epsilon() * matrix_norm * (raw_norm + offset_norm);
}

/// The round trip of one export: each reading corrected by the format's reader, against apply's correction
/// (MagnetometerModel::correct, in double), turned by what the format cannot hold and scaled into its units.
/// Returns the largest error relative to its tolerance (<= 1 passes).
struct RoundTrip {
  double worst_ratio = 0.0;     ///< max over readings of |error| / tolerance
  double worst_relative = 0.0;  ///< max over readings of |error| / |expected|
};

inline RoundTrip round_trip(const Compass& cal, io::ExportFormat format, const io::ExportOptions& o,
                            const std::string& text, const std::vector<Vec3>& raws) {
  RoundTrip r;
  Mat3 turn = Mat3::Identity();  // the firmware's field is U^T h_b
  double unit = 1.0;             // the reader's units per field unit
  std::map<std::string, float> params;
  CHeaderCorrection header;
  JsonCorrection json;
  double matrix_norm = 0.0, offset_norm = 0.0, raw_scale = 1.0;
  if (format == io::ExportFormat::kArduPilot || format == io::ExportFormat::kPx4) {
    const double g_unit = io::gauss_per_field_unit(cal, o);
    const io::SymmetricCorrection s = io::symmetric_correction(cal, *o.lsb_per_gauss, g_unit);
    turn = s.rotation_lost.transpose();
    const bool ap = format == io::ExportFormat::kArduPilot;
    unit = g_unit * (ap ? 1000.0 : 1.0);
    raw_scale = (ap ? 1000.0 : 1.0) / *o.lsb_per_gauss;
    params = ap ? read_ardupilot(text) : read_px4(text);
    matrix_norm = s.matrix.reshaped().stableNorm();
    offset_norm = s.offset_gauss.stableNorm() * (ap ? 1000.0 : 1.0);
  } else if (format == io::ExportFormat::kCHeader) {
    header = read_c_header(text);
    matrix_norm = header.mag_matrix.cast<double>().reshaped().stableNorm();
    offset_norm = header.mag_bias_lsb.cast<double>().stableNorm();
  } else {
    json = read_json(text);
    matrix_norm = json.matrix.reshaped().stableNorm();
    offset_norm = json.offset_lsb.stableNorm();
  }
  for (const Vec3& raw : raws) {
    const Vec3 expected = unit * (turn * cal.mag.correct(raw));
    const Vec3f rf = raw.cast<float>();
    Vec3 got = Vec3::Zero();
    switch (format) {
      case io::ExportFormat::kArduPilot:
        got = ardupilot_correct(params, rf, float(raw_scale)).cast<double>();
        break;
      case io::ExportFormat::kPx4:
        got = px4_correct(params, rf, float(raw_scale)).cast<double>();
        break;
      case io::ExportFormat::kCHeader:
        got = c_correct_mag(header, rf).cast<double>();
        break;
      case io::ExportFormat::kJson:
        got = json.matrix * (raw - json.offset_lsb);
        break;
    }
    const double err = (got - expected).stableNorm();
    const double tol = float_tolerance(matrix_norm, raw.stableNorm() * raw_scale, offset_norm) +
                       1e-12 * expected.stableNorm();  // the double computations on both sides
    r.worst_ratio = std::max(r.worst_ratio, err / tol);
    r.worst_relative = std::max(r.worst_relative, err / expected.stableNorm());
  }
  return r;
}

}  // namespace compasscal::test
