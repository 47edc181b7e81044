// Private: open-addressing hash from integer cell coordinates to a 32-bit value (meshoptimizer
// style: power-of-two table, triangular quadratic probing, which visits every slot).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace airtree {
namespace detail {

class VoxelHash {
 public:
  static constexpr uint32_t kEmpty = 0xffffffffu;

  // Table for up to `expected` distinct keys at load factor <= 1/2. May throw std::bad_alloc.
  explicit VoxelHash(size_t expected) {
    size_t cap = 16;
    while (cap < 2 * expected) cap *= 2;
    slots_.assign(cap, Slot{{0, 0, 0}, kEmpty});
    mask_ = cap - 1;
  }

  // Value stored for key, or kEmpty.
  uint32_t find(int32_t x, int32_t y, int32_t z) const noexcept {
    for (size_t i = hash(x, y, z) & mask_, probe = 1;; i = (i + probe++) & mask_) {
      const Slot& s = slots_[i];
      if (s.value == kEmpty) return kEmpty;
      if (s.key[0] == x && s.key[1] == y && s.key[2] == z) return s.value;
    }
  }
  // Pointer to the value slot of key, inserted with kEmpty-initialised value if absent. The
  // caller must store a value != kEmpty. At most `expected` distinct keys may be inserted.
  uint32_t* insert(int32_t x, int32_t y, int32_t z) noexcept {
    for (size_t i = hash(x, y, z) & mask_, probe = 1;; i = (i + probe++) & mask_) {
      Slot& s = slots_[i];
      if (s.value == kEmpty) {
        s.key[0] = x, s.key[1] = y, s.key[2] = z;
        return &s.value;
      }
      if (s.key[0] == x && s.key[1] == y && s.key[2] == z) return &s.value;
    }
  }

 private:
  struct Slot {
    int32_t key[3];
    uint32_t value;
  };
  static size_t hash(int32_t x, int32_t y, int32_t z) noexcept {
    uint64_t h = uint64_t(uint32_t(x)) * 0x9e3779b97f4a7c15ull;
    h ^= uint64_t(uint32_t(y)) * 0xc2b2ae3d27d4eb4full;
    h ^= uint64_t(uint32_t(z)) * 0x165667b19e3779f9ull;
    h ^= h >> 29;
    h *= 0xbf58476d1ce4e5b9ull;
    return size_t(h ^ (h >> 32));
  }
  std::vector<Slot> slots_;
  size_t mask_ = 0;
};

}  // namespace detail
}  // namespace airtree
