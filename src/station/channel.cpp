#include "compasscal/station/channel.hpp"

#include "compasscal/io/errors.hpp"

#include <fmt/format.h>
#include <libserialport.h>

#include <fcntl.h>
#include <netdb.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <cstring>
#include <vector>

namespace compasscal::station {

using io::InputError;

Channel::Channel(std::string name, int fd, bool writable, bool own_fd)
    : name_(std::move(name)), fd_(fd), writable_(writable), own_fd_(own_fd) {}

Channel::~Channel() {
  if (own_fd_ && fd_ >= 0) ::close(fd_);
}

bool Channel::next_line(std::string& line) {
  const std::size_t nl = buf_.find('\n', begin_);
  if (nl == std::string::npos) {
    if (begin_ > 0) {
      buf_.erase(0, begin_);
      begin_ = 0;
    }
    // At the end of the input a last line without its newline still counts.
    if (closed_ && !buf_.empty()) {
      line = std::move(buf_);
      buf_.clear();
      if (!line.empty() && line.back() == '\r') line.pop_back();
      return true;
    }
    return false;
  }
  line.assign(buf_, begin_, nl - begin_);
  if (!line.empty() && line.back() == '\r') line.pop_back();
  begin_ = nl + 1;
  return true;
}

void Channel::write_line(const std::string& line) {
  if (!writable_)
    throw StationError(fmt::format("{}: cannot send '{}': the source is read-only", name_, line));
  const std::string out = line + "\n";
  std::size_t done = 0;
  while (done < out.size()) {
    const ssize_t n = ::write(fd_, out.data() + done, out.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
      pollfd p{fd_, POLLOUT, 0};
      if (::poll(&p, 1, 5000) <= 0)
        throw StationError(fmt::format("{}: cannot send '{}': the device takes no data", name_, line));
      continue;
    }
    if (n < 0) throw StationError(fmt::format("{}: cannot send '{}': {}", name_, line, std::strerror(errno)));
    done += std::size_t(n);
  }
}

void Channel::read_available() {
  char block[8192];
  while (true) {
    const ssize_t n = ::read(fd_, block, sizeof block);
    if (n > 0) {
      buf_.append(block, std::size_t(n));
      if (buf_.size() - begin_ > kMaxLine && buf_.find('\n', begin_) == std::string::npos)
        throw InputError(fmt::format("{}: a line longer than {} bytes", name_, kMaxLine));
      if (std::size_t(n) < sizeof block) return;
      continue;
    }
    if (n == 0 || (n < 0 && errno == EIO)) {  // EIO: a pty whose other side has closed
      closed_ = true;
      return;
    }
    if (errno == EINTR) continue;
    if (errno == EAGAIN || errno == EWOULDBLOCK) return;
    closed_ = true;
    return;
  }
}

bool Channel::wait(std::span<Channel* const> channels, std::chrono::milliseconds timeout) {
  std::vector<pollfd> fds;
  for (Channel* c : channels) fds.push_back({c->closed_ ? -1 : c->fd_, POLLIN, 0});
  const int r = ::poll(fds.data(), nfds_t(fds.size()), int(timeout.count()));
  if (r <= 0) return false;
  for (std::size_t i = 0; i < fds.size(); ++i)
    if (fds[i].revents & (POLLIN | POLLHUP | POLLERR)) channels[i]->read_available();
  return true;
}

bool parse_tcp_spec(const std::string& spec, std::string* host, int* port) {
  if (!spec.starts_with("tcp:")) return false;
  const std::string rest = spec.substr(4);
  const std::size_t colon = rest.rfind(':');
  if (colon == std::string::npos || colon == 0) return false;
  const std::string p = rest.substr(colon + 1);
  int v = 0;
  auto [end, ec] = std::from_chars(p.data(), p.data() + p.size(), v);
  if (ec != std::errc() || end != p.data() + p.size() || p.empty() || v < 1 || v > 65535) return false;
  *host = rest.substr(0, colon);
  *port = v;
  return true;
}

namespace {

void set_nonblocking(int fd) {
  const int flags = ::fcntl(fd, F_GETFL);
  if (flags >= 0) ::fcntl(fd, F_SETFL, flags | O_NONBLOCK);
}

/// A terminal device in raw mode (a pty; a serial port libserialport does not know).
void make_raw(int fd, int baud, const std::string& name) {
  termios t{};
  if (::tcgetattr(fd, &t) != 0)
    throw InputError(fmt::format("{}: not a terminal device: {}", name, std::strerror(errno)));
  ::cfmakeraw(&t);
  if (baud > 0) {
    const speed_t s = baud == 9600     ? B9600
                      : baud == 19200  ? B19200
                      : baud == 38400  ? B38400
                      : baud == 57600  ? B57600
                      : baud == 230400 ? B230400
                      : baud == 460800 ? B460800
                      : baud == 921600 ? B921600
                                       : B115200;
    ::cfsetspeed(&t, s);
  }
  t.c_cflag |= CLOCAL | CREAD;
  ::tcsetattr(fd, TCSANOW, &t);
  ::tcflush(fd, TCIFLUSH);  // what arrived before this run is not this run's
}

class FdChannel final : public Channel {
 public:
  FdChannel(std::string name, int fd, bool writable, bool own)
      : Channel(std::move(name), fd, writable, own) {}
};

}  // namespace

class SerialChannel final : public Channel {
 public:
  SerialChannel(std::string name, sp_port* port, int fd)
      : Channel(std::move(name), fd, true, false), port_(port) {}
  ~SerialChannel() override {
    sp_close(port_);
    sp_free_port(port_);
  }

 private:
  sp_port* port_;
};

namespace {

std::unique_ptr<Channel> open_serial(const std::string& spec) {
  // serial:DEVICE:BAUD
  const std::string rest = spec.substr(7);
  const std::size_t colon = rest.rfind(':');
  int baud = 0;
  if (colon != std::string::npos) {
    const std::string b = rest.substr(colon + 1);
    auto [end, ec] = std::from_chars(b.data(), b.data() + b.size(), baud);
    if (ec != std::errc() || end != b.data() + b.size() || b.empty() || baud < 50 || baud > 4000000)
      throw InputError(
          fmt::format("{}: '{}' is not a baud rate (serial:DEVICE:BAUD, e.g. "
                      "serial:/dev/ttyUSB0:115200)",
                      spec, b));
  } else {
    throw InputError(fmt::format("{}: expected serial:DEVICE:BAUD (e.g. serial:/dev/ttyUSB0:115200)", spec));
  }
  const std::string device = rest.substr(0, colon);
  sp_port* port = nullptr;
  if (sp_get_port_by_name(device.c_str(), &port) == SP_OK) {
    if (sp_open(port, SP_MODE_READ_WRITE) != SP_OK) {
      char* m = sp_last_error_message();
      const std::string why = m ? m : "cannot open";
      sp_free_error_message(m);
      sp_free_port(port);
      throw InputError(fmt::format("{}: cannot open the serial port: {}", spec, why));
    }
    if (sp_set_baudrate(port, baud) != SP_OK || sp_set_bits(port, 8) != SP_OK ||
        sp_set_parity(port, SP_PARITY_NONE) != SP_OK || sp_set_stopbits(port, 1) != SP_OK ||
        sp_set_flowcontrol(port, SP_FLOWCONTROL_NONE) != SP_OK) {
      char* m = sp_last_error_message();
      const std::string why = m ? m : "cannot configure";
      sp_free_error_message(m);
      sp_close(port);
      sp_free_port(port);
      throw InputError(fmt::format("{}: cannot set {} baud 8N1: {}", spec, baud, why));
    }
    sp_flush(port, SP_BUF_INPUT);
    int fd = -1;
    sp_get_port_handle(port, &fd);
    set_nonblocking(fd);
    return std::make_unique<SerialChannel>(spec, port, fd);
  }
  // libserialport knows the ports the kernel lists (sysfs); a pty is not one of them but is a terminal all
  // the same.
  const int fd = ::open(device.c_str(), O_RDWR | O_NOCTTY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0)
    throw InputError(fmt::format("{}: cannot open the serial port: {}", spec, std::strerror(errno)));
  try {
    make_raw(fd, baud, spec);
  } catch (...) {
    ::close(fd);
    throw;
  }
  return std::make_unique<FdChannel>(spec, fd, true, true);
}

std::unique_ptr<Channel> open_tcp(const std::string& spec) {
  std::string host;
  int port = 0;
  if (!parse_tcp_spec(spec, &host, &port))
    throw InputError(fmt::format("{}: expected tcp:HOST:PORT with a port from 1 to 65535", spec));
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* res = nullptr;
  if (const int e = ::getaddrinfo(host.c_str(), std::to_string(port).c_str(), &hints, &res); e != 0)
    throw InputError(fmt::format("{}: cannot resolve '{}': {}", spec, host, ::gai_strerror(e)));
  int fd = -1, err = 0;
  for (addrinfo* a = res; a; a = a->ai_next) {
    fd = ::socket(a->ai_family, a->ai_socktype | SOCK_CLOEXEC, a->ai_protocol);
    if (fd < 0) continue;
    if (::connect(fd, a->ai_addr, a->ai_addrlen) == 0) break;
    err = errno;
    ::close(fd);
    fd = -1;
  }
  ::freeaddrinfo(res);
  if (fd < 0) throw InputError(fmt::format("{}: cannot connect: {}", spec, std::strerror(err)));
  set_nonblocking(fd);
  return std::make_unique<FdChannel>(spec, fd, true, true);
}

}  // namespace

std::unique_ptr<Channel> Channel::open(const std::string& spec) {
  if (spec.empty()) throw InputError("empty source (give -, a file, serial:DEVICE:BAUD or tcp:HOST:PORT)");
  if (spec == "-") {
    set_nonblocking(STDIN_FILENO);
    return std::make_unique<FdChannel>("<stdin>", STDIN_FILENO, false, false);
  }
  if (spec.starts_with("serial:")) return open_serial(spec);
  if (spec.starts_with("tcp:")) return open_tcp(spec);
  struct stat st {};
  if (::stat(spec.c_str(), &st) != 0)
    throw InputError(fmt::format("{}: cannot open: {}", spec, std::strerror(errno)));
  if (S_ISDIR(st.st_mode)) throw InputError(fmt::format("{}: is a directory, not a source", spec));
  if (S_ISCHR(st.st_mode)) {  // a terminal device: both ways
    const int fd = ::open(spec.c_str(), O_RDWR | O_NOCTTY | O_CLOEXEC | O_NONBLOCK);
    if (fd < 0) throw InputError(fmt::format("{}: cannot open: {}", spec, std::strerror(errno)));
    if (::isatty(fd)) {
      try {
        make_raw(fd, 0, spec);
      } catch (...) {
        ::close(fd);
        throw;
      }
      return std::make_unique<FdChannel>(spec, fd, true, true);
    }
    return std::make_unique<FdChannel>(spec, fd, false, true);
  }
  // A file or a FIFO (opening a FIFO waits for its writer, as a shell's < does).
  const int fd = ::open(spec.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw InputError(fmt::format("{}: cannot open: {}", spec, std::strerror(errno)));
  set_nonblocking(fd);
  return std::make_unique<FdChannel>(spec, fd, false, true);
}

}  // namespace compasscal::station
