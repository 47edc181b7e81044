// airtree — private: the per-slice engine of core points (paper III-A), exposed white-box so
// that tests can step it one insertion at a time and compare it with from-scratch oracles.
//
// Model (paper III-A.1): pixels are closed unit squares centred at integer (u, v); S is the union
// of the pixels inserted so far, 8-connected; its complement is 4-connected and the outside of the
// image belongs to the unbounded complement component. Insertion order: increasing value, ties by
// row-major index.
//
// Contour (paper Fig. 4): marching squares over grid squares whose corners are 4 neighbouring
// pixel centres; on an interval from an F vertex a to a non-F vertex b the endpoint is
// a + (t - va) / (vb - va) (b - a); saddles connect the two F vertices through the centre.
// Per component F we keep, over the squares with at least one F vertex:
//   A(t) = a0 + a1 t + a2 t^2                 exact (each square's F area is quadratic in t)
//   P(t) ~ p0 + p1 t                          exact for the 1-, 3-vertex and saddle cases (their
//                                             segments have a fixed direction, so their length
//                                             is linear in t); the 2-adjacent-vertex case
//                                             (length sqrt(1 + (s2 - s1)^2)) is replaced by its
//                                             chord over the square's lifetime [t_start, t_end],
//                                             t_start = max value of its S vertices, t_end = min
//                                             value of the others. The chord overestimates P;
//                                             measured against exact marching squares after
//                                             every insertion on 200 random 6..12 px noise
//                                             images: worst relative error 5.2 %, most
//                                             contours exact (tests/test_slice_topology.cpp).
// Sums are kept only for "tracked" components: no boundary flag (such a component can never be
// admissible again; the air outside the body and, later, the body itself form one boundary
// component) and minimum <= airway_upper (otherwise it can never emit: body tissue). An
// untracked component without the boundary flag keeps a pixel list (next_); when it merges into
// a tracked one its sums are rebuilt from scratch from the list (each pixel at most once per
// slice, since the minimum only decreases and the boundary flag is final). The output is the
// same as with sums everywhere: a merge is a topological event, so R tracking restarts anyway.
//
// Cost (callgrind, bench_core_points 256x256x100 with the earlier white-noise generator, slice
// gains attached, 3 x 6.55 M insertions per run, whole compute_core_points): 461 instructions
// per insertion before the tracking rule, 454 after (-1.7 %: the body's noise blobs mostly merge
// into lung components before reaching the border, so their sums are rebuilt). Split after:
// insertion/union-find/rebuild 173, square updates 157, sort 64, canonical sort 14, reset 12.
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

#include "airtree/core_points.h"

namespace airtree {
namespace detail {

// A(t) = a0 + a1 t + a2 t^2 and P(t) = p0 + p1 t of one square or one component.
struct ContourSums {
  double a0 = 0, a1 = 0, a2 = 0, p0 = 0, p1 = 0;
};

// Contribution of one grid square. v: the values of its vertices in cyclic order (q0..q3 around
// the square); in_f bit k set when q_k is in F. Values of non-F vertices must be >= those of the
// F vertices (true for any square while its configuration is current).
ContourSums square_contribution(const float v[4], unsigned in_f) noexcept;

class SliceTopology {
 public:
  // Upper bound of the heap bytes used for a width x height image (for memory budgets).
  static size_t scratch_bytes(int width, int height) noexcept;

  // Loads an image (row-major, u fastest) and sorts its pixels; S starts empty. Non-finite and
  // huge values are clamped to [-1e7, 1e7] (NaN -> 1e7) so that the arithmetic stays finite.
  // Only the pixels whose (clamped) value is <= sort_limit are sorted and can be inserted (a run
  // with stop_above = sort_limit never reaches the others): the sort is the largest cost after
  // the insertions, and a chest slice stopped at -400 HU inserts about half of its pixels.
  // May throw std::bad_alloc (callers at the public boundary catch it).
  void reset(const float* pixels, int width, int height,
             float sort_limit = std::numeric_limits<float>::infinity());

  // Inserts every remaining pixel, appending core points to *out.
  // Inserts the remaining pixels. With stop_above finite, stops before the first pixel brighter
  // than it and emits every component still admissible as if an event had ended it; so does the
  // end of the sorted pixels when reset() left some out (sort_limit).
  // With max_size > 0 the caller keeps only points of size <= max_size (core points' area cap):
  // a component that can no longer yield one stops being tracked (its insertions skip the
  // contour sums and the measure), and points larger than max_size may or may not be appended.
  // The points of size <= max_size are exactly those of max_size = 0, in the same order.
  void run(float airway_upper, std::vector<SliceCorePoint>* out,
           float stop_above = std::numeric_limits<float>::infinity(), uint32_t max_size = 0);

  // --- stepping interface (tests) ---
  size_t pixel_count() const noexcept { return size_t(width_) * size_t(height_); }
  // Pixels that can be inserted: those <= reset()'s sort_limit (all by default).
  size_t sorted_count() const noexcept { return order_.size(); }
  size_t inserted() const noexcept { return inserted_; }
  // Row-major (unpadded) index of the pixel inserted at rank r.
  uint32_t pixel_at_rank(size_t r) const noexcept;
  // The (clamped) value of a pixel, row-major index.
  float value(uint32_t pixel) const noexcept { return val_[pad(pixel)]; }
  // Inserts the next pixel in order.
  void insert_next(float airway_upper, std::vector<SliceCorePoint>* out);

  bool in_set(uint32_t pixel) const noexcept { return par_[pad(pixel)] != kNotIn; }
  // Component queries, by any pixel of the component (must be in S).
  uint32_t root_of(uint32_t pixel);  // padded index of the root: equal for the same component
  int holes(uint32_t pixel);
  bool touches_border(uint32_t pixel);
  uint32_t size(uint32_t pixel);
  // Whether the component's contour sums are maintained (no boundary flag, minimum <= the
  // airway_upper of the insertions, and not too large for run()'s max_size).
  bool tracked(uint32_t pixel);
  // Pixels whose squares were summed from scratch when an untracked component became tracked.
  uint64_t rebuilt_pixels() const noexcept { return rebuilt_pixels_; }
  // Valid only for a tracked component, at t in [its latest value, next value].
  double area(uint32_t pixel, double t);
  double perimeter(uint32_t pixel, double t);

 private:
  static constexpr int32_t kNotIn = -1;  // par_: not in S; >= 0 parent; <= -2 root of comp -(p+2)

  struct Comp {
    double a0, a1, a2, p0, p1;  // contour sums (maintained while !border)
    double su, sv;              // coordinate sums, for the centroid
    uint32_t size;
    int32_t holes;
    float tlast;  // value of the latest pixel added (t1 of the expansion measure)
    float minv;   // minimum intensity (= the value of its first pixel, by insertion order)
    float rmin, rt, mu, mv;  // minimum R since the last event, its T and centroid
    uint32_t msize;
    uint32_t head, tail;  // pixel list (via next_), kept only while untracked and !border
    uint8_t border, measured, tracked;
  };

  uint32_t pad(uint32_t pixel) const noexcept {
    return (pixel / uint32_t(width_) + 1) * uint32_t(pw_) + pixel % uint32_t(width_) + 1;
  }
  uint32_t find(uint32_t x) noexcept;
  Comp& comp_at_root(uint32_t root) noexcept { return comps_[size_t(-par_[root] - 2)]; }
  void insert_pixel(uint32_t p, float airway_upper, std::vector<SliceCorePoint>* out);
  void emit(const Comp& c, float airway_upper, std::vector<SliceCorePoint>* out);
  void update_squares(uint32_t p, unsigned mask, Comp& c) noexcept;
  void rebuild_sums(Comp& c) noexcept;
  void sort_pixels(float sort_limit);

  int width_ = 0, height_ = 0, pw_ = 0;
  double inv_pw_ = 0;
  int32_t off_[8] = {};  // padded offsets of the ring N, NE, E, SE, S, SW, W, NW
  size_t inserted_ = 0;
  uint32_t max_size_ = 0;       // run()'s max_size (0: none; insert_next after reset: none)
  std::vector<float> val_;      // padded (width+2) x (height+2)
  std::vector<int32_t> par_;    // padded; the frame stays kNotIn forever
  std::vector<uint32_t> next_;  // padded; next pixel of an untracked component's list
  uint64_t rebuilt_pixels_ = 0;
  std::vector<uint32_t> order_;  // padded indices in insertion order
  std::vector<uint32_t> keys_, keys_tmp_, order_tmp_, hist_;
  std::vector<Comp> comps_;
  std::vector<int32_t> free_comps_;
};

}  // namespace detail
}  // namespace airtree
