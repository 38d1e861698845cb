#include "compasscal/station/sim_device.hpp"

#include "compasscal/io/csv.hpp"
#include "compasscal/io/errors.hpp"
#include "compasscal/station/channel.hpp"

#include <fmt/format.h>

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <deque>
#include <optional>
#include <sstream>

namespace compasscal::station {

using io::InputError;

bool SimDeviceOptions::validate(std::string* error) const {
  if (!(std::isfinite(speed) && speed > 0.0 && speed <= 100000.0)) {
    if (error) *error = "the speed must be a number in (0, 100000]";
    return false;
  }
  if (!fault.empty() && fault != "silent" && fault != "garbage") {
    if (error) *error = "the fault must be silent or garbage";
    return false;
  }
  return true;
}

namespace {

using Clock = std::chrono::steady_clock;
constexpr const char* kHeader = "enc_x_deg,enc_y_deg,enc_z_deg,mag_x,mag_y,mag_z,acc_x,acc_y,acc_z,t_s";
constexpr std::size_t kMaxQueued = 1 << 16;  // readings beyond this are dropped (a station not reading)

void set_nonblocking(int fd) {
  const int flags = ::fcntl(fd, F_GETFL);
  if (flags >= 0) ::fcntl(fd, F_SETFL, flags | O_NONBLOCK);
}

class Device {
 public:
  Device(const Compass& truth, const StationSimOptions& sim, const SimDeviceOptions& o)
      : sim_(truth, sim), rate_(sim.rate_hz), o_(o) {}

  void serve(const std::function<void(const std::string&)>& ready) {
    open_endpoint(ready);
    start_ = Clock::now();
    auto last_header = Clock::now() - std::chrono::seconds(10);
    while (!(o_.stop && o_.stop->load())) {
      if (fd_ < 0) accept_client();
      const double now = sim_time();
      // Every reading due by now (at most a wall second's worth at once: a device stalled for longer, e.g.
      // stopped, does not flood its station when it goes on).
      std::int64_t due = std::int64_t(std::floor(now * rate_));
      const auto burst = std::int64_t(std::ceil(rate_ * std::max(1.0, o_.speed)));
      if (due - next_k_ > burst + 1) next_k_ = due - burst;
      if (fd_ >= 0 && Clock::now() - last_header > std::chrono::seconds(1)) {
        queue(kHeader, false);
        last_header = Clock::now();
      }
      for (; next_k_ <= due; ++next_k_) {
        const double t = double(next_k_) / rate_;
        answer_due(t);
        const StationSample s = sim_.sample(t);
        if (fd_ >= 0)
          queue(fmt::format("{},{},{},{},{},{},{},{},{},{}", io::format_number(s.enc_deg.x()),
                            io::format_number(s.enc_deg.y()), io::format_number(s.enc_deg.z()),
                            io::format_number(s.mag.x()), io::format_number(s.mag.y()),
                            io::format_number(s.mag.z()), io::format_number(s.acc.x()),
                            io::format_number(s.acc.y()), io::format_number(s.acc.z()), io::format_number(t)),
                false);
      }
      flush();
      // Wait for a command, or until the next reading is due.
      const double wait_s = (double(next_k_) / rate_ - sim_time()) / o_.speed;
      const int ms = std::clamp(int(std::ceil(wait_s * 1000.0)), 0, 100);
      if (fd_ < 0) {  // no station: wait for one (or for the next reading)
        pollfd l{listen_fd_, POLLIN, 0};
        ::poll(&l, listen_fd_ >= 0 ? 1 : 0, ms);
        continue;
      }
      pollfd p{fd_, short(POLLIN | (out_.empty() ? 0 : POLLOUT)), 0};
      if (::poll(&p, 1, ms) > 0 && (p.revents & (POLLIN | POLLHUP | POLLERR))) read_commands();
    }
    if (fd_ >= 0 && fd_ != master_) ::close(fd_);
    if (master_ >= 0) ::close(master_);
    if (listen_fd_ >= 0) ::close(listen_fd_);
  }

 private:
  double sim_time() const { return std::chrono::duration<double>(Clock::now() - start_).count() * o_.speed; }

  void open_endpoint(const std::function<void(const std::string&)>& ready) {
    if (o_.pty) {
      master_ = ::posix_openpt(O_RDWR | O_NOCTTY | O_CLOEXEC);
      if (master_ < 0 || ::grantpt(master_) != 0 || ::unlockpt(master_) != 0)
        throw InputError(fmt::format("cannot open a pty: {}", std::strerror(errno)));
      termios t{};
      ::tcgetattr(master_, &t);
      ::cfmakeraw(&t);  // no echo, no line editing: the bytes as they are, both ways
      ::tcsetattr(master_, TCSANOW, &t);
      set_nonblocking(master_);
      ready(::ptsname(master_));
      return;
    }
    std::string host;
    int port = 0;
    const std::string spec = o_.listen;
    // tcp:HOST:0 is any free port
    if (spec.starts_with("tcp:") && spec.ends_with(":0")) {
      host = spec.substr(4, spec.size() - 6);
    } else if (!parse_tcp_spec(spec, &host, &port)) {
      throw InputError(fmt::format("--listen '{}': expected tcp:127.0.0.1:PORT", spec));
    }
    in_addr a{};
    if (::inet_pton(AF_INET, host.c_str(), &a) != 1 || (ntohl(a.s_addr) >> 24) != 127)
      throw InputError(
          fmt::format("--listen '{}': the simulated station listens on a loopback address only "
                      "(127.x.x.x)",
                      spec));
    listen_fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    const int one = 1;
    ::setsockopt(listen_fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    sockaddr_in sa{};
    sa.sin_family = AF_INET;
    sa.sin_addr = a;
    sa.sin_port = htons(std::uint16_t(port));
    if (::bind(listen_fd_, reinterpret_cast<sockaddr*>(&sa), sizeof sa) != 0 || ::listen(listen_fd_, 1) != 0)
      throw InputError(fmt::format("--listen '{}': {}", spec, std::strerror(errno)));
    socklen_t len = sizeof sa;
    ::getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&sa), &len);
    set_nonblocking(listen_fd_);
    ready(fmt::format("tcp:{}:{}", host, ntohs(sa.sin_port)));
  }

  void accept_client() {
    if (master_ >= 0) {
      // A pty has its station when the other side is open: the master then reads without EIO.
      pollfd p{master_, POLLIN, 0};
      ::poll(&p, 1, 0);
      if (p.revents & POLLHUP) return;
      fd_ = master_;
      return;
    }
    const int c = ::accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC | SOCK_NONBLOCK);
    if (c < 0) return;
    fd_ = c;
    out_.clear();
    inbuf_.clear();
    queue(kHeader, false);
  }

  void drop_client() {
    if (fd_ >= 0 && fd_ != master_) ::close(fd_);
    fd_ = -1;
    out_.clear();
    inbuf_.clear();
  }

  void queue(const std::string& line, bool reply) {
    if (!reply && out_.size() > kMaxQueued) return;
    out_ += line;
    out_ += '\n';
  }

  void flush() {
    while (fd_ >= 0 && !out_.empty()) {
      const ssize_t n = ::write(fd_, out_.data(), out_.size());
      if (n > 0) {
        out_.erase(0, std::size_t(n));
        continue;
      }
      if (n < 0 && errno == EINTR) continue;
      if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) return;
      drop_client();  // EPIPE, EIO: the station has gone
    }
  }

  void read_commands() {
    char buf[4096];
    while (true) {
      const ssize_t n = ::read(fd_, buf, sizeof buf);
      if (n > 0) {
        inbuf_.append(buf, std::size_t(n));
        continue;
      }
      if (n < 0 && errno == EINTR) continue;
      if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) break;
      drop_client();  // 0 (TCP closed) or EIO (the pty's other side closed)
      return;
    }
    std::size_t nl;
    while ((nl = inbuf_.find('\n')) != std::string::npos) {
      std::string line = inbuf_.substr(0, nl);
      inbuf_.erase(0, nl + 1);
      if (!line.empty() && line.back() == '\r') line.pop_back();
      command(line);
    }
  }

  void command(const std::string& line) {
    // A command takes effect at the device's next reading (its cycle), so that the table's motion is the
    // same, reading by reading, however late in the cycle the command arrived.
    const double now = double(next_k_) / rate_;
    std::istringstream in(line);
    std::string word;
    in >> word;
    if (word.empty()) return;
    if (o_.fault == "silent") return;
    if (o_.fault == "garbage") {
      queue("OK?? \x7f#@!", true);
      return;
    }
    if (word == "GOTO") {
      std::string a[3], extra;
      in >> a[0] >> a[1] >> a[2];
      Vec3 e;
      try {
        for (int i = 0; i < 3; ++i) e[i] = io::parse_number(a[i], "GOTO", 0, "angle");
        if (in >> extra) throw InputError("extra");
      } catch (const InputError&) {
        queue(fmt::format("ERROR '{}' is not GOTO x y z (three numbers, deg)", line), true);
        return;
      }
      const double t = sim_.move_to(now, e);
      due_ = Reply{t, fmt::format("AT {} {} {}", a[0], a[1], a[2])};
      return;
    }
    if (word == "MOUNT") {
      std::string m;
      in >> m;
      try {
        due_ = Reply{sim_.mount(now, m), "MOUNTED " + m};
      } catch (const std::invalid_argument&) {
        queue(fmt::format("ERROR '{}' is not a mounting", m), true);
      }
      return;
    }
    queue(fmt::format("ERROR unknown command '{}' (GOTO x y z, MOUNT m)", word), true);
  }

  void answer_due(double t) {
    if (due_ && t >= due_->t) {
      queue(due_->text, true);
      due_.reset();
    }
  }

  struct Reply {
    double t;
    std::string text;
  };
  StationSimulator sim_;
  double rate_;
  const SimDeviceOptions& o_;
  Clock::time_point start_;
  int master_ = -1, listen_fd_ = -1, fd_ = -1;
  std::string out_, inbuf_;
  std::optional<Reply> due_;
  std::int64_t next_k_ = 0;  // the next reading to send (its time next_k_ / rate)
};

}  // namespace

void serve_simulated_station(const Compass& truth, const StationSimOptions& sim,
                             const SimDeviceOptions& options,
                             const std::function<void(const std::string&)>& ready) {
  Device(truth, sim, options).serve(ready);
}

}  // namespace compasscal::station
