// compasscal apply: heading, pitch and roll of every reading of a session, streamed block by block (constant
// memory, usable in a pipe), the other columns passed through (docs/formats.md, "Apply output CSV").

#include "commands.hpp"

#include "compasscal/core/batch.hpp"
#include "compasscal/core/lag.hpp"
#include "compasscal/io/columns.hpp"
#include "compasscal/io/csv.hpp"
#include "compasscal/io/csv_stream.hpp"
#include "compasscal/io/errors.hpp"
#include "compasscal/io/files.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <deque>
#include <iterator>
#include <memory>
#include <optional>
#include <string_view>
#include <vector>

namespace compasscal::cli {

namespace {

const char* const kMag[] = {"mag_x", "mag_y", "mag_z"};
const char* const kAcc[] = {"acc_x", "acc_y", "acc_z"};
const char* const kOutColumns[] = {"heading_deg", "pitch_deg", "roll_deg"};

int find_column(const std::vector<std::string>& header, std::string_view name) {
  const auto it = std::find(header.begin(), header.end(), name);
  return it == header.end() ? -1 : int(it - header.begin());
}

/// Shortest round-trip text (as io::format_number), or `precision` digits after the point.
class NumberWriter {
 public:
  explicit NumberWriter(int precision)
      : precision_(precision), half_step_(precision >= 0 ? 0.5 * std::pow(10.0, -precision) : 0.0) {}
  void operator()(std::string& out, double x) const {
    // Never "-0" (nor "-0.000"): a zero, or a value that rounds to one, is written without a sign.
    if (x == 0.0 || std::fabs(x) < half_step_) x = 0.0;
    if (precision_ < 0)
      fmt::format_to(std::back_inserter(out), "{}", x);
    else
      fmt::format_to(std::back_inserter(out), "{:.{}f}", x, precision_);
  }
  /// A heading that would print as 360 once rounded is written as 0 (C4: [0, 360)).
  double heading(double deg) const { return precision_ >= 0 && deg >= 360.0 - half_step_ ? 0.0 : deg; }

 private:
  int precision_;
  double half_step_;  ///< half the last written digit's step: what rounds to zero (0 for the shortest text)
};

/// The columns of the magnetometer's and the accelerometer's outputs in a session's header.
struct SensorColumns {
  int mag[3] = {-1, -1, -1}, acc[3] = {-1, -1, -1};
  bool has_acc = false;
};

/// The sensor columns of `header`: the magnetometer's always, the accelerometer's all three or, with
/// `assume_level`, none.
SensorColumns find_sensor_columns(const std::vector<std::string>& header, const std::string& source,
                                  std::size_t header_line, bool assume_level) {
  SensorColumns s;
  int* mag = s.mag;
  int* acc = s.acc;
  int n_acc = 0;
  if (const std::string m = io::suggest_mapping(header); find_column(header, kMag[0]) < 0 && !m.empty())
    throw io::InputError::at_line(source, header_line,
                                  fmt::format("missing column 'mag_x' (every session has the magnetometer's "
                                              "raw output); the header's own names look like another "
                                              "tool's: map them with --columns {}",
                                              m));
  for (int i = 0; i < 3; ++i) {
    if ((mag[i] = find_column(header, kMag[i])) < 0)
      throw io::InputError::at_line(
          source, header_line,
          fmt::format("missing column '{}' (every session has the magnetometer's raw output)", kMag[i]));
    n_acc += (acc[i] = find_column(header, kAcc[i])) >= 0;
  }
  for (int i = 0; n_acc > 0 && n_acc < 3 && i < 3; ++i)
    if (acc[i] < 0)
      throw io::InputError::at_line(
          source, header_line,
          fmt::format("missing column '{}' (acc_x, acc_y and acc_z come together)", kAcc[i]));
  s.has_acc = n_acc == 3;
  if (!s.has_acc && !assume_level)
    throw io::InputError(
        fmt::format("{}: no accelerometer columns (acc_x, acc_y, acc_z): tilt cannot be "
                    "compensated; pass --assume-level for a compass held level",
                    source));
  return s;
}

/// The columns that are not sensor columns, in order: they pass through before the three angles. Their
/// header and the angles' goes to `out_header_out`.
std::vector<std::size_t> passed_columns(const std::vector<std::string>& header, const SensorColumns& s,
                                        const std::string& source, std::size_t header_line,
                                        std::string* out_header_out) {
  std::vector<std::size_t> pass;
  std::string& out_header = *out_header_out;
  const int* mag = s.mag;
  const int* acc = s.acc;
  const bool has_acc = s.has_acc;
  for (std::size_t c = 0; c < header.size(); ++c) {
    if (std::count(mag, mag + 3, int(c)) || (has_acc && std::count(acc, acc + 3, int(c)))) continue;
    if (std::find(std::begin(kOutColumns), std::end(kOutColumns), header[c]) != std::end(kOutColumns))
      throw io::InputError::at_line(
          source, header_line,
          fmt::format("column '{}' is one apply writes: rename it (or drop it) first", header[c]));
    pass.push_back(c);
    out_header += header[c];
    out_header += ',';
  }
  out_header += "heading_deg,pitch_deg,roll_deg\n";
  return pass;
}

/// The passed columns of one output row, each followed by a comma.
void append_passed(const std::vector<std::string_view>& fields, const std::vector<std::size_t>& pass,
                   std::string* out) {
  for (std::size_t c : pass) {
    *out += fields[c];
    *out += ',';
  }
}

/// The end of one output row: heading, pitch and roll.
void append_angles(const NumberWriter& number, const HeadingSolution& h, std::string* block_out) {
  std::string& block = *block_out;
  number(block, number.heading(h.heading_deg));
  block += ',';
  number(block, h.pitch_deg);
  block += ',';
  number(block, h.roll_deg);
  block += '\n';
}

/// The magnetometer's lag a calibration file records (quality.handheld.mag_lag_s, HH14); nullopt for a
/// built-in compass, a compass file or a calibration that did not see it.
std::optional<double> recorded_mag_lag(const std::string& cal_path) {
  std::string text;
  try {
    text = io::read_text(cal_path);
  } catch (const std::exception&) {
    return std::nullopt;  // a built-in compass's name
  }
  const nlohmann::json doc = nlohmann::json::parse(text, nullptr, false);
  const nlohmann::json* v = &doc;
  for (const char* key : {"quality", "handheld", "mag_lag_s"}) {
    if (!v->is_object() || !v->contains(key)) return std::nullopt;
    v = &(*v)[key];
  }
  return v->is_number() ? std::optional<double>(v->get<double>()) : std::nullopt;
}

/// The lag apply compensates (docs/formats.md, "Apply output CSV"): --mag-lag, else the calibration's, unless
/// --no-lag; 0 for none. Says on standard error what it does.
double lag_to_compensate(const std::string& cal_path, std::optional<double> given, bool off, bool has_time) {
  const std::optional<double> lag = given ? given : recorded_mag_lag(cal_path);
  if (off || !lag || *lag == 0.0) return 0.0;
  const char* whose = given ? "--mag-lag" : "the calibration's lag, quality.handheld.mag_lag_s";
  if (!has_time) {
    fmt::print(stderr,
               "compasscal: apply: the magnetometer's lag ({:.4f} s, {}) is not compensated: the session has "
               "no times (t_s)\n",
               *lag, whose);
    return 0.0;
  }
  fmt::print(stderr,
             "compasscal: apply: the magnetometer's readings taken at t {} {:.4f} s ({}), interpolated "
             "linearly in time; --no-lag to turn it off\n",
             *lag > 0 ? "+" : "-", std::abs(*lag), whose);
  return *lag;
}

/// The rows as they come out: passed columns and angles, in input order, each row's magnetometer at t + lag
/// where a lag is compensated (rows wait in `pending` until a later reading brackets it).
class RowWriter {
 public:
  RowWriter(const HeadingBatch& solver, const NumberWriter& number, bool has_acc, double lag_s)
      : solver_(solver), number_(number), has_acc_(has_acc) {
    if (lag_s != 0.0) shift_.emplace(lag_s);
  }
  bool shifting() const { return shift_.has_value(); }
  /// One row read: written at once, or held until its magnetometer reading at t + lag is known. False when
  /// its time is before the previous row's.
  bool add(const std::vector<std::string_view>& fields, const std::vector<std::size_t>& pass, double t,
           const Vec3& m, const Vec3& a, std::string* block) {
    if (!shift_) {
      append_passed(fields, pass, block);
      append_angles(number_, solve(m, a), block);
      ++rows_;
      return true;
    }
    if (!shift_->push(t, m)) return false;
    PendingRow& row = pending_.emplace_back();
    row.acc = a;
    append_passed(fields, pass, &row.passed);
    drain(block);
    return true;
  }
  /// The input ended: the rows still held, each with the nearest reading where none follows t + lag.
  void finish(std::string* block) {
    if (!shift_) return;
    shift_->finish();
    drain(block);
  }
  std::uint64_t rows() const { return rows_; }
  std::size_t outside() const { return shift_ ? shift_->outside() : 0; }

 private:
  HeadingSolution solve(const Vec3& m, const Vec3& a) const {
    return has_acc_ ? solver_.solve(m, a) : solver_.solve_level(m);
  }
  void drain(std::string* block) {
    Vec3 m;
    while (shift_->pop(&m)) {
      *block += pending_.front().passed;
      append_angles(number_, solve(m, pending_.front().acc), block);
      pending_.pop_front();
      ++rows_;
    }
  }
  struct PendingRow {
    std::string passed;
    Vec3 acc = Vec3::Zero();
  };
  const HeadingBatch& solver_;
  const NumberWriter& number_;
  bool has_acc_;
  std::optional<MagLagShift> shift_;
  std::deque<PendingRow> pending_;
  std::uint64_t rows_ = 0;
};

struct ApplyOptions {
  std::string cal;
  std::string input = "-";
  std::string out = "-";
  std::string stage = "all";
  SessionInput session;
  int precision = -1;
  bool assume_level = false;
  bool skip_bad = false;
  bool no_lag = false;
  std::optional<double> mag_lag;
};

/// The command: every row of the session out with its angles.
void run_apply(const ApplyOptions& o) {
  const Compass cal = load_compass(o.cal);
  o.session.check_against_calibration(o.cal);
  const io::SessionReadOptions read = o.session.read_options();
  const io::ColumnMapping& mapping = read.columns;
  const double acc_factor =
      read.acc_scale * (read.acc_convention == io::AccConvention::kGravity ? -1.0 : 1.0);
  io::CsvStreamReader in(o.input);
  const std::string source = in.table().source;
  const std::size_t header_line = in.table().header_line;
  io::check_format(in.table(), "compasscal-session/1");
  mapping.rename(in.header(), source, header_line);
  const std::vector<std::string>& header = in.table().header;

  const SensorColumns columns = find_sensor_columns(header, source, header_line, o.assume_level);
  const int* mag = columns.mag;
  const int* acc = columns.acc;
  const bool has_acc = columns.has_acc;
  std::string out_header;
  const std::vector<std::size_t> pass = passed_columns(header, columns, source, header_line, &out_header);

  const HeadingBatch solver(cal, *mag_stage_from_string(o.stage));
  const NumberWriter number(o.precision);
  io::AtomicStreamWriter out(o.out);
  ProgressBar bar(in.total_bytes(), o.out == "-", [](std::uint64_t done, std::uint64_t total) {
    return fmt::format("{:.1f} of {:.1f} MB", double(done) / 1e6, double(total) / 1e6);
  });
  const int t_col = find_column(header, "t_s");
  RowWriter writer(solver, number, has_acc, lag_to_compensate(o.cal, o.mag_lag, o.no_lag, t_col >= 0));
  std::string block = out_header;
  std::vector<std::string_view> fields;
  std::uint64_t skipped = 0;
  std::string first_skipped;
  while (in.read_block()) {
    while (true) {
      std::size_t line = 0;
      Vec3 m, a = Vec3::Zero();
      try {
        if (!in.next_row(fields, line)) break;
        for (int i = 0; i < 3; ++i)
          m[i] = io::parse_number(fields[std::size_t(mag[i])], source, line, kMag[i]);
        if (has_acc)
          for (int i = 0; i < 3; ++i)
            a[i] = acc_factor * io::parse_number(fields[std::size_t(acc[i])], source, line, kAcc[i]);
        const double t =
            writer.shifting() ? io::parse_number(fields[std::size_t(t_col)], source, line, "t_s") : 0.0;
        if (!writer.add(fields, pass, t, m, a, &block))
          throw io::InputError::at_line(source, line,
                                        "t_s is before the previous row's: the magnetometer's lag is "
                                        "compensated in time order (--no-lag applies without)");
      } catch (const io::InputError& e) {
        if (!o.skip_bad) throw;
        if (skipped++ == 0) first_skipped = e.what();
        continue;
      }
    }
    if (writer.rows() >
        0) {  // the header goes out with the first rows, so that a file of none writes nothing
      out.write(block);
      block.clear();
    }
    bar.update(in.bytes_read());
  }
  writer.finish(&block);
  if (writer.rows() > 0) out.write(block);
  bar.finish();
  const std::uint64_t rows = writer.rows();
  if (rows == 0)
    throw io::InputError::at_line(
        source, 0,
        skipped ? fmt::format("no readings ({} bad rows skipped; the first: {})", skipped, first_skipped)
                : std::string("no readings (only a header)"));
  out.commit();
  if (writer.outside() > 0)
    fmt::print(stderr,
               "compasscal: apply: {} row{} near the ends, with no reading at t + lag, took the nearest "
               "reading's magnetometer\n",
               writer.outside(), writer.outside() == 1 ? "" : "s");
  if (skipped > 0)
    fmt::print(stderr, "compasscal: apply: skipped {} bad row{} of {} (the first: {})\n", skipped,
               skipped == 1 ? "" : "s", rows + skipped, first_skipped);
}

}  // namespace

void add_apply(CLI::App& app) {
  auto o = std::make_shared<ApplyOptions>();
  CLI::App* sub = app.add_subcommand("apply", "Heading, pitch and roll of every reading with a calibration");
  sub->add_option("--cal", o->cal, "Calibration (compass file, JSON), or 'paper'")->required();
  sub->add_option("input", o->input, "Session file (CSV), or - for standard input")->capture_default_str();
  sub->add_option("--out", o->out, "Output file (CSV), or - for standard output")->capture_default_str();
  sub->add_option("--stage", o->stage, "Magnetometer correction: raw, bias, bias_scale or all")
      ->capture_default_str()
      ->check(CLI::IsMember({"raw", "bias", "bias_scale", "all"}));
  sub->add_flag("--assume-level", o->assume_level,
                "For a session without accelerometer columns: take pitch = roll = 0");
  add_session_input_options(sub, o->session);
  sub->add_option("--precision", o->precision,
                  "Digits after the decimal point of the output angles (default: the shortest exact text)")
      ->check(CLI::Range(0, 17));
  sub->add_flag("--no-lag", o->no_lag,
                "Do not shift the magnetometer's readings by their lag (the calibration's "
                "quality.handheld.mag_lag_s, or --mag-lag)");
  sub->add_option("--mag-lag", o->mag_lag,
                  "The magnetometer's lag behind the other columns, s (default: the calibration's): its "
                  "readings are taken at t + lag, interpolated in time; needs a t_s column");
  sub->add_flag("--skip-bad", o->skip_bad,
                "Skip rows that cannot be read (counted on standard error) instead of stopping at the first");
  sub->callback([o] { run_apply(*o); });
}

}  // namespace compasscal::cli
