#pragma once
// Column names of a session file that differ from compasscal's (`--columns mag_x=mx,mag_y=my,...`): a
// mapping from the names compasscal reads (docs/formats.md, session CSV) to the file's own, applied to a
// header before it is read, so that every reader of sessions can take it.

#include <cstddef>
#include <string>
#include <utility>
#include <vector>

namespace compasscal::io {

/// For a header without mag_x..z: a mapping of the header's own names that look like another tool's sensor
/// columns (mx, magX, mag.x, Mag_X, hx, ...; ax, accX, accel_x, ...), as
/// "mag_x=mx,mag_y=my,mag_z=mz[,acc_x=ax, acc_y=ay,acc_z=az]", or "" when the header has no such three
/// magnetometer columns.
std::string suggest_mapping(const std::vector<std::string>& header);

class ColumnMapping {
 public:
  /// The names a mapping may set: mag_x, mag_y, mag_z, acc_x, acc_y, acc_z, position, phase, enc_x_deg,
  /// enc_y_deg, enc_z_deg, mounting, t_s, pose.
  static const std::vector<std::string>& known_names();

  /// Parses "NAME=COLUMN[,NAME=COLUMN...]" (spaces around names trimmed; "" is the empty mapping). Throws
  /// InputError for an unknown NAME, a NAME or COLUMN given twice, or a malformed entry.
  static ColumnMapping parse(const std::string& spec);

  /// Renames, in `header`, each mapped COLUMN to its NAME. Throws InputError at `header_line` of `source`
  /// when a mapped COLUMN is not in the header, or when NAME is itself a column of the header (the file
  /// would then have it twice).
  void rename(std::vector<std::string>& header, const std::string& source, std::size_t header_line) const;

  bool empty() const { return entries_.empty(); }
  /// (NAME, COLUMN) pairs in the order given.
  const std::vector<std::pair<std::string, std::string>>& entries() const { return entries_; }

 private:
  std::vector<std::pair<std::string, std::string>> entries_;
};

}  // namespace compasscal::io
