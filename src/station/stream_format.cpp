#include "stream_format.hpp"

#include "compasscal/io/errors.hpp"

#include <fmt/format.h>

namespace compasscal::station {

namespace {
std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}
bool starts_word(std::string_view s, std::string_view word) {
  return s.starts_with(word) && (s.size() == word.size() || s[word.size()] == ' ');
}
}  // namespace

LineKind classify_line(std::string_view line) {
  const std::string_view t = trim(line);
  if (t.empty()) return LineKind::kBlank;
  if (t.front() == '#') return LineKind::kComment;
  if (starts_word(t, "AT") || starts_word(t, "MOUNTED") || starts_word(t, "ERROR")) return LineKind::kReply;
  const char c = t.front();
  if ((c >= '0' && c <= '9') || c == '-' || c == '+' || c == '.') return LineKind::kData;
  return LineKind::kOther;
}

StreamFormat::StreamFormat(const std::string& text, const io::SessionReadOptions& options,
                           const std::string& source, std::size_t line)
    : source_(source) {
  // The header's rules are a session file's (parse_csv), its names mapped as calibrate maps them.
  io::CsvTable t = io::parse_csv(text + "\n", source);
  t.header_line = line;
  names_ = t.header;  // messages name the device's own columns
  options.columns.rename(t.header, source, line);
  if (t.column("mag_x") < 0)
    if (const std::string m = io::suggest_mapping(t.header); !m.empty())
      throw io::InputError::at_line(
          source, line,
          fmt::format("missing column 'mag_x'; the header's own names look like another tool's: map them "
                      "with the column mapping {}",
                      m));
  const char* mag[] = {"mag_x", "mag_y", "mag_z"};
  const char* acc[] = {"acc_x", "acc_y", "acc_z"};
  const char* enc[] = {"enc_x_deg", "enc_y_deg", "enc_z_deg"};
  int n_enc = 0;
  for (int i = 0; i < 3; ++i) {
    mag_[i] = t.column(mag[i]);
    acc_[i] = t.column(acc[i]);
    enc_[i] = t.column(enc[i]);
    if (mag_[i] < 0)
      throw io::InputError::at_line(source, line,
                                    fmt::format("missing column '{}' (the stream carries the magnetometer's "
                                                "raw output: mag_x, mag_y, mag_z)",
                                                mag[i]));
    if (acc_[i] < 0)
      throw io::InputError::at_line(source, line,
                                    fmt::format("missing column '{}' (the station calibrates the "
                                                "accelerometer too: acc_x, acc_y, acc_z)",
                                                acc[i]));
    n_enc += enc_[i] >= 0;
  }
  if (n_enc > 0 && n_enc < 3)
    for (int i = 0; i < 3; ++i)
      if (enc_[i] < 0)
        throw io::InputError::at_line(
            source, line,
            fmt::format("missing column '{}' (the encoder columns come all three or none)", enc[i]));
  time_ = t.column("t_s");
  columns_ = t.header.size();
  acc_factor_ = options.acc_scale * (options.acc_convention == io::AccConvention::kGravity ? -1.0 : 1.0);
  header_text_ = std::string(trim(text));
}

StreamReading StreamFormat::parse(std::string_view text, std::size_t line) const {
  std::vector<std::string_view> f;
  const std::string_view all = trim(text);
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = all.find(',', start);
    f.push_back(trim(all.substr(start, comma == std::string_view::npos ? all.npos : comma - start)));
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  if (f.size() != columns_)
    throw io::InputError::at_line(
        source_, line, fmt::format("{} fields, but the header has {} columns", f.size(), columns_));
  StreamReading r;
  r.line = line;
  auto num = [&](int c) {
    return io::parse_number(f[std::size_t(c)], source_, line, names_[std::size_t(c)]);
  };
  for (int i = 0; i < 3; ++i) {
    r.mag[i] = num(mag_[i]);
    r.acc[i] = acc_factor_ * num(acc_[i]);
  }
  if (has_enc()) {
    r.has_enc = true;
    for (int i = 0; i < 3; ++i) r.enc_deg[i] = num(enc_[i]);
  }
  if (time_ >= 0) r.t_s = num(time_);
  return r;
}

}  // namespace compasscal::station
