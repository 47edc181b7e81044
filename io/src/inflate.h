// Private: bounded, streaming zlib/gzip inflation for the volume readers.
//
// A compressed volume is inflated once, straight into an anonymous mapping of exactly the
// declared size (DESIGN.md: no other whole-volume copy). The declared size is the bound: a
// stream that ends early is "truncated", one that produces more is an error.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include <zlib.h>

#include "airtree/io/mapped_file.h"
#include "airtree/io/volume_file.h"
#include "airtree/status.h"
#include "text_header.h"

namespace airtree::io::detail {

// True when the bytes start with the gzip magic 1f 8b.
inline bool is_gzip(const unsigned char* p, size_t n) {
  return n >= 2 && p[0] == 0x1f && p[1] == 0x8b;
}

// Pulls inflated bytes from a zlib or gzip stream (auto-detected; concatenated gzip members are
// followed). Errors name `context` ("PATH: nifti") and are kInvalidInput.
class Inflater {
 public:
  Inflater(const unsigned char* src, size_t n, std::string context);
  ~Inflater();
  Inflater(const Inflater&) = delete;
  Inflater& operator=(const Inflater&) = delete;

  // Fills dst with exactly n bytes, or fails with "...: compressed data truncated".
  Status read(unsigned char* dst, size_t n);
  // Discards n bytes of output.
  Status skip(uint64_t n);
  // Succeeds only when the stream has no more output ("inflates past its declared size").
  Status expect_end();
  uint64_t produced() const noexcept { return produced_; }

 private:
  // Inflates into dst up to n bytes; *got receives the count; stops at the end of the stream.
  Status pull(unsigned char* dst, size_t n, size_t* got);

  z_stream zs_{};
  const unsigned char* src_;
  size_t remaining_;  // input bytes not yet handed to zlib
  std::string context_;
  uint64_t produced_ = 0;
  bool init_ok_ = false;
  bool ended_ = false;
};

// Where a reader's voxel bytes live: a byte range of `src` (raw) or, when compressed, the
// inflated stream after skipping `offset` bytes.
struct DataSource {
  const unsigned char* src = nullptr;
  size_t size = 0;
  bool compressed = false;
};

// Makes `bytes` of voxel data available at *base: for a raw source it checks that
// [offset, offset+bytes) lies inside src and points into it (the caller keeps src mapped); for a
// compressed source it inflates into an anonymous mapping owned by `out`, then seals it.
// `total_stream` (>= offset + bytes) is the declared inflated size: when the stream is compressed
// and check_end is set, the output beyond offset+bytes is skipped up to total_stream and anything
// more is an error.
// Before anything is mapped or inflated (decompression bombs): the inflated copy must fit in
// options.max_inflated_bytes (kLimitExceeded, stated in MB), and the compressed bytes must be able
// to produce offset + bytes at all (deflate inflates at most kMaxDeflateRatio : 1; otherwise the
// stream is necessarily truncated: kInvalidInput).
Status load_voxels(const DataSource& source, uint64_t offset, uint64_t bytes, uint64_t total_stream,
                   bool check_end, const std::string& context, const ReadOptions& options,
                   VolumeFile* out, const unsigned char** base);

// Deflate's largest expansion (a 258-byte match per ~2 bits, plus block overhead: 1032:1).
constexpr uint64_t kMaxDeflateRatio = 1032;

// "12.5 MB" / "4094 MB" (MiB, rounded up) for messages about sizes and limits.
std::string megabytes(uint64_t bytes);

}  // namespace airtree::io::detail
