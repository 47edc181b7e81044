// airtree — a static 3D k-d tree over an index permutation (nanoflann style, no virtual calls).
//
// Median split on the widest axis, leaves of at most 12 points, squared float distances. All
// comparisons are inclusive (<=). Queries are const and may run concurrently on one tree.
// Limits: count < 2^32. build() allocates and may throw std::bad_alloc (engine callers catch it
// and return kLimitExceeded); queries never allocate except by growing *out.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace airtree {

class KdTree {
 public:
  // Builds over count points; point p is at xyz[3*p .. 3*p+2]. The tree keeps a copy of the
  // coordinates (float). Leaf size 10–16.
  void build(const float* xyz, size_t count);

  size_t size() const noexcept { return count_; }

  // Appends to *out every index whose squared distance to q is <= radius2 (unsorted).
  void radius_search(const float q[3], float radius2, std::vector<uint32_t>* out) const;
  // Index of a nearest point and its squared distance; returns false on an empty tree.
  bool nearest(const float q[3], uint32_t* index, float* dist2) const;
  // Number of points within distance eps (squared: eps2) of the segment [a, b] (a == b is a
  // point). The search is pruned by the ball of radius |ab|/2 + eps around the midpoint
  // (paper III-B) and by the segment's bounding box grown by eps.
  size_t count_near_segment(const float a[3], const float b[3], float eps2) const;
  // Appends to *out every index within distance eps of the segment [a, b].
  void near_segment(const float a[3], const float b[3], float eps2,
                    std::vector<uint32_t>* out) const;

 private:
  struct Node {
    float lo[3], hi[3];    // bounding box of the node's points
    uint32_t begin, end;   // range in perm_
    uint32_t left, right;  // child nodes, 0 for a leaf (root is node 0, never a child)
  };
  size_t count_ = 0;
  std::vector<float> xyz_;      // 3*count, in permuted order
  std::vector<uint32_t> perm_;  // permuted position -> original index
  std::vector<Node> nodes_;
  uint32_t build_node(uint32_t begin, uint32_t end, int depth);
};

}  // namespace airtree
