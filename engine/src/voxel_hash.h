// Private: open-addressing hash from integer cell coordinates to a 32-bit value (meshoptimizer
// style: power-of-two table, triangular quadratic probing, which visits every slot).
//
// Keys are packed into one 64-bit word (21 bits per axis), and keys and values live in separate
// arrays: most lookups of the decimation hit empty cells and touch only the key array.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace airtree {
namespace detail {

class VoxelHash {
 public:
  static constexpr uint32_t kEmpty = 0xffffffffu;
  // Cell coordinates must satisfy |c| < kMaxCell (checked by the caller).
  static constexpr int32_t kMaxCell = (1 << 20) - 2;

  // Starts small and doubles at load 1/2. May throw std::bad_alloc.
  VoxelHash() { rehash(1024); }

  // Value stored for cell (x, y, z), or kEmpty.
  uint32_t find(int32_t x, int32_t y, int32_t z) const noexcept {
    const uint64_t key = pack(x, y, z);
    for (size_t i = hash(key) & mask_, probe = 1;; i = (i + probe++) & mask_) {
      const uint64_t k = keys_[i];
      if (k == key) return values_[i];
      if (k == kEmptyKey) return kEmpty;
    }
  }
  // Value slot of cell (x, y, z), inserted with kEmpty if absent; valid until the next insert.
  // May throw std::bad_alloc when the table grows.
  uint32_t* insert(int32_t x, int32_t y, int32_t z) {
    if (2 * (size_ + 1) > keys_.size()) rehash(2 * keys_.size());
    const uint64_t key = pack(x, y, z);
    size_t i = hash(key) & mask_;
    for (size_t probe = 1;; i = (i + probe++) & mask_) {
      if (keys_[i] == key) return &values_[i];
      if (keys_[i] == kEmptyKey) break;
    }
    keys_[i] = key;
    values_[i] = kEmpty;
    ++size_;
    return &values_[i];
  }

 private:
  static constexpr uint64_t kEmptyKey = ~uint64_t(0);  // never produced by pack()
  static uint64_t pack(int32_t x, int32_t y, int32_t z) noexcept {
    const uint64_t o = uint64_t(1) << 20;
    return (uint64_t(int64_t(x) + int64_t(o))) | (uint64_t(int64_t(y) + int64_t(o)) << 21) |
           (uint64_t(int64_t(z) + int64_t(o)) << 42);
  }
  static size_t hash(uint64_t k) noexcept {
    k ^= k >> 31;
    k *= 0x9e3779b97f4a7c15ull;
    return size_t(k ^ (k >> 29));
  }
  void rehash(size_t cap) {
    std::vector<uint64_t> old_keys(cap, kEmptyKey);
    std::vector<uint32_t> old_values(cap, kEmpty);
    old_keys.swap(keys_);
    old_values.swap(values_);
    mask_ = cap - 1;
    for (size_t j = 0; j < old_keys.size(); ++j) {
      if (old_keys[j] == kEmptyKey) continue;
      size_t i = hash(old_keys[j]) & mask_;
      for (size_t probe = 1; keys_[i] != kEmptyKey; i = (i + probe++) & mask_) {}
      keys_[i] = old_keys[j];
      values_[i] = old_values[j];
    }
  }
  std::vector<uint64_t> keys_;
  std::vector<uint32_t> values_;
  size_t mask_ = 0;
  size_t size_ = 0;
};

}  // namespace detail
}  // namespace airtree
