#pragma once
// Reading and writing whole files. Writes go to a temporary name beside the target and are renamed into
// place, so a failed run leaves no partial file and never clobbers an existing one. The rules (symbolic
// links, devices, permissions, signals, sets of files) are in docs/formats.md, "Output files".

#include <cstdio>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace compasscal::io {

/// The name of `path` in messages: "<stdin>" for "-", else the path itself.
std::string display_name(const std::string& path);

/// The whole file, or "-" for standard input. Throws InputError when it cannot be read.
std::string read_text(const std::string& path);

/// Writes `content` to standard output and flushes it. Throws std::runtime_error when it cannot (a full
/// device, a closed pipe).
void write_standard_output(const std::string& content);

/// Writes `content` to `path` atomically ("-" writes to standard output). A symbolic link is followed; a
/// device, FIFO or socket is written through, never replaced; a replaced file keeps its permissions; a
/// directory, a file the user cannot write and a read-only file are refused. The temporary is removed on
/// every failure and on each of temporary_signals(). Throws InputError when the named file cannot be used or
/// written, std::runtime_error when standard output cannot be written.
void write_text_atomically(const std::string& path, const std::string& content);

/// What write_files_atomically does with a folder that does not exist.
enum class NewFolder {
  kRefuse,  ///< bad input, as for every single output file (`report`)
  kCreate,  ///< made (its parent must exist), and removed again when the set cannot be written (`demo`)
};

/// Writes several files into `dir`: every target is checked first (a directory, a device or an unwritable
/// file where one of them should go refuses the set before anything is written), each is then written under
/// a temporary name, and only when all are written are they renamed into place, so a failed write leaves
/// none of them. The folder is locked (flock(2)) from the checks to the last rename, so concurrent runs into
/// one folder leave one run's complete set. Each file is atomic; the set is not (a rename failing half-way,
/// which disk space cannot cause, leaves the earlier ones renamed).
void write_files_atomically(const std::string& dir,
                            const std::vector<std::pair<std::string, std::string>>& files,
                            NewFolder new_folder = NewFolder::kRefuse);

/// The signals on which every temporary of the run is removed before the signal ends the process as
/// usual: each whose default action ends it (signal(7)), but those that report a fault of the program
/// (SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGTRAP, SIGSYS, SIGABRT). A signal the process was started with
/// ignored stays ignored.
std::vector<int> temporary_signals();

/// Declares the files this run reads, before it reads any of them: each name's device and inode, after
/// symbolic links ("-": standard input). Names that are not a regular file (a built-in compass, a pipe, a
/// device, nothing) are left out. Replaces an earlier declaration.
void declare_inputs(const std::vector<std::string>& paths);

/// Throws InputError when `path` ("-": standard output) is the same file as a declared input, however it
/// is named (`..`, a hard link, a symbolic link). Every output of this file's functions passes it.
void refuse_output_that_is_an_input(const std::string& path);

/// An output written piece by piece, for one too large to hold in memory. "-" is standard output, written
/// through at each write(); a file is written under a temporary name beside it, as write_text_atomically
/// does, and renamed into place by commit(). Destroyed without commit() (an error part-way), the temporary
/// is removed and an existing file is left as it was. Throws std::runtime_error on failure.
class AtomicStreamWriter {
 public:
  explicit AtomicStreamWriter(const std::string& path);
  ~AtomicStreamWriter();
  AtomicStreamWriter(const AtomicStreamWriter&) = delete;
  AtomicStreamWriter& operator=(const AtomicStreamWriter&) = delete;

  /// Writes and flushes `data` (the caller gathers a block first).
  void write(std::string_view data);
  /// Renames the file into place (nothing more to do for standard output).
  void commit();

 private:
  std::string target_;
  std::string tmp_;
  int slot_ = -1;  ///< the temporary's entry in the signal handler's list
  std::FILE* file_ = nullptr;
  bool committed_ = false;
};

}  // namespace compasscal::io
