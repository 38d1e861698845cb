#include "compasscal/station/session_writer.hpp"

#include "compasscal/core/model.hpp"
#include "compasscal/io/csv.hpp"
#include "compasscal/io/errors.hpp"
#include "compasscal/io/files.hpp"

#include <fmt/format.h>

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>

namespace compasscal::station {

using io::InputError;

namespace {

int write_all(int fd, const std::string& s) {
  std::size_t done = 0;
  while (done < s.size()) {
    const ssize_t n = ::write(fd, s.data() + done, s.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return errno;
    done += std::size_t(n);
  }
  return 0;
}

std::string header(bool mountings) {
  return mountings
             ? "position,phase,mounting,enc_x_deg,enc_y_deg,enc_z_deg,mag_x,mag_y,mag_z,acc_x,acc_y,acc_z\n"
             : "position,phase,enc_x_deg,enc_y_deg,enc_z_deg,mag_x,mag_y,mag_z,acc_x,acc_y,acc_z\n";
}

/// Writes `content` to a temporary beside `path`, syncs it and renames it into place.
void replace_file(const std::string& path, const std::string& content) {
  const std::string tmp = path + ".rewrite.tmp";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0666);
  if (fd < 0) throw InputError(fmt::format("{}: cannot write: {}", tmp, std::strerror(errno)));
  const int err = write_all(fd, content);
  if (err != 0 || ::fsync(fd) != 0) {
    const int e = err ? err : errno;
    ::close(fd);
    ::unlink(tmp.c_str());
    throw InputError(fmt::format("{}: write failed: {}", path, std::strerror(e)));
  }
  ::close(fd);
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    const int e = errno;
    ::unlink(tmp.c_str());
    throw InputError(fmt::format("{}: cannot replace: {}", path, std::strerror(e)));
  }
}

/// The text up to and including line `line` (1-based) of `text`.
std::string first_lines(const std::string& text, std::size_t line) {
  std::size_t pos = 0;
  for (std::size_t i = 0; i < line && pos != std::string::npos; ++i) {
    pos = text.find('\n', pos);
    if (pos != std::string::npos) ++pos;
  }
  return pos == std::string::npos ? text : text.substr(0, pos);
}

}  // namespace

std::string session_rows(const std::vector<Reading>& readings, bool mountings) {
  std::string out;
  for (const Reading& r : readings) {
    out += fmt::format("{},{},", r.position, r.phase);
    if (mountings) out += fmt::format("{},", is_first_mounting(r.mounting) ? "0" : r.mounting);
    out +=
        fmt::format("{},{},{},{},{},{},{},{},{}\n", io::format_number(r.enc_deg.x()),
                    io::format_number(r.enc_deg.y()), io::format_number(r.enc_deg.z()),
                    io::format_number(r.mag.x()), io::format_number(r.mag.y()), io::format_number(r.mag.z()),
                    io::format_number(r.acc.x()), io::format_number(r.acc.y()), io::format_number(r.acc.z()));
  }
  return out;
}

SessionWriter::SessionWriter(SessionWriter&& o) noexcept
    : path_(std::move(o.path_)),
      fd_(o.fd_),
      mountings_(o.mountings_),
      complete_(std::move(o.complete_)),
      repairs_(std::move(o.repairs_)) {
  o.fd_ = -1;
}

SessionWriter& SessionWriter::operator=(SessionWriter&& o) noexcept {
  if (this != &o) {
    if (fd_ >= 0) ::close(fd_);
    path_ = std::move(o.path_);
    fd_ = o.fd_;
    mountings_ = o.mountings_;
    complete_ = std::move(o.complete_);
    repairs_ = std::move(o.repairs_);
    o.fd_ = -1;
  }
  return *this;
}

SessionWriter::~SessionWriter() {
  if (fd_ >= 0) ::close(fd_);
}

void SessionWriter::open_for_append() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = ::open(path_.c_str(), O_WRONLY | O_APPEND | O_CLOEXEC);
  if (fd_ < 0)
    throw InputError(fmt::format("{}: cannot open for appending: {}", path_, std::strerror(errno)));
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0)
    throw InputError(fmt::format("{}: another station is writing this session (locked)", path_));
}

SessionWriter SessionWriter::create(const std::string& path,
                                    const std::map<std::string, std::string>& metadata, bool mountings) {
  SessionWriter w;
  w.path_ = path;
  w.mountings_ = mountings;
  Session head;  // the metadata lines as session_to_csv writes them (escaped, sorted)
  head.metadata = metadata;
  std::string text = io::session_to_csv(head);
  text = text.substr(0, text.rfind('\n', text.size() - 2) + 1);  // without session_to_csv's own header
  text += header(mountings);
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
  if (fd < 0) {
    if (errno == EEXIST)
      throw InputError(fmt::format("{}: exists (continue it with --resume, or give another --out)", path));
    throw InputError(fmt::format("{}: cannot create: {}", path, std::strerror(errno)));
  }
  const int err = write_all(fd, text);
  if (err != 0 || ::fsync(fd) != 0) {
    ::close(fd);
    ::unlink(path.c_str());
    throw InputError(fmt::format("{}: write failed: {}", path, std::strerror(err ? err : errno)));
  }
  ::close(fd);
  w.open_for_append();
  return w;
}

SessionWriter SessionWriter::resume(const std::string& path, const Plan& plan, int repeats,
                                    const std::map<std::string, std::string>& must_match) {
  SessionWriter w;
  w.path_ = path;
  std::string text = io::read_text(path);
  bool changed = false;
  if (!text.empty() && text.back() != '\n') {  // a torn last line
    const std::size_t keep = text.rfind('\n') + 1;
    w.repairs_.push_back(fmt::format("cut a torn last line ({} bytes)", text.size() - keep));
    text.resize(keep);
    changed = true;
  }
  io::CsvTable t = io::parse_csv(text, io::display_name(path));
  io::check_format(t, "compasscal-session/1");
  for (const auto& [k, v] : must_match) {
    const auto it = t.metadata.find(k);
    const std::string have = it == t.metadata.end() ? "(none)" : it->second;
    if (have != v)
      throw InputError(
          fmt::format("{}: its '# {}:' is '{}', this run's is '{}': not a session of this plan "
                      "(give another --out)",
                      path, k, have, v));
  }
  w.mountings_ = t.column("mounting") >= 0;
  std::map<int, const PlanPosition*> by_number;
  for (const PlanPosition& p : plan.positions) by_number[p.position] = &p;
  std::map<int, int> counts;
  if (!t.rows.empty()) {
    const Session s = io::session_from_csv(t);
    for (const Reading& r : s.readings) {
      const auto it = by_number.find(r.position);
      if (it == by_number.end())
        throw InputError::at_line(
            s.source, r.line,
            fmt::format("position {} is not in the plan (not a session of this plan)", r.position));
      if ((is_first_mounting(it->second->mounting) ? "0" : it->second->mounting) != r.mounting)
        throw InputError::at_line(s.source, r.line,
                                  fmt::format("position {} is in mounting {}, the plan's in {}", r.position,
                                              r.mounting, it->second->mounting));
      ++counts[r.position];
    }
    std::set<int> torn;
    for (const auto& [pos, n] : counts) {
      if (n == repeats) {
        w.complete_.insert(pos);
      } else if (n < repeats) {
        torn.insert(pos);
        w.repairs_.push_back(
            fmt::format("removed position {}: {} of {} readings (cut by a crash)", pos, n, repeats));
      } else {
        throw InputError(fmt::format("{}: position {} has {} readings, more than the {} a position takes",
                                     path, pos, n, repeats));
      }
    }
    if (!torn.empty()) {
      std::vector<Reading> kept;
      for (const Reading& r : s.readings)
        if (!torn.contains(r.position)) kept.push_back(r);
      text = first_lines(text, t.header_line) + session_rows(kept, w.mountings_);
      changed = true;
    }
  }
  if (changed) replace_file(path, text);
  w.open_for_append();
  return w;
}

void SessionWriter::append(const std::vector<Reading>& rows) {
  const std::string text = session_rows(rows, mountings_);
  struct stat st {};
  ::fstat(fd_, &st);
  const int err = write_all(fd_, text);
  if (err != 0 || ::fsync(fd_) != 0) {
    const int e = err ? err : errno;
    if (::ftruncate(fd_, st.st_size) == 0) ::fsync(fd_);
    throw InputError(fmt::format("{}: write failed: {}", path_, std::strerror(e)));
  }
  for (const Reading& r : rows) complete_.insert(r.position);
}

void SessionWriter::remove_positions(const std::set<int>& positions) {
  std::string text = io::read_text(path_);
  io::CsvTable t = io::parse_csv(text, io::display_name(path_));
  std::vector<Reading> kept;
  if (!t.rows.empty())
    for (Reading& r : io::session_from_csv(t).readings)
      if (!positions.contains(r.position)) kept.push_back(std::move(r));
  replace_file(path_, first_lines(text, t.header_line) + session_rows(kept, mountings_));
  for (int p : positions) complete_.erase(p);
  open_for_append();
}

}  // namespace compasscal::station
