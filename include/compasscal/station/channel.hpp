#pragma once
// Where the station's lines come from and its commands go (docs/station.md, "Sources"): standard input
// ("-"), a file or FIFO (a path), a terminal device such as a pty (a path), a serial port through
// libserialport ("serial:/dev/ttyUSB0:115200", 8N1, no flow control), a TCP client ("tcp:HOST:PORT"). One
// interface: lines in, lines out (where the transport has a way back), with waits bounded by a timeout.

#include <chrono>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>

namespace compasscal::station {

/// A run that cannot go on (the stream lost, a controller that does not answer in time): the session is
/// left complete up to its last finished position. Bad data in the stream is io::InputError.
class StationError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Channel {
 public:
  /// The longest line accepted (a longer one is an error naming the source).
  static constexpr std::size_t kMaxLine = 65536;

  /// Opens a source by its spec. Throws io::InputError for a malformed spec or one that cannot be opened
  /// (a missing file, a port that does not exist, a connection refused), naming it.
  static std::unique_ptr<Channel> open(const std::string& spec);
  virtual ~Channel();
  Channel(const Channel&) = delete;
  Channel& operator=(const Channel&) = delete;

  /// The spec as given, for messages.
  const std::string& name() const { return name_; }
  /// Whether lines can be written back (a serial port, a terminal device, TCP; not a file or a pipe).
  bool writable() const { return writable_; }
  /// Whether the end of the input was reached (a file's end, a closed pipe or connection, a pty whose
  /// other side has gone).
  bool closed() const { return closed_; }

  /// The next complete line (its "\r\n" or "\n" removed) already read; false when none is.
  bool next_line(std::string& line);
  /// Writes one line and "\n". Throws StationError when it cannot.
  void write_line(const std::string& line);

  /// Waits until one of `channels` has input (or ends) or `timeout` passes, and reads what arrived into
  /// each one's buffer. Returns false on the timeout (or a signal). Throws io::InputError for a line longer
  /// than kMaxLine.
  static bool wait(std::span<Channel* const> channels, std::chrono::milliseconds timeout);

 protected:
  Channel(std::string name, int fd, bool writable, bool own_fd);
  void read_available();

 private:
  std::string name_;
  int fd_ = -1;
  bool writable_ = false;
  bool own_fd_ = false;
  bool closed_ = false;
  std::string buf_;
  std::size_t begin_ = 0;
  friend class SerialChannel;
};

/// Splits "tcp:HOST:PORT" into host and port; false when it is not of that form (port 1-65535).
bool parse_tcp_spec(const std::string& spec, std::string* host, int* port);

}  // namespace compasscal::station
