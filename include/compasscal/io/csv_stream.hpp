#pragma once
// Reading a CSV file (the dialect of docs/formats.md) block by block, so that memory does not grow with the
// file: the metadata and header are read first (by parse_csv, so that their rules are the same), then the
// data rows are handed out one at a time from a buffer of one block.

#include "compasscal/io/csv.hpp"

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace compasscal::io {

class CsvStreamReader {
 public:
  /// The longest line accepted; a longer one is an error that --skip-bad cannot skip.
  static constexpr std::size_t kDefaultBlockBytes = std::size_t(1) << 20;

  /// Opens `path` ("-" for standard input) and reads the metadata and header. Throws InputError (cannot
  /// open, no header, a bad header).
  explicit CsvStreamReader(const std::string& path, std::size_t block_bytes = kDefaultBlockBytes);
  ~CsvStreamReader();
  CsvStreamReader(const CsvStreamReader&) = delete;
  CsvStreamReader& operator=(const CsvStreamReader&) = delete;

  /// Header, metadata, header line and source name (display_name of the path); no rows.
  const CsvTable& table() const { return table_; }
  CsvTable& table() { return table_; }
  /// Renames header columns (e.g. by a ColumnMapping) before rows are read.
  std::vector<std::string>& header() { return table_.header; }

  /// Reads the next block of input (what one read() returns, up to the block size; in a pipe, what has
  /// arrived), unless complete rows are still waiting in the buffer (those read with the header): they are
  /// handed out first, without waiting for more input. False at the end of input, when every row has been
  /// handed out.
  bool read_block();
  /// The next data row complete in the current block: its fields (valid until the next read_block) and its
  /// line number. False when the block has no more complete rows. A row with the wrong number of fields, a
  /// NUL byte, a byte that is not UTF-8 or a second byte-order mark throws InputError naming its line; the
  /// reader has then moved past it, so reading can go on.
  bool next_row(std::vector<std::string_view>& fields, std::size_t& line);

  /// Bytes read so far, and the input's size (0 when unknown, as for a pipe).
  std::uint64_t bytes_read() const { return bytes_read_; }
  std::uint64_t total_bytes() const { return total_bytes_; }

 private:
  bool fill();  // reads more into the buffer; false at end of input

  CsvTable table_;
  int fd_ = -1;
  bool own_fd_ = false;
  bool eof_ = false;
  std::string buf_;
  std::size_t begin_ = 0;  // first unread byte in buf_
  std::size_t end_ = 0;    // one past the last byte read into buf_
  std::size_t line_no_ = 0;
  std::uint64_t bytes_read_ = 0;
  std::uint64_t total_bytes_ = 0;
};

/// A session file read reading by reading (the same rules as read_session, which is built on it), so that
/// a caller can hold less than the whole file: the header's checks are done on construction, each row's as
/// it is read.
class SessionStreamReader {
 public:
  /// Opens `path` ("-" for standard input), reads its metadata and header and checks them as a session's.
  /// Throws InputError.
  SessionStreamReader(const std::string& path, const SessionReadOptions& options);
  ~SessionStreamReader();
  SessionStreamReader(const SessionStreamReader&) = delete;
  SessionStreamReader& operator=(const SessionStreamReader&) = delete;

  /// The session's source, metadata and flags (has_platform, has_acc, ...), with no readings.
  const Session& head() const;
  /// The next reading; false at the end of the file. Throws InputError naming the line of a bad row, and
  /// for a file with no readings at all. The platform's check that a position's repeats agree is the
  /// caller's (read_session does it).
  bool next(Reading& reading);
  /// Readings read so far.
  std::size_t rows_read() const;

 private:
  struct State;
  std::unique_ptr<State> state_;
};

}  // namespace compasscal::io
