#include "compasscal/io/csv_stream.hpp"

#include "compasscal/io/errors.hpp"
#include "compasscal/io/files.hpp"
#include "csv_dialect.hpp"

#include <fmt/format.h>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace compasscal::io {

CsvStreamReader::CsvStreamReader(const std::string& path, std::size_t block_bytes) {
  const std::string source = display_name(path);
  if (path == "-") {
    fd_ = STDIN_FILENO;
  } else {
    fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd_ < 0) throw InputError(fmt::format("{}: cannot open: {}", path, std::strerror(errno)));
    own_fd_ = true;
  }
  struct stat st {};
  if (::fstat(fd_, &st) == 0) {
    if (S_ISDIR(st.st_mode)) {
      if (own_fd_) ::close(fd_);
      throw InputError(fmt::format("{}: is a directory, not a file", path));
    }
    if (S_ISREG(st.st_mode)) total_bytes_ = std::uint64_t(st.st_size);
  }
  buf_.resize(block_bytes);
  // The metadata and header lines, then parse_csv on them alone: the header's rules are parse_csv's.
  table_.source = source;
  while (end_ - begin_ < 3 && fill()) {
  }
  if (std::string_view(buf_.data() + begin_, end_ - begin_).starts_with(detail::kByteOrderMark))
    begin_ += 3;  // a UTF-8 byte-order mark, as parse_csv skips it
  std::string preamble;
  while (true) {
    const void* nl = std::memchr(buf_.data() + begin_, '\n', end_ - begin_);
    if (nl == nullptr && fill()) continue;
    if (begin_ == end_) break;
    const std::size_t stop = nl ? std::size_t(static_cast<const char*>(nl) - buf_.data()) : end_;
    const std::string_view line(buf_.data() + begin_, stop - begin_);
    begin_ = nl ? stop + 1 : end_;
    ++line_no_;
    // Checked here, before parse_csv, which would skip a mark at the start of the preamble as the file's.
    detail::refuse_byte_order_mark(line, source, line_no_);
    preamble.append(line).push_back('\n');
    const std::string_view t = detail::trim(line);
    if (!t.empty() && t.front() != '#') break;  // the header
  }
  table_ = parse_csv(preamble, source);
}

CsvStreamReader::~CsvStreamReader() {
  if (own_fd_) ::close(fd_);
}

bool CsvStreamReader::fill() {
  if (eof_) return false;
  if (begin_ > 0) {
    std::memmove(buf_.data(), buf_.data() + begin_, end_ - begin_);
    end_ -= begin_;
    begin_ = 0;
  }
  if (end_ == buf_.size())
    throw InputError::at_line(table_.source, line_no_ + 1,
                              fmt::format("a line longer than {} bytes", buf_.size()));
  ssize_t n = 0;
  do {
    n = ::read(fd_, buf_.data() + end_, buf_.size() - end_);
  } while (n < 0 && errno == EINTR);
  if (n < 0) throw InputError(fmt::format("{}: read failed: {}", table_.source, std::strerror(errno)));
  if (n == 0) {
    eof_ = true;
    return false;
  }
  end_ += std::size_t(n);
  bytes_read_ += std::uint64_t(n);
  return true;
}

bool CsvStreamReader::read_block() {
  // Complete lines already in the buffer (those read with the header) are handed out before anything more
  // is read, so that in a slow pipe each row goes out as soon as it has arrived.
  if (std::memchr(buf_.data() + begin_, '\n', end_ - begin_) != nullptr) return true;
  // A line that fills the block up is an error (fill); otherwise read at least one byte or reach the end,
  // where a last line without its newline is still to be handed out.
  return fill() || begin_ < end_;
}

bool CsvStreamReader::next_row(std::vector<std::string_view>& fields, std::size_t& line) {
  while (begin_ < end_) {
    const void* nl_ptr = std::memchr(buf_.data() + begin_, '\n', end_ - begin_);
    if (nl_ptr == nullptr && !eof_) return false;  // the rest of this line is in the next block
    const std::size_t stop = nl_ptr ? std::size_t(static_cast<const char*>(nl_ptr) - buf_.data()) : end_;
    const std::string_view raw(buf_.data() + begin_, stop - begin_);
    const std::string_view text = detail::trim(raw);
    begin_ = nl_ptr ? stop + 1 : end_;
    ++line_no_;
    // The same rules as the whole-file reader: a row apply would pass through must be text compasscal reads.
    detail::refuse_byte_order_mark(raw, table_.source, line_no_);
    detail::refuse_non_text(raw, table_.source, line_no_);
    if (text.empty() || text.front() == '#') continue;
    fields.clear();
    std::size_t start = 0;
    while (true) {
      const std::size_t comma = text.find(',', start);
      fields.push_back(
          detail::trim(text.substr(start, comma == std::string_view::npos ? text.npos : comma - start)));
      if (comma == std::string_view::npos) break;
      start = comma + 1;
    }
    if (fields.size() != table_.header.size())
      throw InputError::at_line(
          table_.source, line_no_,
          fmt::format("{} fields, but the header has {} columns", fields.size(), table_.header.size()));
    line = line_no_;
    return true;
  }
  return false;
}

}  // namespace compasscal::io
