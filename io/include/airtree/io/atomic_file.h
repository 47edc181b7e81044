// airtree io — atomic output files (git's lock files, mkstemp(3)): every writer of the project
// (meshes, point sets, volumes, the CLI report, the phantom's truth) goes through this one class.
//
// The data go to a temporary created exclusively next to the target
// (".NAME.tmp-XXXXXXXXXXXX", twelve random characters; O_CREAT|O_EXCL|O_NOFOLLOW: never an
// existing file, never through a link planted at that name), then fsync, close, rename over the
// target. A reader never sees a partial file and the target is untouched on any failure: every
// error path and the destructor remove the temporary. Live temporaries are kept in a fixed
// registry that remove_temporaries_signal_safe() unlinks from a signal handler.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "airtree/status.h"

namespace airtree::io {

class AtomicFile {
 public:
  AtomicFile() = default;
  ~AtomicFile();  // removes the temporary unless committed
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  // Creates the temporary for `path`. `format` names the file kind in messages
  // ("PATH: FORMAT: cannot create a temporary file: <errno text>"). Returns kOk or kIoError.
  Status open(const std::string& path, const std::string& format);
  // Appends n bytes (retrying short writes and EINTR). Returns kOk or kIoError.
  Status write(const void* data, size_t n);
  // Writes n bytes at offset `at` without moving the append position. Returns kOk or kIoError.
  Status pwrite(const void* data, size_t n, uint64_t at);
  // fsync + close; the rename is separate so that two files can be committed together.
  // Returns kOk or kIoError (deferred write errors are reported here).
  Status finish();
  // finish() if not done yet, then renames the temporary over the target. Returns kOk or kIoError.
  Status commit();
  // Removes the temporary now (idempotent; nothing happens after commit()).
  void discard() noexcept;

  bool is_open() const noexcept { return fd_ >= 0; }
  uint64_t written() const noexcept { return written_; }
  const std::string& path() const noexcept { return path_; }
  const std::string& temp_path() const noexcept { return tmp_; }

 private:
  Status error(const char* what, int err) const;
  Status write_all(const void* data, size_t n, int64_t at);
  std::string path_, format_, tmp_;
  int fd_ = -1;
  int slot_ = -1;  // registry slot, -1 when none
  bool committed_ = false;
  uint64_t written_ = 0;
};

// Writes n bytes to path atomically (one AtomicFile: open, write, commit).
// Returns kOk or kIoError "PATH: FORMAT: what failed: <errno text>".
Status write_file_atomic(const std::string& path, const std::string& format, const void* data,
                         size_t n);

// Unlinks every temporary that is still live. Async-signal-safe (only unlink(2) on paths stored
// in a fixed array): for a host's SIGINT/SIGTERM handler before it exits. The registry holds 64
// temporaries at once; one opened beyond that still works but is not seen here.
void remove_temporaries_signal_safe() noexcept;

// A fixed list of extra paths that the same kind of handler may unlink, for a host that wants
// the outputs it already committed during a run removed on a signal too. add returns a handle
// (-1 when the 64 slots are full); remove forgets it. Thread-safe; remove_paths_signal_safe is
// async-signal-safe.
int add_cleanup_path(const std::string& path) noexcept;
void remove_cleanup_path(int handle) noexcept;
void remove_paths_signal_safe() noexcept;

}  // namespace airtree::io
