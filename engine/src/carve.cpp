// Carving the airway surface out of the Delaunay tetrahedralization (paper III-D).
//
// E starts as O (tetrahedra holding a seed), B (tetrahedra with a convex-hull face) and one
// singleton per other tetrahedron. Internal triangles are scanned by decreasing circumradius
// (physical ijk); the sets K, L of the two incident tetrahedra are merged when they differ and at
// least one is unclassified, except that an unclassified set of more than
// CarveParams::size_limit tetrahedra is never merged into B. The initial
// reconstruction is every triangle with exactly one incident tetrahedron in B; the output is its
// largest edge-connected component. Ours, beyond the paper: oversized tetrahedra start in B, and an
// unclassified set larger than the limit that meets O through a triangle far narrower than its own
// widest inner triangle joins B instead (CarveParams::cavity_ratio).
// A partial tetrahedralization (the block-parallel Delaunay) leaves out tetrahedra wider than
// Tetrahedralization::omitted_radius_mm; when that is at least max_tet_radius_mm, every one of
// them would have started in B as oversized, so the space they leave is one more member of B (a
// virtual tetrahedron, index tet_count): each face toward it is scanned like the face toward the
// oversized tetrahedron it stands for, and the carving is the same as on the full
// tetrahedralization (docs/delaunay.md).
#include <algorithm>
#include <cmath>
#include <limits>
#include <new>
#include <string>
#include <utility>
#include <vector>

#include "airtree/carve.h"
#include "disjoint_set.h"
#include "kdtree.h"
#include "spacing.h"
#include "stage_ticker.h"
#include "thin_slice.h"

namespace airtree {
namespace {

// Face i of a positively oriented tetrahedron is opposite vertex i; with these local vertex
// orders its normal points out of the tetrahedron.
constexpr int kFaceVerts[4][3] = {{1, 2, 3}, {0, 3, 2}, {0, 1, 3}, {0, 2, 1}};

enum : uint8_t { kUnclassified = 0, kAirway = 1, kBoundary = 2 };

struct Vec3 {
  double x, y, z;
};
inline Vec3 sub(const Vec3& a, const Vec3& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline double dot(const Vec3& a, const Vec3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline double orient3d(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  return dot(sub(b, a), cross(sub(c, a), sub(d, a)));
}

// Circumradius R = |ab| |bc| |ca| / (4 area); a degenerate (collinear) triangle has R = +inf so
// that it is scanned first, as the limit of ever flatter triangles would be.
double circumradius(const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 ab = sub(b, a), ac = sub(c, a), bc = sub(c, b);
  const Vec3 n = cross(ab, ac);
  const double twice_area = std::sqrt(dot(n, n));
  const double prod = std::sqrt(dot(ab, ab) * dot(ac, ac) * dot(bc, bc));
  if (!(twice_area > 0) || !std::isfinite(prod)) return std::numeric_limits<double>::infinity();
  const double r = prod / (2.0 * twice_area);
  return std::isfinite(r) ? r : std::numeric_limits<double>::infinity();
}

// Circumradius of a tetrahedron; +inf when it is flat (zero volume up to rounding), so that
// degenerate tetrahedra of cospherical input are never taken as oversized.
double tet_circumradius(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  const Vec3 u = sub(b, a), v = sub(c, a), w = sub(d, a);
  const double det = dot(u, cross(v, w));
  const double scale = std::sqrt(dot(u, u) * dot(v, v) * dot(w, w));
  if (!(std::fabs(det) > 1e-9 * scale)) return std::numeric_limits<double>::infinity();
  // Circumcentre offset from a: (|u|^2 (v x w) + |v|^2 (w x u) + |w|^2 (u x v)) / (2 det).
  const Vec3 vw = cross(v, w), wu = cross(w, u), uv = cross(u, v);
  const double uu = dot(u, u), vv = dot(v, v), ww = dot(w, w);
  const Vec3 o = {(uu * vw.x + vv * wu.x + ww * uv.x) / (2 * det),
                  (uu * vw.y + vv * wu.y + ww * uv.y) / (2 * det),
                  (uu * vw.z + vv * wu.z + ww * uv.z) / (2 * det)};
  return std::sqrt(dot(o, o));
}

class Carver {
 public:
  Carver(const float* xyz, size_t count, const Tetrahedralization& tets,
         const VolumeGeometry& geometry)
      : xyz_(xyz), count_(count), tets_(tets), tet_count_(tets.tet_count()), geometry_(geometry) {
    for (int a = 0; a < 3; ++a) scale_[a] = geometry.spacing[a];
  }

  Status validate() {
    AIRTREE_FAIL_IF(tets_.tet_v.size() % 4 != 0 || tets_.tet_n.size() != tets_.tet_v.size(),
                    StatusCode::kInvalidArgument, "carve: tet_v/tet_n sizes do not match");
    AIRTREE_FAIL_IF(tet_count_ == 0, StatusCode::kInvalidArgument, "carve: no tetrahedra");
    AIRTREE_FAIL_IF(tet_count_ >= size_t(kNoIndex), StatusCode::kLimitExceeded,
                    "carve: too many tetrahedra");
    AIRTREE_FAIL_IF(xyz_ == nullptr && count_ > 0, StatusCode::kInvalidArgument,
                    "carve: null points");
    for (int a = 0; a < 3; ++a)
      AIRTREE_FAIL_IF(!(scale_[a] > 0 && std::isfinite(scale_[a])), StatusCode::kInvalidArgument,
                      "carve: geometry.spacing[" + std::to_string(a) + "] is not positive");
    for (size_t k = 0; k < tets_.tet_v.size(); ++k) {
      AIRTREE_FAIL_IF(tets_.tet_v[k] >= count_, StatusCode::kInvalidArgument,
                      "carve: tet_v[" + std::to_string(k) +
                          "] = " + std::to_string(tets_.tet_v[k]) + " is not a point index");
      const uint32_t n = tets_.tet_n[k];
      AIRTREE_FAIL_IF(n != kNoIndex && n != kOmittedTet && n >= tet_count_,
                      StatusCode::kInvalidArgument,
                      "carve: tet_n[" + std::to_string(k) + "] is not a tetrahedron index");
      has_omitted_ = has_omitted_ || n == kOmittedTet;
    }
    return Status::Ok();
  }

  Vec3 point(uint32_t p) const {
    return {double(xyz_[3 * size_t(p)]) * scale_[0], double(xyz_[3 * size_t(p) + 1]) * scale_[1],
            double(xyz_[3 * size_t(p) + 2]) * scale_[2]};
  }
  Vec3 tet_point(size_t t, int i) const { return point(tets_.tet_v[4 * t + i]); }

  // Barycentric-style orientations of q against the faces of t: lambda[i] > 0 when q is on the
  // inner side of the face opposite vertex i. Returns the tetrahedron's own orientation.
  double lambdas(size_t t, const Vec3& q, double lambda[4]) const {
    Vec3 v[4];
    for (int i = 0; i < 4; ++i) v[i] = tet_point(t, i);
    for (int i = 0; i < 4; ++i) {
      Vec3 w[4] = {v[0], v[1], v[2], v[3]};
      w[i] = q;
      lambda[i] = orient3d(w[0], w[1], w[2], w[3]);
    }
    return orient3d(v[0], v[1], v[2], v[3]);
  }
  bool degenerate(double vol, const double lambda[4]) const {
    const double s =
        std::fabs(lambda[0]) + std::fabs(lambda[1]) + std::fabs(lambda[2]) + std::fabs(lambda[3]);
    return !(vol > 1e-12 * s);
  }
  bool contains(size_t t, const Vec3& q) const {
    double lambda[4];
    const double vol = lambdas(t, q, lambda);
    if (degenerate(vol, lambda)) return false;
    const double tol = -1e-12 * vol;
    return lambda[0] >= tol && lambda[1] >= tol && lambda[2] >= tol && lambda[3] >= tol;
  }

  // Point location: a visibility walk through tet_n from `start`, with a step limit (zero-volume
  // tetrahedra and rounding can make it cycle), then brute force. Returns kNoIndex when q lies
  // outside every non-degenerate tetrahedron, i.e. outside the hull.
  uint32_t locate(const Vec3& q, uint32_t start) const {
    uint32_t t = start;
    const size_t max_steps = 4096 + 4 * size_t(std::cbrt(double(tet_count_))) * 16;
    for (size_t step = 0; step < max_steps && t != kNoIndex; ++step) {
      double lambda[4];
      const double vol = lambdas(t, q, lambda);
      const bool flat = degenerate(vol, lambda);
      if (!flat) {
        const double tol = -1e-12 * vol;
        if (lambda[0] >= tol && lambda[1] >= tol && lambda[2] >= tol && lambda[3] >= tol) return t;
      }
      // Cross a face q is beyond; rotate the first face tried so that a cycle is unlikely.
      int best = -1;
      for (int r = 0; r < 4; ++r) {
        const int i = int((r + step) & 3);
        if (lambda[i] < 0) {
          best = i;
          break;
        }
      }
      if (best < 0) break;
      const uint32_t n = tets_.tet_n[4 * size_t(t) + best];
      if (n == kNoIndex) {
        if (!flat) return kNoIndex;  // beyond a hull face's plane: outside the convex hull
        break;
      }
      if (n == kOmittedTet) break;  // into left-out space (or beyond): brute force decides
      t = n;
    }
    for (size_t u = 0; u < tet_count_; ++u)
      if (contains(u, q)) return uint32_t(u);
    return kNoIndex;
  }

  // The carving in its phases. Progress: (done, total) counts the phases' work items (hull
  // tetrahedra, seeds, triangles merged, output triangles) over about 6 x the tetrahedra.
  Status run(const std::vector<float>& seeds_ijk, const LumenPoints* lumen,
             const IntensityClasses* classes, const CarveParams& params, const Progress& progress,
             TriMesh* mesh, CarveStats* stats) {
    AIRTREE_TRY(validate());
    classes_ = classes;
    if (has_omitted_) {
      const double bound = tets_.omitted_radius_mm;
      AIRTREE_FAIL_IF(
          !(bound > 0) || !(params.max_tet_radius_mm > 0) || params.max_tet_radius_mm > bound,
          StatusCode::kInvalidArgument,
          "carve: the tetrahedralization leaves out tetrahedra wider than " +
              std::to_string(bound) + " mm, but max_tet_radius_mm = " +
              std::to_string(params.max_tet_radius_mm) + " (must be > 0 and at most that)");
    }
    AIRTREE_FAIL_IF(seeds_ijk.size() % 3 != 0, StatusCode::kInvalidArgument,
                    "carve: seeds_ijk size is not a multiple of 3");
    CarveStats st;
    detail::StageTicker ticker(progress, Stage::kCarve);
    total_ = 6 * uint64_t(tet_count_) + 1;
    AIRTREE_TRY(ticker.report(0, total_));
    cls_.assign(tet_count_, kUnclassified);
    AIRTREE_TRY(classify_boundary(params, &ticker, &st));
    const Status seeded = classify_seeds(seeds_ijk, &ticker, &st);
    if (stats) *stats = st;
    AIRTREE_TRY(seeded);
    AIRTREE_TRY(classify_lumen(lumen, params, &st));
    AIRTREE_TRY(merge_sets(params, &ticker, &st));
    std::vector<uint32_t> tris;
    AIRTREE_TRY(initial_surface(&ticker, &tris));
    st.initial_triangles = tris.size() / 3;
    if (stats) *stats = st;
    AIRTREE_FAIL_IF(tris.empty(), StatusCode::kNoAirway,
                    "the carved surface is empty (every tetrahedron joined the boundary set)");
    AIRTREE_TRY(keep_component(tris, params.keep_largest_component, &ticker, mesh, &st));
    if (stats) *stats = st;
    return ticker.report(total_, total_);
  }

 private:
  // B: tetrahedra with a face on the convex hull, and (ours) oversized tetrahedra
  // (CarveParams::max_tet_radius_mm).
  Status classify_boundary(const CarveParams& params, detail::StageTicker* ticker, CarveStats* st) {
    const double r_max = params.max_tet_radius_mm;
    for (size_t t = 0; t < tet_count_; ++t) {
      AIRTREE_TRY(ticker->tick(t, total_));
      for (int i = 0; i < 4; ++i) {
        if (tets_.tet_n[4 * t + i] == kNoIndex) {
          cls_[t] = kBoundary;
          ++st->boundary_tets;
          break;
        }
      }
      if (cls_[t] == kBoundary || !(r_max > 0)) continue;
      const double r =
          tet_circumradius(tet_point(t, 0), tet_point(t, 1), tet_point(t, 2), tet_point(t, 3));
      if (std::isfinite(r) && r > r_max) {
        cls_[t] = kBoundary;
        ++st->boundary_tets;
        ++st->oversized_tets;
      }
    }
    return Status::Ok();
  }

  // O: tetrahedra holding a seed. The walk starts at a tetrahedron incident to the vertex
  // nearest the seed.
  Status classify_seeds(const std::vector<float>& seeds_ijk, detail::StageTicker* ticker,
                        CarveStats* st) {
    std::vector<uint32_t> incident(count_, kNoIndex);
    for (size_t t = 0; t < tet_count_; ++t)
      for (int i = 0; i < 4; ++i) incident[tets_.tet_v[4 * t + i]] = uint32_t(t);
    for (size_t s = 0; s < seeds_ijk.size() / 3; ++s) {
      const float* sp = &seeds_ijk[3 * s];
      if (!(std::isfinite(sp[0]) && std::isfinite(sp[1]) && std::isfinite(sp[2]))) continue;
      const Vec3 q = {double(sp[0]) * scale_[0], double(sp[1]) * scale_[1],
                      double(sp[2]) * scale_[2]};
      double best_d = std::numeric_limits<double>::infinity();
      uint32_t start = 0;
      for (size_t p = 0; p < count_; ++p) {
        AIRTREE_TRY(ticker->tick(tet_count_, total_));
        if (incident[p] == kNoIndex) continue;
        const Vec3 d = sub(point(uint32_t(p)), q);
        const double dd = dot(d, d);
        if (dd < best_d) {
          best_d = dd;
          start = incident[p];
        }
      }
      const uint32_t t = locate(q, start);
      if (t == kNoIndex) continue;
      ++st->seeds_inside_hull;
      // A seed tetrahedron on the hull stays in B: the paper requires the airway set and the
      // boundary set to be disjoint, and only B-vs-rest triangles form a closed surface, so a
      // seed outside the body's air pocket boundary cannot open the surface to the hull.
      if (cls_[t] == kBoundary) {
        ++st->seeds_on_hull;
        continue;
      }
      if (cls_[t] != kAirway) ++st->seed_tets;
      cls_[t] = kAirway;
    }
    AIRTREE_FAIL_IF(st->seeds_inside_hull == 0, StatusCode::kNoAirway,
                    "no seed point lies inside the wall-point hull");
    AIRTREE_FAIL_IF(st->seed_tets == 0, StatusCode::kNoAirway,
                    "every seed point lies in a tetrahedron on the wall-point hull");
    return Status::Ok();
  }

  // Ours (CarveParams::lumen_seed_factor): a candidate lumen point whose unclassified
  // tetrahedron is at most lumen_seed_factor x its lumen radius wide joins O.
  Status classify_lumen(const LumenPoints* lumen, const CarveParams& params, CarveStats* st) {
    if (lumen == nullptr || lumen->radius_mm.empty()) return Status::Ok();
    AIRTREE_FAIL_IF(lumen->ijk.size() != 3 * lumen->radius_mm.size(), StatusCode::kInvalidArgument,
                    "carve: lumen points and radii differ in count");
    const double factor = params.lumen_seed_factor;
    if (!detail::lumen_seeds_apply(params, geometry_)) return Status::Ok();
    std::vector<uint32_t> incident(count_, kNoIndex);
    for (size_t t = 0; t < tet_count_; ++t)
      for (int i = 0; i < 4; ++i) incident[tets_.tet_v[4 * t + i]] = uint32_t(t);
    std::vector<float> vxyz;
    std::vector<uint32_t> vid;
    for (size_t p = 0; p < count_; ++p) {
      if (incident[p] == kNoIndex) continue;
      const Vec3 v = point(uint32_t(p));
      vxyz.insert(vxyz.end(), {float(v.x), float(v.y), float(v.z)});
      vid.push_back(uint32_t(p));
    }
    if (vid.empty()) return Status::Ok();
    KdTree tree;
    tree.build(vxyz.data(), vid.size());
    for (size_t s = 0; s < lumen->radius_mm.size(); ++s) {
      const float* sp = &lumen->ijk[3 * s];
      const double r = lumen->radius_mm[s];
      if (!(std::isfinite(sp[0]) && std::isfinite(sp[1]) && std::isfinite(sp[2]) &&
            std::isfinite(r) && r > 0 && r <= params.lumen_seed_max_radius_mm))
        continue;
      const Vec3 q = {double(sp[0]) * scale_[0], double(sp[1]) * scale_[1],
                      double(sp[2]) * scale_[2]};
      const float qf[3] = {float(q.x), float(q.y), float(q.z)};
      uint32_t near = 0;
      float d2 = 0;
      if (!tree.nearest(qf, &near, &d2)) continue;
      const uint32_t t = locate(q, incident[vid[near]]);
      if (t == kNoIndex || cls_[t] != kUnclassified) continue;
      const double tr =
          tet_circumradius(tet_point(t, 0), tet_point(t, 1), tet_point(t, 2), tet_point(t, 3));
      if (!(tr <= factor * r)) continue;
      cls_[t] = kAirway;
      ++st->lumen_seed_tets;
    }
    return Status::Ok();
  }

  // E: one set for O, one for B, singletons elsewhere (cls_ is meaningful at roots only); then
  // internal triangles by decreasing circumradius merge the sets of their two tetrahedra.
  Status merge_sets(const CarveParams& params, detail::StageTicker* ticker, CarveStats* st) {
    // The virtual member of B (index tet_count_) stands for the left-out tetrahedra.
    const uint32_t omitted = uint32_t(tet_count_);
    sets_ = DisjointSet(tet_count_ + (has_omitted_ ? 1 : 0));
    if (has_omitted_) {
      cls_.push_back(kBoundary);
      b_first_ = omitted;
    }
    uint32_t o_first = kNoIndex;
    for (size_t t = 0; t < tet_count_; ++t) {
      if (cls_[t] == kAirway) {
        if (o_first == kNoIndex)
          o_first = uint32_t(t);
        else
          sets_.unite(o_first, uint32_t(t));
      } else if (cls_[t] == kBoundary) {
        if (b_first_ == kNoIndex)
          b_first_ = uint32_t(t);
        else
          sets_.unite(b_first_, uint32_t(t));
      }
    }
    cls_[sets_.find(o_first)] = kAirway;
    cls_[sets_.find(b_first_)] = kBoundary;

    // Internal triangles, each once (from its lower-index tetrahedron), by decreasing
    // circumradius; ties by face code 4t+i so the order is a total order.
    struct Face {
      double r;
      uint64_t code;
    };
    std::vector<Face> faces;
    faces.reserve(2 * tet_count_ + 4);
    for (size_t t = 0; t < tet_count_; ++t) {
      AIRTREE_TRY(ticker->tick(tet_count_ + t, total_));
      for (int i = 0; i < 4; ++i) {
        const uint32_t n = tets_.tet_n[4 * t + i];
        if (n == kNoIndex || n < t) continue;
        const double r =
            circumradius(tet_point(t, kFaceVerts[i][0]), tet_point(t, kFaceVerts[i][1]),
                         tet_point(t, kFaceVerts[i][2]));
        faces.push_back({r, 4 * uint64_t(t) + uint64_t(i)});
      }
    }
    AIRTREE_TRY(detail::sort_with_ticks(
        &faces,
        [](const Face& a, const Face& b) { return a.r != b.r ? a.r > b.r : a.code < b.code; },
        ticker, 2 * uint64_t(tet_count_), total_));
    AIRTREE_TRY(ticker->report(3 * uint64_t(tet_count_), total_));
    const uint32_t limit = params.size_limit;
    const double limit_radius =
        detail::limit_applies(params, geometry_) ? params.limit_radius_mm : 0.0;
    const uint32_t limit_floor = std::min(limit, params.limit_floor);
    const uint32_t wall_face_min = classes_ != nullptr && !classes_->bits.empty() &&
                                           detail::wall_face_applies(params, geometry_)
                                       ? params.wall_face_min_tets
                                       : 0;
    // Cavity rule (CarveParams::cavity_ratio): the widest triangle across which an
    // unclassified set's own tetrahedra merged (0 for a singleton), meaningful at roots only.
    const double cavity_ratio = params.cavity_ratio;
    const bool cavity_rule = cavity_ratio > 0;  // false for NaN too
    std::vector<double> widest(cavity_rule ? tet_count_ + 1 : 0, 0.0);
    // The cavity split (CarveParams::cavity_split): the merge history of the unclassified sets.
    const bool split = cavity_rule && params.cavity_split;
    if (split) history_.reset(tet_count_);
    for (size_t fi = 0; fi < faces.size(); ++fi) {
      AIRTREE_TRY(ticker->tick(3 * uint64_t(tet_count_) + fi, total_));
      const Face& f = faces[fi];
      const uint32_t t = uint32_t(f.code >> 2);
      const uint32_t n = tets_.tet_n[f.code] == kOmittedTet ? omitted : tets_.tet_n[f.code];
      const uint32_t k = sets_.find(t), l = sets_.find(n);
      if (k == l) continue;
      const uint8_t ck = cls_[k], cl = cls_[l];
      if (ck != kUnclassified && cl != kUnclassified) continue;  // O and B never merge
      // Size limit following the local feature size (ours; CarveParams::limit_radius_mm): the
      // count that protects a set from B shrinks with the circumradius of the triangle being
      // scanned, i.e. with the calibre of the airway the merge happens in.
      uint32_t lim = limit;
      if (limit_radius > 0 && f.r < limit_radius)
        lim = std::max<uint32_t>(limit_floor, uint32_t(double(limit) * f.r / limit_radius));
      if (ck == kBoundary && sets_.size_of_root(l) > lim) continue;
      if (cl == kBoundary && sets_.size_of_root(k) > lim) continue;
      if (cavity_rule) {
        if (ck == kUnclassified && cl == kUnclassified) {
          const double w = std::max({widest[k], widest[l], f.r});
          const uint32_t root = sets_.unite_roots(k, l);
          if (split) history_.merge(k, t, l, n, root, f.r, w, sets_.size_of_root(root));
          widest[root] = w;
          continue;
        }
        // One side is O or B, the other unclassified: a large set meeting O through a triangle
        // much narrower than itself is a separate cavity, and joins B.
        const uint32_t u = ck == kUnclassified ? k : l;
        if ((ck == kAirway || cl == kAirway) && sets_.size_of_root(u) > limit &&
            widest[u] > cavity_ratio * f.r) {
          if (split && split_at_neck(u, u == k ? t : n, ck == kAirway ? k : l, f.r, params, st))
            continue;
          ++st->cavities;
          st->cavity_tets += sets_.size_of_root(u);
          const uint32_t b_root = sets_.find(b_first_);
          cls_[sets_.unite_roots(u, b_root)] = kBoundary;
          continue;
        }
      }
      // Wall-face rule (CarveParams::wall_face_min_tets): a set meeting O through a triangle
      // centred in a wall or in tissue lies behind that wall, and joins B.
      if (wall_face_min > 0 && (ck == kAirway || cl == kAirway)) {
        const uint32_t u = ck == kUnclassified ? k : l;
        if (sets_.size_of_root(u) >= wall_face_min && face_in_wall(f.code)) {
          ++st->wall_face_sets;
          st->wall_face_tets += sets_.size_of_root(u);
          const uint32_t b_root = sets_.find(b_first_);
          cls_[sets_.unite_roots(u, b_root)] = kBoundary;
          continue;
        }
      }
      const uint32_t root = sets_.unite_roots(k, l);
      cls_[root] = ck != kUnclassified ? ck : cl;
    }
    return Status::Ok();
  }

  // The merge history of the unclassified sets (a binary tree: leaves are the tetrahedra, every
  // merge of two unclassified sets a node over their two nodes), for the cavity split.
  struct History {
    std::vector<uint32_t> node_of_root;  // per set root: its node
    std::vector<uint32_t> up;            // per node: the merge node above it (kNoIndex: none)
    // Per merge node m (index m - leaves): its two nodes, and the two tetrahedra of the merging
    // triangle, the first in the first node's set.
    std::vector<uint32_t> kids, tets;
    std::vector<double> r, widest;  // per merge node: the triangle's circumradius, the set's width
    std::vector<uint32_t> size;     // per merge node: its tetrahedra
    uint32_t leaves = 0;
    void reset(size_t n) {
      leaves = uint32_t(n);
      node_of_root.resize(n);
      for (size_t t = 0; t < n; ++t) node_of_root[t] = uint32_t(t);
      up.assign(n, kNoIndex);
      up.reserve(2 * n);  // at most n - 1 merges: 56 bytes per tetrahedron
      kids.reserve(2 * n);
      tets.reserve(2 * n);
      r.reserve(n);
      widest.reserve(n);
      size.reserve(n);
    }
    // Sets k (holding tetrahedron tk) and l (holding tl) merged into root through a triangle of
    // circumradius fr; w is the merged set's width, n its size.
    void merge(uint32_t k, uint32_t tk, uint32_t l, uint32_t tl, uint32_t root, double fr, double w,
               uint32_t n) {
      const uint32_t m = uint32_t(up.size());
      kids.insert(kids.end(), {node_of_root[k], node_of_root[l]});
      tets.insert(tets.end(), {tk, tl});
      up[node_of_root[k]] = up[node_of_root[l]] = m;
      up.push_back(kNoIndex);
      r.push_back(fr);
      widest.push_back(w);
      size.push_back(n);
      node_of_root[root] = m;
    }
    uint32_t node_size(uint32_t x) const { return x < leaves ? 1 : size[x - leaves]; }
    double node_widest(uint32_t x) const { return x < leaves ? 0.0 : widest[x - leaves]; }
  };

  // A part of a set being split (split_at_neck): the history nodes whose tetrahedra it holds
  // (its own node first, then the sets that merged into it later, in merge order), the
  // tetrahedron and circumradius of the triangle it meets O by, and the stamp its tetrahedra
  // carry in side_.
  struct Part {
    std::vector<uint32_t> nodes;
    std::vector<double> node_r;    // per later node: the circumradius it merged through
    std::vector<uint32_t> node_t;  // per later node: its tetrahedron on that triangle
    uint32_t entry = 0;
    double r = 0;
    uint32_t stamp = 0;
  };

  // Visits every tetrahedron under history node `top`.
  template <typename F>
  void for_leaves(uint32_t top, std::vector<uint32_t>* stack, F&& f) const {
    const History& h = history_;
    stack->assign(1, top);
    while (!stack->empty()) {
      const uint32_t x = stack->back();
      stack->pop_back();
      if (x < h.leaves) {
        f(x);
        continue;
      }
      stack->push_back(h.kids[2 * size_t(x - h.leaves)]);
      stack->push_back(h.kids[2 * size_t(x - h.leaves) + 1]);
    }
  }

  // The image class (IntensityClasses) of the voxel nearest the centroid of the n points v
  // (indices into xyz_); -1 outside the classes' box.
  int centroid_class(const uint32_t* v, int n) const {
    int64_t c[3];
    for (int a = 0; a < 3; ++a) {
      double q = 0;
      for (int i = 0; i < n; ++i) q += double(xyz_[3 * size_t(v[i]) + a]);
      c[a] = int64_t(std::llround(q / n)) - classes_->lo[a];
      if (c[a] < 0 || c[a] >= classes_->dims[a]) return -1;
    }
    return classes_->at(c[0], c[1], c[2]);
  }

  // Whether the centroid of face `code` (4 t + i) lies in a voxel not darker than the dark
  // threshold (classes 0 and 2 of IntensityClasses; outside its box: no).
  bool face_in_wall(uint64_t code) const {
    const uint32_t* tv = &tets_.tet_v[4 * size_t(code >> 2)];
    const int* fv = kFaceVerts[code & 3];
    const uint32_t v[3] = {tv[fv[0]], tv[fv[1]], tv[fv[2]]};
    const int cls = centroid_class(v, 3);
    return cls == 0 || cls == 2;
  }

  // Whether tetrahedron t's centroid lies in a voxel darker than the lumen threshold (class 3 of
  // IntensityClasses; outside its box: not lumen).
  bool lumen_voxel(uint32_t t) const { return centroid_class(&tets_.tet_v[4 * size_t(t)], 4) == 3; }

  // The cavity split (CarveParams::cavity_split): unclassified set u (root) meets O (root o)
  // through a triangle of circumradius fr too narrow for it, at its tetrahedron tu. u's merges
  // are replayed from tu's leaf as if tu were O: a set that merged into tu's side through a
  // triangle cavity_ratio x narrower than its own width (and larger than size_limit) is split
  // off, and a set that merged later through a triangle on a part split off goes with that part;
  // what is left joins O when it meets O within the ratio and, with the image classes, holds at
  // least split_min_lumen_share of lumen. Each part split off is in turn replayed from its
  // tetrahedron on the triangle it merged through, or joins B whole when what is left of it
  // fails. Returns false when already u's own remainder fails: then u joins B whole, as without
  // the split.
  bool split_at_neck(uint32_t u, uint32_t tu, uint32_t o, double fr, const CarveParams& params,
                     CarveStats* st) {
    const History& h = history_;
    const uint32_t limit = params.size_limit;
    const double ratio = params.cavity_ratio;
    const bool lumen_test =
        classes_ != nullptr && !classes_->bits.empty() && params.split_min_lumen_share > 0;
    const uint32_t b_root = sets_.find(b_first_);
    if (side_.empty()) side_.assign(tet_count_, 0);
    std::vector<Part> parts(1);
    parts[0].nodes = {h.node_of_root[u]};
    parts[0].entry = tu;
    parts[0].r = fr;
    parts[0].stamp = ++stamp_;
    std::vector<uint32_t> stack;
    for_leaves(parts[0].nodes[0], &stack, [&](uint32_t t) { side_[t] = parts[0].stamp; });
    uint32_t o_root = o, kept_total = 0;
    size_t split_off = 0;
    bool first = true;
    while (!parts.empty()) {
      Part p = std::move(parts.back());
      parts.pop_back();
      std::vector<Part> cut;
      uint32_t kept = 1;
      double kept_widest = 0;
      // One merge into the part's side: a set (node x, tetrahedron tx on the triangle) merged
      // through a triangle of circumradius r whose other tetrahedron is tc.
      auto merge_in = [&](uint32_t x, uint32_t tx, uint32_t tc, double r) {
        if (side_[tc] != p.stamp) {  // through a part split off: it goes with that part
          for (Part& c : cut)
            if (c.stamp == side_[tc]) {
              c.nodes.push_back(x);
              c.node_r.push_back(r);
              c.node_t.push_back(tx);
              for_leaves(x, &stack, [&](uint32_t t) { side_[t] = c.stamp; });
              return;
            }
          // Not reached (tc is on this part's side or on a part split off it); were it, x is
          // judged as merging into this side.
          for_leaves(x, &stack, [&](uint32_t t) { side_[t] = p.stamp; });
        }
        if (h.node_size(x) > limit && h.node_widest(x) > ratio * r) {
          Part c;
          c.nodes = {x};
          c.entry = tx;
          c.r = r;
          c.stamp = ++stamp_;
          for_leaves(x, &stack, [&](uint32_t t) { side_[t] = c.stamp; });
          cut.push_back(std::move(c));
          return;
        }
        kept += h.node_size(x);
        kept_widest = std::max({kept_widest, h.node_widest(x), r});
      };
      // Climb from the entry's leaf to the part's own node, then the sets merged into it later.
      for (uint32_t c = p.entry; c != p.nodes[0];) {
        const uint32_t m = h.up[c];
        const size_t mi = m - h.leaves;
        const int side = h.kids[2 * mi + 1] == c ? 1 : 0;
        merge_in(h.kids[2 * mi + 1 - side], h.tets[2 * mi + 1 - side], h.tets[2 * mi + side],
                 h.r[mi]);
        c = m;
      }
      for (size_t i = 1; i < p.nodes.size(); ++i) {
        // A later node's tetrahedron on its triangle is node_t; the other one is on this side.
        const uint32_t x = p.nodes[i];
        const uint32_t m = h.up[x];
        const size_t mi = m - h.leaves;
        const int side = h.kids[2 * mi + 1] == x ? 0 : 1;
        merge_in(x, p.node_t[i - 1], h.tets[2 * mi + side], p.node_r[i - 1]);
      }
      bool fails = kept > limit && kept_widest > ratio * p.r;
      if (!fails && lumen_test && !cut.empty()) {
        double all = 0, dark = 0;
        for (const uint32_t x : p.nodes)
          for_leaves(x, &stack, [&](uint32_t t) {
            if (side_[t] != p.stamp) return;
            const Vec3 v[4] = {tet_point(t, 0), tet_point(t, 1), tet_point(t, 2), tet_point(t, 3)};
            const double vol = std::fabs(orient3d(v[0], v[1], v[2], v[3]));
            all += vol;
            if (lumen_voxel(t)) dark += vol;
          });
        fails = !(dark >= params.split_min_lumen_share * all);
      }
      if (fails && first) return false;
      first = false;
      // Regroup: into B the whole part when what is left fails, else what is left into O.
      for (const uint32_t x : p.nodes)
        for_leaves(x, &stack, [&](uint32_t t) {
          if (fails) {
            sets_.attach_to_root(t, b_root);
            ++st->cavity_tets;
          } else if (side_[t] == p.stamp) {
            sets_.make_root(t, 1);
            o_root = sets_.unite_roots(o_root, t);
          }
        });
      if (fails) {
        ++split_off;
        continue;
      }
      kept_total += kept;
      for (Part& c : cut) parts.push_back(std::move(c));
    }
    cls_[o_root] = kAirway;
    st->cavities += split_off;
    ++st->cavity_splits;
    st->split_kept_tets += kept_total;
    return true;
  }

  // Initial reconstruction: faces of non-B tetrahedra whose neighbour is in B, oriented out of
  // the non-B tetrahedron, i.e. into B (outward from the airway).
  Status initial_surface(detail::StageTicker* ticker, std::vector<uint32_t>* tris) {
    const uint32_t b_root = sets_.find(b_first_);
    for (size_t t = 0; t < tet_count_; ++t) {
      AIRTREE_TRY(ticker->tick(5 * uint64_t(tet_count_) + t, total_));
      if (sets_.find(uint32_t(t)) == b_root) continue;
      for (int i = 0; i < 4; ++i) {
        uint32_t n = tets_.tet_n[4 * t + i];
        if (n == kOmittedTet) n = uint32_t(tet_count_);  // the virtual member of B
        if (n == kNoIndex || sets_.find(n) != b_root) continue;
        for (int c = 0; c < 3; ++c) tris->push_back(tets_.tet_v[4 * t + kFaceVerts[i][c]]);
      }
    }
    return Status::Ok();
  }

  // The output: the largest edge-connected component of the initial reconstruction (or all of
  // it), vertices compacted in order of first use.
  Status keep_component(const std::vector<uint32_t>& tris, bool largest_only,
                        detail::StageTicker* ticker, TriMesh* mesh, CarveStats* st) const {
    const size_t tri_count = tris.size() / 3;
    struct Edge {
      uint32_t a, b, tri;
    };
    std::vector<Edge> edges(3 * tri_count);
    for (size_t f = 0; f < tri_count; ++f) {
      for (int c = 0; c < 3; ++c) {
        const uint32_t a = tris[3 * f + c], b = tris[3 * f + (c + 1) % 3];
        edges[3 * f + c] = {std::min(a, b), std::max(a, b), uint32_t(f)};
      }
    }
    // Stable: equal edges keep their triangle order, as the components need no more.
    AIRTREE_TRY(detail::sort_with_ticks(
        &edges, [](const Edge& x, const Edge& y) { return x.a != y.a ? x.a < y.a : x.b < y.b; },
        ticker, 6 * uint64_t(tet_count_), total_));
    DisjointSet comps(tri_count);
    for (size_t e = 1; e < edges.size(); ++e)
      if (edges[e].a == edges[e - 1].a && edges[e].b == edges[e - 1].b)
        comps.unite(edges[e].tri, edges[e - 1].tri);
    std::vector<Edge>().swap(edges);
    // Largest by triangle count; ties go to the component of the lowest-indexed triangle (each
    // component is first met at its lowest triangle), whatever the union order made its root.
    uint32_t best_root = kNoIndex;
    std::vector<uint8_t> seen(tri_count, 0);
    for (size_t f = 0; f < tri_count; ++f) {
      const uint32_t r = comps.find(uint32_t(f));
      if (seen[r]) continue;
      seen[r] = 1;
      ++st->components;
      if (best_root == kNoIndex || comps.size_of_root(r) > comps.size_of_root(best_root))
        best_root = r;
    }
    mesh->vertices.clear();
    mesh->triangles.clear();
    std::vector<uint32_t> remap(count_, kNoIndex);
    for (size_t f = 0; f < tri_count; ++f) {
      if (largest_only && comps.find(uint32_t(f)) != best_root) continue;
      for (int c = 0; c < 3; ++c) {
        const uint32_t p = tris[3 * f + c];
        if (remap[p] == kNoIndex) {
          remap[p] = uint32_t(mesh->vertices.size() / 3);
          mesh->vertices.push_back(xyz_[3 * size_t(p)]);
          mesh->vertices.push_back(xyz_[3 * size_t(p) + 1]);
          mesh->vertices.push_back(xyz_[3 * size_t(p) + 2]);
        }
        mesh->triangles.push_back(remap[p]);
      }
    }
    st->kept_triangles = mesh->triangle_count();
    return Status::Ok();
  }

  const float* xyz_;
  size_t count_;
  const Tetrahedralization& tets_;
  size_t tet_count_;
  double scale_[3];
  VolumeGeometry geometry_;   // for the thin-slice gates (thin_slice.h)
  uint64_t total_ = 1;        // progress units of the whole carving
  std::vector<uint8_t> cls_;  // kUnclassified / kAirway / kBoundary (at set roots)
  DisjointSet sets_;
  History history_;             // for CarveParams::cavity_split
  std::vector<uint32_t> side_;  // its replay: per tetrahedron, the stamp of the part holding it
  uint32_t stamp_ = 0;
  const IntensityClasses* classes_ = nullptr;  // its lumen test (null: none)
  uint32_t b_first_ = kNoIndex;                // a tetrahedron of B
  bool has_omitted_ = false;  // some tet_n is kOmittedTet (then B has a virtual member)
};

}  // namespace

void carve_seed_points(const std::vector<CorePoint>& filtered, size_t count,
                       std::vector<float>* seeds_ijk) {
  const size_t n = std::min(filtered.size(), count);
  seeds_ijk->clear();
  seeds_ijk->reserve(3 * n);
  for (size_t i = 0; i < n; ++i)
    seeds_ijk->insert(seeds_ijk->end(), {filtered[i].x, filtered[i].y, filtered[i].z});
}

void carve_top_seed_points(const std::vector<CorePoint>& filtered, const VolumeGeometry& geometry,
                           double min_area_mm2, size_t count, std::vector<float>* seeds_ijk) {
  seeds_ijk->clear();
  const double* s = geometry.spacing;
  const double pixel_area[3] = {s[1] * s[2], s[0] * s[2], s[0] * s[1]};
  std::vector<std::pair<double, size_t>> order;  // (-superior z, index)
  for (size_t i = 0; i < filtered.size(); ++i) {
    const CorePoint& c = filtered[i];
    if (c.orientation > 2 || double(c.size) * pixel_area[c.orientation] < min_area_mm2) continue;
    const double ijk[3] = {c.x, c.y, c.z};
    double w[3];
    geometry.index_to_world(ijk, w);
    order.push_back({-w[2], i});
  }
  std::sort(order.begin(), order.end());
  const size_t n = std::min(order.size(), count);
  seeds_ijk->reserve(3 * n);
  for (size_t i = 0; i < n; ++i) {
    const CorePoint& c = filtered[order[i].second];
    seeds_ijk->insert(seeds_ijk->end(), {c.x, c.y, c.z});
  }
}

void offset_surface(TriMesh* mesh, const VolumeGeometry& g, double offset_mm) {
  if (!(offset_mm != 0) || !std::isfinite(offset_mm)) return;
  const size_t nv = mesh->vertex_count();
  std::vector<double> n(3 * nv, 0.0);
  const double sc[3] = {g.spacing[0], g.spacing[1], g.spacing[2]};
  auto pt = [&](uint32_t v) {
    return Vec3{double(mesh->vertices[3 * size_t(v)]) * sc[0],
                double(mesh->vertices[3 * size_t(v) + 1]) * sc[1],
                double(mesh->vertices[3 * size_t(v) + 2]) * sc[2]};
  };
  for (size_t f = 0; f < mesh->triangle_count(); ++f) {
    const uint32_t* t = &mesh->triangles[3 * f];
    if (t[0] >= nv || t[1] >= nv || t[2] >= nv) continue;
    const Vec3 a = pt(t[0]);
    const Vec3 fn = cross(sub(pt(t[1]), a), sub(pt(t[2]), a));  // twice the area, outward
    for (int c = 0; c < 3; ++c) {
      n[3 * size_t(t[c])] += fn.x;
      n[3 * size_t(t[c]) + 1] += fn.y;
      n[3 * size_t(t[c]) + 2] += fn.z;
    }
  }
  for (size_t v = 0; v < nv; ++v) {
    const double len =
        std::sqrt(n[3 * v] * n[3 * v] + n[3 * v + 1] * n[3 * v + 1] + n[3 * v + 2] * n[3 * v + 2]);
    if (!(len > 0)) continue;
    for (int a = 0; a < 3; ++a)
      mesh->vertices[3 * v + size_t(a)] += float(offset_mm * n[3 * v + size_t(a)] / len / sc[a]);
  }
}

void carve_lumen_points(const std::vector<CorePoint>& filtered, const VolumeGeometry& g,
                        LumenPoints* out) {
  out->ijk.clear();
  out->radius_mm.clear();
  out->ijk.reserve(3 * filtered.size());
  out->radius_mm.reserve(filtered.size());
  for (const CorePoint& c : filtered) {
    out->ijk.insert(out->ijk.end(), {c.x, c.y, c.z});
    out->radius_mm.push_back(float(detail::disk_radius_mm(c, g)));  // as WallPoint::feature_mm
  }
}

Status carve_surface(const float* xyz, size_t count, const Tetrahedralization& tets,
                     const std::vector<float>& seeds_ijk, const VolumeGeometry& geometry,
                     const CarveParams& params, const Execution& exec, TriMesh* mesh,
                     CarveStats* stats) {
  return carve_surface(xyz, count, tets, seeds_ijk, nullptr, geometry, params, exec, mesh, stats);
}

Status carve_surface(const float* xyz, size_t count, const Tetrahedralization& tets,
                     const std::vector<float>& seeds_ijk, const LumenPoints* lumen,
                     const VolumeGeometry& geometry, const CarveParams& params,
                     const Execution& exec, TriMesh* mesh, CarveStats* stats) {
  return carve_surface(xyz, count, tets, seeds_ijk, lumen, nullptr, geometry, params, exec, mesh,
                       stats);
}

Status carve_surface(const float* xyz, size_t count, const Tetrahedralization& tets,
                     const std::vector<float>& seeds_ijk, const LumenPoints* lumen,
                     const IntensityClasses* classes, const VolumeGeometry& geometry,
                     const CarveParams& params, const Execution& exec, TriMesh* mesh,
                     CarveStats* stats) {
  AIRTREE_FAIL_IF(mesh == nullptr, StatusCode::kInvalidArgument, "carve: null mesh");
  try {
    Carver carver(xyz, count, tets, geometry);
    Status s = carver.run(seeds_ijk, lumen, classes, params, exec.progress, mesh, stats);
    if (!s.ok()) {
      mesh->vertices.clear();
      mesh->triangles.clear();
    }
    return s;
  } catch (const std::bad_alloc&) {
    mesh->vertices.clear();
    mesh->triangles.clear();
    return Status::Error(StatusCode::kLimitExceeded, "carve: out of memory");
  }
}

}  // namespace airtree
