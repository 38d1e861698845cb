#include "compasscal/station/controller.hpp"

#include "compasscal/core/model.hpp"
#include "compasscal/io/csv.hpp"
#include "compasscal/io/errors.hpp"

#include <fmt/format.h>

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <sstream>
#include <vector>

extern char** environ;

namespace compasscal::station {

using io::InputError;

std::string set_instruction(const Vec3& enc_deg) {
  return fmt::format("set x {:.1f}°, y {:.1f}°, z {:.1f}°", enc_deg.x(), enc_deg.y(), enc_deg.z());
}

std::string mount_instruction(const std::string& mounting) {
  if (is_first_mounting(mounting)) return "return the case to its first mounting (0) in its fixture";
  // "z180" -> "turn the case 180° about z", "z90x180" -> "... 90° about z, then 180° about x"
  std::string words;
  std::size_t i = 0;
  while (i < mounting.size()) {
    const char axis = mounting[i++];
    std::size_t j = i;
    while (j < mounting.size() && std::isdigit(static_cast<unsigned char>(mounting[j]))) ++j;
    words += fmt::format("{}{}° about {}", words.empty() ? "" : ", then ", mounting.substr(i, j - i), axis);
    i = j;
  }
  return fmt::format("turn the case {} in its fixture (mounting {}, from mounting 0)", words, mounting);
}

std::string goto_command(const Vec3& e) {
  return fmt::format("GOTO {} {} {}", io::format_number(e.x()), io::format_number(e.y()),
                     io::format_number(e.z()));
}

namespace {

/// Reads the three numbers after a reply's keyword.
Vec3 parse_angles(const std::string& line, const std::string& where) {
  std::istringstream in(line.substr(line.find(' ') + 1));
  std::string a, b, c, extra;
  in >> a >> b >> c;
  if (a.empty() || b.empty() || c.empty() || (in >> extra))
    throw InputError(fmt::format("{}: '{}' is not 'AT x y z' (three numbers)", where, io::excerpt(line)));
  return Vec3(io::parse_number(a, where, 0, "x"), io::parse_number(b, where, 0, "y"),
              io::parse_number(c, where, 0, "z"));
}

class LineController final : public Controller {
 public:
  LineController(Channel* ch, std::unique_ptr<Channel> own) : ch_(ch), own_(std::move(own)) {
    if (!ch_->writable())
      throw InputError(
          fmt::format("{}: the line protocol needs a way back to the controller (a serial port, a "
                      "terminal device or TCP), not a file or pipe",
                      ch_->name()));
  }
  void move(const Vec3& e) override {
    target_ = e;
    awaiting_ = Await::kAt;
    ch_->write_line(goto_command(e));
  }
  void mount(const std::string& m) override {
    mounting_ = m;
    awaiting_ = Await::kMounted;
    ch_->write_line("MOUNT " + m);
  }
  bool on_reply(const std::string& line, const std::string& where) override {
    if (line.starts_with("ERROR"))
      throw StationError(fmt::format("{}: the controller reports an error: {}", where, io::excerpt(line)));
    if (line.starts_with("AT")) {
      const Vec3 at = parse_angles(line, where);
      // A reply to an earlier command (before a reconnection) is not this one's.
      if (awaiting_ != Await::kAt || (at - target_).cwiseAbs().maxCoeff() > 1e-6) return false;
      awaiting_ = Await::kNone;
      return true;
    }
    if (line.starts_with("MOUNTED")) {
      const std::string m = line.size() > 8 ? line.substr(8) : "";
      if (awaiting_ != Await::kMounted || m != mounting_) return false;
      awaiting_ = Await::kNone;
      return true;
    }
    return false;
  }
  bool done() override { return awaiting_ == Await::kNone; }
  bool commanded() const override { return true; }
  std::string describe() const override { return "the line protocol (GOTO/AT) on " + ch_->name(); }
  Channel* channel() override { return own_.get(); }

 private:
  enum class Await { kNone, kAt, kMounted };
  Channel* ch_;
  std::unique_ptr<Channel> own_;
  Await awaiting_ = Await::kNone;
  Vec3 target_ = Vec3::Zero();
  std::string mounting_;
};

/// The operator's confirmation: a line (Enter) on the terminal, /dev/tty, or on the source given instead
/// (--confirm-from: a FIFO, another terminal, a button box that sends a line).
class OperatorConsole {
 public:
  explicit OperatorConsole(std::string path) : path_(std::move(path)) {}
  OperatorConsole(const OperatorConsole&) = delete;
  OperatorConsole& operator=(const OperatorConsole&) = delete;
  void ask() {
    if (fd_ < 0) {
      fd_ = ::open(path_.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC | O_NOCTTY);
      if (fd_ < 0)
        throw StationError(fmt::format(
            "an operator must confirm{}, but {} cannot be opened: {} (--confirm-from names another source)",
            path_ == kTerminal ? " on a terminal" : "", path_, std::strerror(errno)));
    }
    char buf[256];
    while (::read(fd_, buf, sizeof buf) > 0) {  // what was typed before the question
    }
    waiting_ = true;
  }
  bool confirmed() {
    if (!waiting_) return true;
    char buf[256];
    ssize_t n;
    while ((n = ::read(fd_, buf, sizeof buf)) > 0)
      if (std::memchr(buf, '\n', std::size_t(n))) waiting_ = false;
    return !waiting_;
  }
  const std::string& path() const { return path_; }
  ~OperatorConsole() {
    if (fd_ >= 0) ::close(fd_);
  }

 private:
  std::string path_;
  int fd_ = -1;
  bool waiting_ = false;
};

std::string replace_all(std::string s, const std::string& from, const std::string& to) {
  for (std::size_t p = s.find(from); p != std::string::npos; p = s.find(from, p + to.size()))
    s.replace(p, from.size(), to);
  return s;
}

class CommandController final : public Controller {
 public:
  CommandController(std::string t, const std::string& confirm_from)
      : template_(std::move(t)), console_(confirm_from) {
    for (const char* k : {"{x}", "{y}", "{z}"})
      if (template_.find(k) == std::string::npos)
        throw InputError(
            fmt::format("--platform 'cmd:{}': the command template has no {} (it takes {{x}} {{y}} "
                        "{{z}}, and {{mounting}} when the program turns the case too)",
                        template_, k));
    with_mounting_ = template_.find("{mounting}") != std::string::npos;
  }
  ~CommandController() override {
    if (pid_ > 0) {
      ::kill(pid_, SIGTERM);
      int st = 0;
      ::waitpid(pid_, &st, 0);
    }
  }
  void move(const Vec3& e) override {
    last_ = e;
    run(command_for(e, mounting_));
  }
  void mount(const std::string& m) override {
    mounting_ = m;
    if (with_mounting_) {
      run(command_for(last_, m));
    } else {
      console_.ask();
      operator_ = true;
    }
  }
  bool on_reply(const std::string&, const std::string&) override { return false; }
  bool done() override {
    if (operator_) {
      if (!console_.confirmed()) return false;
      operator_ = false;
      return true;
    }
    if (pid_ <= 0) return true;
    int st = 0;
    const pid_t r = ::waitpid(pid_, &st, WNOHANG);
    if (r == 0) return false;
    pid_ = -1;
    if (r < 0) throw StationError(fmt::format("platform command '{}': {}", command_, std::strerror(errno)));
    if (WIFEXITED(st) && WEXITSTATUS(st) == 0) return true;
    if (WIFEXITED(st))
      throw StationError(
          fmt::format("platform command '{}' failed (exit status {})", command_, WEXITSTATUS(st)));
    throw StationError(fmt::format("platform command '{}' was ended by signal {}", command_, WTERMSIG(st)));
  }
  bool commanded() const override { return true; }
  std::string describe() const override { return fmt::format("the command '{}'", template_); }

 private:
  std::string command_for(const Vec3& e, const std::string& m) const {
    std::string c = replace_all(template_, "{x}", io::format_number(e.x()));
    c = replace_all(c, "{y}", io::format_number(e.y()));
    c = replace_all(c, "{z}", io::format_number(e.z()));
    return replace_all(c, "{mounting}", is_first_mounting(m) ? "0" : m);
  }
  void run(const std::string& command) {
    command_ = command;
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    // The command's output would break the status block: to standard error, which the log goes to.
    posix_spawn_file_actions_adddup2(&fa, STDERR_FILENO, STDOUT_FILENO);
    posix_spawn_file_actions_addopen(&fa, STDIN_FILENO, "/dev/null", O_RDONLY, 0);
    const char* argv[] = {"/bin/sh", "-c", command.c_str(), nullptr};
    const int e = ::posix_spawn(&pid_, "/bin/sh", &fa, nullptr, const_cast<char**>(argv), environ);
    posix_spawn_file_actions_destroy(&fa);
    if (e != 0) {
      pid_ = -1;
      throw StationError(fmt::format("platform command '{}': cannot start: {}", command, std::strerror(e)));
    }
  }
  std::string template_;
  bool with_mounting_ = false;
  std::string command_;
  std::string mounting_ = "0";
  Vec3 last_ = Vec3::Zero();
  pid_t pid_ = -1;
  OperatorConsole console_;
  bool operator_ = false;
};

class OperatorController final : public Controller {
 public:
  explicit OperatorController(const std::string& confirm_from) : console_(confirm_from) {}
  void stream_has_encoders(bool enc) override { enc_ = enc; }
  void move(const Vec3&) override {
    if (!enc_) console_.ask();
  }
  void mount(const std::string&) override { console_.ask(); }
  bool on_reply(const std::string&, const std::string&) override { return false; }
  bool done() override { return console_.confirmed(); }
  bool commanded() const override { return false; }
  std::string describe() const override {
    const std::string where = console_.path() == kTerminal ? "the terminal" : console_.path();
    return enc_ ? fmt::format(
                      "the operator (positions announced; the stream's encoders confirm them, the "
                      "turns of the case a line on {})",
                      where)
                : fmt::format("the operator (positions announced and confirmed by a line on {})", where);
  }

 private:
  bool enc_ = false;
  OperatorConsole console_;
};

}  // namespace

std::unique_ptr<Controller> make_line_controller(Channel* channel, std::unique_ptr<Channel> own) {
  Channel* ch = own ? own.get() : channel;
  return std::make_unique<LineController>(ch, std::move(own));
}

std::unique_ptr<Controller> make_command_controller(const std::string& command_template,
                                                    const std::string& confirm_from) {
  return std::make_unique<CommandController>(command_template, confirm_from);
}

std::unique_ptr<Controller> make_operator_controller(const std::string& confirm_from) {
  return std::make_unique<OperatorController>(confirm_from);
}

}  // namespace compasscal::station
