// DICOM RLE Lossless decoder (PS3.5 Annex G). See dicom_rle.h.
#include "dicom_rle.h"

#include <algorithm>
#include <cstring>

namespace airtree::io::dicom_detail {
namespace {

uint32_t le32(const unsigned char* p) {
  return uint32_t(p[0]) | uint32_t(p[1]) << 8 | uint32_t(p[2]) << 16 | uint32_t(p[3]) << 24;
}

}  // namespace

Status rle_decode_frame(const unsigned char* src, size_t size, uint32_t rows, uint32_t columns,
                        unsigned bytes_per_sample, unsigned char* dst, size_t dst_size,
                        const std::string& context) {
  const auto fail = [&](const std::string& what) {
    return Status::Error(StatusCode::kInvalidInput, context + ": RLE: " + what);
  };
  if (bytes_per_sample != 1 && bytes_per_sample != 2 && bytes_per_sample != 4)
    return fail("bytes per sample " + std::to_string(bytes_per_sample));
  const uint64_t plane = uint64_t(rows) * columns;
  if (dst_size != plane * bytes_per_sample) return fail("output buffer size mismatch");
  if (size < 64)
    return fail("fragment of " + std::to_string(size) + " bytes has no 64-byte header");
  const uint32_t segments = le32(src);
  if (segments != bytes_per_sample) {
    if (segments == 3 * bytes_per_sample)
      return Status::Error(StatusCode::kUnsupported,
                           context + ": RLE: " + std::to_string(segments) +
                               " segments: 3 samples per pixel (colour) are not supported");
    return fail("header declares " + std::to_string(segments) + " segments, " +
                std::to_string(bytes_per_sample * 8) + "-bit samples need " +
                std::to_string(bytes_per_sample));
  }
  uint32_t offset[16];
  for (uint32_t s = 0; s < segments; ++s) offset[s] = le32(src + 4 + 4 * size_t(s));
  offset[segments] = uint32_t(std::min<size_t>(size, 0xFFFFFFFFu));
  if (offset[0] != 64)
    return fail("segment 1 offset " + std::to_string(offset[0]) + " (must be 64)");
  for (uint32_t s = 0; s < segments; ++s)
    if (offset[s + 1] < offset[s] || offset[s + 1] > size)
      return fail("segment " + std::to_string(s + 1) + " offsets " + std::to_string(offset[s]) +
                  ".." + std::to_string(offset[s + 1]) + " outside the " + std::to_string(size) +
                  "-byte fragment");
  for (uint32_t s = 0; s < segments; ++s) {
    // Segment s holds byte (bytes_per_sample - 1 - s) of every little-endian sample.
    unsigned char* out = dst + (bytes_per_sample - 1 - s);
    const size_t stride = bytes_per_sample;
    const unsigned char* p = src + offset[s];
    const unsigned char* end = src + offset[s + 1];
    uint64_t got = 0;
    const auto too_long = [&](uint64_t n) {
      return fail("segment " + std::to_string(s + 1) + " decodes to more than " +
                  std::to_string(plane) + " bytes (" + std::to_string(columns) + "x" +
                  std::to_string(rows) + "): a run of " + std::to_string(n) + " at byte " +
                  std::to_string(got));
    };
    while (p < end) {
      if (got == plane) {
        // G.4: one byte of padding to an even length is allowed after the data.
        if (end - p <= 1) break;
        return too_long(uint64_t(end - p));
      }
      const int8_t h = int8_t(*p++);
      if (h >= 0) {  // literal: h + 1 bytes follow
        const uint64_t n = uint64_t(h) + 1;
        if (uint64_t(end - p) < n)
          return fail("segment " + std::to_string(s + 1) + " literal run of " + std::to_string(n) +
                      " bytes runs past the segment end");
        if (n > plane - got) return too_long(n);
        for (uint64_t i = 0; i < n; ++i) out[(got + i) * stride] = p[i];
        p += n;
        got += n;
      } else if (h != -128) {  // replicate the next byte 1 - h times
        const uint64_t n = uint64_t(1 - int(h));
        if (p >= end)
          return fail("segment " + std::to_string(s + 1) + " replicate run has no byte to repeat");
        if (n > plane - got) return too_long(n);
        const unsigned char v = *p++;
        for (uint64_t i = 0; i < n; ++i) out[(got + i) * stride] = v;
        got += n;
      }
    }
    if (got != plane)
      return fail("segment " + std::to_string(s + 1) + " decodes to " + std::to_string(got) +
                  " bytes, the frame needs " + std::to_string(plane) + " (" +
                  std::to_string(columns) + "x" + std::to_string(rows) + ")");
  }
  return Status::Ok();
}

}  // namespace airtree::io::dicom_detail
