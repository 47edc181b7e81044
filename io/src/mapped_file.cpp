#include "airtree/io/mapped_file.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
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
  }
  return *this;
}

void MappedFile::reset() noexcept {
  if (data_ != nullptr && map_size_ > 0) ::munmap(data_, map_size_);
  data_ = nullptr;
  size_ = map_size_ = 0;
  writable_ = false;
}

Status MappedFile::map_file(const std::string& path, MappedFile* out) {
  out->reset();
  int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return Status::Error(StatusCode::kIoError, path + ": cannot open: " + std::strerror(errno));
  struct stat st;
  if (::fstat(fd, &st) != 0) {
    int e = errno;
    ::close(fd);
    return Status::Error(StatusCode::kIoError, path + ": cannot stat: " + std::strerror(e));
  }
  if (!S_ISREG(st.st_mode)) {
    ::close(fd);
    return Status::Error(StatusCode::kIoError, path + ": not a regular file");
  }
  if (st.st_size == 0) {
    ::close(fd);
    return Status::Ok();
  }
  void* p = ::mmap(nullptr, size_t(st.st_size), PROT_READ, MAP_PRIVATE, fd, 0);
  int e = errno;
  ::close(fd);  // the mapping stays valid
  if (p == MAP_FAILED) return Status::Error(StatusCode::kIoError, path + ": cannot map: " + std::strerror(e));
  out->data_ = static_cast<unsigned char*>(p);
  out->size_ = out->map_size_ = size_t(st.st_size);
  return Status::Ok();
}

Status MappedFile::map_anonymous(size_t size, MappedFile* out) {
  out->reset();
  if (size == 0) return Status::Ok();
  void* p = ::mmap(nullptr, size, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS | MAP_NORESERVE, -1, 0);
  if (p == MAP_FAILED)
    return Status::Error(StatusCode::kLimitExceeded,
                         "cannot map " + std::to_string(size) + " bytes: " + std::strerror(errno));
  out->data_ = static_cast<unsigned char*>(p);
  out->size_ = out->map_size_ = size;
  out->writable_ = true;
  return Status::Ok();
}

void MappedFile::seal() noexcept {
  if (writable_ && data_ != nullptr) ::mprotect(data_, map_size_, PROT_READ);
  writable_ = false;
}

}  // namespace airtree::io
