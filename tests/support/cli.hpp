#pragma once
// Runs the compasscal tool as a user would, capturing its exit code, standard output and standard error.

#include <sys/wait.h>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <string>

#include "support/paths.hpp"

namespace compasscal::test {

struct CliResult {
  int code = -1;
  std::string out;
  std::string err;
};

inline std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

/// A fresh scratch directory, removed at the end of the test.
class ScratchDir {
 public:
  ScratchDir() {
    std::random_device rd;
    path_ = std::filesystem::temp_directory_path() /
            ("compasscal-test-" + std::to_string(rd()) + std::to_string(rd()));
    std::filesystem::create_directories(path_);
  }
  ~ScratchDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  const std::filesystem::path& path() const { return path_; }
  std::string file(const std::string& name) const { return (path_ / name).string(); }
  void write(const std::string& name, const std::string& content) const {
    std::ofstream(path_ / name, std::ios::binary) << content;
  }
  /// Number of entries in the directory.
  std::size_t count() const {
    std::size_t n = 0;
    for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(path_)) ++n;
    return n;
  }

 private:
  std::filesystem::path path_;
};

/// Runs `compasscal ARGS` in `dir` (a shell command line; quote arguments yourself).
inline CliResult run_cli(const std::string& args, const ScratchDir& dir, const std::string& stdin_file = "") {
  const std::string out = dir.file(".stdout"), err = dir.file(".stderr");
  std::string cmd = "cd '" + dir.path().string() + "' && '" + std::string(COMPASSCAL_CLI) + "' " + args +
                    " >'" + out + "' 2>'" + err + "'";
  if (!stdin_file.empty())
    cmd += " <'" + stdin_file + "'";
  else
    cmd += " </dev/null";
  const int status = std::system(cmd.c_str());
  CliResult r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = slurp(out);
  r.err = slurp(err);
  std::filesystem::remove(out);
  std::filesystem::remove(err);
  return r;
}

/// Runs a shell command line in `dir` (for redirections and limits run_cli does not make): its exit code,
/// or 128 + the signal that ended it, as a shell reports it.
inline int shell(const std::string& cmd, const ScratchDir& dir) {
  const int status = std::system(("cd '" + dir.path().string() + "' && " + cmd).c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : WIFSIGNALED(status) ? 128 + WTERMSIG(status) : -1;
}

}  // namespace compasscal::test
