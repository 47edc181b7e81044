// Atomic output files and the signal-safe registry of live temporaries.
#include "airtree/io/atomic_file.h"

#include <fcntl.h>
#include <sys/random.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdint>
#include <chrono>
#include <cstring>

namespace airtree::io {
namespace {

// A fixed table of paths that a signal handler may unlink. A slot is free (0), being filled
// (1) or live (2); the handler reads only live slots, and a slot is marked free before it is
// ever refilled, so the handler never sees a half-written path.
constexpr int kSlots = 64;
constexpr size_t kPathMax = 4096;
struct Slot {
  std::atomic<int> state{0};
  char path[kPathMax] = {};
};
static_assert(std::atomic<int>::is_always_lock_free, "the signal handler needs lock-free atomics");

struct Registry {
  Slot slots[kSlots];
  int add(const std::string& p) noexcept {
    if (p.size() >= kPathMax) return -1;
    for (int i = 0; i < kSlots; ++i) {
      int expected = 0;
      if (slots[i].state.compare_exchange_strong(expected, 1)) {
        std::memcpy(slots[i].path, p.c_str(), p.size() + 1);
        slots[i].state.store(2);
        return i;
      }
    }
    return -1;
  }
  void remove(int i) noexcept {
    if (i >= 0 && i < kSlots) slots[i].state.store(0);
  }
  void unlink_all() noexcept {
    for (Slot& s : slots)
      if (s.state.load() == 2) ::unlink(s.path);
  }
};

// Constant-initialised (no constructor runs), so a signal handler may use them at any time.
Registry g_temporaries;
Registry g_cleanup_paths;
Registry& temporaries() { return g_temporaries; }
Registry& cleanup_paths() { return g_cleanup_paths; }

// Twelve characters of [A-Za-z0-9] from getrandom(2), or from the clock and a counter when the
// kernel has none to give (the exclusive create still guarantees a fresh file).
std::string random_suffix() {
  static const char kChars[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789";
  unsigned char r[12];
  if (::getrandom(r, sizeof r, GRND_NONBLOCK) != ssize_t(sizeof r)) {
    static std::atomic<uint64_t> counter{0};
    uint64_t x = uint64_t(std::chrono::steady_clock::now().time_since_epoch().count()) ^
                 (counter.fetch_add(1) * 0x9e3779b97f4a7c15ull) ^ (uint64_t(::getpid()) << 40);
    for (unsigned char& c : r) {
      x ^= x >> 33, x *= 0xff51afd7ed558ccdull, x ^= x >> 29;
      c = static_cast<unsigned char>(x);
    }
  }
  std::string s(sizeof r, 'x');
  for (size_t i = 0; i < sizeof r; ++i) s[i] = kChars[r[i] % 62];
  return s;
}

}  // namespace

AtomicFile::~AtomicFile() { discard(); }

Status AtomicFile::error(const char* what, int err) const {
  return Status::Error(StatusCode::kIoError,
                       path_ + ": " + format_ + ": " + what + ": " + std::strerror(err));
}

Status AtomicFile::open(const std::string& path, const std::string& format) {
  discard();
  path_ = path;
  format_ = format;
  committed_ = false;
  written_ = 0;
  if (path.empty() || path.back() == '/')
    return Status::Error(StatusCode::kIoError, path + ": " + format + ": not a file name");
  for (int attempt = 0; attempt < 100; ++attempt) {
    std::string tmp = path + ".tmp-" + random_suffix();
    // Registered before it exists, so that a signal between the create and the registration
    // cannot leave it behind (unlinking a name that does not exist yet is harmless).
    const int slot = temporaries().add(tmp);
    const int fd =
        ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC | O_NOCTTY, 0666);
    if (fd >= 0) {
      fd_ = fd;
      slot_ = slot;
      tmp_ = std::move(tmp);
      return Status::Ok();
    }
    const int e = errno;
    temporaries().remove(slot);
    if (e != EEXIST) return error("cannot create a temporary file", e);
  }
  return error("cannot create a temporary file", EEXIST);
}

// Writes all n bytes at `at` (pwrite) or at the file position (at < 0), retrying short writes
// and EINTR; any other failure discards the temporary.
Status AtomicFile::write_all(const void* data, size_t n, int64_t at) {
  if (fd_ < 0) return error("write failed", EBADF);
  const unsigned char* p = static_cast<const unsigned char*>(data);
  while (n > 0) {
    const ssize_t w = at < 0 ? ::write(fd_, p, n) : ::pwrite(fd_, p, n, off_t(at));
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) {
      const int e = w < 0 ? errno : EIO;
      discard();
      return error("write failed", e);
    }
    p += w;
    n -= size_t(w);
    if (at < 0)
      written_ += uint64_t(w);
    else
      at += w;
  }
  return Status::Ok();
}

Status AtomicFile::write(const void* data, size_t n) { return write_all(data, n, -1); }

Status AtomicFile::pwrite(const void* data, size_t n, uint64_t at) {
  if (at > uint64_t(INT64_MAX)) return error("write failed", EINVAL);
  return write_all(data, n, int64_t(at));
}

Status AtomicFile::finish() {
  if (fd_ < 0) return tmp_.empty() ? error("not open", EBADF) : Status::Ok();
  if (::fsync(fd_) != 0 && errno != EINVAL && errno != EROFS) {
    const int e = errno;
    discard();
    return error("fsync failed", e);
  }
  const int fd = fd_;
  fd_ = -1;
  if (::close(fd) != 0 && errno != EINTR) {
    const int e = errno;
    discard();
    return error("close failed", e);
  }
  return Status::Ok();
}

Status AtomicFile::commit() {
  if (committed_) return Status::Ok();
  AIRTREE_TRY(finish());
  if (tmp_.empty()) return error("not open", EBADF);
  if (::rename(tmp_.c_str(), path_.c_str()) != 0) {
    const int e = errno;
    discard();
    return error("rename failed", e);
  }
  committed_ = true;
  temporaries().remove(slot_);
  slot_ = -1;
  tmp_.clear();
  return Status::Ok();
}

void AtomicFile::discard() noexcept {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  if (!tmp_.empty() && !committed_) ::unlink(tmp_.c_str());
  temporaries().remove(slot_);
  slot_ = -1;
  tmp_.clear();
}

Status write_file_atomic(const std::string& path, const std::string& format, const void* data,
                         size_t n) {
  AtomicFile f;
  AIRTREE_TRY(f.open(path, format));
  AIRTREE_TRY(f.write(data, n));
  return f.commit();
}

void remove_temporaries_signal_safe() noexcept { temporaries().unlink_all(); }

int add_cleanup_path(const std::string& path) noexcept { return cleanup_paths().add(path); }
void remove_cleanup_path(int handle) noexcept { cleanup_paths().remove(handle); }
void remove_paths_signal_safe() noexcept { cleanup_paths().unlink_all(); }

}  // namespace airtree::io
