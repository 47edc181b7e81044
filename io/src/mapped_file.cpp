#include "airtree/io/mapped_file.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstring>
#include <utility>

namespace airtree::io {

MappedFile::~MappedFile() { reset(); }

MappedFile::MappedFile(MappedFile&& other) noexcept { *this = std::move(other); }

MappedFile& MappedFile::operator=(MappedFile&& other) noexcept {
  if (this != &other) {
    reset();
    data_ = std::exchange(other.data_, nullptr);
    size_ = std::exchange(other.size_, 0);
    map_size_ = std::exchange(other.map_size_, 0);
    writable_ = std::exchange(other.writable_, false);
    anonymous_ = std::exchange(other.anonymous_, false);
  }
  return *this;
}

void MappedFile::reset() noexcept {
  if (data_ != nullptr && map_size_ > 0) ::munmap(data_, map_size_);
  data_ = nullptr;
  size_ = map_size_ = 0;
  writable_ = false;
  anonymous_ = false;
}

static const char* file_kind(mode_t mode) {
  if (S_ISDIR(mode)) return "a directory";
  if (S_ISFIFO(mode)) return "a FIFO";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISSOCK(mode)) return "a socket";
  return "not a regular file";
}

Status open_regular_file(const std::string& path, int* fd_out, uint64_t* size_out) {
  *fd_out = -1;
  // O_NONBLOCK: opening a FIFO (or a device) must not wait for a writer before the check below.
  // It has no effect on the reads and maps of a regular file.
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC | O_NOCTTY);
  if (fd < 0)
    return Status::Error(StatusCode::kIoError, path + ": cannot open: " + std::strerror(errno));
  struct stat st;
  if (::fstat(fd, &st) != 0) {
    const int e = errno;
    ::close(fd);
    return Status::Error(StatusCode::kIoError, path + ": cannot stat: " + std::strerror(e));
  }
  if (!S_ISREG(st.st_mode)) {
    ::close(fd);
    const char* kind = file_kind(st.st_mode);
    return Status::Error(
        StatusCode::kIoError,
        path + ": not a regular file" +
            (std::strcmp(kind, "not a regular file") ? std::string(" (") + kind + ")" : ""));
  }
  *fd_out = fd;
  *size_out = uint64_t(st.st_size);
  return Status::Ok();
}

Status MappedFile::map_file(const std::string& path, MappedFile* out) {
  out->reset();
  int fd = -1;
  uint64_t size = 0;
  AIRTREE_TRY(open_regular_file(path, &fd, &size));
  if (size == 0) {
    ::close(fd);
    return Status::Ok();
  }
  if (size > uint64_t(SIZE_MAX)) {
    ::close(fd);
    return Status::Error(StatusCode::kLimitExceeded, path + ": file too large to map");
  }
  void* p = ::mmap(nullptr, size_t(size), PROT_READ, MAP_PRIVATE, fd, 0);
  int e = errno;
  ::close(fd);  // the mapping stays valid
  if (p == MAP_FAILED)
    return Status::Error(StatusCode::kIoError, path + ": cannot map: " + std::strerror(e));
  out->data_ = static_cast<unsigned char*>(p);
  out->size_ = out->map_size_ = size_t(size);
  return Status::Ok();
}

Status MappedFile::map_anonymous(size_t size, MappedFile* out) {
  out->reset();
  if (size == 0) return Status::Ok();
  void* p = ::mmap(nullptr, size, PROT_READ | PROT_WRITE,
                   MAP_PRIVATE | MAP_ANONYMOUS | MAP_NORESERVE, -1, 0);
  if (p == MAP_FAILED)
    return Status::Error(StatusCode::kLimitExceeded,
                         "cannot map " + std::to_string(size) + " bytes: " + std::strerror(errno));
  out->data_ = static_cast<unsigned char*>(p);
  out->size_ = out->map_size_ = size;
  out->writable_ = true;
  out->anonymous_ = true;
  return Status::Ok();
}

void MappedFile::seal() noexcept {
  if (writable_ && data_ != nullptr) ::mprotect(data_, map_size_, PROT_READ);
  writable_ = false;
}

}  // namespace airtree::io
