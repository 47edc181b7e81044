#include "inflate.h"

#include "airtree/io/boundary.h"

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdio>
#include <new>
#include <utility>

namespace airtree::io::detail {

Inflater::Inflater(const unsigned char* src, size_t n, std::string context)
    : src_(src), remaining_(n), context_(std::move(context)) {
  // 15 + 32: zlib or gzip header, detected automatically (MetaIO writes zlib, NIfTI/NRRD gzip).
  init_ok_ = inflateInit2(&zs_, 15 + 32) == Z_OK;
}

Inflater::~Inflater() {
  if (init_ok_) inflateEnd(&zs_);
}

Status Inflater::pull(unsigned char* dst, size_t n, size_t* got) {
  *got = 0;
  AIRTREE_FAIL_IF(!init_ok_, StatusCode::kInternal, context_ + ": zlib initialisation failed");
  while (*got < n && !ended_) {
    if (zs_.avail_in == 0 && remaining_ > 0) {
      const size_t chunk = std::min<size_t>(remaining_, size_t(1) << 30);
      zs_.next_in = const_cast<Bytef*>(src_);
      zs_.avail_in = uInt(chunk);
      src_ += chunk;
      remaining_ -= chunk;
    }
    const size_t want = std::min<size_t>(n - *got, size_t(1) << 30);
    zs_.next_out = dst + *got;
    zs_.avail_out = uInt(want);
    const int rc = inflate(&zs_, Z_NO_FLUSH);
    const size_t made = want - zs_.avail_out;
    *got += made;
    produced_ += made;
    if (rc == Z_STREAM_END) {
      // Another gzip member may follow (gzip allows concatenation); anything else after the
      // end, such as padding, is ignored.
      const size_t left = zs_.avail_in + remaining_;
      const unsigned char* next = zs_.next_in;
      if (left >= 2 && next[0] == 0x1f && next[1] == 0x8b) {
        AIRTREE_FAIL_IF(inflateReset(&zs_) != Z_OK, StatusCode::kInternal,
                        context_ + ": zlib reset failed");
        continue;
      }
      ended_ = true;
      break;
    }
    if (rc == Z_BUF_ERROR && zs_.avail_in == 0 && remaining_ == 0) break;  // input exhausted
    if (rc != Z_OK && rc != Z_BUF_ERROR) {
      return Status::Error(StatusCode::kInvalidInput,
                           context_ + ": corrupt compressed data: " +
                               (zs_.msg ? zs_.msg : "zlib error " + std::to_string(rc)));
    }
    if (made == 0 && zs_.avail_in == 0 && remaining_ == 0) break;
  }
  return Status::Ok();
}

Status Inflater::read(unsigned char* dst, size_t n) {
  size_t got = 0;
  AIRTREE_TRY(pull(dst, n, &got));
  AIRTREE_FAIL_IF(got < n, StatusCode::kInvalidInput,
                  context_ + ": compressed data truncated: stream ends after " +
                      std::to_string(produced_) + " bytes, " + std::to_string(produced_ - got + n) +
                      " expected");
  return Status::Ok();
}

Status Inflater::skip(uint64_t n) {
  unsigned char scratch[16384];
  while (n > 0) {
    const size_t step = size_t(std::min<uint64_t>(n, sizeof scratch));
    AIRTREE_TRY(read(scratch, step));
    n -= step;
  }
  return Status::Ok();
}

Status Inflater::expect_end() {
  unsigned char one;
  size_t got = 0;
  const uint64_t declared = produced_;
  AIRTREE_TRY(pull(&one, 1, &got));
  AIRTREE_FAIL_IF(got != 0, StatusCode::kInvalidInput,
                  context_ + ": compressed data inflates past its declared size of " +
                      std::to_string(declared) + " bytes");
  return Status::Ok();
}

std::string megabytes(uint64_t bytes) {
  char buf[40];
  const double mb = double(bytes) / 1048576.0;
  if (mb < 10)
    std::snprintf(buf, sizeof buf, "%.1f MB", std::ceil(mb * 10) / 10);
  else
    std::snprintf(buf, sizeof buf, "%.0f MB", std::ceil(mb));
  return buf;
}

Status load_voxels(const DataSource& source, uint64_t offset, uint64_t bytes, uint64_t total_stream,
                   bool check_end, const std::string& context, const ReadOptions& options,
                   VolumeFile* out, const unsigned char** base) {
  uint64_t end = 0;
  AIRTREE_FAIL_IF(add_overflows(offset, bytes, &end), StatusCode::kInvalidInput,
                  context + ": data offset " + std::to_string(offset) + " + size overflows");
  if (!source.compressed) {
    AIRTREE_FAIL_IF(end > source.size, StatusCode::kInvalidInput,
                    context + ": data truncated: " + std::to_string(bytes) +
                        " bytes needed at offset " + std::to_string(offset) + ", file has " +
                        std::to_string(source.size));
    *base = source.src + offset;
    return Status::Ok();
  }
  AIRTREE_FAIL_IF(bytes > uint64_t(SIZE_MAX), StatusCode::kLimitExceeded,
                  context + ": data too large");
  AIRTREE_FAIL_IF(options.max_inflated_bytes != 0 && bytes > options.max_inflated_bytes,
                  StatusCode::kLimitExceeded,
                  context + ": the compressed voxels inflate to " + megabytes(bytes) +
                      ", over the limit of " + megabytes(options.max_inflated_bytes) +
                      " for an inflated copy (ReadOptions::max_inflated_bytes, CLI --memory-mb)");
  {
    // The largest output the compressed bytes could give; more declared means truncated for sure.
    uint64_t most = 0;
    if (!mul_overflows(uint64_t(source.size), kMaxDeflateRatio, &most) &&
        !add_overflows(most, 4096, &most))
      AIRTREE_FAIL_IF(end > most, StatusCode::kInvalidInput,
                      context + ": compressed data truncated: " + std::to_string(source.size) +
                          " compressed bytes cannot inflate to the " + std::to_string(end) +
                          " bytes declared");
  }
  MappedFile m;
  Status st = MappedFile::map_anonymous(size_t(bytes), &m);
  if (!st.ok()) return Status::Error(st.code, context + ": " + st.detail);
  AIRTREE_TRY(guarded(context + ": inflating", [&] {
    Inflater inf(source.src, source.size, context);
    AIRTREE_TRY(inf.skip(offset));
    if (bytes > 0) AIRTREE_TRY(inf.read(m.writable_data(), size_t(bytes)));
    if (check_end) {
      if (total_stream > end) AIRTREE_TRY(inf.skip(total_stream - end));
      AIRTREE_TRY(inf.expect_end());
    }
    return Status::Ok();
  }));
  m.seal();
  *base = m.data();
  out->add_mapping(std::move(m));
  return Status::Ok();
}

}  // namespace airtree::io::detail
