// compasscal apply: heading, pitch and roll of every reading of a session, streamed block by block (constant
// memory, usable in a pipe), the other columns passed through (docs/formats.md, "Apply output CSV").

#include "commands.hpp"

#include "compasscal/core/batch.hpp"
#include "compasscal/io/columns.hpp"
#include "compasscal/io/csv.hpp"
#include "compasscal/io/csv_stream.hpp"
#include "compasscal/io/errors.hpp"
#include "compasscal/io/files.hpp"

#include <fmt/format.h>

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <iterator>
#include <memory>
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

/// One output row: the passed columns, then heading, pitch and roll.
void append_row(const std::vector<std::string_view>& fields, const std::vector<std::size_t>& pass,
                const NumberWriter& number, const HeadingSolution& h, std::string* block_out) {
  std::string& block = *block_out;
  for (std::size_t c : pass) {
    block += fields[c];
    block += ',';
  }
  number(block, number.heading(h.heading_deg));
  block += ',';
  number(block, h.pitch_deg);
  block += ',';
  number(block, h.roll_deg);
  block += '\n';
}

}  // namespace

void add_apply(CLI::App& app) {
  struct Opts {
    std::string cal;
    std::string input = "-";
    std::string out = "-";
    std::string stage = "all";
    SessionInput session;
    int precision = -1;
    bool assume_level = false;
    bool skip_bad = false;
  };
  auto o = std::make_shared<Opts>();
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
  sub->add_flag("--skip-bad", o->skip_bad,
                "Skip rows that cannot be read (counted on standard error) instead of stopping at the first");
  sub->callback([o] {
    const Compass cal = load_compass(o->cal);
    o->session.check_against_calibration(o->cal);
    const io::SessionReadOptions read = o->session.read_options();
    const io::ColumnMapping& mapping = read.columns;
    const double acc_factor =
        read.acc_scale * (read.acc_convention == io::AccConvention::kGravity ? -1.0 : 1.0);
    io::CsvStreamReader in(o->input);
    const std::string source = in.table().source;
    const std::size_t header_line = in.table().header_line;
    io::check_format(in.table(), "compasscal-session/1");
    mapping.rename(in.header(), source, header_line);
    const std::vector<std::string>& header = in.table().header;

    const SensorColumns columns = find_sensor_columns(header, source, header_line, o->assume_level);
    const int* mag = columns.mag;
    const int* acc = columns.acc;
    const bool has_acc = columns.has_acc;
    std::string out_header;
    const std::vector<std::size_t> pass = passed_columns(header, columns, source, header_line, &out_header);

    const HeadingBatch solver(cal, *mag_stage_from_string(o->stage));
    const NumberWriter number(o->precision);
    io::AtomicStreamWriter out(o->out);
    ProgressBar bar(in.total_bytes(), o->out == "-", [](std::uint64_t done, std::uint64_t total) {
      return fmt::format("{:.1f} of {:.1f} MB", double(done) / 1e6, double(total) / 1e6);
    });
    std::string block = out_header;
    std::vector<std::string_view> fields;
    std::uint64_t rows = 0, skipped = 0;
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
        } catch (const io::InputError& e) {
          if (!o->skip_bad) throw;
          if (skipped++ == 0) first_skipped = e.what();
          continue;
        }
        const HeadingSolution h = has_acc ? solver.solve(m, a) : solver.solve_level(m);
        append_row(fields, pass, number, h, &block);
        ++rows;
      }
      if (rows > 0) {  // the header goes out with the first rows, so that a file of none writes nothing
        out.write(block);
        block.clear();
      }
      bar.update(in.bytes_read());
    }
    bar.finish();
    if (rows == 0)
      throw io::InputError::at_line(
          source, 0,
          skipped ? fmt::format("no readings ({} bad rows skipped; the first: {})", skipped, first_skipped)
                  : std::string("no readings (only a header)"));
    out.commit();
    if (skipped > 0)
      fmt::print(stderr, "compasscal: apply: skipped {} bad row{} of {} (the first: {})\n", skipped,
                 skipped == 1 ? "" : "s", rows + skipped, first_skipped);
  });
}

}  // namespace compasscal::cli
