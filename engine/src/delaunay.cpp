// Delaunay tetrahedralization through Qhull's reentrant API (paper III-D: "Quickhull [21]").
//
// This is the only file of the project that includes Qhull headers. Qhull reports errors by
// longjmp to the setjmp inside qh_new_qhull, which then returns a nonzero exit code; outside that
// window qh_errexit would call exit(), so after qh_new_qhull returns we only read Qhull's data
// structures (no Qhull call that can fail) and free them on every path.
//
// Options "d Qbb Qt Qz": d Delaunay (lift to the paraboloid), Qbb scale the lifted coordinate,
// Qt triangulate merged (cospherical, lattice-like) facets into possibly zero-volume tets, Qz a
// point at infinity that keeps cospherical input well conditioned (its facets are upper-Delaunay
// and dropped). 'Qc' was dropped: it only keeps coplanar (non-vertex) points in facet lists,
// which we never read, at a few % of time.
// Performance (2-core shared machine, CPU seconds, median of 3, tools/bench/bench_delaunay):
//   input            before (Qc, std qh_pointid matching)   after        qdelaunay Qt Qz Fv
//   63,360 CT wall   3.05 s                                 2.49 s       3.03 s
//   50k tubes        2.29 s                                 1.64 s       2.07 s
//   100k tubes       5.37 s                                 3.57 s       4.47 s
//   200k tubes      11.13 s                                 8.72 s      10.44 s   (466 MB RSS)
// (wall time under load was up to 2-3x these). What helped: Morton pre-sort of the points (Qhull
// partitions points by facet; locality cuts cache misses, ~10-20 %, more for larger inputs),
// neighbour matching by vertex pointers with inlined point ids (our extraction was ~15 % of the
// time through qh_pointid/qh_setsize calls), no 'Qc'. Qhull itself is ~85 % of the time
// (qh_distplane, vertex-neighbour upkeep for merging, qh_findgood_all): ~20-30k points/s here,
// growing slightly super-linearly; no option changes that by more than ~25 %.
// 'QJ' (joggle, no merging) measured 2.31/1.35/3.05/6.78 s for the rows above (15-25 % faster,
// 15 % less memory) but was not chosen: tets are then Delaunay only for the joggled points (the
// exact input may violate the empty sphere by ~1e-11 relative), near-duplicates become vertices
// of tiny tets, and Qhull may retry with larger joggle; the gain does not reach the pipeline's
// budget either. A few-second Delaunay of 300k points needs an incremental (Bowyer-Watson,
// BRIO/Hilbert order) tetrahedralizer instead of Qhull.
//
// Duplicates: exact duplicate input points are removed before Qhull (the lowest index is kept,
// later copies appear in no tet); points Qhull finds within its precision of another vertex are
// likewise not vertices. Point ids are mapped back to input indices at the end.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <new>
#include <string>
#include <vector>

#include "airtree/delaunay.h"
#include "stage_ticker.h"

extern "C" {
#include <libqhull_r/qhull_ra.h>
}

namespace airtree {
namespace {

// An in-memory FILE for Qhull's messages: Qhull must never write to the host's stderr.
class MemFile {
 public:
  MemFile() { file_ = ::open_memstream(&buf_, &size_); }
  ~MemFile() {
    if (file_) std::fclose(file_);
    std::free(buf_);
  }
  MemFile(const MemFile&) = delete;
  MemFile& operator=(const MemFile&) = delete;
  FILE* get() const { return file_; }
  // First line of what was written (Qhull error messages start with the essential line).
  std::string first_line() {
    if (!file_) return std::string();
    std::fflush(file_);
    std::string s(buf_ ? buf_ : "", size_);
    size_t start = s.find_first_not_of(" \n\r\t");
    if (start == std::string::npos) return std::string();
    size_t end = s.find('\n', start);
    return s.substr(start, end == std::string::npos ? std::string::npos : end - start);
  }

 private:
  FILE* file_ = nullptr;
  char* buf_ = nullptr;
  size_t size_ = 0;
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
#define AIRTREE_QHULL_OPTIONS "qhull d Qbb Qt Qz"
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

Status run(const float* xyz, size_t count, const double scale[3], const Progress& progress,
           Tetrahedralization* out) {
  AIRTREE_FAIL_IF(out == nullptr, StatusCode::kInvalidArgument, "delaunay: null output");
  out->tet_v.clear();
  out->tet_n.clear();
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
  std::vector<uint32_t> original;  // Qhull point id -> input index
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
  std::vector<coordT> pts(3 * unique);
  for (size_t q = 0; q < unique; ++q)
    for (int a = 0; a < 3; ++a) pts[3 * q + a] = double(xyz[3 * size_t(original[q]) + a]) * scale[a];

  // Qhull cannot be interrupted: progress is reported before and after it, and through the
  // bookkeeping around it (about a tenth of the stage).
  detail::StageTicker ticker(progress, Stage::kDelaunay);
  AIRTREE_TRY(ticker.report(0, 4));
  MemFile err;
  AIRTREE_FAIL_IF(err.get() == nullptr, StatusCode::kLimitExceeded,
                  "delaunay: cannot allocate Qhull's message buffer");
  QhullSession session(err.get());
  qhT* qh = session.get();
  AIRTREE_FAIL_IF(qh == nullptr, StatusCode::kLimitExceeded, "delaunay: cannot allocate Qhull");

  char options[] = AIRTREE_QHULL_OPTIONS;
  const int exitcode = qh_new_qhull(qh, 3, int(unique), pts.data(), False, options, nullptr,
                                    err.get());
  if (exitcode != 0) {
    std::string msg = err.first_line();
    if (msg.empty()) msg = "exit code " + std::to_string(exitcode);
    switch (exitcode) {
      case qh_ERRsingular:
      case qh_ERRprec:
      case qh_ERRinput:
        return Status::Error(StatusCode::kInvalidArgument,
                             "delaunay: degenerate input (all points coplanar or nearly so?): qhull: " + msg);
      case qh_ERRmem:
        return Status::Error(StatusCode::kLimitExceeded, "delaunay: qhull: " + msg);
      default:
        return Status::Error(StatusCode::kInternal, "delaunay: qhull: " + msg);
    }
  }

  AIRTREE_TRY(ticker.report(3, 4));
  // Map Qhull facet ids to our tetrahedron indices (lower-Delaunay facets only).
  const unsigned facet_id_bound = qh->facet_id;
  std::vector<uint32_t> tet_of_facet(facet_id_bound, kNoIndex);
  facetT* facet;
  size_t tet_count = 0;
  FORALLfacets {
    if (facet->upperdelaunay) continue;
    AIRTREE_FAIL_IF(!facet->simplicial || qh_setsize(qh, facet->vertices) != 4 ||
                        qh_setsize(qh, facet->neighbors) != 4,
                    StatusCode::kInternal, "delaunay: qhull returned a non-simplicial facet");
    AIRTREE_FAIL_IF(facet->id >= facet_id_bound, StatusCode::kInternal,
                    "delaunay: qhull facet id out of range");
    AIRTREE_FAIL_IF(tet_count >= size_t(kNoIndex), StatusCode::kLimitExceeded,
                    "delaunay: more than 2^32-1 tetrahedra");
    tet_of_facet[facet->id] = uint32_t(tet_count++);
  }
  AIRTREE_FAIL_IF(tet_count == 0, StatusCode::kInvalidArgument,
                  "delaunay: no tetrahedra (degenerate input)");

  std::vector<uint32_t>& tv = out->tet_v;
  std::vector<uint32_t>& tn = out->tet_n;
  tv.assign(4 * tet_count, kNoIndex);
  tn.assign(4 * tet_count, kNoIndex);
  std::vector<uint8_t> toporient(tet_count, 0);

  // Qhull's point id is the offset of the (lifted) point in its own array; inlined qh_pointid.
  const pointT* first_point = qh->first_point;
  const ptrdiff_t dim = qh->hull_dim;
  FORALLfacets {
    if (facet->upperdelaunay) continue;
    const uint32_t t = tet_of_facet[facet->id];
    toporient[t] = facet->toporient ? 1 : 0;
    vertexT* fv[4];
    for (int i = 0; i < 4; ++i) {
      fv[i] = static_cast<vertexT*>(facet->vertices->e[i].p);
      const ptrdiff_t off = fv[i]->point - first_point;
      AIRTREE_FAIL_IF(off < 0 || off % dim != 0 || size_t(off / dim) >= unique,
                      StatusCode::kInternal, "delaunay: qhull vertex outside the input points");
      tv[4 * t + i] = uint32_t(off / dim);
    }
    // Neighbour across the face opposite vertex i: the neighbouring facet that lacks vertex i
    // (for simplicial facets Qhull stores it at position i, but it is verified, not assumed).
    // Upper-Delaunay neighbours mean the face lies on the convex hull (kNoIndex).
    for (int n = 0; n < 4; ++n) {
      const facetT* neighbor = static_cast<facetT*>(facet->neighbors->e[n].p);
      // Qhull sets are NULL-terminated; a neighbour has at most a few vertices after 'Qt'.
      void* const* nv = &neighbor->vertices->e[0].p;
      int missing = -1, missing_count = 0;
      for (int k = 0; k < 4; ++k) {
        const int want = (n + k) & 3;  // try vertex n first: usually the missing one
        bool found = false;
        for (int m = 0; nv[m] != nullptr && !found; ++m) found = nv[m] == fv[want];
        if (!found) {
          missing = want;
          if (++missing_count > 1) break;
        }
      }
      AIRTREE_FAIL_IF(missing_count != 1, StatusCode::kInternal,
                      "delaunay: qhull neighbour does not share a face");
      if (!neighbor->upperdelaunay) {
        AIRTREE_FAIL_IF(neighbor->id >= facet_id_bound, StatusCode::kInternal,
                        "delaunay: qhull neighbour id out of range");
        tn[4 * t + missing] = tet_of_facet[neighbor->id];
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
    if ((vol[t] > 0) == (toporient[t] != 0)) ++agree; else ++disagree;
  }
  const bool top_means_positive = agree >= disagree;
  for (size_t t = 0; t < tet_count; ++t) {
    bool positive;
    if (std::fabs(vol[t]) > degenerate_tol) positive = vol[t] > 0;
    else positive = (toporient[t] != 0) == top_means_positive;
    if (!positive) {
      std::swap(tv[4 * t], tv[4 * t + 1]);
      std::swap(tn[4 * t], tn[4 * t + 1]);
    }
  }

  // Adjacency must be symmetric; anything else is a Qhull/bookkeeping bug.
  for (size_t t = 0; t < tet_count; ++t) {
    for (int i = 0; i < 4; ++i) {
      const uint32_t u = tn[4 * t + i];
      if (u == kNoIndex) continue;
      bool back = false;
      for (int k = 0; k < 4; ++k) back |= tn[4 * size_t(u) + k] == uint32_t(t);
      AIRTREE_FAIL_IF(!back, StatusCode::kInternal, "delaunay: asymmetric tetrahedron adjacency");
    }
  }
  for (uint32_t& v : tv) v = original[v];
  return ticker.report(4, 4);
}

}  // namespace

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
                               const Execution& exec, Tetrahedralization* out) {
  try {
    Status s = run(xyz, count, scale, exec.progress, out);
    if (!s.ok() && out) {
      out->tet_v.clear();
      out->tet_n.clear();
    }
    return s;
  } catch (const std::bad_alloc&) {
    if (out) {
      out->tet_v.clear();
      out->tet_n.clear();
    }
    return Status::Error(StatusCode::kLimitExceeded, "delaunay: out of memory");
  }
}

}  // namespace airtree
