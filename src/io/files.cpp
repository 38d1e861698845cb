#include "compasscal/io/files.hpp"

#include "compasscal/io/errors.hpp"

#include <fmt/format.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <random>
#include <sstream>
#include <stdexcept>

namespace compasscal::io {

namespace fs = std::filesystem;

std::string display_name(const std::string& path) {
  return path == "-" ? "<stdin>" : path;
}

std::string read_text(const std::string& path) {
  if (path == "-") {
    std::ostringstream ss;
    ss << std::cin.rdbuf();
    return ss.str();
  }
  std::error_code ec;
  if (fs::is_directory(path, ec)) throw InputError(fmt::format("{}: is a directory, not a file", path));
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(fmt::format("{}: cannot open: {}", path, std::strerror(errno)));
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

namespace {

fs::path temporary_beside(const fs::path& target) {
  std::random_device rd;
  return target.parent_path() / fmt::format(".{}.tmp-{:08x}", target.filename().string(), rd());
}

}  // namespace

namespace {

/// Writes `content` to a temporary file beside `target` and returns its path; removes it and throws on
/// failure.
fs::path stage(const fs::path& target, const std::string& content) {
  const fs::path tmp = temporary_beside(target);
  std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
  if (!out)
    throw std::runtime_error(fmt::format("{}: cannot create: {}", target.string(), std::strerror(errno)));
  out << content;
  out.flush();
  if (!out) {
    out.close();
    std::error_code ec;
    fs::remove(tmp, ec);
    throw std::runtime_error(fmt::format("{}: write failed", target.string()));
  }
  return tmp;
}

void commit(const fs::path& tmp, const fs::path& target) {
  std::error_code ec;
  fs::rename(tmp, target, ec);
  if (ec) {
    std::error_code ec2;
    fs::remove(tmp, ec2);
    throw std::runtime_error(fmt::format("{}: cannot rename into place: {}", target.string(), ec.message()));
  }
}

}  // namespace

void write_text_atomically(const std::string& path, const std::string& content) {
  if (path == "-") {
    std::cout << content;
    std::cout.flush();
    if (!std::cout) throw std::runtime_error("cannot write to standard output");
    return;
  }
  const fs::path target(path);
  commit(stage(target, content), target);
}

void write_files_atomically(const std::string& dir,
                            const std::vector<std::pair<std::string, std::string>>& files) {
  std::error_code ec;
  if (fs::exists(dir, ec) && !fs::is_directory(dir, ec))
    throw std::runtime_error(fmt::format("{}: exists and is not a directory", dir));
  fs::create_directories(dir, ec);
  if (ec) throw std::runtime_error(fmt::format("{}: cannot create directory: {}", dir, ec.message()));
  // Every file is written under a temporary name first; only when all are written are they renamed into
  // place, so a failed write leaves none of them (a rename, which does not fail for want of space, comes
  // last).
  std::vector<std::pair<fs::path, fs::path>> staged;
  try {
    for (const auto& [name, content] : files) {
      const fs::path target = fs::path(dir) / name;
      staged.emplace_back(stage(target, content), target);
    }
  } catch (...) {
    for (const auto& [tmp, target] : staged) fs::remove(tmp, ec);
    throw;
  }
  for (std::size_t k = 0; k < staged.size(); ++k) {
    try {
      commit(staged[k].first, staged[k].second);
    } catch (...) {
      for (std::size_t m = k + 1; m < staged.size(); ++m) fs::remove(staged[m].first, ec);
      throw;
    }
  }
}

AtomicStreamWriter::AtomicStreamWriter(const std::string& path) : target_(path) {
  if (path == "-") {
    file_ = stdout;
    return;
  }
  tmp_ = temporary_beside(fs::path(path)).string();
  file_ = std::fopen(tmp_.c_str(), "wb");
  if (file_ == nullptr)
    throw std::runtime_error(fmt::format("{}: cannot create: {}", path, std::strerror(errno)));
}

AtomicStreamWriter::~AtomicStreamWriter() {
  if (tmp_.empty() || committed_) return;
  if (file_ != nullptr) std::fclose(file_);
  std::error_code ec;
  fs::remove(tmp_, ec);
}

void AtomicStreamWriter::write(std::string_view data) {
  if (std::fwrite(data.data(), 1, data.size(), file_) != data.size() || std::fflush(file_) != 0)
    throw std::runtime_error(tmp_.empty()
                                 ? std::string("cannot write to standard output")
                                 : fmt::format("{}: write failed: {}", target_, std::strerror(errno)));
}

void AtomicStreamWriter::commit() {
  if (tmp_.empty()) return;
  const bool closed = std::fclose(file_) == 0;
  file_ = nullptr;
  if (!closed) throw std::runtime_error(fmt::format("{}: write failed", target_));
  committed_ = true;
  io::commit(fs::path(tmp_), fs::path(target_));  // the free function above: rename, or remove and throw
}

}  // namespace compasscal::io
