// Static 3D k-d tree over an index permutation (nanoflann style): median split on the widest
// axis of each node's bounding box, leaves of at most kLeafSize points, squared distances.
// Used by the core filter (paper III-B) for the segment neighbourhood queries.
#include "kdtree.h"

#include <algorithm>
#include <cmath>

#include "segment_distance.h"

namespace airtree {

namespace {

constexpr uint32_t kLeafSize = 12;
// Median splits halve the count, so the depth is <= 32 for 2^32 points; DFS pushing both
// children needs at most depth + 1 stack slots.
constexpr int kStackSize = 80;

inline float sq(float v) noexcept { return v * v; }

// Squared distance from q to an axis-aligned box (0 inside). Rounding is monotone, so for any
// point p inside the box this never exceeds the squared distance computed by point_dist2:
// pruning with it never loses a point the exact test would accept.
inline float box_dist2(const float lo[3], const float hi[3], const float q[3]) noexcept {
  float d = 0;
  for (int a = 0; a < 3; ++a) {
    if (q[a] < lo[a])
      d += sq(lo[a] - q[a]);
    else if (q[a] > hi[a])
      d += sq(q[a] - hi[a]);
  }
  return d;
}

inline float point_dist2(const float* p, const float q[3]) noexcept {
  return sq(p[0] - q[0]) + sq(p[1] - q[1]) + sq(p[2] - q[2]);
}

// A query segment with the bounds used for pruning.
struct Segment {
  detail::SegmentRef ref;
  float mid[3], ball2;  // ball around the midpoint that contains every accepted point
  float lo[3], hi[3];   // bounding box of the segment, grown by eps
};

Segment make_segment(const float a[3], const float b[3], float eps2) noexcept {
  Segment s{detail::SegmentRef(a, b), {}, 0, {}, {}};
  float len2 = 0;
  for (int k = 0; k < 3; ++k) {
    len2 += s.ref.ab[k] * s.ref.ab[k];
    s.mid[k] = 0.5f * (a[k] + b[k]);
  }
  const float eps = std::sqrt(std::max(eps2, 0.0f));
  // Slack so that float rounding in the bounds never rejects a point the exact test accepts
  // (paper III-B: search restricted to the ball of radius lambda/2 + eps around the midpoint).
  const float slack = 1e-5f * (std::sqrt(len2) + eps) + 1e-6f;
  const float r = 0.5f * std::sqrt(len2) + eps + slack;
  s.ball2 = r * r;
  for (int k = 0; k < 3; ++k) {
    s.lo[k] = std::min(a[k], b[k]) - eps - slack;
    s.hi[k] = std::max(a[k], b[k]) + eps + slack;
  }
  return s;
}

inline bool box_may_touch(const Segment& s, const float lo[3], const float hi[3]) noexcept {
  for (int k = 0; k < 3; ++k)
    if (hi[k] < s.lo[k] || lo[k] > s.hi[k]) return false;
  return box_dist2(lo, hi, s.mid) <= s.ball2;
}

}  // namespace

void KdTree::build(const float* xyz, size_t count) {
  count_ = count;
  nodes_.clear();
  perm_.resize(count);
  for (size_t i = 0; i < count; ++i) perm_[i] = uint32_t(i);
  xyz_.assign(xyz, xyz + 3 * count);  // original order during the build
  if (count == 0) return;
  nodes_.reserve(2 * (count / kLeafSize + 1));
  build_node(0, uint32_t(count), 0);
  // Store coordinates in permuted order so that leaf scans are contiguous.
  std::vector<float> permuted(3 * count);
  for (size_t i = 0; i < count; ++i)
    for (int a = 0; a < 3; ++a) permuted[3 * i + a] = xyz_[3 * size_t(perm_[i]) + a];
  xyz_.swap(permuted);
}

uint32_t KdTree::build_node(uint32_t begin, uint32_t end, int depth) {
  (void)depth;  // balanced by construction: depth <= 32, no cap needed
  const uint32_t id = uint32_t(nodes_.size());
  nodes_.push_back(Node{});
  Node n;
  n.begin = begin;
  n.end = end;
  n.left = n.right = 0;
  for (int a = 0; a < 3; ++a) {
    n.lo[a] = xyz_[3 * size_t(perm_[begin]) + a];
    n.hi[a] = n.lo[a];
  }
  for (uint32_t i = begin + 1; i < end; ++i)
    for (int a = 0; a < 3; ++a) {
      const float v = xyz_[3 * size_t(perm_[i]) + a];
      n.lo[a] = std::min(n.lo[a], v);
      n.hi[a] = std::max(n.hi[a], v);
    }
  if (end - begin > kLeafSize) {
    int axis = 0;
    for (int a = 1; a < 3; ++a)
      if (n.hi[a] - n.lo[a] > n.hi[axis] - n.lo[axis]) axis = a;
    // Split by count, not by value: degenerate sets (all equal, collinear) still halve, which
    // bounds the depth. Ties on the split value may fall on both sides; the boxes stay exact.
    const uint32_t mid = begin + (end - begin) / 2;
    const float* c = xyz_.data();
    std::nth_element(perm_.begin() + begin, perm_.begin() + mid, perm_.begin() + end,
                     [c, axis](uint32_t x, uint32_t y) {
                       return c[3 * size_t(x) + axis] < c[3 * size_t(y) + axis];
                     });
    n.left = build_node(begin, mid, depth + 1);
    n.right = build_node(mid, end, depth + 1);
  }
  nodes_[id] = n;
  return id;
}

void KdTree::radius_search(const float q[3], float radius2, std::vector<uint32_t>* out) const {
  if (count_ == 0) return;
  uint32_t stack[kStackSize];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& n = nodes_[stack[--top]];
    if (box_dist2(n.lo, n.hi, q) > radius2) continue;
    if (n.left == 0) {
      for (uint32_t i = n.begin; i < n.end; ++i)
        if (point_dist2(&xyz_[3 * size_t(i)], q) <= radius2) out->push_back(perm_[i]);
    } else {
      stack[top++] = n.right;
      stack[top++] = n.left;
    }
  }
}

bool KdTree::nearest(const float q[3], uint32_t* index, float* dist2) const {
  if (count_ == 0) return false;
  struct Entry {
    uint32_t node;
    float d2;
  };
  Entry stack[kStackSize];
  int top = 0;
  stack[top++] = {0, box_dist2(nodes_[0].lo, nodes_[0].hi, q)};
  float best = INFINITY;
  uint32_t best_i = perm_[0];
  bool found = false;
  while (top > 0) {
    const Entry e = stack[--top];
    if (found && e.d2 > best) continue;
    const Node& n = nodes_[e.node];
    if (n.left == 0) {
      for (uint32_t i = n.begin; i < n.end; ++i) {
        const float d = point_dist2(&xyz_[3 * size_t(i)], q);
        if (!found || d < best) {
          best = d;
          best_i = perm_[i];
          found = true;
        }
      }
    } else {
      const float dl = box_dist2(nodes_[n.left].lo, nodes_[n.left].hi, q);
      const float dr = box_dist2(nodes_[n.right].lo, nodes_[n.right].hi, q);
      // Push the farther child first so the nearer one is explored first.
      if (dl <= dr) {
        stack[top++] = {n.right, dr};
        stack[top++] = {n.left, dl};
      } else {
        stack[top++] = {n.left, dl};
        stack[top++] = {n.right, dr};
      }
    }
  }
  *index = best_i;
  *dist2 = best;
  return true;
}

size_t KdTree::count_near_segment(const float a[3], const float b[3], float eps2) const {
  if (count_ == 0) return 0;
  const Segment s = make_segment(a, b, eps2);
  size_t total = 0;
  uint32_t stack[kStackSize];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& n = nodes_[stack[--top]];
    if (!box_may_touch(s, n.lo, n.hi)) continue;
    if (n.left == 0) {
      for (uint32_t i = n.begin; i < n.end; ++i)
        total += s.ref.dist2(&xyz_[3 * size_t(i)]) <= eps2 ? 1 : 0;
    } else {
      stack[top++] = n.right;
      stack[top++] = n.left;
    }
  }
  return total;
}

void KdTree::near_segment(const float a[3], const float b[3], float eps2,
                          std::vector<uint32_t>* out) const {
  if (count_ == 0) return;
  const Segment s = make_segment(a, b, eps2);
  uint32_t stack[kStackSize];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& n = nodes_[stack[--top]];
    if (!box_may_touch(s, n.lo, n.hi)) continue;
    if (n.left == 0) {
      for (uint32_t i = n.begin; i < n.end; ++i)
        if (s.ref.dist2(&xyz_[3 * size_t(i)]) <= eps2) out->push_back(perm_[i]);
    } else {
      stack[top++] = n.right;
      stack[top++] = n.left;
    }
  }
}

}  // namespace airtree
