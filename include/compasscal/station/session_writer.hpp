#pragma once
// The station's session file (docs/station.md, "Crash-safe and resumable"): a session CSV
// (docs/formats.md) written position by position. Each finished position's rows go out in one write(2),
// then fsync(2): a crash (SIGKILL, a power cut) leaves the positions written before it and at worst a torn
// last position, which resume() cuts off. The file is locked (flock) while a station writes it.

#include "compasscal/core/session.hpp"

#include <map>
#include <set>
#include <string>
#include <vector>

namespace compasscal::station {

class SessionWriter {
 public:
  /// Creates `path` with `metadata` and the header (with the mounting column when `mountings`). Throws
  /// io::InputError when it exists (a session is continued with resume(), never overwritten) or cannot
  /// be written.
  static SessionWriter create(const std::string& path, const std::map<std::string, std::string>& metadata,
                              bool mountings);
  /// Opens an existing session to continue it: a torn last line or a position with fewer than `repeats`
  /// rows (cut by a crash) is removed; every other position is complete. Throws io::InputError when the
  /// file is not a station session of this plan: its metadata differs at `must_match` keys (e.g. plan,
  /// repeats), or it holds a position `plan` does not have, or in another mounting or with other rows.
  static SessionWriter resume(const std::string& path, const Plan& plan, int repeats,
                              const std::map<std::string, std::string>& must_match);

  SessionWriter(SessionWriter&&) noexcept;
  SessionWriter& operator=(SessionWriter&&) noexcept;
  ~SessionWriter();

  /// The positions complete in the file.
  const std::set<int>& complete() const { return complete_; }
  /// What resume() cut off (empty after create()), for the log.
  const std::vector<std::string>& repairs() const { return repairs_; }

  /// Appends one position's readings (all of one position) and syncs. Throws io::InputError when the
  /// write fails (the file is then cut back to its last whole position).
  void append(const std::vector<Reading>& rows);
  /// Rewrites the file without `positions` (a re-take): written beside it and renamed into place, so it
  /// is the old file or the new one, never a mixture.
  void remove_positions(const std::set<int>& positions);

  const std::string& path() const { return path_; }

 private:
  SessionWriter() = default;
  void open_for_append();
  std::string path_;
  int fd_ = -1;
  bool mountings_ = false;
  std::set<int> complete_;
  std::vector<std::string> repairs_;
};

/// The rows of `readings` as session CSV lines, in the columns SessionWriter writes.
std::string session_rows(const std::vector<Reading>& readings, bool mountings);

}  // namespace compasscal::station
