#pragma once
// A compasscal process in the background (a simulated station, a station to interrupt): its standard output
// read line by line, its exit code awaited.

#include "support/cli.hpp"

#include <gtest/gtest.h>

#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <string>

extern char** environ;

namespace compasscal::test {

/// A compasscal process in the background: its standard output on a pipe, its standard error in a file.
class Background {
 public:
  Background(const std::string& args, const ScratchDir& dir, const std::string& err_name) {
    int p[2];
    EXPECT_EQ(::pipe(p), 0);
    out_ = p[0];
    const std::string cmd = "cd '" + dir.path().string() + "' && exec '" + std::string(COMPASSCAL_CLI) +
                            "' " + args + " 2>'" + dir.file(err_name) + "' </dev/null";
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, p[1], STDOUT_FILENO);
    posix_spawn_file_actions_addclose(&fa, p[0]);
    const char* argv[] = {"/bin/sh", "-c", cmd.c_str(), nullptr};
    EXPECT_EQ(::posix_spawn(&pid_, "/bin/sh", &fa, nullptr, const_cast<char**>(argv), environ), 0);
    posix_spawn_file_actions_destroy(&fa);
    ::close(p[1]);
  }
  ~Background() {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      wait();
    }
    ::close(out_);
  }
  /// The next line of its standard output (empty after 20 s or at its end).
  std::string line() {
    std::string l;
    poll_line(l, 20000);
    return l;
  }
  /// The next line of its standard output into `l`, waiting at most `timeout_ms` (0: only what has come);
  /// false when none came in that time or the output has ended.
  bool poll_line(std::string& l, int timeout_ms) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
    while (true) {
      if (const std::size_t nl = buf_.find('\n'); nl != std::string::npos) {
        l = buf_.substr(0, nl);
        buf_.erase(0, nl + 1);
        return true;
      }
      const int ms = std::max(0, int(std::chrono::duration_cast<std::chrono::milliseconds>(
                                         deadline - std::chrono::steady_clock::now())
                                         .count()));
      pollfd pf{out_, POLLIN, 0};
      if (::poll(&pf, 1, ms) <= 0) {
        l.clear();
        return false;
      }
      char b[4096];
      const ssize_t n = ::read(out_, b, sizeof b);
      if (n <= 0) {
        l.clear();
        return false;
      }
      buf_.append(b, std::size_t(n));
    }
  }
  void signal(int sig) { ::kill(pid_, sig); }
  /// Waits for it to end; its exit code (128 + N for signal N).
  int wait() {
    if (pid_ <= 0) return code_;
    int st = 0;
    ::waitpid(pid_, &st, 0);
    pid_ = -1;
    code_ = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
    return code_;
  }

 private:
  pid_t pid_ = -1;
  int out_ = -1;
  int code_ = -1;
  std::string buf_;
};

}  // namespace compasscal::test
