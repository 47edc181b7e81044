// The airway tree from a closed lumen mesh: geodesic level sets of the scan-converted lumen give
// the branches and their order from the trachea, plane sections of the mesh give the calibres.
// See airtree/tree.h for the pipeline and docs/tree.md for the reasoning and the measured errors.
#include "airtree/tree.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <new>
#include <queue>
#include <string>
#include <utility>
#include <vector>

#include "airtree/mesh_stats.h"
#include "airtree/rasterize.h"
#include "disjoint_set.h"
// The k-d tree header is moving from the public include directory into engine/src.
#if __has_include("kdtree.h")
#include "kdtree.h"
#else
#include "airtree/kdtree.h"
#endif

namespace airtree {

namespace {

using V3 = std::array<double, 3>;
constexpr uint32_t kNone = 0xffffffffu;
constexpr double kPi = 3.14159265358979323846;

inline V3 add(const V3& a, const V3& b) { return {a[0] + b[0], a[1] + b[1], a[2] + b[2]}; }
inline V3 sub(const V3& a, const V3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
inline V3 mul(const V3& a, double s) { return {a[0] * s, a[1] * s, a[2] * s}; }
inline double dot(const V3& a, const V3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
inline V3 cross(const V3& a, const V3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
inline double norm(const V3& a) { return std::sqrt(dot(a, a)); }
inline V3 normalized(const V3& a) {
  const double n = norm(a);
  return n > 0 ? mul(a, 1.0 / n) : V3{0, 0, 0};
}

// Open-addressing hash (power-of-two table, linear probing) from a voxel's linear index in the
// cropped grid to its compact index among the lumen voxels.
class VoxelIndex {
 public:
  explicit VoxelIndex(size_t n) {
    size_t cap = 16;
    while (cap < 2 * n + 16) cap <<= 1;
    keys_.assign(cap, kEmpty);
    vals_.assign(cap, kNone);
    mask_ = cap - 1;
  }
  void insert(uint64_t key, uint32_t val) {
    size_t h = slot(key);
    while (keys_[h] != kEmpty) h = (h + 1) & mask_;
    keys_[h] = key;
    vals_[h] = val;
  }
  uint32_t find(uint64_t key) const {
    size_t h = slot(key);
    while (keys_[h] != kEmpty) {
      if (keys_[h] == key) return vals_[h];
      h = (h + 1) & mask_;
    }
    return kNone;
  }

 private:
  static constexpr uint64_t kEmpty = ~uint64_t(0);
  size_t slot(uint64_t key) const { return size_t((key * 0x9e3779b97f4a7c15ull) >> 20) & mask_; }
  std::vector<uint64_t> keys_;
  std::vector<uint32_t> vals_;
  size_t mask_ = 0;
};

// One level-set piece: the lumen voxels of one bin of the geodesic distance, connected.
struct Slab {
  uint32_t count = 0;
  double sum[3] = {0, 0, 0};  // ijk (crop) sums
  float dmax = 0;
  uint32_t parent = kNone;
  std::vector<uint32_t> children;
  bool alive = true;
};

// A chain of slabs between two splits (or a split and a tip).
struct Chain {
  std::vector<uint32_t> slabs;
  uint32_t parent = kNone;  // chain index
  std::vector<uint32_t> children;
  double radius_mm = 0;  // median equivalent radius of its slabs (slab volume / bin width)
  bool merged = false;   // a short middle segment folded into its parent's branch point
};

// The axes a branch point is fitted to are local: the parent's last radii before the split and
// the children's first radii after it, in lumen radii of the chain. Bronchi bend, and a chain runs
// on through single-child continuations and pruned spurs; fitting whole chains put 27 / 28 / 25
// of 43 / 53 / 50 branch points of the realistic phantom (seeds 1-3) within 1.5 mm, these windows
// 35 / 38 / 37 (docs/tree.md).
constexpr double kParentAxisFrom = 6.0;
constexpr double kParentAxisTo = 1.5;
constexpr double kChildAxisTo = 4.0;
// The parent's axis counts kParentAxisWeight times each child's in the least-squares branch point:
// it is fitted over 4.5 radii of the widest lumen at the split, a child's over at most 3 of its
// own, often fewer (a short child, a cap, a child running on through a bend). With equal weights
// the point left the parent's axis by a median 0.19 parent radii on the phantom (seeds 1-3),
// with 3 by 0.12, and 110 -> 114 of 146 branch points fell within 1.5 mm (docs/tree.md).
constexpr double kParentAxisWeight = 3.0;
// A child whose median slab radius is below kChannelRatio x its parent's, next to a sibling that
// is not, is removed with its subtree (prune()). Airway children are rarely narrower than 0.4 of
// their parent (0.38 the smallest on LIDC-IDRI-0001, 0.65 by construction on the phantom, about
// 0.4 there as detected); on the phantom's seed 1 a 2 mm channel out of the 12.5 mm right main
// bronchus towards a separate shell of the mesh (0.16) came out as a branch with two false
// children.
constexpr double kChannelRatio = 0.25;

// A stub, for TreeParams::stub_fold_factor: a terminal branch whose centreline is shorter than
// kStubLength x its parent's radius. Longer ones are taken for real branches: a true middle
// branch of the realistic phantom is at least 3.2 parent radii long, and on seed 3 the pocket
// that prompted the rule was 1.4 (6.4 mm beside a parent of radius 4.6 as detected).
constexpr double kStubLength = 2.0;

// Least-squares line through points: centroid and principal direction (power iteration).
bool fit_line(const std::vector<V3>& pts, V3* c, V3* u) {
  if (pts.size() < 2) return false;
  V3 m{0, 0, 0};
  for (const V3& p : pts) m = add(m, p);
  m = mul(m, 1.0 / double(pts.size()));
  double cov[3][3] = {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}};
  for (const V3& p : pts) {
    const V3 d = sub(p, m);
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) cov[a][b] += d[a] * d[b];
  }
  V3 v = normalized(sub(pts.back(), pts.front()));
  if (norm(v) == 0) return false;
  for (int it = 0; it < 30; ++it) {
    V3 w{0, 0, 0};
    for (int a = 0; a < 3; ++a) w[a] = cov[a][0] * v[0] + cov[a][1] * v[1] + cov[a][2] * v[2];
    const V3 wn = normalized(w);
    if (norm(wn) == 0) break;
    v = wn;
  }
  if (dot(v, sub(pts.back(), pts.front())) < 0) v = mul(v, -1.0);
  *c = m;
  *u = v;
  return true;
}

// Point nearest (least squares) to a set of lines; false when they are (nearly) parallel.
bool nearest_to_lines(const std::vector<V3>& cs, const std::vector<V3>& us,
                      const std::vector<double>& ws, V3* x) {
  double A[3][3] = {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}}, b[3] = {0, 0, 0};
  for (size_t l = 0; l < cs.size(); ++l) {
    const V3& u = us[l];
    const double wl = ws[l];
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) {
        const double m = wl * ((r == c ? 1.0 : 0.0) - u[r] * u[c]);
        A[r][c] += m;
        b[r] += m * cs[l][c];
      }
  }
  const double det = A[0][0] * (A[1][1] * A[2][2] - A[1][2] * A[2][1]) -
                     A[0][1] * (A[1][0] * A[2][2] - A[1][2] * A[2][0]) +
                     A[0][2] * (A[1][0] * A[2][1] - A[1][1] * A[2][0]);
  if (!(std::fabs(det) > 1e-3))
    return false;  // A's eigenvalues are in [0, n]: 1e-3 = near parallel
  V3 r;
  for (int k = 0; k < 3; ++k) {
    double M[3][3];
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) M[i][j] = j == k ? b[i] : A[i][j];
    r[k] = (M[0][0] * (M[1][1] * M[2][2] - M[1][2] * M[2][1]) -
            M[0][1] * (M[1][0] * M[2][2] - M[1][2] * M[2][0]) +
            M[0][2] * (M[1][0] * M[2][1] - M[1][1] * M[2][0])) /
           det;
  }
  *x = r;
  return true;
}

double median(std::vector<double> v) {
  v.erase(std::remove_if(v.begin(), v.end(), [](double x) { return !std::isfinite(x); }), v.end());
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// Cross-sections of the world-space mesh by planes: the lumen around a point as a star-shaped
// polygon (the nearest mesh crossing of each of `rays` in-plane rays).
class Sectioner {
 public:
  Sectioner(const std::vector<V3>& verts, const std::vector<uint32_t>& tris, int rays)
      : verts_(verts), tris_(tris), rays_(std::max(8, rays)) {
    const size_t nt = tris.size() / 3;
    std::vector<float> c(3 * nt);
    for (size_t t = 0; t < nt; ++t) {
      V3 m{0, 0, 0};
      for (int k = 0; k < 3; ++k) m = add(m, verts[tris[3 * t + k]]);
      m = mul(m, 1.0 / 3.0);
      double r = 0;
      for (int k = 0; k < 3; ++k) r = std::max(r, norm(sub(verts[tris[3 * t + k]], m)));
      max_tri_radius_ = std::max(max_tri_radius_, r);
      for (int a = 0; a < 3; ++a) c[3 * t + a] = float(m[a]);
    }
    tree_.build(c.data(), nt);
  }

  // Area (mm^2) of the section through p normal to n, searching crossings within reach mm; NaN
  // when some ray meets no crossing.
  double area(const V3& p, const V3& n, double reach, V3* centroid = nullptr) {
    V3 e1 = cross(n, std::fabs(n[0]) < 0.9 ? V3{1, 0, 0} : V3{0, 1, 0});
    e1 = normalized(e1);
    const V3 e2 = cross(n, e1);
    const float q[3] = {float(p[0]), float(p[1]), float(p[2])};
    const double r = reach + max_tri_radius_;
    found_.clear();
    tree_.radius_search(q, float(r * r), &found_);
    segs_.clear();
    for (uint32_t t : found_) {
      double s[3];
      V3 v[3];
      for (int k = 0; k < 3; ++k) {
        v[k] = sub(verts_[tris_[3 * size_t(t) + k]], p);
        s[k] = dot(v[k], n);
      }
      double pt[2][2];
      int m = 0;
      for (int k = 0; k < 3 && m < 2; ++k) {
        const int l = (k + 1) % 3;
        if ((s[k] < 0) == (s[l] < 0)) continue;
        const double w = s[k] / (s[k] - s[l]);
        const V3 x = add(v[k], mul(sub(v[l], v[k]), w));
        pt[m][0] = dot(x, e1);
        pt[m][1] = dot(x, e2);
        ++m;
      }
      if (m == 2) segs_.push_back({pt[0][0], pt[0][1], pt[1][0], pt[1][1]});
    }
    double sum = 0;
    hits_.clear();
    for (int k = 0; k < rays_; ++k) {
      const double th = 2 * kPi * (k + 0.5) / rays_;
      const double dx = std::cos(th), dy = std::sin(th);
      double best = std::numeric_limits<double>::infinity();
      for (const auto& sg : segs_) {
        // Ray t*(dx, dy) against segment a + u*(b - a).
        const double ex = sg[2] - sg[0], ey = sg[3] - sg[1];
        const double den = dx * ey - dy * ex;
        if (den == 0) continue;
        const double t = (sg[0] * ey - sg[1] * ex) / den;
        const double u = (sg[0] * dy - sg[1] * dx) / den;
        if (t > 0 && u >= 0 && u <= 1 && t < best) best = t;
      }
      if (!(best <= reach)) return std::numeric_limits<double>::quiet_NaN();
      sum += best * best;
      hits_.push_back({best * dx, best * dy});
    }
    if (centroid) {
      // Centroid of the star-shaped polygon of the ray hits (shoelace), back in world space.
      double a2 = 0, cx = 0, cy = 0;
      for (size_t k = 0; k < hits_.size(); ++k) {
        const auto& p0 = hits_[k];
        const auto& p1 = hits_[(k + 1) % hits_.size()];
        const double cr = p0[0] * p1[1] - p1[0] * p0[1];
        a2 += cr;
        cx += (p0[0] + p1[0]) * cr;
        cy += (p0[1] + p1[1]) * cr;
      }
      *centroid = a2 != 0 ? add(p, add(mul(e1, cx / (3 * a2)), mul(e2, cy / (3 * a2)))) : p;
    }
    return 0.5 * sum * (2 * kPi / rays_);
  }

 private:
  const std::vector<V3>& verts_;
  const std::vector<uint32_t>& tris_;
  int rays_;
  double max_tri_radius_ = 0;
  KdTree tree_;
  std::vector<uint32_t> found_;
  std::vector<std::array<double, 4>> segs_;
  std::vector<std::array<double, 2>> hits_;
};

class Analyzer {
 public:
  Analyzer(const TriMesh& mesh, const VolumeGeometry& g, const TreeParams& p,
           const VolumeView* image)
      : mesh_(mesh), g_(g), p_(p), image_(image) {}

  Status run(AirwayTree* out) {
    AIRTREE_TRY(validate());
    AIRTREE_TRY(scan_convert(out));
    AIRTREE_TRY(geodesic(out));
    build_slabs(out);
    build_chains();
    prune(out);
    merge_short(out);
    AIRTREE_FAIL_IF(chains_[0].children.empty(), StatusCode::kNoAirway,
                    "no branch point: the mesh is a blob or a single tube, not a tree (" +
                        std::to_string(out->reached_voxels) +
                        " lumen voxels reached from the top)");
    build_sectioner();
    // The spur rule again on the final centrelines: a terminal branch can be long enough in
    // geodesic distance from its split yet end up shorter than its parent's radius once it starts
    // at the fitted branch point and its tip's cap is cut (on the phantom: stubs of 0.3-2 mm).
    for (int round = 0;; ++round) {
      recentre();
      centrelines();
      if (round == 4 || !prune_short_centrelines(out)) break;
    }
    if (fold_short_segments(out)) centrelines();
    AIRTREE_FAIL_IF(chains_[0].children.empty(), StatusCode::kNoAirway,
                    "no branch point: the mesh is a blob or a single tube, not a tree");
    measure();
    assemble(out);
    return Status::Ok();
  }

 private:
  const TriMesh& mesh_;
  const VolumeGeometry& g_;
  const TreeParams& p_;
  const VolumeView* image_;
  std::vector<std::vector<double>> mesh_radius_;
  std::vector<V3> world_verts_;
  std::unique_ptr<Sectioner> sec_;
  std::vector<V3> slab_pos_;  // slab centroids moved to the centre of the mesh section through them
  // Crop of the grid.
  int64_t lo_[3] = {0, 0, 0}, cd_[3] = {0, 0, 0};
  double h_ = 1;                // bin width, mm
  std::vector<int32_t> vox_;    // 3 per lumen voxel, crop ijk
  std::vector<float> dist_;     // geodesic distance from the root, mm (inf: not reached)
  std::vector<uint32_t> pred_;  // Dijkstra predecessor
  std::vector<uint32_t> slab_of_;
  std::vector<Slab> slabs_;
  uint32_t root_slab_ = kNone;
  std::vector<Chain> chains_;
  // Per surviving chain: world points, and the final polyline per chain.
  std::vector<std::vector<V3>> pts_;
  std::vector<V3> start_bp_, end_bp_;
  std::vector<char> has_start_bp_, has_end_bp_;
  std::vector<std::vector<double>> area_, radius_;

  Status validate() {
    AIRTREE_FAIL_IF(mesh_.triangle_count() == 0, StatusCode::kInvalidArgument,
                    "tree: the mesh has no triangles");
    const size_t nv = mesh_.vertex_count();
    for (uint32_t v : mesh_.triangles)
      AIRTREE_FAIL_IF(v >= nv, StatusCode::kInvalidArgument,
                      "tree: triangle index " + std::to_string(v) + " out of range");
    for (float x : mesh_.vertices)
      AIRTREE_FAIL_IF(!std::isfinite(x), StatusCode::kInvalidArgument,
                      "tree: a vertex is not finite");
    for (int a = 0; a < 3; ++a) {
      AIRTREE_FAIL_IF(g_.dims[a] <= 0, StatusCode::kInvalidArgument, "tree: empty grid");
      AIRTREE_FAIL_IF(!(g_.spacing[a] > 0 && std::isfinite(g_.spacing[a])),
                      StatusCode::kInvalidArgument, "tree: spacing is not positive");
    }
    AIRTREE_FAIL_IF(!(p_.spur_factor >= 0) || !(p_.merge_factor >= 0) ||
                        !(p_.stub_fold_factor >= 0) || !(p_.root_slab_mm > 0) ||
                        !(p_.bin_mm >= 0) || !(p_.sample_mm >= 0) || p_.section_rays < 8 ||
                        p_.section_rays > 4096,
                    StatusCode::kInvalidArgument, "tree: parameters out of range");
    const MeshStats ms = mesh_stats(mesh_, g_);
    AIRTREE_FAIL_IF(
        !ms.closed, StatusCode::kInvalidInput,
        "the mesh is not closed (some edge has no matching reverse edge): its inside is "
        "undefined; close it or pass the mesh airtree reconstruct writes");
    return Status::Ok();
  }

  Status scan_convert(AirwayTree* out) {
    double mn[3], mx[3];
    for (int a = 0; a < 3; ++a) mn[a] = std::numeric_limits<double>::infinity(), mx[a] = -mn[a];
    for (size_t v = 0; v < mesh_.vertex_count(); ++v)
      for (int a = 0; a < 3; ++a) {
        mn[a] = std::min(mn[a], double(mesh_.vertices[3 * v + a]));
        mx[a] = std::max(mx[a], double(mesh_.vertices[3 * v + a]));
      }
    uint64_t cells = 1;
    for (int a = 0; a < 3; ++a) {
      const double l = std::max(0.0, std::floor(mn[a]) - 1),
                   h = std::min(double(g_.dims[a] - 1), std::ceil(mx[a]) + 1);
      AIRTREE_FAIL_IF(!(h >= l), StatusCode::kNoAirway, "the mesh lies outside the analysis grid");
      lo_[a] = int64_t(l);
      cd_[a] = int64_t(h) - lo_[a] + 1;
      cells *= uint64_t(cd_[a]);
    }
    AIRTREE_FAIL_IF(
        cells > p_.max_grid_voxels, StatusCode::kLimitExceeded,
        "tree: the analysis grid (" + std::to_string(cells) + " voxels) exceeds the limit");
    VolumeGeometry cg = g_;
    const double ijk0[3] = {double(lo_[0]), double(lo_[1]), double(lo_[2])};
    g_.index_to_world(ijk0, cg.origin);
    for (int a = 0; a < 3; ++a) cg.dims[a] = cd_[a];
    TriMesh shifted = mesh_;
    for (size_t v = 0; v < shifted.vertex_count(); ++v)
      for (int a = 0; a < 3; ++a) shifted.vertices[3 * v + a] -= float(lo_[a]);
    std::vector<uint8_t> mask;
    AIRTREE_TRY(rasterize_mesh(shifted, cg, &mask));
    out->grid_voxels = mask.size();
    for (size_t v = 0; v < mask.size(); ++v) {
      if (!mask[v]) continue;
      const int64_t i = int64_t(v) % cd_[0], j = (int64_t(v) / cd_[0]) % cd_[1],
                    k = int64_t(v) / (cd_[0] * cd_[1]);
      vox_.push_back(int32_t(i));
      vox_.push_back(int32_t(j));
      vox_.push_back(int32_t(k));
    }
    out->lumen_voxels = vox_.size() / 3;
    AIRTREE_FAIL_IF(vox_.size() / 3 < 27, StatusCode::kNoAirway,
                    "the mesh encloses " + std::to_string(vox_.size() / 3) +
                        " voxel centres of the analysis grid: a fragment, not an airway tree");
    AIRTREE_FAIL_IF(vox_.size() / 3 >= size_t(kNone), StatusCode::kLimitExceeded,
                    "tree: too many lumen voxels");
    return Status::Ok();
  }

  uint64_t key(int64_t i, int64_t j, int64_t k) const {
    return uint64_t(i + cd_[0] * (j + cd_[1] * k));
  }

  template <typename F>
  void for_neighbours(const VoxelIndex& index, uint32_t v, F&& f) const {
    const int64_t i = vox_[3 * size_t(v)], j = vox_[3 * size_t(v) + 1], k = vox_[3 * size_t(v) + 2];
    for (int dk = -1; dk <= 1; ++dk)
      for (int dj = -1; dj <= 1; ++dj)
        for (int di = -1; di <= 1; ++di) {
          if (!di && !dj && !dk) continue;
          const int64_t a = i + di, b = j + dj, c = k + dk;
          if (a < 0 || b < 0 || c < 0 || a >= cd_[0] || b >= cd_[1] || c >= cd_[2]) continue;
          const uint32_t u = index.find(key(a, b, c));
          if (u != kNone) f(u, di, dj, dk);
        }
  }

  Status geodesic(AirwayTree* out) {
    const size_t n = vox_.size() / 3;
    VoxelIndex index(n);
    for (size_t v = 0; v < n; ++v)
      index.insert(key(vox_[3 * v], vox_[3 * v + 1], vox_[3 * v + 2]), uint32_t(v));
    // The superior index axis and its sense.
    int sup = 0;
    for (int a = 1; a < 3; ++a)
      if (std::fabs(g_.direction[6 + a]) > std::fabs(g_.direction[6 + sup])) sup = a;
    const bool up = g_.direction[6 + sup] > 0;
    int32_t top = up ? std::numeric_limits<int32_t>::min() : std::numeric_limits<int32_t>::max();
    for (size_t v = 0; v < n; ++v)
      top = up ? std::max(top, vox_[3 * v + sup]) : std::min(top, vox_[3 * v + sup]);
    const double slab_vox = p_.root_slab_mm / g_.spacing[sup];
    auto in_slab = [&](uint32_t v) {
      return std::fabs(double(vox_[3 * size_t(v) + sup] - top)) <= slab_vox;
    };
    // Root: the largest connected piece of the top slab (the trachea is the widest airway that
    // reaches the top; a smaller piece there is an esophageal pocket or a cut branch).
    DisjointSet top_sets(n);
    for (size_t v = 0; v < n; ++v) {
      if (!in_slab(uint32_t(v))) continue;
      for_neighbours(index, uint32_t(v), [&](uint32_t u, int, int, int) {
        if (in_slab(u)) top_sets.unite(uint32_t(v), u);
      });
    }
    uint32_t best = kNone;
    for (size_t v = 0; v < n; ++v) {
      if (!in_slab(uint32_t(v)) || top_sets.find(uint32_t(v)) != v) continue;
      if (best == kNone || top_sets.size_of_root(uint32_t(v)) > top_sets.size_of_root(best))
        best = uint32_t(v);
    }
    // Dijkstra over the 26-neighbourhood with physical step lengths.
    dist_.assign(n, std::numeric_limits<float>::infinity());
    pred_.assign(n, kNone);
    using Item = std::pair<float, uint32_t>;
    std::priority_queue<Item, std::vector<Item>, std::greater<Item>> queue;
    // Sources: the root piece's voxels in the topmost index plane it reaches (planar fronts from
    // the start; every other voxel gets a predecessor, so the slabs form one tree).
    int32_t root_top =
        up ? std::numeric_limits<int32_t>::min() : std::numeric_limits<int32_t>::max();
    for (size_t v = 0; v < n; ++v)
      if (in_slab(uint32_t(v)) && top_sets.find(uint32_t(v)) == best)
        root_top =
            up ? std::max(root_top, vox_[3 * v + sup]) : std::min(root_top, vox_[3 * v + sup]);
    for (size_t v = 0; v < n; ++v)
      if (in_slab(uint32_t(v)) && top_sets.find(uint32_t(v)) == best &&
          vox_[3 * v + sup] == root_top) {
        dist_[v] = 0;
        queue.push({0.0f, uint32_t(v)});
      }
    double step[27];
    for (int dk = -1; dk <= 1; ++dk)
      for (int dj = -1; dj <= 1; ++dj)
        for (int di = -1; di <= 1; ++di)
          step[(dk + 1) * 9 + (dj + 1) * 3 + di + 1] = std::sqrt(
              di * di * g_.spacing[0] * g_.spacing[0] + dj * dj * g_.spacing[1] * g_.spacing[1] +
              dk * dk * g_.spacing[2] * g_.spacing[2]);
    size_t reached = 0;
    while (!queue.empty()) {
      const Item it = queue.top();
      queue.pop();
      if (it.first > dist_[it.second]) continue;
      ++reached;
      for_neighbours(index, it.second, [&](uint32_t u, int di, int dj, int dk) {
        const float d = float(it.first + step[(dk + 1) * 9 + (dj + 1) * 3 + di + 1]);
        if (d < dist_[u]) {
          dist_[u] = d;
          pred_[u] = it.second;
          queue.push({d, u});
        }
      });
    }
    out->reached_voxels = reached;
    h_ = p_.bin_mm > 0 ? p_.bin_mm : 1.5 * g_.mean_spacing();
    // Level-set pieces: the voxels of bin b connected through the voxels of bins b and b+1. A one
    // bin thick set can be broken by the chamfer metric's jumps (up to a diagonal step between
    // neighbours) and then splits one lumen into parallel pieces; through the two-bin band it
    // cannot, and a real split (two lumens apart) is delayed by at most one bin.
    std::vector<int64_t> bin(n, -1);
    int64_t max_bin = -1;
    for (size_t v = 0; v < n; ++v)
      if (std::isfinite(dist_[v])) max_bin = std::max(max_bin, bin[v] = int64_t(dist_[v] / h_));
    std::vector<uint32_t> by_bin(n), first(size_t(max_bin + 2) + 1, 0);
    for (size_t v = 0; v < n; ++v)
      if (bin[v] >= 0) ++first[size_t(bin[v]) + 1];
    for (size_t b = 1; b < first.size(); ++b) first[b] += first[b - 1];
    {
      std::vector<uint32_t> fill(first.begin(), first.end() - 1);
      for (size_t v = 0; v < n; ++v)
        if (bin[v] >= 0) by_bin[fill[size_t(bin[v])]++] = uint32_t(v);
    }
    std::vector<uint32_t> local(n, kNone);
    slab_of_.assign(n, kNone);
    for (int64_t b = 0; b <= max_bin; ++b) {
      const uint32_t lo = first[size_t(b)], mid = first[size_t(b) + 1];
      const uint32_t hi = first[std::min(size_t(b) + 2, first.size() - 1)];
      for (uint32_t q = lo; q < hi; ++q) local[by_bin[q]] = q - lo;
      DisjointSet band(hi - lo);
      for (uint32_t q = lo; q < hi; ++q) {
        const uint32_t v = by_bin[q];
        for_neighbours(index, v, [&](uint32_t u, int, int, int) {
          if (u > v && local[u] != kNone) band.unite(local[v], local[u]);
        });
      }
      std::vector<uint32_t> id_of_root(hi - lo, kNone);
      for (uint32_t q = lo; q < mid; ++q) {
        const uint32_t r = band.find(q - lo);
        if (id_of_root[r] == kNone) {
          id_of_root[r] = uint32_t(slabs_.size());
          slabs_.emplace_back();
        }
        slab_of_[by_bin[q]] = id_of_root[r];
      }
      for (uint32_t q = lo; q < hi; ++q) local[by_bin[q]] = kNone;
    }
    return Status::Ok();
  }

  void build_slabs(AirwayTree* out) {
    const size_t n = vox_.size() / 3;
    std::vector<std::pair<uint32_t, uint32_t>> votes;  // (slab, slab of a predecessor outside it)
    for (size_t v = 0; v < n; ++v) {
      const uint32_t s = slab_of_[v];
      if (s == kNone) continue;
      Slab& sl = slabs_[s];
      ++sl.count;
      for (int a = 0; a < 3; ++a) sl.sum[a] += vox_[3 * v + a];
      sl.dmax = std::max(sl.dmax, dist_[v]);
      if (pred_[v] != kNone && slab_of_[pred_[v]] != s) votes.push_back({s, slab_of_[pred_[v]]});
      if (pred_[v] == kNone && root_slab_ == kNone) root_slab_ = s;
    }
    // Each slab's parent: the slab its voxels' shortest paths come from most often (always an
    // earlier bin, so the slabs form a tree rooted at the root's slab).
    std::sort(votes.begin(), votes.end());
    for (size_t i = 0; i < votes.size();) {
      size_t j = i, best_count = 0;
      uint32_t best = kNone;
      while (j < votes.size() && votes[j].first == votes[i].first) {
        size_t k = j;
        while (k < votes.size() && votes[k] == votes[j]) ++k;
        if (k - j > best_count) best_count = k - j, best = votes[j].second;
        j = k;
      }
      slabs_[votes[i].first].parent = best;
      i = j;
    }
    for (size_t s = 0; s < slabs_.size(); ++s)
      if (slabs_[s].parent != kNone) slabs_[slabs_[s].parent].children.push_back(uint32_t(s));
    out->slab_count = slabs_.size();
  }

  double slab_radius(uint32_t s) const {
    const double voxel = g_.spacing[0] * g_.spacing[1] * g_.spacing[2];
    return std::sqrt(double(slabs_[s].count) * voxel / h_ / kPi);
  }

  std::vector<uint32_t> live_children(uint32_t s) const {
    std::vector<uint32_t> c;
    for (uint32_t x : slabs_[s].children)
      if (slabs_[x].alive) c.push_back(x);
    return c;
  }

  // Chains of slabs: chain 0 starts at the root slab; a chain goes on while its slab has exactly
  // one live child.
  void build_chains() {
    chains_.clear();
    std::vector<std::pair<uint32_t, uint32_t>> todo = {
        {root_slab_, kNone}};  // (first slab, parent chain)
    while (!todo.empty()) {
      const auto [first, parent] = todo.back();
      todo.pop_back();
      const uint32_t c = uint32_t(chains_.size());
      chains_.emplace_back();
      chains_[c].parent = parent;
      if (parent != kNone) chains_[parent].children.push_back(c);
      uint32_t s = first;
      for (;;) {
        chains_[c].slabs.push_back(s);
        const std::vector<uint32_t> kids = live_children(s);
        if (kids.size() == 1) {
          s = kids[0];
          continue;
        }
        for (uint32_t k : kids) todo.push_back({k, c});
        break;
      }
      std::vector<double> r;
      for (uint32_t x : chains_[c].slabs) r.push_back(slab_radius(x));
      chains_[c].radius_mm = median(r);
    }
  }

  float subtree_dmax(uint32_t c) const {
    float d = 0;
    for (uint32_t s : chains_[c].slabs) d = std::max(d, slabs_[s].dmax);
    for (uint32_t k : chains_[c].children) d = std::max(d, subtree_dmax(k));
    return d;
  }

  void kill(uint32_t s) {
    std::vector<uint32_t> st = {s};
    while (!st.empty()) {
      const uint32_t x = st.back();
      st.pop_back();
      slabs_[x].alive = false;
      for (uint32_t k : slabs_[x].children) st.push_back(k);
    }
  }

  // Spurs: terminal chains shorter than spur_factor x the parent's radius. When every child of a
  // split is short, the longest stays (the parent goes on through it). Repeated until stable,
  // because removing a spur joins two chains into one.
  void prune(AirwayTree* out) {
    for (;;) {
      bool changed = false;
      for (size_t c = 0; c < chains_.size(); ++c) {
        const Chain& ch = chains_[c];
        if (ch.children.empty()) continue;
        const float d_split = slabs_[ch.slabs.back()].dmax;
        const double limit = p_.spur_factor * ch.radius_mm;
        // Channels: a child (with its subtree) narrower than kChannelRatio x the parent, beside a
        // sibling that is not, is a leak through the wall or a carving artefact, not a bronchus.
        std::vector<uint32_t> channels;
        for (uint32_t k : ch.children)
          if (chains_[k].radius_mm < kChannelRatio * ch.radius_mm) channels.push_back(k);
        if (!channels.empty() && channels.size() < ch.children.size()) {
          for (uint32_t k : channels) {
            kill(chains_[k].slabs.front());
            ++out->spurs_pruned;
          }
          changed = true;
          continue;
        }
        std::vector<std::pair<float, uint32_t>> terminal;  // (length, chain)
        size_t kept = 0;
        for (uint32_t k : ch.children) {
          const float len = subtree_dmax(k) - d_split;
          if (chains_[k].children.empty() && len < limit)
            terminal.push_back({len, k});
          else
            ++kept;
        }
        if (terminal.empty()) continue;
        std::sort(terminal.begin(), terminal.end());
        if (kept == 0) terminal.pop_back();  // the longest continues the parent
        for (const auto& t : terminal) {
          kill(chains_[t.second].slabs.front());
          ++out->spurs_pruned;
          changed = true;
        }
      }
      if (!changed) break;
      build_chains();
    }
  }

  // A middle chain shorter than merge_factor x its radius: its children hang from its parent's
  // split (a trifurcation, or two splits the level sets resolved a slab apart).
  void merge_short(AirwayTree* out) {
    out->segments_merged = 0;
    for (size_t c = 1; c < chains_.size(); ++c) {
      Chain& ch = chains_[c];
      if (ch.children.empty() || ch.parent == kNone) continue;
      uint32_t p = ch.parent;
      while (chains_[p].merged) p = chains_[p].parent;
      const float len = slabs_[ch.slabs.back()].dmax - slabs_[chains_[p].slabs.back()].dmax;
      if (len < p_.merge_factor * ch.radius_mm) {
        ch.merged = true;
        ++out->segments_merged;
      }
    }
  }

  // Terminal branches whose centreline is shorter than spur_factor x the parent's radius are
  // removed (the longest stays when all children of a split are such); chains are rebuilt.
  // Returns whether anything was removed.
  bool prune_short_centrelines(AirwayTree* out) {
    auto length = [&](uint32_t c) {
      double l = 0;
      for (size_t i = 1; i < pts_[c].size(); ++i) l += norm(sub(pts_[c][i], pts_[c][i - 1]));
      return l;
    };
    std::vector<uint32_t> doomed;
    for (size_t c = 0; c < chains_.size(); ++c) {
      if (chains_[c].merged) continue;
      std::vector<uint32_t> kids;
      eff_children(uint32_t(c), &kids);
      if (kids.empty()) continue;
      // At least two grid spacings: a stub that short is not resolved as a branch by the grid.
      const double limit = p_.spur_factor * std::max(chains_[c].radius_mm, 2 * g_.mean_spacing());
      std::vector<std::pair<double, uint32_t>> short_kids;
      for (uint32_t k : kids) {
        std::vector<uint32_t> gk;
        eff_children(k, &gk);
        const double l = length(k);
        if (gk.empty() && l < limit) short_kids.push_back({l, k});
      }
      if (short_kids.empty()) continue;
      std::sort(short_kids.begin(), short_kids.end());
      if (short_kids.size() == kids.size()) short_kids.pop_back();
      for (const auto& sk : short_kids) doomed.push_back(sk.second);
    }
    if (doomed.empty()) return false;
    for (uint32_t c : doomed) {
      kill(chains_[c].slabs.front());
      ++out->spurs_pruned;
    }
    build_chains();
    merge_short(out);
    return true;
  }

  // The length of chain c's centreline.
  double centreline_length(uint32_t c) const {
    double l = 0;
    for (size_t i = 1; i < pts_[c].size(); ++i) l += norm(sub(pts_[c][i], pts_[c][i - 1]));
    return l;
  }

  // Whether middle branch c of parent p has a stub sibling: terminal and shorter (centreline) than
  // kStubLength x p's radius.
  bool beside_stub(uint32_t c, uint32_t p) const {
    std::vector<uint32_t> sibs;
    eff_children(p, &sibs);
    for (uint32_t q : sibs) {
      if (q == c) continue;
      std::vector<uint32_t> gq;
      eff_children(q, &gq);
      if (gq.empty() && centreline_length(q) < kStubLength * chains_[p].radius_mm) return true;
    }
    return false;
  }

  // A middle branch whose centreline (fitted branch point to fitted branch point) is shorter than
  // spur_factor x its parent's radius (at least two grid spacings) is no bifurcation level: it
  // folds into its parent's branch point and its children become siblings of its siblings, as
  // merge_short() does on the geodesic length. On the phantom such segments are 1-2 mm pieces
  // between two splits the level sets resolved apart (seed 3: 1.2 mm between a bump and the true
  // split, which put the two children below it one generation too deep). Next to a stub the limit
  // is TreeParams::stub_fold_factor x the parent's radius (seed 3: a 5.2 mm segment between the
  // left lower lobe's pocket and the true split). Returns whether any segment was folded.
  bool fold_short_segments(AirwayTree* out) {
    bool any = false;
    for (size_t c = 1; c < chains_.size(); ++c) {
      if (chains_[c].merged || chains_[c].children.empty()) continue;
      std::vector<uint32_t> kids;
      eff_children(uint32_t(c), &kids);
      if (kids.empty()) continue;
      const uint32_t p = eff_parent(uint32_t(c));
      if (p == kNone) continue;
      const double l = centreline_length(uint32_t(c));
      // Beside a stub (a terminal sibling shorter than kStubLength x the parent's radius) the
      // limit is stub_fold_factor x the parent's radius: the stub is a pocket or a bump at the
      // true split and the segment the piece between two splits of one bifurcation.
      double factor = p_.spur_factor;
      if (p_.stub_fold_factor > factor && beside_stub(uint32_t(c), p)) factor = p_.stub_fold_factor;
      const double limit = factor * std::max(chains_[p].radius_mm, 2 * g_.mean_spacing());
      if (l < limit) {
        chains_[c].merged = true;
        ++out->segments_merged;
        any = true;
      }
    }
    return any;
  }

  // The effective parent (skipping merged chains) and children (through merged chains).
  uint32_t eff_parent(uint32_t c) const {
    uint32_t p = chains_[c].parent;
    while (p != kNone && chains_[p].merged) p = chains_[p].parent;
    return p;
  }
  void eff_children(uint32_t c, std::vector<uint32_t>* out) const {
    for (uint32_t k : chains_[c].children) {
      if (chains_[k].merged)
        eff_children(k, out);
      else
        out->push_back(k);
    }
  }

  V3 world(const double ijk_crop[3]) const {
    const double ijk[3] = {ijk_crop[0] + double(lo_[0]), ijk_crop[1] + double(lo_[1]),
                           ijk_crop[2] + double(lo_[2])};
    V3 w;
    g_.index_to_world(ijk, w.data());
    return w;
  }
  void build_sectioner() {
    world_verts_.resize(mesh_.vertex_count());
    for (size_t v = 0; v < world_verts_.size(); ++v) {
      const double ijk[3] = {mesh_.vertices[3 * v], mesh_.vertices[3 * v + 1],
                             mesh_.vertices[3 * v + 2]};
      g_.index_to_world(ijk, world_verts_[v].data());
    }
    sec_.reset(new Sectioner(world_verts_, mesh_.triangles, p_.section_rays));
  }

  // Slab centroids lean towards the inner side of bends and of the crotch (the level sets are
  // curved there); the centre of the mesh's cross-section through them, normal to the chain, does
  // not. Slabs whose section is not closed (at splits and tips) keep their centroid.
  void recentre() {
    slab_pos_.assign(slabs_.size(), V3{0, 0, 0});
    for (size_t s = 0; s < slabs_.size(); ++s)
      if (slabs_[s].alive && slabs_[s].count > 0) slab_pos_[s] = raw_centroid(uint32_t(s));
    for (size_t c = 0; c < chains_.size(); ++c) {
      const std::vector<uint32_t>& sl = chains_[c].slabs;
      const double r0 = std::max(chains_[c].radius_mm, g_.mean_spacing());
      std::vector<V3> moved(sl.size());
      for (size_t i = 0; i < sl.size(); ++i) {
        moved[i] = slab_pos_[sl[i]];
        const size_t a = i >= 2 ? i - 2 : 0, b = std::min(sl.size() - 1, i + 2);
        const V3 t = normalized(sub(slab_pos_[sl[b]], slab_pos_[sl[a]]));
        if (norm(t) == 0) continue;
        V3 cen;
        const double A = sec_->area(slab_pos_[sl[i]], t, 3 * r0 + 2 * g_.mean_spacing(), &cen);
        if (std::isfinite(A) && norm(sub(cen, slab_pos_[sl[i]])) < r0) moved[i] = cen;
      }
      for (size_t i = 0; i < sl.size(); ++i) slab_pos_[sl[i]] = moved[i];
    }
  }

  V3 slab_centroid(uint32_t s) const { return slab_pos_.empty() ? raw_centroid(s) : slab_pos_[s]; }

  V3 raw_centroid(uint32_t s) const {
    const double c[3] = {slabs_[s].sum[0] / slabs_[s].count, slabs_[s].sum[1] / slabs_[s].count,
                         slabs_[s].sum[2] / slabs_[s].count};
    return world(c);
  }

  // Slab centroids of chain c whose distance lies in [d0, d1] (mm of geodesic distance), as the
  // level sets give them: fitting the branch-point axes to the re-centred points instead moved
  // the phantom's branch points further (11 instead of 14 of 46 within 1.5 mm; the crotch's
  // sections span both children) although it helped the Y tube (0.06 instead of 0.86 mm).
  std::vector<V3> chain_points(uint32_t c, double d0, double d1) const {
    std::vector<V3> pts;
    for (uint32_t s : chains_[c].slabs)
      if (slabs_[s].dmax >= d0 && slabs_[s].dmax <= d1) pts.push_back(raw_centroid(s));
    return pts;
  }

  void centrelines() {
    const size_t nc = chains_.size();
    pts_.assign(nc, {});
    start_bp_.assign(nc, V3{0, 0, 0});
    end_bp_.assign(nc, V3{0, 0, 0});
    has_start_bp_.assign(nc, 0);
    has_end_bp_.assign(nc, 0);
    // Raw points: slab centroids; the distal cap of a terminal chain (slabs narrower than 0.85 x the
    // chain's typical slab) is dropped: the centreline ends where the full lumen section ends.
    for (size_t c = 0; c < nc; ++c) {
      if (chains_[c].merged) continue;
      const Chain& ch = chains_[c];
      std::vector<double> counts;
      for (uint32_t s : ch.slabs) counts.push_back(slabs_[s].count);
      const double typical = median(counts);
      size_t last = ch.slabs.size();
      if (ch.children.empty())
        while (last > 1 && slabs_[ch.slabs[last - 1]].count < 0.85 * typical) --last;
      for (size_t i = 0; i < last; ++i) pts_[c].push_back(slab_centroid(ch.slabs[i]));
    }
    // Branch points: the point nearest to the axes of the parent (its distal part) and of the
    // children (their proximal part), each axis fitted away from the split where the slabs bend.
    for (size_t c = 0; c < nc; ++c) {
      if (chains_[c].merged) continue;
      std::vector<uint32_t> kids;
      eff_children(uint32_t(c), &kids);
      if (kids.empty()) continue;
      const double d_split = slabs_[chains_[c].slabs.back()].dmax;
      const double rp = chains_[c].radius_mm;
      std::vector<V3> cs, us;
      std::vector<double> ws;
      V3 lc, lu;
      // Parent: its slabs over the last kParentAxisFrom radii before the split, up to
      // kParentAxisTo radii before it (the crotch, where the level sets still span both children,
      // bends them), and from one radius after its own start.
      const double d_start = slabs_[chains_[c].slabs.front()].dmax;
      std::vector<V3> pp = chain_points(
          uint32_t(c), std::max(d_start + (c == 0 ? 0.0 : rp), d_split - kParentAxisFrom * rp),
          d_split - kParentAxisTo * rp);
      if (pp.size() < 3) pp = chain_points(uint32_t(c), d_split - 4 * rp, d_split - 0.5 * rp);
      if (pp.size() < 3) pp = chain_points(uint32_t(c), -1, d_split);
      if (fit_line(pp, &lc, &lu))
        cs.push_back(lc), us.push_back(lu), ws.push_back(kParentAxisWeight);
      for (uint32_t k : kids) {
        // Child: from one radius after the split to kChildAxisTo radii after it, and at most to
        // two radii before its own split or one before its tip.
        const double d0 = slabs_[chains_[k].slabs.front()].dmax;
        const double d1 = slabs_[chains_[k].slabs.back()].dmax;
        const double rk = chains_[k].radius_mm;
        std::vector<V3> kp = chain_points(
            k, d0 + rk,
            std::min(d0 + kChildAxisTo * rk, d1 - (chains_[k].children.empty() ? rk : 2 * rk)));
        if (kp.size() < 3) kp = chain_points(k, d0 + 0.5 * rk, d1);
        if (kp.size() < 3) kp = chain_points(k, d0, d1);
        // A short window (a short child, or a late split such as the carina's: the level sets
        // separate the children near the crotch's apex, up to 1.5 parent radii past the branch
        // point) gives a poorly determined axis; widen it then.
        auto span = [](const std::vector<V3>& q) {
          return q.size() < 2 ? 0.0 : norm(sub(q.back(), q.front()));
        };
        if (span(kp) < p_.child_axis_min_span * rk) {
          std::vector<V3> wide =
              chain_points(k, d0 + 0.5 * rk, std::min(d0 + kChildAxisTo * rk, d1 - rk));
          if (wide.size() >= 3 && span(wide) > span(kp)) kp.swap(wide);
        }
        if (fit_line(kp, &lc, &lu)) cs.push_back(lc), us.push_back(lu), ws.push_back(1.0);
      }
      const V3 split = slab_centroid(chains_[c].slabs.back());
      V3 bp = split;
      V3 x;
      if (cs.size() >= 2 && nearest_to_lines(cs, us, ws, &x) && norm(sub(x, split)) <= 2.5 * rp)
        bp = x;
      end_bp_[c] = bp;
      has_end_bp_[c] = 1;
      for (uint32_t k : kids) {
        start_bp_[k] = bp;
        has_start_bp_[k] = 1;
      }
    }
    // Trim the raw points to the branch points and smooth.
    for (size_t c = 0; c < nc; ++c) {
      if (chains_[c].merged) continue;
      std::vector<V3>& P = pts_[c];
      if (P.size() >= 2 && has_end_bp_[c]) {
        const V3 u = normalized(sub(P.back(), P.front()));
        while (P.size() > 1 && dot(sub(P.back(), end_bp_[c]), u) > -0.25 * h_) P.pop_back();
        P.push_back(end_bp_[c]);
      } else if (has_end_bp_[c]) {
        P.push_back(end_bp_[c]);
      }
      if (has_start_bp_[c]) {
        const double r = chains_[c].radius_mm;
        const V3 u = normalized(sub(P.back(), P.front()));
        size_t drop = 0;
        while (drop + 1 < P.size() && dot(sub(P[drop], start_bp_[c]), u) < 0.5 * r) ++drop;
        P.erase(P.begin(), P.begin() + std::ptrdiff_t(drop));
        P.insert(P.begin(), start_bp_[c]);
      }
      for (int pass = 0; pass < 2; ++pass) {
        std::vector<V3> q = P;
        for (size_t i = 1; i + 1 < P.size(); ++i)
          q[i] = mul(add(add(P[i - 1], P[i + 1]), mul(P[i], 2.0)), 0.25);
        P.swap(q);
      }
      // Resample every sample_mm.
      const double step = p_.sample_mm > 0 ? p_.sample_mm : std::max(0.5, 0.5 * g_.mean_spacing());
      double len = 0;
      for (size_t i = 1; i < P.size(); ++i) len += norm(sub(P[i], P[i - 1]));
      const size_t m = std::max<size_t>(1, size_t(std::ceil(len / step)));
      std::vector<V3> R;
      R.push_back(P.front());
      size_t seg = 1;
      double at = 0;  // arc length at P[seg-1]
      for (size_t s = 1; s < m && P.size() > 1; ++s) {
        const double target = len * double(s) / double(m);
        while (seg + 1 < P.size() && at + norm(sub(P[seg], P[seg - 1])) < target)
          at += norm(sub(P[seg], P[seg - 1])), ++seg;
        const double sl = norm(sub(P[seg], P[seg - 1]));
        const double w = sl > 0 ? std::clamp((target - at) / sl, 0.0, 1.0) : 0.0;
        R.push_back(add(P[seg - 1], mul(sub(P[seg], P[seg - 1]), w)));
      }
      if (P.size() > 1) R.push_back(P.back());
      P.swap(R);
    }
  }

  // Lumen area at p in the plane normal to n from the CT: half-maximum edge on each ray; NaN when
  // fewer than half the rays meet a wall within reach.
  double image_area(const V3& p, const V3& n, double reach) const {
    V3 e1 = normalized(cross(n, std::fabs(n[0]) < 0.9 ? V3{1, 0, 0} : V3{0, 1, 0}));
    const V3 e2 = cross(n, e1);
    const VolumeGeometry& ig = image_->geometry;
    // A quarter of the smallest spacing: the edge is interpolated between samples anyway.
    const double step = 0.25 * std::min({ig.spacing[0], ig.spacing[1], ig.spacing[2]});
    // world -> ijk is affine: map the point and the unit vectors once, then march linearly in ijk.
    double pijk[3], e1w[3], e2w[3], o0[3], zero[3] = {0, 0, 0};
    if (!ig.world_to_index(p.data(), pijk) || !ig.world_to_index(zero, o0))
      return std::numeric_limits<double>::quiet_NaN();
    ig.world_to_index(e1.data(), e1w);
    ig.world_to_index(e2.data(), e2w);
    for (int k = 0; k < 3; ++k) e1w[k] -= o0[k], e2w[k] -= o0[k];
    const int rays = std::max(8, p_.section_rays / 2);
    std::vector<float> v;
    double sum2 = 0;
    int hits = 0;
    for (int k = 0; k < rays; ++k) {
      const double th = 2 * kPi * (k + 0.5) / rays;
      const double ct = std::cos(th), sn = std::sin(th);
      const double dijk[3] = {ct * e1w[0] + sn * e2w[0], ct * e1w[1] + sn * e2w[1],
                              ct * e1w[2] + sn * e2w[2]};
      auto at = [&](size_t s, double ijk[3]) {
        for (int k = 0; k < 3; ++k) ijk[k] = pijk[k] + double(s) * step * dijk[k];
        return image_->contains(ijk[0], ijk[1], ijk[2]);
      };
      v.clear();
      // March out to the first maximum that rises wall_rise_hu above the darkest sample so far.
      float vmin = std::numeric_limits<float>::infinity();
      size_t imin = 0, peak = 0;
      bool found = false;
      for (size_t s = 0; double(s) * step <= reach; ++s) {
        double ijk[3];
        if (!at(s, ijk)) break;
        v.push_back(image_->sample(ijk[0], ijk[1], ijk[2]));
        if (v.back() < vmin) vmin = v.back(), imin = s;
        if (v.back() >= vmin + float(p_.wall_rise_hu)) {
          peak = s;
          // Walk on to the wall's maximum: past noise dips, until the profile falls clearly below
          // the highest value so far or runs 1.5 spacings beyond it.
          const double window = 1.5 * ig.mean_spacing();
          for (size_t q = s + 1; double(q) * step <= reach; ++q) {
            double ijk2[3];
            if (!at(q, ijk2)) break;
            const float x = image_->sample(ijk2[0], ijk2[1], ijk2[2]);
            v.push_back(x);
            if (x > v[peak]) peak = q;
            if (x < v[peak] - std::max(50.0f, 0.1f * (v[peak] - vmin)) ||
                double(q - peak) * step > window)
              break;
          }
          found = true;
          break;
        }
      }
      if (!found) continue;
      const float half = 0.5f * (vmin + v[peak]);
      for (size_t q = imin + 1; q <= peak; ++q)
        if (v[q] >= half) {
          const double f =
              v[q] > v[q - 1] ? double(half - v[q - 1]) / double(v[q] - v[q - 1]) : 0.0;
          const double t = (double(q - 1) + f) * step;
          sum2 += t * t;
          ++hits;
          break;
        }
    }
    if (2 * hits < rays) return std::numeric_limits<double>::quiet_NaN();
    return kPi * sum2 / hits;
  }

  void measure() {
    Sectioner& sec = *sec_;
    const size_t nc = chains_.size();
    area_.assign(nc, {});
    radius_.assign(nc, {});
    mesh_radius_.assign(nc, {});
    for (size_t c = 0; c < nc; ++c) {
      if (chains_[c].merged) continue;
      const std::vector<V3>& P = pts_[c];
      const double r0 = std::max(chains_[c].radius_mm, g_.mean_spacing());
      const double reach = 3 * r0 + 2 * g_.mean_spacing();
      // Tangent over a window of about one radius either side.
      std::vector<double> arc(P.size(), 0);
      for (size_t i = 1; i < P.size(); ++i) arc[i] = arc[i - 1] + norm(sub(P[i], P[i - 1]));
      for (size_t i = 0; i < P.size(); ++i) {
        size_t a = i, b = i;
        while (a > 0 && arc[i] - arc[a] < r0) --a;
        while (b + 1 < P.size() && arc[b] - arc[i] < r0) ++b;
        const V3 t = normalized(sub(P[b], P[a]));
        const double A =
            norm(t) > 0 ? sec.area(P[i], t, reach) : std::numeric_limits<double>::quiet_NaN();
        const double rm = std::isfinite(A) ? std::sqrt(A / kPi) : A;
        mesh_radius_[c].push_back(rm);
        double Ai = A;
        // In the CT, only where the mesh section is closed (not at branch points).
        if (image_ && std::isfinite(A)) {
          const double B = image_area(P[i], t, std::min(reach, 2 * rm + 3 * g_.mean_spacing()));
          if (std::isfinite(B)) Ai = B;
        }
        area_[c].push_back(Ai);
        radius_[c].push_back(std::isfinite(Ai) ? std::sqrt(Ai / kPi) : Ai);
      }
    }
  }

  void assemble(AirwayTree* out) {
    const size_t nc = chains_.size();
    // Per-chain summaries before ordering.
    std::vector<TreeBranch> b(nc);
    for (size_t c = 0; c < nc; ++c) {
      if (chains_[c].merged) continue;
      TreeBranch& t = b[c];
      t.points_mm = pts_[c];
      t.area_mm2 = area_[c];
      t.radius_mm = radius_[c];
      const std::vector<V3>& P = t.points_mm;
      std::vector<double> arc(P.size(), 0);
      for (size_t i = 1; i < P.size(); ++i) arc[i] = arc[i - 1] + norm(sub(P[i], P[i - 1]));
      t.length_mm = arc.back();
      t.chord_mm = norm(sub(P.back(), P.front()));
      t.tortuosity = t.chord_mm > 0 ? t.length_mm / t.chord_mm : 1.0;
      t.direction = normalized(sub(P.back(), P.front()));
      const double r = median(t.radius_mm);
      const double rr = std::isfinite(r) ? r : chains_[c].radius_mm;
      std::vector<double> mid, all;
      for (size_t i = 0; i < P.size(); ++i) {
        if (!std::isfinite(t.radius_mm[i])) continue;
        all.push_back(i);
        if (arc[i] >= rr && t.length_mm - arc[i] >= rr) mid.push_back(i);
      }
      const std::vector<double>& use = mid.empty() ? all : mid;
      double sd = 0, sa = 0, mn = std::numeric_limits<double>::infinity();
      for (double i : use) {
        sd += 2 * t.radius_mm[size_t(i)];
        sa += t.area_mm2[size_t(i)];
        mn = std::min(mn, 2 * t.radius_mm[size_t(i)]);
      }
      const double nan = std::numeric_limits<double>::quiet_NaN();
      t.mean_diameter_mm = use.empty() ? nan : sd / double(use.size());
      t.mean_area_mm2 = use.empty() ? nan : sa / double(use.size());
      t.min_diameter_mm = use.empty() ? nan : mn;
      double smd = 0;
      size_t nmd = 0;
      for (double i : use)
        if (std::isfinite(mesh_radius_[c][size_t(i)])) smd += 2 * mesh_radius_[c][size_t(i)], ++nmd;
      t.mesh_mean_diameter_mm = nmd ? smd / double(nmd) : nan;
    }
    // Breadth-first ids from the trachea, children widest first.
    auto wider = [&](uint32_t x, uint32_t y) {
      const double a = b[x].mean_diameter_mm, c = b[y].mean_diameter_mm;
      const bool fa = std::isfinite(a), fc = std::isfinite(c);
      if (fa != fc) return fa;
      if (fa && a != c) return a > c;
      return b[x].direction[0] < b[y].direction[0];
    };
    std::vector<uint32_t> order = {0};
    std::vector<int32_t> id_of(nc, -1);
    out->branches.clear();
    for (size_t q = 0; q < order.size(); ++q) {
      const uint32_t c = order[q];
      id_of[c] = int32_t(q);
      std::vector<uint32_t> kids;
      eff_children(c, &kids);
      std::sort(kids.begin(), kids.end(), wider);
      for (uint32_t k : kids) order.push_back(k);
    }
    for (size_t q = 0; q < order.size(); ++q) {
      const uint32_t c = order[q];
      TreeBranch t = std::move(b[c]);
      t.id = int32_t(q);
      const uint32_t pc = eff_parent(c);
      t.parent = pc == kNone ? -1 : id_of[pc];
      std::vector<uint32_t> kids;
      eff_children(c, &kids);
      std::sort(kids.begin(), kids.end(), wider);
      for (uint32_t k : kids) t.children.push_back(id_of[k]);
      t.terminal = t.children.empty();
      out->branches.push_back(std::move(t));
    }
    // Generations, sides and labels, parents first.
    std::vector<TreeBranch>& br = out->branches;
    br[0].generation = 0;
    br[0].side = TreeSide::kCentre;
    br[0].label = "T";
    int left = 0, right = 0;
    for (int32_t k : br[0].children) (br[size_t(k)].direction[0] > 0 ? left : right)++;
    for (size_t i = 0; i < br.size(); ++i) {
      int n = 0;
      for (int32_t k : br[i].children) {
        TreeBranch& ch = br[size_t(k)];
        ch.generation = br[i].generation + 1;
        ++n;
        if (i == 0) {
          ch.side = ch.direction[0] > 0 ? TreeSide::kLeft : TreeSide::kRight;
          ch.label = (left == 1 && right == 1) ? (ch.side == TreeSide::kLeft ? "L" : "R")
                                               : "T." + std::to_string(n);
        } else {
          ch.side = br[i].side;
          ch.label = br[i].label + "." + std::to_string(n);
        }
      }
    }
    out->calibre_from_image = image_ != nullptr;
    out->generation_counts.clear();
    out->total_length_mm = 0;
    for (const TreeBranch& t : br) {
      if (size_t(t.generation) >= out->generation_counts.size())
        out->generation_counts.resize(size_t(t.generation) + 1, 0);
      ++out->generation_counts[size_t(t.generation)];
      out->total_length_mm += t.length_mm;
    }
  }
};

}  // namespace

Status analyze_tree(const TriMesh& mesh, const VolumeGeometry& geometry, const TreeParams& params,
                    AirwayTree* tree, const VolumeView* image) {
  AIRTREE_FAIL_IF(tree == nullptr, StatusCode::kInvalidArgument, "tree: null output");
  *tree = AirwayTree{};
  try {
    // The analysis grid: isotropic, axis-aligned in world space (so that anisotropic CT slices do not
    // make level sets coarse along one axis and the top of the airway is the +z end).
    for (float x : mesh.vertices)
      AIRTREE_FAIL_IF(!std::isfinite(x), StatusCode::kInvalidArgument,
                      "tree: a vertex is not finite");
    AIRTREE_FAIL_IF(mesh.triangle_count() == 0, StatusCode::kInvalidArgument,
                    "tree: the mesh has no triangles");
    for (int a = 0; a < 3; ++a)
      AIRTREE_FAIL_IF(!(geometry.spacing[a] > 0 && std::isfinite(geometry.spacing[a])),
                      StatusCode::kInvalidArgument, "tree: spacing is not positive");
    TriMesh world = mesh;
    for (size_t v = 0; v < world.vertex_count(); ++v) {
      const double ijk[3] = {mesh.vertices[3 * v], mesh.vertices[3 * v + 1],
                             mesh.vertices[3 * v + 2]};
      double w[3];
      geometry.index_to_world(ijk, w);
      for (int a = 0; a < 3; ++a) world.vertices[3 * v + a] = float(w[a]);
    }
    const double s_min = std::min({geometry.spacing[0], geometry.spacing[1], geometry.spacing[2]});
    const double grid = params.grid_mm > 0 ? params.grid_mm : std::max(0.4, s_min);
    VolumeGeometry g2;
    TriMesh m2;
    AIRTREE_TRY(tree_grid_for_mesh(world, grid, &g2, &m2));
    Analyzer a(m2, g2, params, params.measure_in_image && image && image->slices ? image : nullptr);
    Status s = a.run(tree);
    if (!s.ok()) {
      AirwayTree empty;
      empty.lumen_voxels = tree->lumen_voxels;
      *tree = std::move(empty);
    }
    return s;
  } catch (const std::bad_alloc&) {
    *tree = AirwayTree{};
    return Status::Error(StatusCode::kLimitExceeded, "tree: out of memory");
  }
}

Status tree_grid_for_mesh(const TriMesh& world_mesh, double spacing_mm, VolumeGeometry* geometry,
                          TriMesh* ijk_mesh) {
  AIRTREE_FAIL_IF(geometry == nullptr || ijk_mesh == nullptr, StatusCode::kInvalidArgument,
                  "tree: null output");
  AIRTREE_FAIL_IF(world_mesh.vertex_count() == 0 || world_mesh.triangle_count() == 0,
                  StatusCode::kInvalidArgument, "tree: the mesh has no triangles");
  double mn[3], mx[3];
  for (int a = 0; a < 3; ++a) mn[a] = std::numeric_limits<double>::infinity(), mx[a] = -mn[a];
  for (size_t v = 0; v < world_mesh.vertex_count(); ++v)
    for (int a = 0; a < 3; ++a) {
      const double x = world_mesh.vertices[3 * v + a];
      AIRTREE_FAIL_IF(!std::isfinite(x), StatusCode::kInvalidArgument,
                      "tree: a vertex is not finite");
      mn[a] = std::min(mn[a], x);
      mx[a] = std::max(mx[a], x);
    }
  double s = spacing_mm;
  if (!(s > 0)) {
    const double vol = (mx[0] - mn[0]) * (mx[1] - mn[1]) * (mx[2] - mn[2]);
    s = std::max(0.4, std::cbrt(vol / 32e6));
  }
  AIRTREE_FAIL_IF(!std::isfinite(s), StatusCode::kInvalidArgument, "tree: bad grid spacing");
  VolumeGeometry g;
  uint64_t cells = 1;
  for (int a = 0; a < 3; ++a) {
    const double n = std::floor((mx[a] - mn[a]) / s) + 5;
    AIRTREE_FAIL_IF(!(n < 4e6), StatusCode::kLimitExceeded, "tree: the analysis grid is too large");
    g.dims[a] = int64_t(n);
    g.spacing[a] = s;
    g.origin[a] = mn[a] - 2 * s;
    cells *= uint64_t(g.dims[a]);
  }
  AIRTREE_FAIL_IF(cells > (uint64_t(1) << 31), StatusCode::kLimitExceeded,
                  "tree: the analysis grid (" + std::to_string(cells) +
                      " voxels) is too large; pass a coarser spacing");
  *geometry = g;
  *ijk_mesh = world_mesh;
  for (size_t v = 0; v < ijk_mesh->vertex_count(); ++v)
    for (int a = 0; a < 3; ++a)
      ijk_mesh->vertices[3 * v + a] =
          float((double(world_mesh.vertices[3 * v + a]) - g.origin[a]) / s);
  return Status::Ok();
}

}  // namespace airtree
