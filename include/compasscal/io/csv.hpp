#pragma once
// The plan and session CSV files (docs/formats.md): "#" lines are comments or "# key: value" metadata, then a
// header row, then one row per reading. Numbers are written with the shortest text that round-trips exactly.

#include "compasscal/core/session.hpp"
#include "compasscal/io/columns.hpp"

#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace compasscal::io {

/// A parsed CSV table with the source line of every row, for messages.
struct CsvTable {
  std::string source;
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  std::vector<std::size_t> lines;
  std::size_t header_line = 0;  ///< line of the header row, 0 when not read from text
  std::map<std::string, std::string> metadata;

  /// Index of a column, or -1.
  int column(const std::string& name) const;
};

/// Parses CSV text; `source` names the file in messages. Throws InputError.
CsvTable parse_csv(const std::string& text, const std::string& source);

/// Strict number parsing: the whole field must be a finite number. Throws InputError naming the column.
double parse_number(const CsvTable& t, std::size_t row, int col);
/// The same for one field's text, `line` of `source`, in `column`.
double parse_number(std::string_view field, const std::string& source, std::size_t line,
                    std::string_view column);

/// Throws InputError when the table's "# format:" metadata names a format other than `expected` (a later,
/// incompatible format is refused, not misread); a table without one passes.
void check_format(const CsvTable& t, const std::string& expected);

/// What an accelerometer reports (docs/conventions.md C7): compasscal's raw accelerometer output is a
/// specific force (-1 g on z when level, z down); many libraries report the gravity vector instead (+1 g on
/// the axis pointing down, -1 g on the one pointing up), the same numbers with the sign turned.
enum class AccConvention { kSpecificForce, kGravity };

/// How a session file "as it comes" is read (docs/formats.md, "Session files from other tools"): its own
/// column names, the accelerometer's unit and convention, the magnetometer's unit as a label. The defaults
/// read compasscal's own files unchanged.
struct SessionReadOptions {
  ColumnMapping columns;  ///< the file's names for compasscal's columns, applied to the header first
  /// Each acc_* value is multiplied by this on reading: 1 for a file in g (or in LSB), 1 / 9.80665 for a file
  /// in m/s^2 (acc_unit_scale), so that the accelerometer's raw output is in g.
  double acc_scale = 1.0;
  /// kGravity: each acc_* value is negated on reading, turning the gravity vector into the specific force.
  AccConvention acc_convention = AccConvention::kSpecificForce;
  /// The magnetometer's unit (uT, gauss, counts, ...): a label only, kept as the session's "mag_unit"
  /// metadata; no field range is assumed of any unit. Empty: the file's "# mag_unit:" line, if any.
  std::string mag_unit;
  /// The unit of the gyr_* columns: "rad/s" or "deg/s"; empty: the file's "# gyr_unit:" line. A session with
  /// gyroscope columns and neither is refused (a rate read in the wrong unit is 57 x wrong).
  std::string gyr_unit;
};

/// The factor that takes an accelerometer unit to g: "g" 1, "m/s2" (or "m/s^2") 1 / 9.80665 (standard
/// gravity); nullopt for another name.
std::optional<double> acc_unit_scale(const std::string& unit);
/// "specific-force" or "gravity"; nullopt for another name.
std::optional<AccConvention> acc_convention_from_string(const std::string& name);
const char* to_string(AccConvention convention);
/// The factor that takes a gyroscope unit to rad/s: "rad/s" 1, "deg/s" pi / 180; nullopt for another name.
std::optional<double> gyr_unit_scale(const std::string& unit);

/// A session from a CSV table: mag_x..z required; acc_* all or none; position, phase and enc_*_deg together;
/// t_s (finite, non-decreasing) and pose (empty or one of kPoseNames) optional.
Session session_from_csv(const CsvTable& table);
/// The same after the options (`table` is taken by value: its header is renamed by the mapping).
Session session_from_csv(CsvTable table, const SessionReadOptions& options);
Session read_session(const std::string& path);
/// Throws InputError when rows sharing a position (repeats at one platform position) differ in their
/// encoder angles or mounting; a session without a platform passes. read_session and session_from_csv
/// check it; a caller of SessionStreamReader (csv_stream.hpp) calls it on what it collected.
void check_repeats_agree(const Session& session);
Session read_session(const std::string& path, const SessionReadOptions& options);
std::string session_to_csv(const Session& session);

Plan plan_from_csv(const CsvTable& table);
Plan read_plan(const std::string& path);
std::string plan_to_csv(const Plan& plan);

/// Shortest decimal text that parses back to exactly `x`.
std::string format_number(double x);

}  // namespace compasscal::io
