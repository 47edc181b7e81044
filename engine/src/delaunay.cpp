// Delaunay tetrahedralization through Qhull's reentrant API (paper III-D: "Quickhull [21]").
//
// This is the only file of the project that includes Qhull headers. Qhull reports errors by
// longjmp to the setjmp inside qh_new_qhull, which then returns a nonzero exit code; outside that
// window qh_errexit would call exit(), so after qh_new_qhull returns we only read Qhull's data
// structures (no Qhull call that can fail) and free them on every path.
//
// Options "d Qbb Qt Qz Q5": d Delaunay (lift to the paraboloid), Qbb scale the lifted coordinate,
// Qt triangulate merged (cospherical, lattice-like) facets into possibly zero-volume tets, Qz a
// point at infinity that keeps cospherical input well conditioned (its facets are upper-Delaunay
// and dropped). 'Qc' was dropped: it only keeps coplanar (non-vertex) points in facet lists,
// which we never read, at a few % of time. 'Q5' skips qh_check_maxout, the final search that
// raises each facet's outer plane (maxoutside) over the points near it, and with it the keeping
// of near-inside points while partitioning: neither changes a facet or a vertex, and we read
// nothing else (the same tetrahedra, and byte-identical meshes on all nine regression inputs).
// Delaunay stage, medians of 3, quiet: crop 1.92 -> 1.54 s, LIDC 6.61 -> 6.33 s, phantom
// 5.77 -> 5.63 s (session 10).
// Performance (2-core shared machine, CPU seconds, median of 3, tools/bench/bench_delaunay):
//   input            before (Qc, std qh_pointid matching)   after        qdelaunay Qt Qz Fv
//   63,360 CT wall   3.05 s                                 2.49 s       3.03 s
//   50k tubes        2.29 s                                 1.64 s       2.07 s
//   100k tubes       5.37 s                                 3.57 s       4.47 s
//   200k tubes      11.13 s                                 8.72 s      10.44 s   (466 MB RSS)
// (wall time under load was up to 2-3x these). What helped: Morton pre-sort of the points (Qhull
// partitions points by facet; locality cuts cache misses, ~10-20 %, more for larger inputs),
// inlined point ids (our extraction was ~15 % of the time through qh_pointid/qh_setsize calls),
// neighbours in Qhull's documented order verified on our own arrays and tetrahedron indices in
// the facets' visitid (extraction about 13 % -> 5.5 % of the stage, perf; LIDC-IDRI-0001's one
// call 15.5 -> 13.9 CPU s),
// no 'Qc'. Qhull itself is ~85 % of the time
// (qh_distplane, vertex-neighbour upkeep for merging, qh_findgood_all): ~20-30k points/s here,
// growing slightly super-linearly; no option changes that by more than ~25 %.
// 'QJ' (joggle, no merging) measured 2.31/1.35/3.05/6.78 s for the rows above (15-25 % faster,
// 15 % less memory) but was not chosen: tets are then Delaunay only for the joggled points (the
// exact input may violate the empty sphere by ~1e-11 relative), near-duplicates become vertices
// of tiny tets, and Qhull may retry with larger joggle; the gain does not reach the pipeline's
// budget either. A few-second Delaunay of 300k points needs an incremental (Bowyer-Watson,
// BRIO/Hilbert order) tetrahedralizer instead of Qhull.
//
// Blocks (issue 12, DelaunayParams, docs/delaunay.md): from kDelaunayBlockPathPoints points on, or
// when asked, the points are moved by a hashed 2e-8 of their extent (ties), split k-d into blocks,
// each block triangulated by its own qhT on its points plus a ghost margin, on worker threads;
// a block keeps the tetrahedra of radius <= margin whose circumcentre it owns (exactly the global
// ones), and run_blocks sews them by face triples, telling hull faces (one small convex hull of
// the blocks' hull vertices) from faces toward the left-out wide tetrahedra (kOmittedTet), and
// puts them in a canonical order (the same arrays for any block count). The cuts balance the
// points with margins and the count follows the threads (auto_block_count). Any disagreement
// between blocks falls back to the one call. Qhull's progress lines ('TF', through
// an fopencookie stream) carry progress and cancel (qh->STOPadd) into every Qhull run.
//
// Duplicates: exact duplicate input points are removed before Qhull (the lowest index is kept,
// later copies appear in no tet); points Qhull finds within its precision of another vertex are
// likewise not vertices. Point ids are mapped back to input indices at the end.
#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <functional>
#include <limits>
#include <memory>
#include <mutex>
#include <new>
#include <string>
#include <thread>
#include <vector>

#include "airtree/delaunay.h"

extern "C" {
#include <libqhull_r/qhull_ra.h>
}

namespace airtree {
namespace {

// How a Qhull run talks back: a shared stop flag, the calling thread's progress poll (null on
// worker threads: progress.h allows callbacks from the calling thread only) and this run's
// vertex count so far.
struct QhullHook {
  std::atomic<bool>* cancel = nullptr;
  std::function<bool()> poll;
  std::atomic<uint64_t>* vertices = nullptr;
};

// Qhull's message stream: an in-memory FILE (Qhull must never write to the host's stderr) made
// with fopencookie, so that every message Qhull prints runs our code on Qhull's own thread. With
// option 'TFn' Qhull prints a progress line every n new facets (qh_buildtracing, about every
// 10 ms here); on each message we publish the vertex count, poll the host (calling thread) and,
// on cancel, set qh->STOPadd ('TA1'), which qh_buildhull checks before adding each point: Qhull
// then returns normally with a partial hull, which we discard. The progress lines are not kept.
class QhullSink {
 public:
  explicit QhullSink(const QhullHook& hook) : hook_(hook) {
    cookie_io_functions_t io = {nullptr, &QhullSink::write, nullptr, nullptr};
    file_ = ::fopencookie(this, "w", io);
    if (file_) std::setvbuf(file_, nullptr, _IONBF, 0);
  }
  ~QhullSink() {
    if (file_) std::fclose(file_);
  }
  QhullSink(const QhullSink&) = delete;
  QhullSink& operator=(const QhullSink&) = delete;
  FILE* get() const { return file_; }
  void attach(qhT* qh) { qh_ = qh; }
  bool cancelled() const { return cancelled_; }
  // Qhull's error line ("QH6xxx ..."), else the first line written.
  std::string error_line() const {
    size_t at = text_.find("QH6");
    if (at == std::string::npos) at = text_.find_first_not_of(" \n\r\t");
    if (at == std::string::npos) return std::string();
    const size_t end = text_.find('\n', at);
    return text_.substr(at, end == std::string::npos ? std::string::npos : end - at);
  }

 private:
  static ssize_t write(void* cookie, const char* buf, size_t size) {
    QhullSink* self = static_cast<QhullSink*>(cookie);
    size_t lead = 0;
    while (lead < size && (buf[lead] == '\n' || buf[lead] == ' ')) ++lead;
    const bool progress_line = size - lead >= 3 && std::memcmp(buf + lead, "At ", 3) == 0;
    if (!progress_line && self->text_.size() < kMaxText)
      self->text_.append(buf, std::min(size, kMaxText - self->text_.size()));
    self->on_message();
    return ssize_t(size);
  }
  void on_message() {
    if (qh_ == nullptr) return;
    if (hook_.vertices)
      hook_.vertices->store(uint64_t(std::max(0, qh_->num_vertices)), std::memory_order_relaxed);
    bool stop = hook_.cancel && hook_.cancel->load(std::memory_order_relaxed);
    if (!stop && hook_.poll && !hook_.poll()) {
      stop = true;
      if (hook_.cancel) hook_.cancel->store(true);
    }
    if (stop) {
      cancelled_ = true;
      qh_->STOPadd = 1;
    }
  }
  static constexpr size_t kMaxText = 16384;
  QhullHook hook_;
  FILE* file_ = nullptr;
  qhT* qh_ = nullptr;
  std::string text_;
  bool cancelled_ = false;
};

// Owns a qhT and frees Qhull's long and short memory on every exit path.
class QhullSession {
 public:
  explicit QhullSession(FILE* err) {
    qh_ = static_cast<qhT*>(std::calloc(1, sizeof(qhT)));
    if (qh_) qh_zero(qh_, err);
  }
  ~QhullSession() { reset(); }
  QhullSession(const QhullSession&) = delete;
  QhullSession& operator=(const QhullSession&) = delete;
  qhT* get() const { return qh_; }
  void reset() {
    if (!qh_) return;
    int curlong = 0, totlong = 0;
    qh_freeqhull(qh_, !qh_ALL);
    qh_memfreeshort(qh_, &curlong, &totlong);
    std::free(qh_);
    qh_ = nullptr;
  }

 private:
  qhT* qh_ = nullptr;
};

inline double orient3d(const double* a, const double* b, const double* c, const double* d) {
  const double bx = b[0] - a[0], by = b[1] - a[1], bz = b[2] - a[2];
  const double cx = c[0] - a[0], cy = c[1] - a[1], cz = c[2] - a[2];
  const double dx = d[0] - a[0], dy = d[1] - a[1], dz = d[2] - a[2];
  return bx * (cy * dz - cz * dy) - by * (cx * dz - cz * dx) + bz * (cx * dy - cy * dx);
}

// See the top of the file for why these options (and no 'Qc', no 'QJ').
#ifndef AIRTREE_QHULL_OPTIONS  // overridable only for benchmarking experiments
#define AIRTREE_QHULL_OPTIONS "qhull d Qbb Qt Qz Q5"
#endif
// Progress lines (see QhullSink); they change nothing else.
#ifndef AIRTREE_QHULL_REPORT
#define AIRTREE_QHULL_REPORT " TF2000"
#endif
#ifndef AIRTREE_QHULL_PRESORT
#define AIRTREE_QHULL_PRESORT 1
#endif

// Spreads the low 21 bits of v so that bit b lands on bit 3b (for a 63-bit Morton key).
inline uint64_t spread3(uint64_t v) {
  v &= 0x1fffff;
  v = (v | v << 32) & 0x1f00000000ffffULL;
  v = (v | v << 16) & 0x1f0000ff0000ffULL;
  v = (v | v << 8) & 0x100f00f00f00f00fULL;
  v = (v | v << 4) & 0x10c30c30c30c30c3ULL;
  v = (v | v << 2) & 0x1249249249249249ULL;
  return v;
}

// The distinct input points, scaled to physical ijk, in Morton order, with their input indices.
struct Prepared {
  std::vector<uint32_t> original;  // point id -> input index
  std::vector<coordT> pts;         // 3 per point
  double lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};
  size_t count() const { return original.size(); }
};

Status prepare(const float* xyz, size_t count, const double scale[3], Prepared* pr) {
  AIRTREE_FAIL_IF(scale == nullptr, StatusCode::kInvalidArgument, "delaunay: null scale");
  for (int a = 0; a < 3; ++a)
    AIRTREE_FAIL_IF(!(std::isfinite(scale[a]) && scale[a] > 0), StatusCode::kInvalidArgument,
                    "delaunay: scale[" + std::to_string(a) + "] = " + std::to_string(scale[a]));
  AIRTREE_FAIL_IF(count < 4, StatusCode::kInvalidArgument,
                  "delaunay: " + std::to_string(count) + " points, at least 4 needed");
  AIRTREE_FAIL_IF(xyz == nullptr, StatusCode::kInvalidArgument, "delaunay: null points");
  // Qhull counts points in int and ids in 32-bit; keep a margin for the point at infinity.
  AIRTREE_FAIL_IF(count > size_t(std::numeric_limits<int>::max() / 4), StatusCode::kLimitExceeded,
                  "delaunay: " + std::to_string(count) + " points exceed Qhull's limit");

  double lo[3] = {HUGE_VAL, HUGE_VAL, HUGE_VAL}, hi[3] = {-HUGE_VAL, -HUGE_VAL, -HUGE_VAL};
  for (size_t p = 0; p < count; ++p) {
    for (int a = 0; a < 3; ++a) {
      const float v = xyz[3 * p + a];
      AIRTREE_FAIL_IF(!std::isfinite(v), StatusCode::kInvalidArgument,
                      "delaunay: point " + std::to_string(p) + " is not finite");
      const double s = double(v) * scale[a];
      lo[a] = std::fmin(lo[a], s);
      hi[a] = std::fmax(hi[a], s);
    }
  }

  // Exact duplicates are removed here (the lowest index is kept) so that Qhull never sees them;
  // the survivors are handed to Qhull in Morton (Z-curve) order of their physical coordinates,
  // which keeps the points Qhull partitions together close in memory. Sorting by (key, x, y, z,
  // index) is a total order, so the result depends only on the input values.
  double extent = 0;
  for (int a = 0; a < 3; ++a) extent = std::fmax(extent, hi[a] - lo[a]);
  const double to_grid = extent > 0 ? double((1u << 21) - 1) / extent : 0.0;
  struct Key {
    uint64_t morton;
    uint32_t index;
  };
  std::vector<Key> keys(count);
  for (size_t p = 0; p < count; ++p) {
    uint64_t m = 0;
    if (AIRTREE_QHULL_PRESORT) {
      for (int a = 0; a < 3; ++a) {
        const double g = (double(xyz[3 * p + a]) * scale[a] - lo[a]) * to_grid;
        m |= spread3(uint64_t(std::fmin(std::fmax(g, 0.0), double((1u << 21) - 1)))) << a;
      }
    }
    keys[p] = {m, uint32_t(p)};
  }
  std::sort(keys.begin(), keys.end(), [xyz](const Key& a, const Key& b) {
    if (a.morton != b.morton) return a.morton < b.morton;
    for (int c = 0; c < 3; ++c) {
      const float u = xyz[3 * size_t(a.index) + c], v = xyz[3 * size_t(b.index) + c];
      if (u != v) return u < v;
    }
    return a.index < b.index;
  });
  std::vector<uint32_t>& original = pr->original;  // Qhull point id -> input index
  original.clear();
  original.reserve(count);
  for (size_t r = 0; r < count; ++r) {
    if (r > 0) {
      const float* a = &xyz[3 * size_t(keys[r - 1].index)];
      const float* b = &xyz[3 * size_t(keys[r].index)];
      if (a[0] == b[0] && a[1] == b[1] && a[2] == b[2]) continue;  // a later duplicate
    }
    original.push_back(keys[r].index);
  }
  std::vector<Key>().swap(keys);
  const size_t unique = original.size();
  AIRTREE_FAIL_IF(unique < 4, StatusCode::kInvalidArgument,
                  "delaunay: " + std::to_string(unique) + " distinct points, at least 4 needed");
  pr->pts.assign(3 * unique, 0.0);
  for (size_t q = 0; q < unique; ++q)
    for (int a = 0; a < 3; ++a)
      pr->pts[3 * q + a] = double(xyz[3 * size_t(original[q]) + a]) * scale[a];
  for (int a = 0; a < 3; ++a) {
    pr->lo[a] = lo[a];
    pr->hi[a] = hi[a];
  }
  return Status::Ok();
}

Status qhull_error(int exitcode, const QhullSink& sink) {
  std::string msg = sink.error_line();
  if (msg.empty()) msg = "exit code " + std::to_string(exitcode);
  switch (exitcode) {
    case qh_ERRsingular:
    case qh_ERRprec:
    case qh_ERRinput:
      return Status::Error(
          StatusCode::kInvalidArgument,
          "delaunay: degenerate input (all points coplanar or nearly so?): qhull: " + msg);
    case qh_ERRmem:
      return Status::Error(StatusCode::kLimitExceeded, "delaunay: qhull: " + msg);
    default:
      return Status::Error(StatusCode::kInternal, "delaunay: qhull: " + msg);
  }
}

// The element count of a Qhull set (qh_setsize without the call: the count, plus one, is stored
// after the last slot unless the set is full).
inline int set_size(const setT* set) {
  if (set == nullptr) return 0;
  const int stored = set->e[set->maxsize].i;
  return stored ? stored - 1 : set->maxsize;
}

// Whether every neighbour tn[4t + i] (kNoIndex: none) holds the face of t opposite its vertex i:
// the three other vertices of t and not vertex i.
bool faces_match(const std::vector<uint32_t>& tv, const std::vector<uint32_t>& tn) {
  const size_t count = tv.size() / 4;
  for (size_t t = 0; t < count; ++t) {
    const uint32_t* a = &tv[4 * t];
    for (int i = 0; i < 4; ++i) {
      const uint32_t u = tn[4 * t + i];
      if (u == kNoIndex) continue;
      if (u >= count) return false;
      const uint32_t* b = &tv[4 * size_t(u)];
      int shared = 0;
      bool has_opposite = false;
      for (int k = 0; k < 4; ++k) {
        const uint32_t w = b[k];
        if (w == a[i]) has_opposite = true;
        shared += int(w == a[(i + 1) & 3]) + int(w == a[(i + 2) & 3]) + int(w == a[(i + 3) & 3]);
      }
      if (has_opposite || shared != 3) return false;
    }
  }
  return true;
}

// One Qhull Delaunay of n distinct points (3n coordinates): tets over point ids 0..n-1,
// positively oriented in pts, neighbours across the face opposite vertex i, kNoIndex on the
// hull. Returns kCancelled when the hook stopped Qhull.
Status qhull_delaunay(coordT* pts, size_t n, const QhullHook& hook, std::vector<uint32_t>* tv_out,
                      std::vector<uint32_t>* tn_out) {
  QhullSink err(hook);
  AIRTREE_FAIL_IF(err.get() == nullptr, StatusCode::kLimitExceeded,
                  "delaunay: cannot allocate Qhull's message buffer");
  QhullSession session(err.get());
  qhT* qh = session.get();
  AIRTREE_FAIL_IF(qh == nullptr, StatusCode::kLimitExceeded, "delaunay: cannot allocate Qhull");
  err.attach(qh);

  char options[] = AIRTREE_QHULL_OPTIONS AIRTREE_QHULL_REPORT;
  const int exitcode = qh_new_qhull(qh, 3, int(n), pts, False, options, nullptr, err.get());
  err.attach(nullptr);
  if (err.cancelled()) return Status::Error(StatusCode::kCancelled, "delaunay: cancelled");
  if (exitcode != 0) return qhull_error(exitcode, err);

  // Number the lower-Delaunay facets: each one's tetrahedron index goes into its visitid, which
  // Qhull no longer needs (we make no Qhull call before freeing it); upper facets get kNoIndex.
  facetT* facet;
  size_t tet_count = 0;
  FORALLfacets {
    if (facet->upperdelaunay) {
      facet->visitid = kNoIndex;
      continue;
    }
    AIRTREE_FAIL_IF(
        !facet->simplicial || set_size(facet->vertices) != 4 || set_size(facet->neighbors) != 4,
        StatusCode::kInternal, "delaunay: qhull returned a non-simplicial facet");
    AIRTREE_FAIL_IF(tet_count >= size_t(kNoIndex) - 1, StatusCode::kLimitExceeded,
                    "delaunay: more than 2^32-2 tetrahedra");
    facet->visitid = unsigned(tet_count++);
  }
  AIRTREE_FAIL_IF(tet_count == 0, StatusCode::kInvalidArgument,
                  "delaunay: no tetrahedra (degenerate input)");

  std::vector<uint32_t>& tv = *tv_out;
  std::vector<uint32_t>& tn = *tn_out;
  tv.assign(4 * tet_count, kNoIndex);
  tn.assign(4 * tet_count, kNoIndex);
  std::vector<uint8_t> toporient(tet_count, 0);

  // Qhull's point id is the offset of the (lifted) point in its own array; inlined qh_pointid.
  // The neighbour across the face opposite vertex i is the facet's i-th neighbour: Qhull
  // documents that order for simplicial facets. It is taken as given here and verified below on
  // our own arrays (one compact read per neighbour instead of the neighbour's vertex set);
  // upper-Delaunay neighbours mean the face lies on the convex hull (kNoIndex).
  const pointT* first_point = qh->first_point;
  const ptrdiff_t dim = qh->hull_dim;
  FORALLfacets {
    if (facet->upperdelaunay) continue;
    const uint32_t t = facet->visitid;
    toporient[t] = facet->toporient ? 1 : 0;
    for (int i = 0; i < 4; ++i) {
      const vertexT* v = static_cast<vertexT*>(facet->vertices->e[i].p);
      const ptrdiff_t off = v->point - first_point;
      AIRTREE_FAIL_IF(off < 0 || off % dim != 0 || size_t(off / dim) >= n, StatusCode::kInternal,
                      "delaunay: qhull vertex outside the input points");
      tv[4 * t + i] = uint32_t(off / dim);
      tn[4 * t + i] = static_cast<const facetT*>(facet->neighbors->e[i].p)->visitid;
    }
  }
  if (!faces_match(tv, tn)) {
    // Not Qhull's documented order: find each neighbour's missing vertex instead (slow path).
    FORALLfacets {
      if (facet->upperdelaunay) continue;
      const uint32_t t = facet->visitid;
      const vertexT* fv[4];
      for (int i = 0; i < 4; ++i) {
        fv[i] = static_cast<vertexT*>(facet->vertices->e[i].p);
        tn[4 * t + i] = kNoIndex;
      }
      for (int nb = 0; nb < 4; ++nb) {
        const facetT* neighbor = static_cast<facetT*>(facet->neighbors->e[nb].p);
        // Qhull sets are NULL-terminated; a neighbour has at most a few vertices after 'Qt'.
        void* const* nv = &neighbor->vertices->e[0].p;
        int missing = -1, missing_count = 0;
        for (int k = 0; k < 4; ++k) {
          bool found = false;
          for (int m = 0; nv[m] != nullptr && !found; ++m) found = nv[m] == fv[k];
          if (!found) {
            missing = k;
            if (++missing_count > 1) break;
          }
        }
        AIRTREE_FAIL_IF(missing_count != 1, StatusCode::kInternal,
                        "delaunay: qhull neighbour does not share a face");
        tn[4 * t + missing] = neighbor->visitid;
      }
    }
  }
  session.reset();  // Qhull's memory is no longer needed
  // Orientation: make det(v1-v0, v2-v0, v3-v0) > 0 in physical ijk. Zero-volume tetrahedra
  // (cospherical input split by 'Qt') have no geometric sign; they take their combinatorial one
  // from the lifted facet's orientation (toporient), whose relation to the geometric sign is
  // calibrated on the non-degenerate tetrahedra (it is the same for all lower facets), so that
  // shared faces keep opposite orientations in the two tetrahedra across the whole complex.
  std::vector<double> vol(tet_count);
  double max_abs = 0;
  for (size_t t = 0; t < tet_count; ++t) {
    const double* a = &pts[3 * size_t(tv[4 * t])];
    const double* b = &pts[3 * size_t(tv[4 * t + 1])];
    const double* c = &pts[3 * size_t(tv[4 * t + 2])];
    const double* d = &pts[3 * size_t(tv[4 * t + 3])];
    vol[t] = orient3d(a, b, c, d);
    max_abs = std::fmax(max_abs, std::fabs(vol[t]));
  }
  const double degenerate_tol = max_abs * 1e-12;
  long long agree = 0, disagree = 0;
  for (size_t t = 0; t < tet_count; ++t) {
    if (std::fabs(vol[t]) <= degenerate_tol) continue;
    if ((vol[t] > 0) == (toporient[t] != 0))
      ++agree;
    else
      ++disagree;
  }
  const bool top_means_positive = agree >= disagree;
  for (size_t t = 0; t < tet_count; ++t) {
    bool positive;
    if (std::fabs(vol[t]) > degenerate_tol)
      positive = vol[t] > 0;
    else
      positive = (toporient[t] != 0) == top_means_positive;
    if (!positive) {
      std::swap(tv[4 * t], tv[4 * t + 1]);
      std::swap(tn[4 * t], tn[4 * t + 1]);
    }
  }
  return Status::Ok();
}

// Runs fn(begin, end) over [0, count) cut into `threads` contiguous ranges, one per thread (the
// caller's included; a range whose thread cannot start runs on the caller). fn must not throw.
// Each range writes only its own slots, so the result does not depend on the thread count.
template <typename Fn>
void for_ranges(size_t count, int threads, Fn&& fn) {
  const size_t parts = size_t(std::max(1, std::min<int>(threads, 64)));
  if (parts == 1 || count < 4096) {
    fn(size_t(0), count);
    return;
  }
  std::vector<std::thread> pool;
  std::vector<size_t> on_caller;
  for (size_t p = 1; p < parts; ++p) {
    const size_t b = count * p / parts, e = count * (p + 1) / parts;
    try {
      pool.emplace_back([&fn, b, e]() { fn(b, e); });
    } catch (...) {
      on_caller.push_back(p);
    }
  }
  fn(size_t(0), count / parts);
  for (size_t p : on_caller) fn(count * p / parts, count * (p + 1) / parts);
  for (std::thread& t : pool) t.join();
}

Status check_symmetric(const std::vector<uint32_t>& tn, int threads) {
  // Adjacency must be symmetric; anything else is a Qhull/bookkeeping bug.
  const size_t tet_count = tn.size() / 4;
  std::atomic<int> bad{0};  // 1: a neighbour out of range, 2: no way back
  for_ranges(tet_count, threads, [&](size_t begin, size_t end) {
    for (size_t t = begin; t < end; ++t) {
      for (int i = 0; i < 4; ++i) {
        const uint32_t u = tn[4 * t + i];
        if (u == kNoIndex || u == kOmittedTet) continue;
        if (u >= tet_count) {
          bad.store(1);
          return;
        }
        bool back = false;
        for (int k = 0; k < 4; ++k) back |= tn[4 * size_t(u) + k] == uint32_t(t);
        if (!back) {
          bad.store(2);
          return;
        }
      }
    }
  });
  AIRTREE_FAIL_IF(bad.load() == 1, StatusCode::kInternal, "delaunay: neighbour out of range");
  AIRTREE_FAIL_IF(bad.load() == 2, StatusCode::kInternal,
                  "delaunay: asymmetric tetrahedron adjacency");
  return Status::Ok();
}

// Progress of the stage from the calling thread, at most every 50 ms.
class Poller {
 public:
  Poller(const Progress& progress) : progress_(progress), last_(Clock::now()) {}
  bool due() {
    const Clock::time_point now = Clock::now();
    if (now - last_ < std::chrono::milliseconds(50)) return false;
    last_ = now;
    return true;
  }
  bool report(uint64_t done, uint64_t total) const {
    return progress_.report(Stage::kDelaunay, std::min(done, total), total);
  }

 private:
  using Clock = std::chrono::steady_clock;
  const Progress& progress_;
  Clock::time_point last_;
};

// Today's path: one Qhull call on the prepared points. Progress units: 3 per point added by
// Qhull, then one per point for the bookkeeping.
Status run_single(Prepared& pr, const Progress& progress, Tetrahedralization* out) {
  const size_t unique = pr.count();
  const uint64_t total = 4 * uint64_t(unique);
  Poller poller(progress);
  AIRTREE_FAIL_IF(!poller.report(0, total), StatusCode::kCancelled, "delaunay: cancelled");
  std::atomic<bool> cancel{false};
  std::atomic<uint64_t> vertices{0};
  QhullHook hook;
  hook.cancel = &cancel;
  hook.vertices = &vertices;
  hook.poll = [&]() {
    if (!poller.due()) return true;
    return poller.report(3 * vertices.load(std::memory_order_relaxed), total);
  };
  AIRTREE_TRY(qhull_delaunay(pr.pts.data(), unique, hook, &out->tet_v, &out->tet_n));
  AIRTREE_FAIL_IF(!poller.report(3 * uint64_t(unique), total), StatusCode::kCancelled,
                  "delaunay: cancelled");
  AIRTREE_TRY(check_symmetric(out->tet_n, 1));
  for (uint32_t& v : out->tet_v) v = pr.original[v];
  out->omitted_radius_mm = 0;
  AIRTREE_FAIL_IF(!poller.report(total, total), StatusCode::kCancelled, "delaunay: cancelled");
  return Status::Ok();
}

// ---- The block-parallel Delaunay (DelaunayParams::block_margin_mm > 0; docs/delaunay.md) ----

inline uint64_t mix64(uint64_t z) {  // splitmix64 finaliser
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

// Ties between cospherical points: every point moves by at most `amount` per axis along a
// direction hashed from the bits of its input coordinates (not from its index or its block), so
// every block sees the same moved point and, the moved points being in general position, every
// block's Qhull builds the same (unique) Delaunay tetrahedra where their regions overlap.
void perturb(const float* xyz, Prepared* pr, double amount) {
  for (size_t q = 0; q < pr->count(); ++q) {
    uint32_t bits[3];
    std::memcpy(bits, &xyz[3 * size_t(pr->original[q])], sizeof bits);
    const uint64_t h =
        mix64((uint64_t(bits[0]) << 32 | bits[1]) ^ mix64(bits[2] + 0x9e3779b97f4a7c15ULL));
    for (int a = 0; a < 3; ++a) {
      const double u = double(mix64(h + uint64_t(a)) >> 11) * (1.0 / 9007199254740992.0);  // [0, 1)
      pr->pts[3 * q + a] += amount * (2 * u - 1);
    }
  }
}

// Circumcentre and circumradius of the tetrahedron over point ids v[0..3], always computed from
// the ids in increasing order (one code path, not inlined) so that every block gets the same
// bits for the same tetrahedron and exactly one block owns it. False when flat.
__attribute__((noinline)) bool circumsphere(const coordT* pts, const uint32_t* v, double c[3],
                                            double* r) {
  uint32_t s[4] = {v[0], v[1], v[2], v[3]};
  std::sort(s, s + 4);
  const double* a = &pts[3 * size_t(s[0])];
  double u[3], w[3], x[3];
  for (int k = 0; k < 3; ++k) {
    u[k] = pts[3 * size_t(s[1]) + k] - a[k];
    w[k] = pts[3 * size_t(s[2]) + k] - a[k];
    x[k] = pts[3 * size_t(s[3]) + k] - a[k];
  }
  const double wx[3] = {w[1] * x[2] - w[2] * x[1], w[2] * x[0] - w[0] * x[2],
                        w[0] * x[1] - w[1] * x[0]};
  const double xu[3] = {x[1] * u[2] - x[2] * u[1], x[2] * u[0] - x[0] * u[2],
                        x[0] * u[1] - x[1] * u[0]};
  const double uw[3] = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2],
                        u[0] * w[1] - u[1] * w[0]};
  const double det = u[0] * wx[0] + u[1] * wx[1] + u[2] * wx[2];
  if (!(det != 0)) return false;
  const double uu = u[0] * u[0] + u[1] * u[1] + u[2] * u[2];
  const double ww = w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
  const double xx = x[0] * x[0] + x[1] * x[1] + x[2] * x[2];
  double o[3];
  for (int k = 0; k < 3; ++k) o[k] = (uu * wx[k] + ww * xu[k] + xx * uw[k]) / (2 * det);
  *r = std::sqrt(o[0] * o[0] + o[1] * o[1] + o[2] * o[2]);
  for (int k = 0; k < 3; ++k) c[k] = a[k] + o[k];
  return std::isfinite(*r) && std::isfinite(c[0]) && std::isfinite(c[1]) && std::isfinite(c[2]);
}

// The memory charged for `points` points with `in_flight` of them in Qhull calls at once (one
// call: all of them): the output's share of every point and Qhull's of those in flight.
uint64_t charged_bytes(size_t points, size_t in_flight) {
  return kDelaunayBytesPerPoint * uint64_t(points) +
         kDelaunayBytesPerBlockPoint * uint64_t(in_flight);
}

// A k-d split of the points into blocks; each leaf is a block whose region is a box (half-open:
// a coordinate equal to a split value belongs to the upper side; the outer boxes reach to
// infinity), so every circumcentre has exactly one owner. Each cut is chosen for the points the
// two sides will triangulate, their margins included (`gather`): among cuts along each axis at
// 25 % to 75 % of the node's own points, the one that minimises the larger side's points with
// margins per block below it (issue 12: a median cut through the dense trachea put 74 % of the
// 105 M-voxel phantom's points, with margins, in one of two blocks; this cut puts 54 %). Any
// partition keeps the result exact; this one only balances the work.
class KdSplit {
 public:
  struct Box {
    double lo[3], hi[3];
  };
  // Whether p lies in box grown by g on every side (a point of that block with its margin).
  static bool grown_contains(const Box& box, double g, const double* p) {
    for (int a = 0; a < 3; ++a)
      if (!(p[a] >= box.lo[a] - g && p[a] <= box.hi[a] + g)) return false;
    return true;
  }
  void build(const coordT* pts, size_t n, int blocks, double gather) {
    pts_ = pts;
    n_ = n;
    gather_ = gather;
    std::vector<uint32_t> ids(n);
    for (size_t i = 0; i < n; ++i) ids[i] = uint32_t(i);
    Box all;
    for (int a = 0; a < 3; ++a) {
      all.lo[a] = -HUGE_VAL;
      all.hi[a] = HUGE_VAL;
    }
    node(ids.data(), ids.data() + n, blocks, all);
  }
  size_t block_count() const { return boxes_.size(); }
  const Box& box(size_t b) const { return boxes_[b]; }
  int owner(const double c[3]) const {
    uint32_t i = 0;
    while (nodes_[i].block < 0) i = nodes_[i].child[c[nodes_[i].axis] < nodes_[i].split ? 0 : 1];
    return nodes_[i].block;
  }

 private:
  struct Node {
    int axis = 0;
    double split = 0;
    uint32_t child[2] = {0, 0};
    int block = -1;
  };
  // The cut of the node's own points [b, e) into left_blocks and blocks - left_blocks blocks.
  // False when the points cannot be split.
  bool choose_cut(uint32_t* b, uint32_t* e, int blocks, const Box& box, int* axis_out,
                  double* split_out) const {
    const size_t own = size_t(e - b);
    const int left_blocks = blocks / 2, right_blocks = blocks - left_blocks;
    // Every point within the margin of the node's box: the candidates for either side's margin.
    std::vector<double> grown[3];
    for (size_t q = 0; q < n_; ++q) {
      const double* p = &pts_[3 * q];
      if (grown_contains(box, gather_, p))
        for (int a = 0; a < 3; ++a) grown[a].push_back(p[a]);
    }
    std::vector<double> mine(own);
    double best = HUGE_VAL;
    constexpr int kSteps = 100;
    for (int a = 0; a < 3; ++a) {
      std::sort(grown[a].begin(), grown[a].end());
      for (size_t i = 0; i < own; ++i) mine[i] = pts_[3 * size_t(b[i]) + a];
      std::sort(mine.begin(), mine.end());
      const size_t even = size_t(uint64_t(own) * uint64_t(left_blocks) / uint64_t(blocks));
      for (int step = 0; step <= kSteps; ++step) {
        // Ranks from half to 1.5 times the even share (25 % to 75 % for two blocks).
        const size_t k = std::min(own - 1, size_t(double(even) * (0.5 + double(step) / kSteps)));
        if (k == 0) continue;
        const double split = mine[k];
        if (!(split > mine[0])) continue;  // nothing below: not a cut
        const size_t left = size_t(
            std::upper_bound(grown[a].begin(), grown[a].end(), split + gather_) - grown[a].begin());
        const size_t right = size_t(
            grown[a].end() - std::lower_bound(grown[a].begin(), grown[a].end(), split - gather_));
        const double cost = std::max(double(left) / left_blocks, double(right) / right_blocks);
        if (cost < best) {
          best = cost;
          *axis_out = a;
          *split_out = split;
        }
      }
    }
    return best < HUGE_VAL;
  }
  uint32_t node(uint32_t* b, uint32_t* e, int blocks, const Box& box) {
    const uint32_t me = uint32_t(nodes_.size());
    nodes_.emplace_back();
    uint32_t* mid = b;
    int axis = 0;
    double split = 0;
    const int left_blocks = blocks / 2;
    if (blocks > 1 && e - b >= 16 && choose_cut(b, e, blocks, box, &axis, &split)) {
      const coordT* pts = pts_;
      mid = std::partition(
          b, e, [pts, axis, split](uint32_t x) { return pts[3 * size_t(x) + axis] < split; });
    }
    if (mid == b || mid == e) {  // one block (or points that cannot be split)
      nodes_[me].block = int(boxes_.size());
      boxes_.push_back(box);
      return me;
    }
    Box lower = box, upper = box;
    lower.hi[axis] = split;
    upper.lo[axis] = split;
    const uint32_t c0 = node(b, mid, left_blocks, lower);
    const uint32_t c1 = node(mid, e, blocks - left_blocks, upper);
    nodes_[me].axis = axis;
    nodes_[me].split = split;
    nodes_[me].child[0] = c0;
    nodes_[me].child[1] = c1;
    return me;
  }
  const coordT* pts_ = nullptr;
  size_t n_ = 0;
  double gather_ = 0;
  std::vector<Node> nodes_;
  std::vector<Box> boxes_;
};

// A face of a kept tetrahedron whose neighbour is not kept by the same block.
struct CrossFace {
  uint32_t v[3];   // point ids, increasing
  uint64_t slot;   // 4 * tetrahedron + face (block-local until merged)
  uint8_t hull;    // on the block's own hull
  uint8_t expect;  // 1: the block's neighbour is surely Delaunay and narrow (must be kept
                   // elsewhere); 2: surely Delaunay and wide (must be left out); 0: unknown
};

struct BlockResult {
  std::vector<uint32_t> tet_v, tet_n;  // kept tets; tet_n block-local, kNoIndex = a CrossFace
  std::vector<CrossFace> cross;
  std::vector<uint32_t> hull_vertices;  // vertices of the block's hull faces
  Status status;
  double cpu_seconds = 0;  // the block's thread CPU time
};

// One block: Qhull on its points (own and margin), then the tetrahedra it can vouch for and owns.
Status run_block(const Prepared& pr, const KdSplit& kd, int b, const std::vector<uint32_t>& ids,
                 double margin, const QhullHook& hook, BlockResult* res) {
  const size_t n = ids.size();
  AIRTREE_FAIL_IF(n < 5, StatusCode::kInvalidArgument, "delaunay: a block has too few points");
  std::vector<coordT> local(3 * n);
  for (size_t q = 0; q < n; ++q)
    for (int a = 0; a < 3; ++a) local[3 * q + a] = pr.pts[3 * size_t(ids[q]) + a];
  std::vector<uint32_t> tv, tn;
  AIRTREE_TRY(qhull_delaunay(local.data(), n, hook, &tv, &tn));
  std::vector<coordT>().swap(local);
  for (uint32_t& v : tv) v = ids[v];
  const size_t tet_count = tv.size() / 4;
  const KdSplit::Box& box = kd.box(size_t(b));
  // Per tetrahedron: bit 0 kept, bit 1 surely Delaunay (its circumsphere lies inside the block's
  // box plus margin, where the block has every point), bit 2 narrow (radius <= margin).
  std::vector<uint8_t> flags(tet_count, 0);
  std::vector<uint32_t> kept_of(tet_count, kNoIndex);
  size_t kept = 0;
  for (size_t t = 0; t < tet_count; ++t) {
    double c[3], r;
    if (!circumsphere(pr.pts.data(), &tv[4 * t], c, &r)) continue;
    bool inside = true;
    for (int a = 0; a < 3; ++a)
      inside = inside && c[a] - r >= box.lo[a] - margin && c[a] + r <= box.hi[a] + margin;
    const bool narrow = r <= margin;
    uint8_t f = uint8_t((inside ? 2 : 0) | (narrow ? 4 : 0));
    if (narrow && kd.owner(c) == b) {
      f |= 1;
      kept_of[t] = uint32_t(kept++);
    }
    flags[t] = f;
  }
  res->tet_v.resize(4 * kept);
  res->tet_n.assign(4 * kept, kNoIndex);
  for (size_t t = 0; t < tet_count; ++t) {
    for (int i = 0; i < 4; ++i)
      if (tn[4 * t + i] == kNoIndex)
        for (int k = 1; k < 4; ++k) res->hull_vertices.push_back(tv[4 * t + ((i + k) & 3)]);
    const uint32_t kt = kept_of[t];
    if (kt == kNoIndex) continue;
    for (int i = 0; i < 4; ++i) res->tet_v[4 * size_t(kt) + i] = tv[4 * t + i];
    for (int i = 0; i < 4; ++i) {
      const uint32_t u = tn[4 * t + i];
      if (u != kNoIndex && kept_of[u] != kNoIndex) {
        res->tet_n[4 * size_t(kt) + i] = kept_of[u];
        continue;
      }
      CrossFace cf;
      int m = 0;
      for (int k = 0; k < 4; ++k)
        if (k != i) cf.v[m++] = tv[4 * t + k];
      std::sort(cf.v, cf.v + 3);
      cf.slot = 4 * uint64_t(kt) + uint64_t(i);
      cf.hull = u == kNoIndex;
      cf.expect = 0;
      if (u != kNoIndex && (flags[u] & 2)) cf.expect = (flags[u] & 4) ? 1 : 2;
      res->cross.push_back(cf);
    }
  }
  std::sort(res->hull_vertices.begin(), res->hull_vertices.end());
  res->hull_vertices.erase(std::unique(res->hull_vertices.begin(), res->hull_vertices.end()),
                           res->hull_vertices.end());
  return Status::Ok();
}

// The convex hull of the given points (Qhull "Qt"): triangles as increasing point-id triples,
// sorted.
Status qhull_hull_faces(const Prepared& pr, const std::vector<uint32_t>& ids,
                        std::vector<std::array<uint32_t, 3>>* faces) {
  std::vector<coordT> local(3 * ids.size());
  for (size_t q = 0; q < ids.size(); ++q)
    for (int a = 0; a < 3; ++a) local[3 * q + a] = pr.pts[3 * size_t(ids[q]) + a];
  QhullSink err{QhullHook{}};
  AIRTREE_FAIL_IF(err.get() == nullptr, StatusCode::kLimitExceeded,
                  "delaunay: cannot allocate Qhull's message buffer");
  QhullSession session(err.get());
  qhT* qh = session.get();
  AIRTREE_FAIL_IF(qh == nullptr, StatusCode::kLimitExceeded, "delaunay: cannot allocate Qhull");
  char options[] = "qhull Qt";
  const int exitcode =
      qh_new_qhull(qh, 3, int(ids.size()), local.data(), False, options, nullptr, err.get());
  if (exitcode != 0) return qhull_error(exitcode, err);
  const pointT* first_point = qh->first_point;
  facetT* facet;
  FORALLfacets {
    AIRTREE_FAIL_IF(!facet->simplicial || qh_setsize(qh, facet->vertices) != 3,
                    StatusCode::kInternal, "delaunay: qhull returned a non-simplicial hull facet");
    std::array<uint32_t, 3> f;
    for (int i = 0; i < 3; ++i) {
      const ptrdiff_t off = static_cast<vertexT*>(facet->vertices->e[i].p)->point - first_point;
      AIRTREE_FAIL_IF(off < 0 || off % 3 != 0 || size_t(off / 3) >= ids.size(),
                      StatusCode::kInternal,
                      "delaunay: qhull hull vertex outside the input points");
      f[i] = ids[size_t(off / 3)];
    }
    std::sort(f.begin(), f.end());
    faces->push_back(f);
  }
  std::sort(faces->begin(), faces->end());
  return Status::Ok();
}

// The sewn tetrahedra in an order that depends on nothing but the kept set (issue 12), so that
// every block count, and therefore every thread count and memory limit, gives the same arrays bit
// for bit: each tetrahedron's vertices in increasing point id, the first two swapped when that
// order is negatively oriented (the sign of orient3d on the moved points in that order; a
// tetrahedron flat within 1e-9 of its longest edge cubed keeps its block's orientation), the
// tetrahedra sorted by their vertex ids (a counting sort on the first id), neighbours renumbered
// and permuted with their vertices. Point ids (Morton ranks of the distinct input points) are
// themselves independent of the blocks.
void canonical_order(const Prepared& pr, int threads, std::vector<uint32_t>* tv_io,
                     std::vector<uint32_t>* tn_io) {
  std::vector<uint32_t>& tv = *tv_io;
  std::vector<uint32_t>& tn = *tn_io;
  const size_t tets = tv.size() / 4;
  for_ranges(tets, threads, [&](size_t begin, size_t end) {
    for (size_t t = begin; t < end; ++t) {
      uint32_t* v = &tv[4 * t];
      uint32_t* nb = &tn[4 * t];
      // Insertion sort of the 4 vertices, carrying the neighbours; count the swaps' parity.
      bool odd = false;
      for (int i = 1; i < 4; ++i)
        for (int j = i; j > 0 && v[j - 1] > v[j]; --j) {
          std::swap(v[j - 1], v[j]);
          std::swap(nb[j - 1], nb[j]);
          odd = !odd;
        }
      // The block's orientation was positive; after an odd permutation it is negative.
      bool flip = odd;
      const double* a = &pr.pts[3 * size_t(v[0])];
      const double* b = &pr.pts[3 * size_t(v[1])];
      const double* c = &pr.pts[3 * size_t(v[2])];
      const double* d = &pr.pts[3 * size_t(v[3])];
      const double vol = orient3d(a, b, c, d);
      double longest = 0;
      const double* q[4] = {a, b, c, d};
      for (int i = 0; i < 4; ++i)
        for (int j = i + 1; j < 4; ++j) {
          double e2 = 0;
          for (int k = 0; k < 3; ++k) e2 += (q[i][k] - q[j][k]) * (q[i][k] - q[j][k]);
          longest = std::fmax(longest, e2);
        }
      longest = std::sqrt(longest);
      if (std::fabs(vol) > 1e-9 * longest * longest * longest) flip = vol < 0;
      if (flip) {
        std::swap(v[0], v[1]);
        std::swap(nb[0], nb[1]);
      }
    }
  });
  // Sort key: the sorted vertex ids (positions 0 and 1 may have been swapped back).
  auto key = [&tv](size_t t, int i) -> uint32_t {
    const uint32_t* v = &tv[4 * t];
    if (i >= 2) return v[i];
    const uint32_t lo = std::min(v[0], v[1]), hi = std::max(v[0], v[1]);
    return i == 0 ? lo : hi;
  };
  const size_t points = pr.count();
  std::vector<uint32_t> start(points + 1, 0);
  for (size_t t = 0; t < tets; ++t) ++start[key(t, 0) + 1];
  for (size_t q = 0; q < points; ++q) start[q + 1] += start[q];
  std::vector<uint32_t> order(tets);
  {
    std::vector<uint32_t> fill(start.begin(), start.end() - 1);
    for (size_t t = 0; t < tets; ++t) order[fill[key(t, 0)]++] = uint32_t(t);
  }
  for_ranges(points, threads, [&](size_t begin, size_t end) {
    for (size_t q = begin; q < end; ++q) {
      uint32_t* first = order.data() + start[q];
      uint32_t* last = order.data() + start[q + 1];
      std::sort(first, last, [&key](uint32_t x, uint32_t y) {
        for (int i = 1; i < 4; ++i) {
          const uint32_t kx = key(x, i), ky = key(y, i);
          if (kx != ky) return kx < ky;
        }
        return x < y;
      });
    }
  });
  std::vector<uint32_t>().swap(start);
  std::vector<uint32_t> rank(tets);
  for_ranges(tets, threads, [&](size_t begin, size_t end) {
    for (size_t r = begin; r < end; ++r) rank[order[r]] = uint32_t(r);
  });
  std::vector<uint32_t> ntv(4 * tets), ntn(4 * tets);
  for_ranges(tets, threads, [&](size_t begin, size_t end) {
    for (size_t r = begin; r < end; ++r) {
      const size_t t = order[r];
      for (int i = 0; i < 4; ++i) {
        ntv[4 * r + i] = tv[4 * t + i];
        const uint32_t u = tn[4 * t + i];
        ntn[4 * r + i] = (u == kNoIndex || u == kOmittedTet) ? u : rank[u];
      }
    }
  });
  tv.swap(ntv);
  tn.swap(ntn);
}

double thread_cpu_seconds() {
  timespec ts;
  if (clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts) != 0) return 0;
  return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}

// Blocks disagreed or one could not be triangulated: a recoverable rounding case.
struct Disagreement {};

Status run_blocks(const float* xyz, Prepared& pr, int blocks_wanted, bool automatic, double margin,
                  const Execution& exec, Tetrahedralization* out, DelaunayStats* stats,
                  bool* fall_back) {
  *fall_back = false;
  const size_t n = pr.count();
  double extent = 0;
  for (int a = 0; a < 3; ++a) extent = std::fmax(extent, pr.hi[a] - pr.lo[a]);
  perturb(xyz, &pr, 2e-8 * extent);
  // Every point within the margin of a block's box (a little more, against rounding).
  const double gather = margin * (1 + 1e-9) + 1e-9 * extent;
  KdSplit kd;
  std::vector<std::vector<uint32_t>> ids;
  size_t blocks = 0, max_points = 0, total_points = 0;
  int threads = 1;
  for (int wanted = blocks_wanted;; wanted *= 2) {
    kd = KdSplit();
    kd.build(pr.pts.data(), n, wanted, gather);
    blocks = kd.block_count();
    ids.assign(blocks, std::vector<uint32_t>());
    max_points = total_points = 0;
    for (size_t b = 0; b < blocks; ++b) {
      const KdSplit::Box& box = kd.box(b);
      for (size_t q = 0; q < n; ++q) {
        if (KdSplit::grown_contains(box, gather, &pr.pts[3 * q])) ids[b].push_back(uint32_t(q));
      }
      max_points = std::max(max_points, ids[b].size());
      total_points += ids[b].size();
    }
    // Threads, and blocks in flight within the memory limit (Qhull: 1.84 KB per block point
    // measured on LIDC-IDRI-0001, 1.9 KB on random points; 2 KB charged, after the output's share).
    threads = std::max(1, std::min<int>(exec.thread_count(), int(blocks)));
    int fit = threads;
    if (exec.memory_limit_bytes != 0) {
      const uint64_t held = charged_bytes(n, 0);
      const uint64_t room = exec.memory_limit_bytes > held ? exec.memory_limit_bytes - held : 0;
      const uint64_t per_block = charged_bytes(0, max_points) + 1;
      fit = int(std::min<uint64_t>(uint64_t(threads), room / per_block));
    }
    // The automatic count splits further while the margins make a block much larger than
    // kDelaunayBlockTarget (space-filling points) or the limit would hold back a thread (or even
    // one block), as long as the blocks stay large against their margins.
    const bool fine = fit >= threads && 4 * max_points <= 5 * kDelaunayBlockTarget;
    if (fine || !automatic || wanted >= 256 || max_points < kDelaunayBlockPoints) {
      AIRTREE_FAIL_IF(fit < 1, StatusCode::kLimitExceeded,
                      "delaunay: a block of " + std::to_string(max_points) + " of " +
                          std::to_string(n) + " points needs about " +
                          std::to_string(charged_bytes(n, max_points) >> 20) +
                          " MB, over the memory limit of " +
                          std::to_string(exec.memory_limit_bytes >> 20) + " MB");
      threads = fit;
      break;
    }
  }
  if (stats) {
    stats->blocks = blocks;
    stats->max_block_points = max_points;
    stats->total_block_points = total_points;
  }
  if (stats) stats->blocks_in_flight = size_t(threads);
  const uint64_t total = 4 * uint64_t(total_points);
  Poller poller(exec.progress);
  AIRTREE_FAIL_IF(!poller.report(0, total), StatusCode::kCancelled, "delaunay: cancelled");
  std::vector<BlockResult> results(blocks);
  std::unique_ptr<std::atomic<uint64_t>[]> vertices(new std::atomic<uint64_t>[blocks]);
  for (size_t b = 0; b < blocks; ++b) vertices[b].store(0);
  std::atomic<size_t> next{0};
  std::atomic<uint64_t> done_points{0};
  std::atomic<int> workers_left{0};
  std::atomic<bool> cancel{false}, failed{false};
  bool host_cancelled = false;
  auto done_units = [&]() {
    uint64_t d = done_points.load(std::memory_order_relaxed);
    for (size_t b = 0; b < blocks; ++b) d += vertices[b].load(std::memory_order_relaxed);
    return 3 * d;
  };
  auto poll = [&]() {  // calling thread only
    if (!poller.due()) return true;
    if (poller.report(done_units(), total)) return true;
    host_cancelled = true;
    return false;
  };
  auto work = [&](bool caller) {
    for (;;) {
      if (cancel.load() || failed.load()) return;
      const size_t b = next.fetch_add(1);
      if (b >= blocks) return;
      QhullHook hook;
      hook.cancel = &cancel;
      hook.vertices = &vertices[b];
      if (caller) hook.poll = poll;
      const double cpu0 = thread_cpu_seconds();
      try {
        results[b].status = run_block(pr, kd, int(b), ids[b], margin, hook, &results[b]);
      } catch (const std::bad_alloc&) {
        results[b].status = Status::Error(StatusCode::kLimitExceeded, "delaunay: out of memory");
      }
      results[b].cpu_seconds = thread_cpu_seconds() - cpu0;
      if (!results[b].status.ok()) failed.store(true);
      done_points.fetch_add(ids[b].size());
      vertices[b].store(0);
      if (caller && !poll()) cancel.store(true);
    }
  };
  std::vector<std::thread> pool;
  Status spawn = Status::Ok();
  try {
    for (int t = 1; t < threads; ++t) {
      workers_left.fetch_add(1);
      pool.emplace_back([&]() {
        work(false);
        workers_left.fetch_sub(1);
      });
    }
  } catch (...) {
    workers_left.fetch_sub(1);
    spawn = Status::Error(StatusCode::kInternal, "delaunay: cannot start a thread");
    cancel.store(true);
  }
  work(true);
  // The calling thread has no block left: it keeps reporting (and honours a cancel) until the
  // workers are done.
  while (workers_left.load() > 0) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    if (!poll()) cancel.store(true);
  }
  for (std::thread& t : pool) t.join();
  AIRTREE_TRY(spawn);
  if (host_cancelled) return Status::Error(StatusCode::kCancelled, "delaunay: cancelled");
  for (const BlockResult& r : results)
    if (r.status.code == StatusCode::kLimitExceeded || r.status.code == StatusCode::kCancelled)
      return r.status;
  for (const BlockResult& r : results)
    if (!r.status.ok()) {
      *fall_back = true;
      return Status::Ok();
    }
  std::vector<std::vector<uint32_t>>().swap(ids);
  if (stats)
    for (const BlockResult& r : results) {
      stats->blocks_cpu_seconds += r.cpu_seconds;
      stats->largest_block_cpu_seconds = std::max(stats->largest_block_cpu_seconds, r.cpu_seconds);
    }

  // Merge: concatenate the kept tetrahedra in block order, link the faces between blocks by
  // their vertex triples, then tell hull faces from faces toward left-out tetrahedra.
  std::vector<uint64_t> offset(blocks + 1, 0);
  for (size_t b = 0; b < blocks; ++b) offset[b + 1] = offset[b] + results[b].tet_v.size() / 4;
  const uint64_t tet_count = offset[blocks];
  AIRTREE_FAIL_IF(tet_count >= uint64_t(kOmittedTet), StatusCode::kLimitExceeded,
                  "delaunay: more than 2^32-2 tetrahedra");
  AIRTREE_FAIL_IF(tet_count == 0, StatusCode::kInvalidArgument,
                  "delaunay: no tetrahedra (degenerate input)");
  std::vector<uint32_t>& tv = out->tet_v;
  std::vector<uint32_t>& tn = out->tet_n;
  tv.resize(4 * tet_count);
  tn.resize(4 * tet_count);
  std::vector<CrossFace> cross;
  std::vector<uint32_t> hull_vertices;
  for (size_t b = 0; b < blocks; ++b) {
    BlockResult& r = results[b];
    std::copy(r.tet_v.begin(), r.tet_v.end(), tv.begin() + ptrdiff_t(4 * offset[b]));
    for (size_t k = 0; k < r.tet_n.size(); ++k)
      tn[4 * offset[b] + k] = r.tet_n[k] == kNoIndex ? kNoIndex : uint32_t(offset[b] + r.tet_n[k]);
    for (CrossFace cf : r.cross) {
      cf.slot += 4 * offset[b];
      cross.push_back(cf);
    }
    hull_vertices.insert(hull_vertices.end(), r.hull_vertices.begin(), r.hull_vertices.end());
    BlockResult().tet_v.swap(r.tet_v);
    std::vector<uint32_t>().swap(r.tet_n);
    std::vector<CrossFace>().swap(r.cross);
    std::vector<uint32_t>().swap(r.hull_vertices);
  }
  AIRTREE_FAIL_IF(!poller.report(3 * uint64_t(total_points), total), StatusCode::kCancelled,
                  "delaunay: cancelled");
  std::sort(cross.begin(), cross.end(), [](const CrossFace& a, const CrossFace& b) {
    if (a.v[0] != b.v[0]) return a.v[0] < b.v[0];
    if (a.v[1] != b.v[1]) return a.v[1] < b.v[1];
    if (a.v[2] != b.v[2]) return a.v[2] < b.v[2];
    return a.slot < b.slot;
  });
  std::vector<const CrossFace*> hull_candidates;
  size_t omitted = 0;
  for (size_t i = 0; i < cross.size();) {
    size_t j = i + 1;
    while (j < cross.size() && std::equal(cross[j].v, cross[j].v + 3, cross[i].v)) ++j;
    if (j - i == 2) {
      if (cross[i].expect == 2 || cross[i + 1].expect == 2) *fall_back = true;
      tn[cross[i].slot] = uint32_t(cross[i + 1].slot / 4);
      tn[cross[i + 1].slot] = uint32_t(cross[i].slot / 4);
    } else if (j - i == 1) {
      if (cross[i].expect == 1) *fall_back = true;
      if (cross[i].hull) {
        hull_candidates.push_back(&cross[i]);
      } else {
        tn[cross[i].slot] = kOmittedTet;
        ++omitted;
      }
    } else {
      *fall_back = true;
    }
    i = j;
  }
  if (*fall_back) return Status::Ok();
  if (!hull_candidates.empty()) {
    // A face on its block's hull is a hull face iff it is a face of the hull of all points; that
    // hull's vertices are hull vertices of every block holding them, so the blocks' hull vertices
    // suffice.
    std::sort(hull_vertices.begin(), hull_vertices.end());
    hull_vertices.erase(std::unique(hull_vertices.begin(), hull_vertices.end()),
                        hull_vertices.end());
    std::vector<std::array<uint32_t, 3>> hull;
    if (!qhull_hull_faces(pr, hull_vertices, &hull).ok()) {
      *fall_back = true;
      return Status::Ok();
    }
    for (const CrossFace* cf : hull_candidates) {
      const std::array<uint32_t, 3> key = {cf->v[0], cf->v[1], cf->v[2]};
      if (std::binary_search(hull.begin(), hull.end(), key)) {
        tn[cf->slot] = kNoIndex;
      } else {
        tn[cf->slot] = kOmittedTet;
        ++omitted;
      }
    }
  }
  if (!check_symmetric(tn, exec.thread_count()).ok()) {
    *fall_back = true;
    return Status::Ok();
  }
  canonical_order(pr, exec.thread_count(), &tv, &tn);
  for (uint32_t& v : tv) v = pr.original[v];
  out->omitted_radius_mm = omitted > 0 ? margin : 0;
  if (stats) stats->omitted_faces = omitted;
  AIRTREE_FAIL_IF(!poller.report(total, total), StatusCode::kCancelled, "delaunay: cancelled");
  return Status::Ok();
}

// Below kDelaunayBlockPathPoints one plain call; above, a multiple of the thread count (at most
// the hardware threads) with at
// most about kDelaunayBlockTarget own points per block: Qhull's cost per point grows with the
// point count (one call on the 105 M-voxel phantom's 563 k points: 33 CPU s; two blocks of
// 304 k and 284 k points with margins: 25.7 s), while every extra block adds a margin (seven
// blocks of 80 k there triangulated 1.55 M points: 64.9 s). The tetrahedra do not depend on it.
int auto_block_count(size_t points, int threads) {
  if (points < kDelaunayBlockPathPoints) return 1;
  // Threads beyond the cores only add margins (4 blocks on 2 cores: 36.6 CPU s against 25.7 s).
  const int cores = int(std::thread::hardware_concurrency());
  if (cores > 0) threads = std::min(threads, cores);
  const size_t t = size_t(std::max(1, std::min(threads, 256)));
  const size_t per_round = t * kDelaunayBlockTarget;
  return int(t *
             std::max<size_t>(1, std::min<size_t>(4096 / t, (points + per_round - 1) / per_round)));
}

// True when run() takes the block path for `count` distinct points.
bool block_path(size_t count, const DelaunayParams& params) {
  return params.block_margin_mm > 0 &&
         (params.block_count > 0 || count >= kDelaunayBlockPathPoints);
}

Status run(const float* xyz, size_t count, const double scale[3], const DelaunayParams& params,
           const Execution& exec, Tetrahedralization* out, DelaunayStats* stats) {
  AIRTREE_FAIL_IF(out == nullptr, StatusCode::kInvalidArgument, "delaunay: null output");
  out->tet_v.clear();
  out->tet_n.clear();
  out->omitted_radius_mm = 0;
  if (stats) *stats = DelaunayStats{};
  const double margin = params.block_margin_mm;
  AIRTREE_FAIL_IF(std::isnan(margin) || std::isinf(margin) || margin < 0,
                  StatusCode::kInvalidArgument,
                  "delaunay: block_margin_mm = " + std::to_string(margin));
  Prepared pr;
  AIRTREE_TRY(prepare(xyz, count, scale, &pr));
  // An explicit block count (even 1: one Qhull call on the moved points, narrow tetrahedra
  // only) takes the block path; the automatic count takes it from two blocks on.
  const int blocks = params.block_count > 0 ? params.block_count
                                            : auto_block_count(pr.count(), exec.thread_count());
  // The block path depends on the point count only (never on the threads): from
  // kDelaunayBlockPathPoints distinct points on, whatever the block count.
  if (block_path(pr.count(), params)) {
    bool fall_back = false;
    AIRTREE_TRY(
        run_blocks(xyz, pr, blocks, params.block_count <= 0, margin, exec, out, stats, &fall_back));
    if (!fall_back) return Status::Ok();
    out->tet_v.clear();
    out->tet_n.clear();
    out->omitted_radius_mm = 0;
    if (stats) stats->fell_back = true;
    AIRTREE_TRY(prepare(xyz, count, scale, &pr));  // the unmoved points
  } else if (stats) {
    stats->blocks = 1;
    stats->max_block_points = stats->total_block_points = pr.count();
    stats->blocks_in_flight = 1;
  }
  // One call: Qhull and the tetrahedra made from its facets (2.1 KB per point measured).
  const uint64_t need = charged_bytes(pr.count(), pr.count());
  AIRTREE_FAIL_IF(
      exec.memory_limit_bytes != 0 && need > exec.memory_limit_bytes, StatusCode::kLimitExceeded,
      "delaunay: one Qhull call on " + std::to_string(pr.count()) + " points needs about " +
          std::to_string(need >> 20) + " MB, over the memory limit of " +
          std::to_string(exec.memory_limit_bytes >> 20) + " MB");
  return run_single(pr, exec.progress, out);
}

}  // namespace

uint64_t delaunay_memory_floor(size_t count, const DelaunayParams& params) {
  const uint64_t n = uint64_t(count);
  if (!block_path(count, params)) return charged_bytes(count, count);
  // The smallest block: the explicit count's share, or the finest automatic split's.
  const uint64_t block = params.block_count > 0
                             ? (n + uint64_t(params.block_count) - 1) / uint64_t(params.block_count)
                             : std::min<uint64_t>(n, kDelaunayBlockPoints);
  return charged_bytes(count, size_t(block));
}

Status delaunay_input_points(const std::vector<WallPoint>& wall, const VolumeGeometry& g,
                             std::vector<float>* xyz) {
  AIRTREE_FAIL_IF(xyz == nullptr, StatusCode::kInvalidArgument, "delaunay: null output");
  try {
    xyz->clear();
    xyz->reserve(3 * (wall.size() + kFramePointCount));
    for (const WallPoint& w : wall) xyz->insert(xyz->end(), {w.x, w.y, w.z});
    double lo[3], hi[3];
    for (int a = 0; a < 3; ++a) {
      const double margin = std::max(5.0, 0.1 * double(g.dims[a]));
      lo[a] = -margin;
      hi[a] = double(g.dims[a] - 1) + margin;
    }
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        for (int k = 0; k < 3; ++k) {
          if (i == 1 && j == 1 && k == 1) continue;
          const int c[3] = {i, j, k};
          for (int a = 0; a < 3; ++a)
            xyz->push_back(float(c[a] == 0 ? lo[a] : c[a] == 2 ? hi[a] : 0.5 * (lo[a] + hi[a])));
        }
    return Status::Ok();
  } catch (const std::bad_alloc&) {
    xyz->clear();
    return Status::Error(StatusCode::kLimitExceeded, "delaunay: out of memory");
  }
}

Status delaunay_tetrahedralize(const float* xyz, size_t count, const double scale[3],
                               const DelaunayParams& params, const Execution& exec,
                               Tetrahedralization* out, DelaunayStats* stats) {
  try {
    Status s = run(xyz, count, scale, params, exec, out, stats);
    if (!s.ok() && out) {
      out->tet_v.clear();
      out->tet_n.clear();
      out->omitted_radius_mm = 0;
    }
    return s;
  } catch (const std::bad_alloc&) {
    if (out) {
      out->tet_v.clear();
      out->tet_n.clear();
      out->omitted_radius_mm = 0;
    }
    return Status::Error(StatusCode::kLimitExceeded, "delaunay: out of memory");
  }
}

Status delaunay_tetrahedralize(const float* xyz, size_t count, const double scale[3],
                               const Execution& exec, Tetrahedralization* out) {
  return delaunay_tetrahedralize(xyz, count, scale, DelaunayParams{}, exec, out, nullptr);
}

}  // namespace airtree
