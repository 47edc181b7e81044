// Private: point-to-segment squared distance in float, shared by the k-d tree's segment queries
// and the core filter's candidate scan so that both count exactly the same points.
#pragma once

#include <algorithm>

namespace airtree {
namespace detail {

// Segment [a, a + ab] with 1/|ab|^2 precomputed (0 when degenerate: the segment is a point).
struct SegmentRef {
  float a[3], ab[3], inv_len2;

  SegmentRef(const float pa[3], const float pb[3]) noexcept {
    float len2 = 0;
    for (int k = 0; k < 3; ++k) {
      a[k] = pa[k];
      ab[k] = pb[k] - pa[k];
      len2 += ab[k] * ab[k];
    }
    inv_len2 = len2 > 0 ? 1.0f / len2 : 0.0f;
  }

  float dist2(const float* p) const noexcept {
    const float ap0 = p[0] - a[0], ap1 = p[1] - a[1], ap2 = p[2] - a[2];
    float t = (ap0 * ab[0] + ap1 * ab[1] + ap2 * ab[2]) * inv_len2;
    t = std::min(std::max(t, 0.0f), 1.0f);
    const float e0 = ap0 - t * ab[0], e1 = ap1 - t * ab[1], e2 = ap2 - t * ab[2];
    return e0 * e0 + e1 * e1 + e2 * e2;
  }
};

}  // namespace detail
}  // namespace airtree
