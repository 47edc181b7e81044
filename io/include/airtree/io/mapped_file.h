// airtree io — read-only memory mappings: of a file, or of anonymous memory that is filled once
// (for inflated data) and then sealed read-only.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "airtree/status.h"

namespace airtree::io {

class MappedFile {
 public:
  MappedFile() = default;
  ~MappedFile();
  MappedFile(MappedFile&& other) noexcept;
  MappedFile& operator=(MappedFile&& other) noexcept;
  MappedFile(const MappedFile&) = delete;
  MappedFile& operator=(const MappedFile&) = delete;

  // Maps a whole regular file read-only. An empty file gives size() == 0 and data() == nullptr.
  // The file is opened without blocking and refused unless it is a regular file, so a FIFO or
  // a device never hangs the caller. Returns kOk or kIoError ("PATH: cannot open: <errno
  // text>", "PATH: not a regular file (a FIFO)").
  static Status map_file(const std::string& path, MappedFile* out);
  // Maps size bytes of zeroed anonymous writable memory (for inflation); call seal() when full.
  // Returns kOk or kLimitExceeded.
  static Status map_anonymous(size_t size, MappedFile* out);

  // Makes an anonymous mapping read-only.
  void seal() noexcept;
  void reset() noexcept;

  const unsigned char* data() const noexcept { return data_; }
  unsigned char* writable_data() noexcept { return writable_ ? data_ : nullptr; }
  size_t size() const noexcept { return size_; }
  // True for memory made by map_anonymous (an inflated copy), false for a file mapping.
  bool anonymous() const noexcept { return anonymous_; }

 private:
  unsigned char* data_ = nullptr;
  size_t size_ = 0;
  size_t map_size_ = 0;
  bool writable_ = false;
  bool anonymous_ = false;
};

// Opens path read-only without blocking (O_NONBLOCK, so a FIFO cannot hang) and checks with
// fstat that it is a regular file. On success *fd is open (the caller closes it) and *size is the
// file size. Returns kOk or kIoError ("PATH: cannot open: ...", "PATH: not a regular file (a FIFO)").
Status open_regular_file(const std::string& path, int* fd, uint64_t* size);

}  // namespace airtree::io
