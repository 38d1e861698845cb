#include "compasscal/io/files.hpp"

#include "compasscal/io/errors.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <fmt/format.h>

#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <optional>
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
    if (std::cin.bad()) throw InputError("<stdin>: cannot read standard input");
    return ss.str();
  }
  std::error_code ec;
  if (fs::is_directory(path, ec))
    throw InputError(fmt::format("{}: is a directory, not a file", printable(path)));
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(fmt::format("{}: cannot open: {}", printable(path), std::strerror(errno)));
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw InputError(fmt::format("{}: read failed", printable(path)));
  return text;
}

std::vector<int> temporary_signals() {
  // signal(7): every signal whose default action is Term or Core, but those that report a fault of the
  // program itself (SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGTRAP, SIGSYS, SIGABRT): a handler there would take
  // the fault from the sanitizers and debuggers, and a faulting process has nothing left to trust.
  std::vector<int> sigs = {SIGHUP,  SIGINT,    SIGQUIT, SIGTERM, SIGUSR1, SIGUSR2, SIGPIPE,
                           SIGALRM, SIGVTALRM, SIGPROF, SIGXCPU, SIGXFSZ, SIGIO};
#ifdef SIGPWR
  sigs.push_back(SIGPWR);
#endif
#ifdef SIGSTKFLT
  sigs.push_back(SIGSTKFLT);
#endif
  for (int sig = SIGRTMIN; sig <= SIGRTMAX; ++sig) sigs.push_back(sig);
  return sigs;
}

// ---- outputs that are inputs ----------------------------------------------------------------------------

namespace {

struct InputFile {
  dev_t dev;
  ino_t ino;
  std::string name;
};
std::vector<InputFile> g_inputs;  // the run's inputs, declared before anything is read

/// The regular file `path` names ("-": the standard stream `fd`), after symbolic links; nullopt for no
/// file, or for a device, FIFO or socket (written through, never replaced: nothing to lose).
std::optional<struct stat> regular_file(const std::string& path, int fd) {
  struct stat st {};
  const int rc = path == "-" ? ::fstat(fd, &st) : ::stat(path.c_str(), &st);
  if (rc != 0 || !S_ISREG(st.st_mode)) return std::nullopt;
  return st;
}

}  // namespace

void declare_inputs(const std::vector<std::string>& paths) {
  g_inputs.clear();
  for (const std::string& p : paths)
    if (const auto st = regular_file(p, STDIN_FILENO)) g_inputs.push_back({st->st_dev, st->st_ino, p});
}

void refuse_output_that_is_an_input(const std::string& path) {
  const auto st = regular_file(path, STDOUT_FILENO);
  if (!st) return;
  for (const InputFile& in : g_inputs)
    if (in.dev == st->st_dev && in.ino == st->st_ino)
      throw InputError(fmt::format(
          "{}: is the same file as the input {}: an output may not replace an input; nothing was written",
          path == "-" ? std::string("<stdout>") : printable(path), printable(display_name(in.name))));
}

// ---- temporaries removed on every signal that ends the process ------------------------------------------
//
// A fixed table of paths, written before a slot is marked used and cleared by marking it unused, so that the
// handler (which only reads the table and calls unlink(2), both async-signal-safe) never sees a half-written
// path. The handler then restores the default action and re-raises the signal, so the exit status still
// tells the signal.

namespace {

constexpr int kMaxTemporaries = 64;
constexpr std::size_t kMaxTemporaryPath = 4096;
char g_temporary[kMaxTemporaries][kMaxTemporaryPath];
bool g_is_folder[kMaxTemporaries];  // a folder the run made (removed after the files in it)
std::atomic<int> g_used[kMaxTemporaries];

extern "C" void remove_temporaries_and_reraise(int sig) {
  for (int i = 0; i < kMaxTemporaries; ++i)
    if (g_used[i].load() == 1 && !g_is_folder[i]) ::unlink(g_temporary[i]);
  for (int i = 0; i < kMaxTemporaries; ++i)
    if (g_used[i].load() == 1 && g_is_folder[i]) ::rmdir(g_temporary[i]);
  std::signal(sig, SIG_DFL);
  std::raise(sig);
}

void install_handlers_once() {
  static const bool installed = [] {
    for (int sig : temporary_signals()) {
      struct sigaction old {};
      if (::sigaction(sig, nullptr, &old) == 0 && old.sa_handler == SIG_IGN) continue;  // e.g. under nohup
      struct sigaction sa {};
      sa.sa_handler = remove_temporaries_and_reraise;
      sigemptyset(&sa.sa_mask);
      ::sigaction(sig, &sa, nullptr);
    }
    return true;
  }();
  (void)installed;
}

/// Registers `path` for removal on a signal; returns its slot, or -1 when the table is full or the path too
/// long (the file is then still removed on every ordinary failure, only not on a signal).
int register_temporary(const std::string& path, bool folder = false) {
  install_handlers_once();
  if (path.size() >= kMaxTemporaryPath) return -1;
  for (int i = 0; i < kMaxTemporaries; ++i) {
    int expected = 0;
    if (g_used[i].compare_exchange_strong(expected, 2)) {  // 2: being written, the handler skips it
      std::memcpy(g_temporary[i], path.c_str(), path.size() + 1);
      g_is_folder[i] = folder;
      g_used[i].store(1);
      return i;
    }
  }
  return -1;
}

void unregister_temporary(int slot) {
  if (slot >= 0) g_used[slot].store(0);
}

[[noreturn]] void fail(const fs::path& target, const std::string& what, int err) {
  throw InputError(fmt::format("{}: {}: {}", printable(target.string()), what, std::strerror(err)));
}

/// Writes all of `content` to `fd`; returns 0 or the errno of the failure.
int write_all(int fd, const std::string& content) {
  const char* p = content.data();
  std::size_t left = content.size();
  while (left > 0) {
    const ssize_t n = ::write(fd, p, left);
    if (n < 0) {
      if (errno == EINTR) continue;
      return errno;
    }
    p += n;
    left -= std::size_t(n);
  }
  return 0;
}

/// The file a write to `path` lands in: symbolic links are followed (the link stays, its target is
/// replaced), up to 40 of them as the kernel does.
fs::path resolve_links(fs::path path) {
  for (int hops = 0; hops < 40; ++hops) {
    struct stat st {};
    if (::lstat(path.c_str(), &st) != 0 || !S_ISLNK(st.st_mode)) return path;
    std::error_code ec;
    const fs::path link = fs::read_symlink(path, ec);
    if (ec) fail(path, "cannot read the symbolic link", ec.value());
    path = link.is_absolute() ? link : path.parent_path() / link;
  }
  fail(path, "cannot follow", ELOOP);
}

/// What a write to a target finds there.
struct Target {
  fs::path path;        ///< after symbolic links
  bool exists = false;  ///< a file of some kind is there
  bool regular = true;  ///< false: a device, a FIFO or a socket, written through, never replaced
  mode_t mode = 0;      ///< permission bits of an existing file, kept by the replacement
  uid_t uid = 0;
  gid_t gid = 0;
};

/// Inspects `path` before anything is written: a directory, a file the user cannot write and a read-only file
/// (no write bit for anyone, which root could otherwise overwrite) are refused.
Target inspect(const std::string& path) {
  if (path.empty()) throw InputError("an output file name is empty");
  refuse_output_that_is_an_input(path);
  Target t;
  t.path = resolve_links(fs::path(path));
  struct stat st {};
  if (::stat(t.path.c_str(), &st) != 0) {
    if (errno != ENOENT) fail(t.path, "cannot inspect", errno);
    const fs::path dir = t.path.parent_path().empty() ? fs::path(".") : t.path.parent_path();
    struct stat dst {};
    if (::stat(dir.c_str(), &dst) != 0) fail(t.path, "cannot write into its folder", errno);
    if (!S_ISDIR(dst.st_mode)) fail(t.path, "cannot write into its folder", ENOTDIR);
    return t;
  }
  t.exists = true;
  t.mode = st.st_mode & 07777;
  t.uid = st.st_uid;
  t.gid = st.st_gid;
  if (S_ISDIR(st.st_mode))
    throw InputError(fmt::format("{}: is a directory, not a file", printable(t.path.string())));
  t.regular = S_ISREG(st.st_mode);
  if (::access(t.path.c_str(), W_OK) != 0) fail(t.path, "cannot write", errno);
  if (t.regular && (st.st_mode & 0222) == 0)
    throw InputError(fmt::format("{}: is read-only (no write permission for anyone), not replaced",
                                 printable(t.path.string())));
  return t;
}

/// A temporary file beside a target, removed by the destructor unless it was renamed into place.
class Staged {
 public:
  Staged(const Target& target, const std::string& content) : target_(target.path) {
    const fs::path dir = target_.parent_path();
    std::random_device rd;
    // A short name (".cc-XXXXXXXX.tmp", 16 characters), so that a target near NAME_MAX still has one.
    int fd = -1;
    for (int attempt = 0; attempt < 16 && fd < 0; ++attempt) {
      tmp_ = dir / fmt::format(".cc-{:08x}.tmp", rd());
      slot_ = register_temporary(tmp_.string());
      fd = ::open(tmp_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, target.exists ? 0600 : 0666);
      if (fd < 0) {
        const int err = errno;
        unregister_temporary(slot_);
        slot_ = -1;
        if (err != EEXIST) fail(target_, "cannot create a temporary file beside it", err);
      }
    }
    if (fd < 0) fail(target_, "cannot create a temporary file beside it", EEXIST);
    if (target.exists) {
      // Keep the replaced file's permissions and, where allowed, its owner and group.
      if (::fchown(fd, target.uid, target.gid) != 0) { /* not ours to give away; keep our own */
      }
      ::fchmod(fd, target.mode);
    }
    int err = write_all(fd, content);
    if (::close(fd) != 0 && err == 0) err = errno;
    if (err != 0) {
      remove();
      fail(target_, "write failed", err);
    }
  }
  Staged(const Staged&) = delete;
  Staged& operator=(const Staged&) = delete;
  ~Staged() { remove(); }

  void commit() {
    if (::rename(tmp_.c_str(), target_.c_str()) != 0) {
      const int err = errno;
      remove();
      fail(target_, "cannot rename into place", err);
    }
    unregister_temporary(slot_);
    slot_ = -1;
    tmp_.clear();
  }

 private:
  void remove() {
    if (!tmp_.empty()) ::unlink(tmp_.c_str());
    unregister_temporary(slot_);
    slot_ = -1;
    tmp_.clear();
  }
  fs::path target_, tmp_;
  int slot_ = -1;
};

/// Writes through to a device or FIFO (never replaced, never truncated).
void write_through(const Target& target, const std::string& content) {
  const int fd = ::open(target.path.c_str(), O_WRONLY | O_CLOEXEC);
  if (fd < 0) fail(target.path, "cannot open", errno);
  int err = write_all(fd, content);
  if (::close(fd) != 0 && err == 0) err = errno;
  if (err != 0) fail(target.path, "write failed", err);
}

/// An exclusive lock on a folder for the time of a multi-file write, so that concurrent runs writing into
/// one folder leave one consistent set (the last run's), never a mixture.
class FolderLock {
 public:
  explicit FolderLock(const fs::path& dir) {
    fd_ = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (fd_ < 0) fail(dir, "cannot open the folder", errno);
    while (::flock(fd_, LOCK_EX) != 0)
      if (errno != EINTR) break;  // a file system without locks: go on unlocked
  }
  FolderLock(const FolderLock&) = delete;
  FolderLock& operator=(const FolderLock&) = delete;
  ~FolderLock() { ::close(fd_); }

 private:
  int fd_ = -1;
};

}  // namespace

void write_standard_output(const std::string& content) {
  if (!content.empty() && std::fwrite(content.data(), 1, content.size(), stdout) != content.size())
    throw std::runtime_error(fmt::format("cannot write to standard output: {}", std::strerror(errno)));
  if (std::fflush(stdout) != 0)
    throw std::runtime_error(fmt::format("cannot write to standard output: {}", std::strerror(errno)));
}

void write_text_atomically(const std::string& path, const std::string& content) {
  if (path == "-") {
    refuse_output_that_is_an_input(path);
    return write_standard_output(content);
  }
  const Target target = inspect(path);
  if (!target.regular) return write_through(target, content);
  Staged staged(target, content);
  staged.commit();
}

void write_files_atomically(const std::string& dir,
                            const std::vector<std::pair<std::string, std::string>>& files,
                            NewFolder new_folder) {
  if (dir.empty()) throw InputError("an output folder name is empty");
  std::error_code ec;
  const fs::path folder = resolve_links(fs::path(dir));
  if (fs::exists(folder, ec) && !fs::is_directory(folder, ec))
    throw InputError(fmt::format("{}: exists and is not a directory", printable(dir)));
  // A folder this run made is removed again when the run fails or a signal ends it (it is then empty:
  // the temporaries in it are removed first), so that a failed run leaves nothing.
  struct MadeFolder {
    fs::path path;
    int slot = -1;
    bool keep = false;
    ~MadeFolder() {
      if (!path.empty() && !keep) ::rmdir(path.c_str());
      unregister_temporary(slot);
    }
  } made;
  if (!fs::exists(folder, ec)) {
    if (new_folder == NewFolder::kRefuse) fail(folder, "cannot write into the folder", ENOENT);
    // Only the folder itself is made: a missing parent is refused, as for every other output.
    made.slot = register_temporary(folder.string(), true);
    if (::mkdir(folder.c_str(), 0777) == 0) {
      made.path = folder;
    } else {
      const int err = errno;
      unregister_temporary(made.slot);  // not ours to remove
      made.slot = -1;
      if (err != EEXIST || !fs::is_directory(folder, ec))  // a concurrent run may have made it
        fail(folder, "cannot create the folder", err);
    }
  }
  {
    FolderLock lock(folder);
    // Every target is checked before anything is written (a directory or device where a file should go
    // refuses the whole set), every file is then written under a temporary name, and only when all are
    // written are they renamed into place: a failed write leaves none of them.
    std::vector<Target> targets;
    for (const auto& [name, content] : files) {
      Target t = inspect((folder / name).string());
      if (!t.regular)
        throw InputError(
            fmt::format("{}: is not a regular file; a set of files is only written into a folder "
                        "of regular files",
                        printable(t.path.string())));
      targets.push_back(std::move(t));
    }
    std::vector<std::unique_ptr<Staged>> staged;
    for (std::size_t k = 0; k < files.size(); ++k)
      staged.push_back(std::make_unique<Staged>(targets[k], files[k].second));
    for (auto& s : staged) s->commit();
  }
  made.keep = true;
}

AtomicStreamWriter::AtomicStreamWriter(const std::string& path) : target_(path) {
  if (path == "-") {
    refuse_output_that_is_an_input(path);
    file_ = stdout;
    return;
  }
  const Target target = inspect(path);
  if (!target.regular) {
    // A device or FIFO: written through, never replaced.
    file_ = std::fopen(target.path.c_str(), "wb");
    if (file_ == nullptr) fail(target.path, "cannot open", errno);
    return;
  }
  // A short temporary beside the target, registered for removal on a signal, with the target's mode.
  std::random_device rd;
  int fd = -1;
  for (int attempt = 0; attempt < 16 && fd < 0; ++attempt) {
    tmp_ = (target.path.parent_path() / fmt::format(".cc-{:08x}.tmp", rd())).string();
    slot_ = register_temporary(tmp_);
    fd = ::open(tmp_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, target.exists ? 0600 : 0666);
    if (fd < 0) {
      const int err = errno;
      unregister_temporary(slot_);
      slot_ = -1;
      if (err != EEXIST) {
        tmp_.clear();
        fail(target.path, "cannot create a temporary file beside it", err);
      }
    }
  }
  if (fd < 0) {
    tmp_.clear();
    fail(target.path, "cannot create a temporary file beside it", EEXIST);
  }
  if (target.exists) {
    if (::fchown(fd, target.uid, target.gid) != 0) { /* not ours to give away; keep our own */
    }
    ::fchmod(fd, target.mode);
  }
  target_ = target.path.string();
  file_ = ::fdopen(fd, "wb");
  if (file_ == nullptr) {
    ::close(fd);
    ::unlink(tmp_.c_str());
    unregister_temporary(slot_);
    fail(target.path, "cannot open", errno);
  }
}

AtomicStreamWriter::~AtomicStreamWriter() {
  if (file_ != nullptr && file_ != stdout) std::fclose(file_);
  if (!tmp_.empty() && !committed_) ::unlink(tmp_.c_str());
  unregister_temporary(slot_);
}

void AtomicStreamWriter::write(std::string_view data) {
  if (std::fwrite(data.data(), 1, data.size(), file_) == data.size() && std::fflush(file_) == 0) return;
  const int err = errno;
  // Standard output that cannot be written is exit 1; a file the user named, like every other output, is
  // bad input (exit 2: a full disk, /dev/full, a file-size limit).
  if (file_ == stdout)
    throw std::runtime_error(fmt::format("cannot write to standard output: {}", std::strerror(err)));
  fail(fs::path(target_), "write failed", err);
}

void AtomicStreamWriter::commit() {
  if (file_ == stdout) return;
  const bool closed = std::fclose(file_) == 0;
  const int err = errno;
  file_ = nullptr;
  if (!closed) fail(fs::path(target_), "write failed", err);
  if (tmp_.empty()) return;  // written through
  if (::rename(tmp_.c_str(), target_.c_str()) != 0) {
    const int err = errno;
    ::unlink(tmp_.c_str());
    tmp_.clear();
    fail(fs::path(target_), "cannot rename into place", err);
  }
  committed_ = true;
  unregister_temporary(slot_);
  slot_ = -1;
}

}  // namespace compasscal::io
