// Filtering core points by coherence along segments (paper III-B).
//
// The K lowest-uncertainty core points form C. For each q in C, D random unit directions d are
// tried; the score of d is the number of points of C within eps of the interval [q, q + lambda d]
// (q itself counts). If the best score exceeds N, every point within eps of the best interval is
// marked. The output is the marked points. Distances are in physical ijk (ijk * spacing).
#include "airtree/core_filter.h"

#include <algorithm>
#include <cmath>
#include <new>
#include <numeric>
#include <string>

#include "kdtree.h"
#include "points_parallel.h"
#include "random.h"
#include "segment_distance.h"
#include "spacing.h"
#include "thin_slice.h"

namespace airtree {

int64_t default_selected_count(uint64_t voxel_count) noexcept {
  // Paper III-B: 15,000 for scans of 57–103 M voxels, "roughly proportional to the cube root of
  // the voxel count". Floor of 100 so that tiny test volumes still have a usable C.
  const double k = 15000.0 * std::cbrt(double(voxel_count) / 80e6);
  return std::max<int64_t>(100, int64_t(std::llround(k)));
}

namespace {

// The principal axis (unit eigenvector of the largest eigenvalue of sum (p - q)(p - q)^T) of the
// candidates cxyz around q; with `tip`, only of those within eps2 of the segment q..tip, and
// oriented towards their centroid. False when there are fewer than two points or no spread.
bool principal_axis(const float* q, const std::vector<float>& cxyz, const float* tip, float eps2,
                    double axis[3]) {
  double m[6] = {0, 0, 0, 0, 0, 0}, sum[3] = {0, 0, 0};
  size_t n = 0;
  const detail::SegmentRef seg(q, tip ? tip : q);
  for (size_t c = 0; c + 2 < cxyz.size(); c += 3) {
    if (tip && !(seg.dist2(&cxyz[c]) <= eps2)) continue;
    const double d[3] = {double(cxyz[c]) - q[0], double(cxyz[c + 1]) - q[1],
                         double(cxyz[c + 2]) - q[2]};
    m[0] += d[0] * d[0], m[1] += d[0] * d[1], m[2] += d[0] * d[2];
    m[3] += d[1] * d[1], m[4] += d[1] * d[2], m[5] += d[2] * d[2];
    for (int a = 0; a < 3; ++a) sum[a] += d[a];
    ++n;
  }
  if (n < 2) return false;
  // Power iteration from the coordinate axis of largest variance: the 3x3 matrix is symmetric
  // positive semi-definite, 32 rounds are far more than a streak's dominant axis needs.
  double v[3] = {m[0] >= m[3] && m[0] >= m[5] ? 1.0 : 0.0, m[3] > m[0] && m[3] >= m[5] ? 1.0 : 0.0,
                 m[5] > m[0] && m[5] > m[3] ? 1.0 : 0.0};
  for (int it = 0; it < 32; ++it) {
    const double w[3] = {m[0] * v[0] + m[1] * v[1] + m[2] * v[2],
                         m[1] * v[0] + m[3] * v[1] + m[4] * v[2],
                         m[2] * v[0] + m[4] * v[1] + m[5] * v[2]};
    const double len = std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
    if (!(len > 0)) return false;
    for (int a = 0; a < 3; ++a) v[a] = w[a] / len;
  }
  const double side = v[0] * sum[0] + v[1] * sum[1] + v[2] * sum[2];
  for (int a = 0; a < 3; ++a) axis[a] = side < 0 ? -v[a] : v[a];
  return true;
}

bool finite_point(const CorePoint& p) noexcept {
  return std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z) &&
         std::isfinite(p.uncertainty) && std::isfinite(p.threshold);
}

// (uncertainty, then the canonical order of sort_core_points_canonical, then input index):
// a total order, so the selection and the output do not depend on the input permutation except
// through exact duplicates, which are ordered by index.
struct ByUncertainty {
  const std::vector<CorePoint>* pts;
  bool operator()(uint32_t ia, uint32_t ib) const noexcept {
    const CorePoint& a = (*pts)[ia];
    const CorePoint& b = (*pts)[ib];
    if (a.uncertainty != b.uncertainty) return a.uncertainty < b.uncertainty;
    if (a.orientation != b.orientation) return a.orientation < b.orientation;
    if (a.z != b.z) return a.z < b.z;
    if (a.y != b.y) return a.y < b.y;
    if (a.x != b.x) return a.x < b.x;
    if (a.threshold != b.threshold) return a.threshold < b.threshold;
    if (a.size != b.size) return a.size < b.size;
    return ia < ib;
  }
};

// Size band of a component (CoreFilterParams::band_share): floor(log2(size)), 0 for size <= 1.
int size_band(uint32_t size) noexcept {
  int b = 0;
  while (b < 31 && (uint32_t(2) << b) <= size) ++b;
  return b;
}

// The first k of `in` by ByUncertainty; with 0 < share < 1 a band already holding
// ceil(share x k) selected points is skipped, and when every band is full the skipped ones fill
// k in uncertainty order. The result is in ByUncertainty order.
void select_order(const std::vector<CorePoint>& in, size_t k, double share,
                  std::vector<uint32_t>* order) {
  order->resize(in.size());
  std::iota(order->begin(), order->end(), 0u);
  if (share > 0 && share < 1 && k < in.size()) {
    std::sort(order->begin(), order->end(), ByUncertainty{&in});
    const size_t quota = size_t(std::ceil(share * double(k)));
    size_t used[32] = {};
    std::vector<uint32_t> chosen, skipped;
    chosen.reserve(k);
    for (size_t s = 0; s < order->size() && chosen.size() < k; ++s) {
      const uint32_t i = (*order)[s];
      size_t& u = used[size_band(in[i].size)];
      if (u >= quota) {
        if (skipped.size() < k) skipped.push_back(i);
        continue;
      }
      ++u;
      chosen.push_back(i);
    }
    // Every band full before K: the skipped points fill K in uncertainty order.
    for (size_t s = 0; s < skipped.size() && chosen.size() < k; ++s) chosen.push_back(skipped[s]);
    std::sort(chosen.begin(), chosen.end(), ByUncertainty{&in});
    order->swap(chosen);
  } else if (k < order->size()) {
    std::partial_sort(order->begin(), order->begin() + std::ptrdiff_t(k), order->end(),
                      ByUncertainty{&in});
    order->resize(k);
  } else {
    std::sort(order->begin(), order->end(), ByUncertainty{&in});
  }
}

}  // namespace

double band_share(const VolumeGeometry& g, const CoreFilterParams& p) noexcept {
  const bool thin = detail::max_spacing(g) <= p.band_max_spacing_mm;
  return thin && p.band_share > 0 && p.band_share < 1 ? p.band_share : 0.0;
}

namespace {

Status validate(const std::vector<CorePoint>& in, const VolumeGeometry& g,
                const CoreFilterParams& p) {
  for (int a = 0; a < 3; ++a)
    AIRTREE_FAIL_IF(
        !(std::isfinite(g.spacing[a]) && g.spacing[a] > 0), StatusCode::kInvalidArgument,
        "core filter: spacing[" + std::to_string(a) + "] = " + std::to_string(g.spacing[a]));
  AIRTREE_FAIL_IF(p.selected_count < 0, StatusCode::kInvalidArgument,
                  "core filter: selected_count = " + std::to_string(p.selected_count));
  AIRTREE_FAIL_IF(p.directions < 1 || p.directions > 1000000, StatusCode::kInvalidArgument,
                  "core filter: directions = " + std::to_string(p.directions));
  AIRTREE_FAIL_IF(!(std::isfinite(p.streak_length) && p.streak_length > 0),
                  StatusCode::kInvalidArgument,
                  "core filter: streak_length = " + std::to_string(p.streak_length));
  AIRTREE_FAIL_IF(!(std::isfinite(p.streak_epsilon) && p.streak_epsilon > 0),
                  StatusCode::kInvalidArgument,
                  "core filter: streak_epsilon = " + std::to_string(p.streak_epsilon));
  AIRTREE_FAIL_IF(!(std::isfinite(p.streak_slices) && p.streak_slices >= 0),
                  StatusCode::kInvalidArgument,
                  "core filter: streak_slices = " + std::to_string(p.streak_slices));
  AIRTREE_FAIL_IF(!(p.band_share >= 0 && p.band_share <= 1), StatusCode::kInvalidArgument,
                  "core filter: band_share = " + std::to_string(p.band_share));
  AIRTREE_FAIL_IF(!(p.band_max_spacing_mm >= 0), StatusCode::kInvalidArgument,
                  "core filter: band_max_spacing_mm = " + std::to_string(p.band_max_spacing_mm));
  AIRTREE_FAIL_IF(!(p.continue_wide_ratio >= 0) || !std::isfinite(p.continue_wide_ratio),
                  StatusCode::kInvalidArgument,
                  "core filter: continue_wide_ratio = " + std::to_string(p.continue_wide_ratio));
  AIRTREE_FAIL_IF(p.continue_min_count < 0, StatusCode::kInvalidArgument,
                  "core filter: continue_min_count = " + std::to_string(p.continue_min_count));
  AIRTREE_FAIL_IF(
      !(p.refine_max_spacing_mm >= 0), StatusCode::kInvalidArgument,
      "core filter: refine_max_spacing_mm = " + std::to_string(p.refine_max_spacing_mm));
  AIRTREE_FAIL_IF(p.streak_min_count < 0, StatusCode::kInvalidArgument,
                  "core filter: streak_min_count = " + std::to_string(p.streak_min_count));
  AIRTREE_FAIL_IF(in.size() >= size_t(UINT32_MAX), StatusCode::kLimitExceeded,
                  "core filter: " + std::to_string(in.size()) + " points");
  for (size_t i = 0; i < in.size(); ++i)
    AIRTREE_FAIL_IF(!finite_point(in[i]), StatusCode::kInvalidArgument,
                    "core filter: point " + std::to_string(i) +
                        " has a non-finite coordinate, uncertainty or threshold");
  return Status::Ok();
}

Status filter_impl(const std::vector<CorePoint>& in, const VolumeGeometry& g,
                   const CoreFilterParams& p, const Execution& exec, std::vector<CorePoint>* out) {
  AIRTREE_TRY(validate(in, g, p));
  out->clear();
  const int64_t k_want =
      p.selected_count > 0 ? p.selected_count : default_selected_count(g.voxel_count());
  size_t k = size_t(std::min<int64_t>(k_want, int64_t(in.size())));

  std::vector<uint32_t> order;
  select_order(in, k, band_share(g, p), &order);
  k = order.size();
  // C in physical ijk; position s of C is the point's rank, which also seeds its generator.
  std::vector<float> xyz(3 * k);
  for (size_t s = 0; s < k; ++s) {
    const CorePoint& c = in[order[s]];
    xyz[3 * s] = float(double(c.x) * g.spacing[0]);
    xyz[3 * s + 1] = float(double(c.y) * g.spacing[1]);
    xyz[3 * s + 2] = float(double(c.z) * g.spacing[2]);
  }
  KdTree tree;
  tree.build(xyz.data(), k);

  const double unit = g.mean_spacing();
  // The principal-axis refinement is for slices up to refine_max_spacing_mm (CoreFilterParams).
  const bool refine = detail::refine_applies(p, g);
  // Issue 17: at least streak_slices x (largest - smallest spacing) on anisotropic grids.
  const float lambda =
      std::max(float(p.streak_length * unit), float(p.streak_slices * detail::spacing_excess(g)));
  const float eps = float(p.streak_epsilon * unit);
  const float eps2 = eps * eps;
  std::vector<float> best_end(3 * k);
  std::vector<uint32_t> best_count(k, 0);
  // Every segment from q of length lambda lies in the ball of radius lambda + eps around q, so
  // one radius query per point gathers the candidates of all D directions (a superset of each
  // direction's midpoint ball, paper III-B); each direction then scans only those candidates
  // with the same distance function as KdTree::count_near_segment, hence the same counts.
  const uint64_t seed = derive_stage_seed(exec.seed, 1);
  const float reach = (lambda + eps) * (1.0f + 1e-5f) + 1e-6f;
  // The best streak of C's point s: the direction with the most candidates within epsilon of
  // its segment, over the random directions (and the principal axes when refining); the first
  // best direction wins ties.
  auto best_streak = [&](size_t s, std::vector<uint32_t>& cand, std::vector<float>& cxyz) {
    Rng rng(seed, s);
    const float* q = &xyz[3 * s];
    cand.clear();
    tree.radius_search(q, reach * reach, &cand);
    cxyz.resize(3 * cand.size());
    for (size_t c = 0; c < cand.size(); ++c)
      for (int a = 0; a < 3; ++a) cxyz[3 * c + a] = xyz[3 * size_t(cand[c]) + a];
    size_t best = 0;
    float end[3] = {q[0], q[1], q[2]};
    auto try_dir = [&](const double* d) {
      const float tip[3] = {float(q[0] + lambda * d[0]), float(q[1] + lambda * d[1]),
                            float(q[2] + lambda * d[2])};
      const detail::SegmentRef seg(q, tip);
      size_t count = 0;
      for (size_t c = 0; c < cand.size(); ++c) count += seg.dist2(&cxyz[3 * c]) <= eps2 ? 1 : 0;
      if (count > best) {
        best = count;
        end[0] = tip[0], end[1] = tip[1], end[2] = tip[2];
      }
    };
    for (int t = 0; t < p.directions; ++t) {
      double d[3];
      rng.unit_vector(d);
      try_dir(d);
    }
    if (refine) {
      double axis[3];
      if (principal_axis(q, cxyz, nullptr, 0.0f, axis)) {
        try_dir(axis);
        const double back[3] = {-axis[0], -axis[1], -axis[2]};
        try_dir(back);
      }
      for (int round = 0; round < 2 && best > 0; ++round) {
        const float tip[3] = {end[0], end[1], end[2]};
        if (principal_axis(q, cxyz, tip, eps2, axis)) try_dir(axis);
      }
    }
    best_count[s] = uint32_t(best);
    for (int a = 0; a < 3; ++a) best_end[3 * s + a] = end[a];
  };
  AIRTREE_TRY(detail::parallel_chunks(k, exec.thread_count(), Stage::kFilter, exec.progress,
                                      "core filter", [&](size_t b, size_t e) {
                                        std::vector<uint32_t> cand;
                                        std::vector<float> cxyz;
                                        for (size_t s = b; s < e; ++s) best_streak(s, cand, cxyz);
                                      }));

  // Marking is cheap (one query per accepted point) and done serially, so no shared writes.
  std::vector<uint8_t> marked(k, 0);
  std::vector<uint32_t> hits;
  for (size_t s = 0; s < k; ++s) {
    if (best_count[s] <= uint32_t(p.streak_min_count)) continue;
    hits.clear();
    tree.near_segment(&xyz[3 * s], &best_end[3 * s], eps2, &hits);
    for (uint32_t h : hits) marked[h] = 1;
  }
  // Continuation (CoreFilterParams::continue_min_count): the closure of the rule, by a work
  // list of newly marked points; a candidate within lambda of one marks its own best streak.
  const uint32_t m_cont = uint32_t(std::max(0, p.continue_min_count));
  if (detail::continuation_applies(p, g)) {
    std::vector<uint8_t> pending(k, 0);  // a candidate whose streak is not marked yet
    std::vector<uint32_t> work;
    for (size_t s = 0; s < k; ++s) {
      pending[s] = best_count[s] > m_cont && best_count[s] <= uint32_t(p.streak_min_count);
      if (marked[s]) work.push_back(uint32_t(s));
    }
    const float lambda2 = lambda * lambda;
    std::vector<uint32_t> near;
    // CoreFilterParams::continue_wide_ratio: a candidate within lambda and within 1.5 r + 2 mean
    // spacings of a point the paper's rule marked, of radius r at least the ratio x its own, is
    // never continued (the wall band of a much wider bronchus).
    const double wide = p.continue_wide_ratio;
    if (wide > 0) {
      auto radius = [&](size_t t) { return detail::disk_radius_mm(in[order[t]], g); };
      const double band = 2.0 * g.mean_spacing();
      for (size_t c = 0; c < k; ++c) {
        if (!pending[c]) continue;
        const double rc = radius(c);
        near.clear();
        tree.radius_search(&xyz[3 * c], lambda2, &near);
        for (uint32_t m : near) {
          if (!marked[m]) continue;
          const double rm = radius(m);
          if (!(rm >= wide * rc)) continue;
          double d2 = 0;
          for (int a = 0; a < 3; ++a) {
            const double d = double(xyz[3 * c + a]) - double(xyz[3 * size_t(m) + a]);
            d2 += d * d;
          }
          const double reach = 1.5 * rm + band;
          if (d2 <= reach * reach) {
            pending[c] = 0;
            break;
          }
        }
      }
    }
    while (!work.empty()) {
      const uint32_t m = work.back();
      work.pop_back();
      near.clear();
      tree.radius_search(&xyz[3 * size_t(m)], lambda2, &near);
      for (uint32_t c : near) {
        if (!pending[c]) continue;
        pending[c] = 0;
        hits.clear();
        tree.near_segment(&xyz[3 * size_t(c)], &best_end[3 * size_t(c)], eps2, &hits);
        for (uint32_t h : hits)
          if (!marked[h]) {
            marked[h] = 1;
            work.push_back(h);
          }
      }
    }
  }
  size_t n_marked = 0;
  for (uint8_t m : marked) n_marked += m;
  out->reserve(n_marked);
  for (size_t s = 0; s < k; ++s)
    if (marked[s]) out->push_back(in[order[s]]);
  return Status::Ok();
}

}  // namespace

Status select_core_points(const std::vector<CorePoint>& in, const VolumeGeometry& geometry,
                          const CoreFilterParams& params, std::vector<uint32_t>* order) {
  if (order == nullptr)
    return Status::Error(StatusCode::kInvalidArgument, "core filter: order is null");
  try {
    order->clear();
    AIRTREE_TRY(validate(in, geometry, params));
    const int64_t k_want = params.selected_count > 0
                               ? params.selected_count
                               : default_selected_count(geometry.voxel_count());
    select_order(in, size_t(std::min<int64_t>(k_want, int64_t(in.size()))),
                 band_share(geometry, params), order);
    return Status::Ok();
  } catch (const std::bad_alloc&) {
    order->clear();
    return Status::Error(StatusCode::kLimitExceeded, "core filter: out of memory");
  }
}

Status filter_core_points(const std::vector<CorePoint>& in, const VolumeGeometry& geometry,
                          const CoreFilterParams& params, const Execution& exec,
                          std::vector<CorePoint>* out) {
  if (out == nullptr)
    return Status::Error(StatusCode::kInvalidArgument, "core filter: out is null");
  try {
    return filter_impl(in, geometry, params, exec, out);
  } catch (const std::bad_alloc&) {
    out->clear();
    return Status::Error(StatusCode::kLimitExceeded, "core filter: out of memory");
  } catch (...) {
    out->clear();
    return Status::Error(StatusCode::kInternal, "core filter: unexpected exception");
  }
}

}  // namespace airtree
