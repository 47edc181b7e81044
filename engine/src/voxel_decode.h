// Private: decoding one stored voxel (any byte order). Shared by the volume view, the slab reader
// of the core-point stage and the typed trilinear sampler so that all three read identical bits.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>

namespace airtree::detail {

inline bool host_big_endian() noexcept {
  const uint16_t one = 1;
  unsigned char b;
  std::memcpy(&b, &one, 1);
  return b == 0;
}

// The value of type T stored at p, byte-reversed when swap is set. p need not be aligned.
template <typename T>
inline T load_voxel(const unsigned char* p, bool swap) noexcept {
  T v;
  if (!swap) {
    std::memcpy(&v, p, sizeof(T));
  } else {
    unsigned char b[sizeof(T)];
    for (size_t i = 0; i < sizeof(T); ++i) b[i] = p[sizeof(T) - 1 - i];
    std::memcpy(&v, b, sizeof(T));
  }
  return v;
}

}  // namespace airtree::detail
