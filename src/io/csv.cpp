#include "compasscal/io/csv.hpp"

#include "compasscal/core/model.hpp"
#include "compasscal/io/csv_stream.hpp"
#include "compasscal/io/errors.hpp"
#include "compasscal/io/files.hpp"
#include "csv_dialect.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <memory>
#include <optional>
#include <set>
#include <span>
#include <string_view>

namespace compasscal::io {

namespace {

using detail::trim;

std::vector<std::string> split(std::string_view line) {
  std::vector<std::string> out;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = line.find(',', start);
    out.emplace_back(trim(line.substr(start, comma == std::string_view::npos ? line.npos : comma - start)));
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  return out;
}

const char* kMag[] = {"mag_x", "mag_y", "mag_z"};
const char* kAcc[] = {"acc_x", "acc_y", "acc_z"};
const char* kGyr[] = {"gyr_x", "gyr_y", "gyr_z"};
const char* kEnc[] = {"enc_x_deg", "enc_y_deg", "enc_z_deg"};
int require_column(const CsvTable& t, const std::string& name, const std::string& why) {
  const int c = t.column(name);
  if (c < 0)
    throw InputError::at_line(t.source, t.header_line, fmt::format("missing column '{}' ({})", name, why));
  return c;
}

/// One data row as the parsers read it: its fields (of the whole-file table or of the streaming reader's
/// block) and its line.
struct Row {
  std::span<const std::string_view> fields;
  std::size_t line = 0;
  std::string_view operator[](int col) const { return fields[std::size_t(col)]; }
};

/// The fields of a whole-file table's row as views.
struct TableRow {
  std::vector<std::string_view> views;
  Row row;
  TableRow(const TableRow&) = delete;  // row views views
  TableRow& operator=(const TableRow&) = delete;
  TableRow(const CsvTable& t, std::size_t r) {
    views.assign(t.rows[r].begin(), t.rows[r].end());
    row = Row{views, t.lines[r]};
  }
};

double parse_number(const CsvTable& t, Row row, int col) {
  return io::parse_number(row[col], t.source, row.line, t.header[std::size_t(col)]);
}

int parse_int(const CsvTable& t, Row row, int col) {
  const std::string_view s = row[col];
  int v = 0;
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || p != s.data() + s.size() || s.empty())
    throw InputError::at_line(
        t.source, row.line,
        fmt::format("column '{}': {} is not an integer", t.header[std::size_t(col)], excerpt(s)));
  return v;
}

/// The `mounting` field of a row (docs/formats.md): a name mounting_turn() accepts; empty is "0".
std::string parse_mounting(const CsvTable& t, Row row, int col) {
  if (col < 0) return "0";
  const std::string s(row[col]);
  if (!mounting_turn(s))
    throw InputError::at_line(
        t.source, row.line,
        fmt::format("column 'mounting': '{}' is not a mounting (0, or turns of the case in its fixture in "
                    "multiples of 90 deg about its axes, e.g. z180, x180, z90x180)",
                    s));
  return is_first_mounting(s) ? "0" : s;
}

/// The `pose` field of a row: empty, or one of kPoseNames (core/session.hpp).
std::string parse_pose(const CsvTable& t, Row row, int col) {
  const std::string v(row[col]);
  if (v.empty() || std::find(std::begin(kPoseNames), std::end(kPoseNames), v) != std::end(kPoseNames))
    return v;
  throw InputError::at_line(t.source, row.line,
                            fmt::format("column 'pose': {} is not a pose (empty, or one of {})", excerpt(v),
                                        fmt::join(kPoseNames, ", ")));
}

const char* kRefEuler[] = {"ref_heading_deg", "ref_pitch_deg", "ref_roll_deg"};
const char* kRefQuat[] = {"ref_qw", "ref_qx", "ref_qy", "ref_qz"};

/// A quaternion's norm may differ from 1 by this much (text rounded to 4 decimals, or a float32 source,
/// stays well inside it); it is normalised. Farther off it is not a rotation and refused.
constexpr double kQuaternionNormTolerance = 1e-3;

/// The reference columns of a session (docs/formats.md, "Reference attitudes"): the three Euler angles or
/// the four quaternion components, each form all or nothing, never both.
struct ReferenceColumns {
  ReferenceForm form = ReferenceForm::kNone;
  std::array<int, 4> col{-1, -1, -1, -1};
  int count = 0;
};

ReferenceColumns find_reference_columns(const CsvTable& t) {
  ReferenceColumns e, q;
  for (int i = 0; i < 3; ++i) e.count += (e.col[std::size_t(i)] = t.column(kRefEuler[i])) >= 0;
  for (int i = 0; i < 4; ++i) q.count += (q.col[std::size_t(i)] = t.column(kRefQuat[i])) >= 0;
  if (e.count > 0 && q.count > 0)
    throw InputError::at_line(t.source, t.header_line,
                              "reference attitudes given both as angles (ref_heading_deg, ...) and as a "
                              "quaternion (ref_qw, ...): give one form");
  if (e.count > 0 && e.count < 3)
    for (int i = 0; i < 3; ++i)
      require_column(t, kRefEuler[i], "ref_heading_deg, ref_pitch_deg and ref_roll_deg come together");
  if (q.count > 0 && q.count < 4)
    for (int i = 0; i < 4; ++i)
      require_column(t, kRefQuat[i], "ref_qw, ref_qx, ref_qy and ref_qz come together");
  if (e.count == 3) e.form = ReferenceForm::kEuler;
  if (q.count == 4) q.form = ReferenceForm::kQuaternion;
  return e.count == 3 ? e : q;
}

/// The reference attitude of one row: every field empty (no reference for this row, e.g. the motion capture
/// lost the markers), or all numbers in range.
void parse_reference(const CsvTable& t, Row row, const ReferenceColumns& rc, Reading* rd) {
  const int n = rc.form == ReferenceForm::kEuler ? 3 : 4;
  int empty = 0;
  for (int i = 0; i < n; ++i) empty += row[rc.col[std::size_t(i)]].empty();
  if (empty == n) return;
  const char* const* names = rc.form == ReferenceForm::kEuler ? kRefEuler : kRefQuat;
  if (empty > 0)
    for (int i = 0; i < n; ++i)
      if (row[rc.col[std::size_t(i)]].empty())
        throw InputError::at_line(
            t.source, row.line,
            fmt::format("column '{}' is empty but the row's other reference columns are "
                        "not (leave all of them empty for a row without a reference)",
                        names[i]));
  std::array<double, 4> v{};
  for (int i = 0; i < n; ++i) {
    const std::string_view f = row[rc.col[std::size_t(i)]];
    try {
      v[std::size_t(i)] = parse_number(t, row, rc.col[std::size_t(i)]);
    } catch (const InputError& e) {
      throw InputError(std::string(e.what()) +
                       (f.find_first_of("nN") != std::string::npos
                            ? " (leave the row's reference fields empty where there is no reference)"
                            : ""));
    }
  }
  auto range = [&](int i, double lo, double hi, const char* what) {
    if (v[std::size_t(i)] < lo || v[std::size_t(i)] > hi)
      throw InputError::at_line(
          t.source, row.line,
          fmt::format("column '{}': {} deg is outside {} ({} to {} deg, docs/conventions.md C3)", names[i],
                      format_number(v[std::size_t(i)]), what, format_number(lo), format_number(hi)));
  };
  if (rc.form == ReferenceForm::kEuler) {
    range(0, -360.0, 360.0, "a heading's range");
    range(1, -90.0, 90.0, "a pitch's range");
    range(2, -180.0, 180.0, "a roll's range");
    rd->R_ref_b = R_l_b_from_euler(deg2rad(v[0]), deg2rad(v[1]), deg2rad(v[2]));
  } else {
    const double norm = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2] + v[3] * v[3]);
    if (!(std::abs(norm - 1.0) <= kQuaternionNormTolerance))
      throw InputError::at_line(
          t.source, row.line,
          fmt::format("the reference quaternion (ref_qw, ref_qx, ref_qy, ref_qz) has norm "
                      "{:.6g}, not 1 (within {}): not a rotation",
                      norm, kQuaternionNormTolerance));
    rd->R_ref_b = Eigen::Quaterniond(v[0] / norm, v[1] / norm, v[2] / norm, v[3] / norm).toRotationMatrix();
  }
  rd->reference_values = v;
  rd->has_reference = true;
}

/// The mounting column is written only when some row is not in mounting 0, so that files of one mounting
/// read and write as before the column existed.
template <class Rows>
bool any_other_mounting(const Rows& rows) {
  for (const auto& r : rows)
    if (!is_first_mounting(r.mounting)) return true;
  return false;
}

}  // namespace

void check_format(const CsvTable& t, const std::string& expected) {
  const auto it = t.metadata.find("format");
  if (it != t.metadata.end() && it->second != expected)
    throw InputError::at_line(t.source, 0,
                              fmt::format("unknown format {} in its '# format:' line (expected '{}')",
                                          excerpt(it->second), expected));
}

int CsvTable::column(const std::string& name) const {
  for (std::size_t i = 0; i < header.size(); ++i)
    if (header[i] == name) return int(i);
  return -1;
}

CsvTable parse_csv(const std::string& text, const std::string& source) {
  CsvTable t;
  t.source = source;
  std::size_t line_no = 0;
  std::size_t pos = 0;
  if (text.starts_with(detail::kByteOrderMark)) pos = 3;  // a UTF-8 byte-order mark, as spreadsheets write
  // Text files are UTF-8: a stray byte (Latin-1, binary) is refused here, naming its line, rather than
  // carried into a calibration file's JSON, which must be UTF-8.
  if (const std::size_t bad = invalid_utf8_offset(text); bad != std::string::npos) {
    const std::size_t line =
        1 + std::size_t(std::count(text.begin(), text.begin() + std::ptrdiff_t(bad), '\n'));
    const std::size_t bol = text.rfind('\n', bad == 0 ? 0 : bad - 1);
    const std::size_t column = bad - (bol == std::string::npos || bad == 0 ? 0 : bol + 1) + 1;
    throw InputError::at_line(source, line,
                              fmt::format("byte 0x{:02X} at column {} is not UTF-8 (text files are UTF-8)",
                                          static_cast<unsigned char>(text[bad]), column));
  }
  bool have_header = false;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    std::string_view line = trim(std::string_view(text).substr(pos, end - pos));
    ++line_no;
    detail::refuse_byte_order_mark(std::string_view(text).substr(pos, end - pos), source, line_no);
    pos = end + 1;
    if (line.empty()) continue;
    if (line.front() == '#') {
      std::string_view body = trim(line.substr(1));
      const std::size_t colon = body.find(':');
      if (!have_header && colon != std::string_view::npos && colon > 0 &&
          body.substr(0, colon).find(' ') == std::string_view::npos)
        t.metadata[std::string(body.substr(0, colon))] = std::string(trim(body.substr(colon + 1)));
      continue;
    }
    if (line.find('\0') != std::string_view::npos)
      throw InputError::at_line(source, line_no, "binary data (a NUL byte) in a text file");
    std::vector<std::string> fields = split(line);
    if (!have_header) {
      std::set<std::string> seen;
      for (const auto& f : fields) {
        if (f.empty()) throw InputError::at_line(source, line_no, "empty column name in the header");
        if (!seen.insert(f).second)
          throw InputError::at_line(source, line_no, fmt::format("column {} appears twice", excerpt(f)));
      }
      t.header = std::move(fields);
      t.header_line = line_no;
      have_header = true;
      continue;
    }
    if (fields.size() != t.header.size())
      throw InputError::at_line(
          source, line_no,
          fmt::format("{} fields, but the header has {} columns", fields.size(), t.header.size()));
    t.rows.push_back(std::move(fields));
    t.lines.push_back(line_no);
  }
  if (!have_header)
    throw InputError::at_line(source, 0, "no header row (the file is empty or only comments)");
  return t;
}

double parse_number(const CsvTable& t, std::size_t row, int col) {
  return parse_number(t.rows[row][col], t.source, t.lines[row], t.header[col]);
}

double parse_number(std::string_view s, const std::string& source, std::size_t line,
                    std::string_view column) {
  double v = 0.0;
  const char* first = s.data();
  if (s.size() > 1 && *first == '+' && s[1] != '-' && s[1] != '+') ++first;
  auto [p, ec] = std::from_chars(first, s.data() + s.size(), v);
  if (s.empty() || ec == std::errc::invalid_argument || p != s.data() + s.size())
    throw InputError::at_line(source, line,
                              fmt::format("column '{}': {} is not a number", column, excerpt(s)));
  if (ec == std::errc::result_out_of_range || !std::isfinite(v))
    throw InputError::at_line(source, line,
                              fmt::format("column '{}': {} is not a finite number", column, excerpt(s)));
  return v;
}

std::optional<double> gyr_unit_scale(const std::string& unit) {
  if (unit == "rad/s") return 1.0;
  if (unit == "deg/s") return M_PI / 180.0;
  return std::nullopt;
}

std::optional<double> acc_unit_scale(const std::string& unit) {
  if (unit == "g") return 1.0;
  if (unit == "m/s2" || unit == "m/s^2") return 1.0 / 9.80665;  // standard gravity, exact by definition
  return std::nullopt;
}

std::optional<AccConvention> acc_convention_from_string(const std::string& name) {
  if (name == "specific-force") return AccConvention::kSpecificForce;
  if (name == "gravity") return AccConvention::kGravity;
  return std::nullopt;
}

const char* to_string(AccConvention convention) {
  return convention == AccConvention::kGravity ? "gravity" : "specific-force";
}

namespace {

/// The columns of a session's header and how each row becomes a Reading: shared by the whole-file reader
/// (session_from_csv) and the streaming one (SessionStreamReader), so that both read a file alike.
class SessionRowParser {
 public:
  /// Checks the header (after the options' mapping, applied to `t`) and fills `head`: the session's source,
  /// metadata and flags, no readings. Throws InputError for a header that is not a session's.
  SessionRowParser(CsvTable& t, const SessionReadOptions& options, Session* head) : t_(t) {
    check_format(t, "compasscal-session/1");
    options.columns.rename(t.header, t.source, t.header_line);
    Session& s = *head;
    s.source = t.source;
    s.metadata = t.metadata;
    if (!options.mag_unit.empty()) s.metadata["mag_unit"] = options.mag_unit;
    if (t.column(kMag[0]) < 0)
      if (const std::string m = suggest_mapping(t.header); !m.empty())
        throw InputError::at_line(
            t.source, t.header_line,
            fmt::format("missing column 'mag_x' (every session has the magnetometer's raw output); the "
                        "header's own names look like another tool's: map them with the column mapping {}",
                        m));
    for (int i = 0; i < 3; ++i)
      mag_[i] = require_column(t, kMag[i], "every session has the magnetometer's raw output");
    int n_acc = 0, n_enc = 0;
    for (int i = 0; i < 3; ++i) {
      n_acc += (acc_[i] = t.column(kAcc[i])) >= 0;
      n_enc += (enc_[i] = t.column(kEnc[i])) >= 0;
    }
    if (n_acc > 0 && n_acc < 3)
      for (int i = 0; i < 3; ++i) require_column(t, kAcc[i], "acc_x, acc_y and acc_z come together");
    read_gyroscope_columns(t, options, &s);
    pos_ = t.column("position");
    phase_ = t.column("phase");
    mount_ = t.column("mounting");
    time_ = t.column("t_s");
    pose_ = t.column("pose");
    s.has_acc = n_acc == 3;
    s.has_time = time_ >= 0;
    s.has_pose = pose_ >= 0;
    ref_ = find_reference_columns(t);
    s.reference = ref_.form;
    acc_factor_ = options.acc_scale * (options.acc_convention == AccConvention::kGravity ? -1.0 : 1.0);
    s.has_platform = n_enc > 0 || pos_ >= 0;
    if (s.has_platform) {
      for (int i = 0; i < 3; ++i)
        enc_[i] = require_column(t, kEnc[i], "a platform session has position and the three encoder columns");
      require_column(t, "position", "a platform session has position and the three encoder columns");
    }
    head_ = head;
  }

  /// The reading of one row, the `index`-th (0-based) of the file; `previous` the one before it (for the
  /// time's order), null for the first.
  Reading parse(Row row, std::size_t index, const Reading* previous) const {
    const CsvTable& t = t_;
    const Session& s = *head_;
    Reading rd;
    rd.line = row.line;
    for (int i = 0; i < 3; ++i) rd.mag[i] = parse_number(t, row, mag_[i]);
    if (s.has_acc)
      for (int i = 0; i < 3; ++i) rd.acc[i] = acc_factor_ * parse_number(t, row, acc_[i]);
    if (s.has_gyr)
      for (int i = 0; i < 3; ++i) rd.gyr[i] = gyr_factor_ * parse_number(t, row, gyr_[i]);
    if (s.has_time) {
      rd.t_s = parse_number(t, row, time_);
      if (previous && rd.t_s < previous->t_s)
        throw InputError::at_line(
            t.source, rd.line,
            fmt::format("column 't_s': {} s is earlier than {} s on line {} (time must not decrease)",
                        format_number(rd.t_s), format_number(previous->t_s), previous->line));
    }
    if (s.has_pose) rd.pose = parse_pose(t, row, pose_);
    if (s.has_reference()) parse_reference(t, row, ref_, &rd);
    if (phase_ >= 0) rd.phase = std::string(row[phase_]);
    if (s.has_platform) {
      for (int i = 0; i < 3; ++i) rd.enc_deg[i] = parse_number(t, row, enc_[i]);
      rd.position = parse_int(t, row, pos_);
    } else {
      rd.position = int(index) + 1;
    }
    rd.mounting = parse_mounting(t, row, mount_);
    return rd;
  }

 private:
  /// The gyroscope's columns, all three or none, and their unit (the option, else the metadata line, else
  /// refused); the session's metadata then says rad/s, the unit they are kept in.
  void read_gyroscope_columns(const CsvTable& t, const SessionReadOptions& options, Session* head) {
    int n = 0;
    for (int i = 0; i < 3; ++i) n += (gyr_[i] = t.column(kGyr[i])) >= 0;
    if (n > 0 && n < 3)
      for (int i = 0; i < 3; ++i) require_column(t, kGyr[i], "gyr_x, gyr_y and gyr_z come together");
    head->has_gyr = n == 3;
    if (!head->has_gyr) return;
    const auto it = t.metadata.find("gyr_unit");
    const std::string unit = !options.gyr_unit.empty() ? options.gyr_unit
                             : it != t.metadata.end()  ? it->second
                                                       : std::string();
    const std::optional<double> scale = gyr_unit_scale(unit);
    if (!scale)
      throw InputError::at_line(
          t.source, t.header_line,
          unit.empty() ? std::string("the gyroscope's unit is not given: state it with a '# gyr_unit: rad/s' "
                                     "(or deg/s) line or the reading option (--gyr-unit)")
                       : fmt::format("gyroscope unit '{}' is not rad/s or deg/s", unit));
    gyr_factor_ = *scale;
    head->metadata["gyr_unit"] = "rad/s";
  }

  const CsvTable& t_;
  const Session* head_ = nullptr;
  int mag_[3] = {-1, -1, -1}, acc_[3] = {-1, -1, -1}, enc_[3] = {-1, -1, -1}, gyr_[3] = {-1, -1, -1};
  int pos_ = -1, phase_ = -1, mount_ = -1, time_ = -1, pose_ = -1;
  ReferenceColumns ref_;
  double acc_factor_ = 1.0, gyr_factor_ = 1.0;
};

void refuse_no_readings(const Session& s) {
  if (s.readings.empty()) throw InputError::at_line(s.source, 0, "no readings (only a header)");
}

}  // namespace

void check_repeats_agree(const Session& s) {
  if (!s.has_platform) return;
  std::map<int, std::size_t> first;
  for (std::size_t r = 0; r < s.readings.size(); ++r) {
    auto [it, inserted] = first.try_emplace(s.readings[r].position, r);
    if (!inserted && (s.readings[it->second].enc_deg - s.readings[r].enc_deg).cwiseAbs().maxCoeff() > 1e-9)
      throw InputError::at_line(s.source, s.readings[r].line,
                                fmt::format("position {} has encoder angles different from its first reading "
                                            "on line {}",
                                            s.readings[r].position, s.readings[it->second].line));
    if (!inserted && s.readings[it->second].mounting != s.readings[r].mounting)
      throw InputError::at_line(s.source, s.readings[r].line,
                                fmt::format("position {} is in mounting {}, but its first reading on line {} "
                                            "is in mounting {}",
                                            s.readings[r].position, s.readings[r].mounting,
                                            s.readings[it->second].line, s.readings[it->second].mounting));
  }
}

Session session_from_csv(const CsvTable& t) {
  return session_from_csv(t, SessionReadOptions{});
}

Session session_from_csv(CsvTable t, const SessionReadOptions& options) {
  Session s;
  const SessionRowParser parser(t, options, &s);
  if (t.rows.empty()) refuse_no_readings(s);
  s.readings.reserve(t.rows.size());
  for (std::size_t r = 0; r < t.rows.size(); ++r) {
    const TableRow row(t, r);
    s.readings.push_back(parser.parse(row.row, r, s.readings.empty() ? nullptr : &s.readings.back()));
  }
  check_repeats_agree(s);
  return s;
}

struct SessionStreamReader::State {
  CsvStreamReader csv;
  Session head;
  std::optional<SessionRowParser> parser;
  std::vector<std::string_view> fields;
  std::size_t index = 0;
  Reading previous;
  State(const std::string& path, const SessionReadOptions& options) : csv(path) {
    parser.emplace(csv.table(), options, &head);
  }
};

SessionStreamReader::SessionStreamReader(const std::string& path, const SessionReadOptions& options)
    : state_(std::make_unique<State>(path, options)) {}
SessionStreamReader::~SessionStreamReader() = default;

const Session& SessionStreamReader::head() const {
  return state_->head;
}

bool SessionStreamReader::next(Reading& reading) {
  State& st = *state_;
  while (true) {
    std::size_t line = 0;
    if (st.csv.next_row(st.fields, line)) {
      reading = st.parser->parse(Row{st.fields, line}, st.index, st.index ? &st.previous : nullptr);
      ++st.index;
      st.previous.t_s = reading.t_s;
      st.previous.line = reading.line;
      return true;
    }
    if (!st.csv.read_block()) {
      if (st.index == 0) refuse_no_readings(st.head);
      return false;
    }
  }
}

std::size_t SessionStreamReader::rows_read() const {
  return state_->index;
}

Session read_session(const std::string& path) {
  return read_session(path, SessionReadOptions{});
}

Session read_session(const std::string& path, const SessionReadOptions& options) {
  SessionStreamReader reader(path, options);
  Session s = reader.head();
  Reading r;
  while (reader.next(r)) s.readings.push_back(std::move(r));
  check_repeats_agree(s);
  return s;
}

std::string format_number(double x) {
  return fmt::format("{}", x);
}

namespace {
/// A metadata key or value on one comment line: a newline (e.g. in a file name) or another control character
/// would end the line and make the file unreadable, so it is written escaped (\n, \xNN).
std::string one_line(const std::string& v) {
  std::string out;
  for (const char c : v) {
    const auto u = static_cast<unsigned char>(c);
    if (c == '\n')
      out += "\\n";
    else if (c == '\r')
      out += "\\r";
    else if (u < 0x20 || u == 0x7F)
      out += fmt::format("\\x{:02X}", u);
    else
      out += c;
  }
  return out;
}

void write_metadata(std::string& out, const std::map<std::string, std::string>& metadata) {
  for (const auto& [k, v] : metadata) out += fmt::format("# {}: {}\n", one_line(k), one_line(v));
}
}  // namespace

std::string session_to_csv(const Session& s) {
  std::string out;
  std::map<std::string, std::string> metadata = s.metadata;
  if (s.has_gyr) metadata["gyr_unit"] = "rad/s";  // Reading::gyr's unit
  write_metadata(out, metadata);
  const bool mountings = any_other_mounting(s.readings);
  // A platform-free session writes its phase column only when some row has a phase.
  const bool phases = s.has_platform || std::any_of(s.readings.begin(), s.readings.end(),
                                                    [](const Reading& r) { return !r.phase.empty(); });
  std::vector<std::string> cols;
  if (s.has_platform) cols = {"position", "phase"};
  if (!s.has_platform && phases) cols = {"phase"};
  if (mountings) cols.push_back("mounting");
  if (s.has_platform) cols.insert(cols.end(), {"enc_x_deg", "enc_y_deg", "enc_z_deg"});
  cols.insert(cols.end(), {"mag_x", "mag_y", "mag_z"});
  if (s.has_acc) cols.insert(cols.end(), {"acc_x", "acc_y", "acc_z"});
  if (s.has_gyr) cols.insert(cols.end(), {"gyr_x", "gyr_y", "gyr_z"});
  if (s.has_time) cols.push_back("t_s");
  if (s.has_pose) cols.push_back("pose");
  const int n_ref = s.reference == ReferenceForm::kEuler        ? 3
                    : s.reference == ReferenceForm::kQuaternion ? 4
                                                                : 0;
  for (int i = 0; i < n_ref; ++i) cols.push_back(n_ref == 3 ? kRefEuler[i] : kRefQuat[i]);
  out += fmt::format("{}\n", fmt::join(cols, ","));
  for (const Reading& r : s.readings) {
    if (s.has_platform) out += fmt::format("{},{},", r.position, r.phase);
    if (!s.has_platform && phases) out += fmt::format("{},", r.phase);
    if (mountings) out += fmt::format("{},", is_first_mounting(r.mounting) ? "0" : r.mounting);
    if (s.has_platform)
      out += fmt::format("{},{},{},", format_number(r.enc_deg.x()), format_number(r.enc_deg.y()),
                         format_number(r.enc_deg.z()));
    out +=
        fmt::format("{},{},{}", format_number(r.mag.x()), format_number(r.mag.y()), format_number(r.mag.z()));
    if (s.has_acc)
      out += fmt::format(",{},{},{}", format_number(r.acc.x()), format_number(r.acc.y()),
                         format_number(r.acc.z()));
    if (s.has_gyr)
      out += fmt::format(",{},{},{}", format_number(r.gyr.x()), format_number(r.gyr.y()),
                         format_number(r.gyr.z()));
    if (s.has_time) out += fmt::format(",{}", format_number(r.t_s));
    if (s.has_pose) out += fmt::format(",{}", r.pose);
    for (int i = 0; i < n_ref; ++i)
      out += r.has_reference ? fmt::format(",{}", format_number(r.reference_values[std::size_t(i)])) : ",";
    out += '\n';
  }
  return out;
}

Plan plan_from_csv(const CsvTable& t) {
  check_format(t, "compasscal-plan/1");
  Plan p;
  p.metadata = t.metadata;
  const int c_pos = require_column(t, "position", "a plan lists numbered positions");
  const int c_phase = t.column("phase");
  const int c_mount = t.column("mounting");
  int enc[3];
  for (int i = 0; i < 3; ++i) enc[i] = require_column(t, kEnc[i], "a plan gives the three encoder angles");
  if (t.rows.empty()) throw InputError::at_line(t.source, 0, "no positions (only a header)");
  std::set<int> seen;
  for (std::size_t r = 0; r < t.rows.size(); ++r) {
    PlanPosition pp;
    const TableRow row(t, r);
    pp.position = parse_int(t, row.row, c_pos);
    if (!seen.insert(pp.position).second)
      throw InputError::at_line(t.source, t.lines[r], fmt::format("position {} appears twice", pp.position));
    if (c_phase >= 0) pp.phase = t.rows[r][c_phase];
    pp.mounting = parse_mounting(t, row.row, c_mount);
    for (int i = 0; i < 3; ++i) pp.enc_deg[i] = parse_number(t, r, enc[i]);
    p.positions.push_back(std::move(pp));
  }
  return p;
}

Plan read_plan(const std::string& path) {
  return plan_from_csv(parse_csv(read_text(path), display_name(path)));
}

std::string plan_to_csv(const Plan& p) {
  std::string out;
  write_metadata(out, p.metadata);
  const bool mountings = any_other_mounting(p.positions);
  out += mountings ? "position,phase,mounting,enc_x_deg,enc_y_deg,enc_z_deg\n"
                   : "position,phase,enc_x_deg,enc_y_deg,enc_z_deg\n";
  for (const auto& pp : p.positions) {
    out += fmt::format("{},{},", pp.position, pp.phase);
    if (mountings) out += fmt::format("{},", is_first_mounting(pp.mounting) ? "0" : pp.mounting);
    out += fmt::format("{},{},{}\n", format_number(pp.enc_deg.x()), format_number(pp.enc_deg.y()),
                       format_number(pp.enc_deg.z()));
  }
  return out;
}

}  // namespace compasscal::io
