// airtree — disjoint-set forest (union by size, path halving) over 32-bit indices.
//
// Used by the carving of paper III-D ("the disjoint-set data structure described in [16]") and for
// edge-connected components of the output mesh. Private to the engine.
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

namespace airtree {

class DisjointSet {
 public:
  DisjointSet() = default;
  // n singletons; may throw std::bad_alloc (callers catch it at the public boundary).
  explicit DisjointSet(size_t n) : parent_(n), size_(n, 1) {
    for (size_t i = 0; i < n; ++i) parent_[i] = uint32_t(i);
  }
  size_t element_count() const noexcept { return parent_.size(); }

  uint32_t find(uint32_t x) noexcept {
    // Path halving: every visited node points to its grandparent (amortised near-constant).
    while (parent_[x] != x) {
      parent_[x] = parent_[parent_[x]];
      x = parent_[x];
    }
    return x;
  }
  // Number of elements in the set whose root is `root` (only meaningful for roots).
  uint32_t size_of_root(uint32_t root) const noexcept { return size_[root]; }
  // Merges the sets of roots a and b (a != b, both roots); returns the new root.
  uint32_t unite_roots(uint32_t a, uint32_t b) noexcept {
    if (size_[a] < size_[b]) std::swap(a, b);
    parent_[b] = a;
    size_[a] += size_[b];
    return a;
  }
  // Regrouping (the carving's cavity split): x becomes a root of `size` elements, or a child of
  // root, whose size grows by one. The caller re-points every element of the sets it regroups,
  // so that no path runs through an element of another group.
  void make_root(uint32_t x, uint32_t size) noexcept {
    parent_[x] = x;
    size_[x] = size;
  }
  void attach_to_root(uint32_t x, uint32_t root) noexcept {
    parent_[x] = root;
    ++size_[root];
  }
  uint32_t unite(uint32_t a, uint32_t b) noexcept {
    a = find(a);
    b = find(b);
    return a == b ? a : unite_roots(a, b);
  }

 private:
  std::vector<uint32_t> parent_;
  std::vector<uint32_t> size_;
};

}  // namespace airtree
