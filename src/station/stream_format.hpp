#pragma once
// The lines of a station's stream (docs/station.md, "The stream"): a header of column names, then one
// reading per line in the session CSV's columns (docs/formats.md) — mag_x..z and acc_x..z required,
// enc_x_deg..enc_z_deg and t_s optional, other columns ignored — read with the column mapping and units
// that `calibrate` takes (io::SessionReadOptions: --columns, --acc-unit, --acc-convention). Between them,
// the controller's replies of the line protocol (AT, MOUNTED, ERROR) and "#" comments.

#include "compasscal/core/rotation.hpp"
#include "compasscal/io/csv.hpp"

#include <cstddef>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

namespace compasscal::station {

/// One reading of the stream, the accelerometer already in compasscal's unit and convention.
struct StreamReading {
  bool has_enc = false;
  Vec3 enc_deg = Vec3::Zero();
  Vec3 mag = Vec3::Zero();
  Vec3 acc = Vec3::Zero();
  double t_s = std::numeric_limits<double>::quiet_NaN();  ///< NaN without a t_s column
  std::size_t line = 0;                                   ///< line of the stream
};

/// What a line of the stream is.
enum class LineKind { kBlank, kComment, kReply, kData, kOther };
/// kReply: AT, MOUNTED, ERROR (the line protocol's replies, docs/station.md); kData: a line that starts
/// like a number; kOther: anything else (a header, or garbage).
LineKind classify_line(std::string_view line);

class StreamFormat {
 public:
  StreamFormat() = default;
  /// The header line `text` at `line` of `source`, renamed by options.columns. Throws io::InputError as a
  /// session file's header would (a missing or mapped column, with the mapping to give for another tool's
  /// names), and for a stream without the accelerometer (the station calibrates with it).
  StreamFormat(const std::string& text, const io::SessionReadOptions& options, const std::string& source,
               std::size_t line);

  bool valid() const { return !header_text_.empty(); }
  bool has_enc() const { return enc_[0] >= 0; }
  bool has_time() const { return time_ >= 0; }
  /// The header as it came (to recognise it when the device repeats it).
  const std::string& header_text() const { return header_text_; }

  /// One data line. Throws io::InputError naming the source, line and column (a wrong field count, a
  /// field that is not a finite number).
  StreamReading parse(std::string_view text, std::size_t line) const;

 private:
  std::string source_;
  std::string header_text_;
  std::size_t columns_ = 0;
  int mag_[3] = {-1, -1, -1}, acc_[3] = {-1, -1, -1}, enc_[3] = {-1, -1, -1};
  int time_ = -1;
  std::vector<std::string> names_;
  double acc_factor_ = 1.0;
};

}  // namespace compasscal::station
