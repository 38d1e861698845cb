#pragma once
// The plan and session CSV files (docs/formats.md): "#" lines are comments or "# key: value" metadata, then a
// header row, then one row per reading. Numbers are written with the shortest text that round-trips exactly.

#include "compasscal/core/session.hpp"

#include <map>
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

/// A session from a CSV table: mag_x..z required; acc_* all or none; position, phase and enc_*_deg together.
Session session_from_csv(const CsvTable& table);
Session read_session(const std::string& path);
std::string session_to_csv(const Session& session);

Plan plan_from_csv(const CsvTable& table);
Plan read_plan(const std::string& path);
std::string plan_to_csv(const Plan& plan);

/// Shortest decimal text that parses back to exactly `x`.
std::string format_number(double x);

}  // namespace compasscal::io
