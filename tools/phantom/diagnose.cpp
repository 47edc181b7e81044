// Per-generation, per-stage diagnosis of a reconstruction against the phantom truth (diagnose.h).
#include "phantom/diagnose.h"

#include <algorithm>
#include <cmath>
#include <new>
#include <unordered_map>

namespace airtree {
namespace {

using V3 = std::array<double, 3>;

constexpr double kPi = 3.14159265358979323846;
constexpr double kCellMm = 2.0;

inline V3 sub(const V3& a, const V3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
inline double dot(const V3& a, const V3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
inline double norm(const V3& a) { return std::sqrt(dot(a, a)); }

inline double segment_distance(const V3& p, const V3& a, const V3& b, double* t_out = nullptr) {
  const V3 ab = sub(b, a), ap = sub(p, a);
  const double l2 = dot(ab, ab);
  double t = l2 > 0 ? dot(ap, ab) / l2 : 0.0;
  if (t_out) *t_out = t;
  t = t < 0 ? 0 : (t > 1 ? 1 : t);
  const V3 d{ap[0] - ab[0] * t, ap[1] - ab[1] * t, ap[2] - ab[2] * t};
  return norm(d);
}

// World positions of points in a hash grid of kCellMm cells.
class PointGrid {
 public:
  template <typename P>
  void build(const VolumeGeometry& g, const std::vector<P>* pts) {
    if (!pts) return;
    pos_.reserve(pts->size());
    for (const P& p : *pts) {
      const double ijk[3] = {p.x, p.y, p.z};
      double w[3];
      g.index_to_world(ijk, w);
      const uint32_t id = uint32_t(pos_.size());
      pos_.push_back({w[0], w[1], w[2]});
      cells_[key(cell(w[0]), cell(w[1]), cell(w[2]))].push_back(id);
    }
  }
  bool empty() const { return pos_.empty(); }
  // Calls fn(position) for every point within radius of c (fn returns false to stop).
  template <typename Fn>
  void query(const V3& c, double radius, Fn&& fn) const {
    if (pos_.empty()) return;
    const int64_t lo[3] = {cell(c[0] - radius), cell(c[1] - radius), cell(c[2] - radius)};
    const int64_t hi[3] = {cell(c[0] + radius), cell(c[1] + radius), cell(c[2] + radius)};
    const double r2 = radius * radius;
    for (int64_t z = lo[2]; z <= hi[2]; ++z)
      for (int64_t y = lo[1]; y <= hi[1]; ++y)
        for (int64_t x = lo[0]; x <= hi[0]; ++x) {
          const auto it = cells_.find(key(x, y, z));
          if (it == cells_.end()) continue;
          for (uint32_t id : it->second) {
            const V3 d = sub(pos_[id], c);
            if (dot(d, d) <= r2 && !fn(pos_[id])) return;
          }
        }
  }

 private:
  static int64_t cell(double v) { return int64_t(std::floor(v / kCellMm)); }
  static uint64_t key(int64_t x, int64_t y, int64_t z) {
    return (uint64_t(x + (1 << 20)) << 42) ^ (uint64_t(y + (1 << 20)) << 21) ^
           uint64_t(z + (1 << 20));
  }
  std::vector<V3> pos_;
  std::unordered_map<uint64_t, std::vector<uint32_t>> cells_;
};

struct Seg {
  V3 a, b;
  double radius;
  int32_t branch;
};

// Branch segments listed per coarse cell (a segment in every cell its inflated box touches).
class SegGrid {
 public:
  SegGrid(const std::vector<Seg>& segs, double pad) : segs_(segs) {
    for (size_t s = 0; s < segs.size(); ++s) {
      const Seg& q = segs[s];
      int64_t lo[3], hi[3];
      for (int d = 0; d < 3; ++d) {
        lo[d] = cell(std::min(q.a[size_t(d)], q.b[size_t(d)]) - q.radius - pad);
        hi[d] = cell(std::max(q.a[size_t(d)], q.b[size_t(d)]) + q.radius + pad);
      }
      for (int64_t z = lo[2]; z <= hi[2]; ++z)
        for (int64_t y = lo[1]; y <= hi[1]; ++y)
          for (int64_t x = lo[0]; x <= hi[0]; ++x) cells_[key(x, y, z)].push_back(uint32_t(s));
    }
  }
  // Branch whose lumen surface is nearest to p (-1 when no segment is listed for p's cell).
  int32_t nearest(const V3& p, double* surface_distance) const {
    const auto it = cells_.find(key(cell(p[0]), cell(p[1]), cell(p[2])));
    int32_t best = -1;
    double bd = 1e300;
    if (it != cells_.end())
      for (uint32_t s : it->second) {
        const double d = segment_distance(p, segs_[s].a, segs_[s].b) - segs_[s].radius;
        if (d < bd) bd = d, best = segs_[s].branch;
      }
    *surface_distance = bd;
    return best;
  }

 private:
  static constexpr double kSegCellMm = 4.0;
  static int64_t cell(double v) { return int64_t(std::floor(v / kSegCellMm)); }
  static uint64_t key(int64_t x, int64_t y, int64_t z) {
    return (uint64_t(x + (1 << 20)) << 42) ^ (uint64_t(y + (1 << 20)) << 21) ^
           uint64_t(z + (1 << 20));
  }
  const std::vector<Seg>& segs_;
  std::unordered_map<uint64_t, std::vector<uint32_t>> cells_;
};

// Unit vectors e1, e2 perpendicular to the unit axis a.
void perpendicular_frame(const V3& a, V3* e1, V3* e2) {
  const V3 t = std::fabs(a[0]) < 0.9 ? V3{1, 0, 0} : V3{0, 1, 0};
  V3 u{a[1] * t[2] - a[2] * t[1], a[2] * t[0] - a[0] * t[2], a[0] * t[1] - a[1] * t[0]};
  const double n = norm(u);
  u = {u[0] / n, u[1] / n, u[2] / n};
  *e1 = u;
  *e2 = {a[1] * u[2] - a[2] * u[1], a[2] * u[0] - a[0] * u[2], a[0] * u[1] - a[1] * u[0]};
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  const size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + long(m), v.end());
  double r = v[m];
  if (v.size() % 2 == 0) r = 0.5 * (r + *std::max_element(v.begin(), v.begin() + long(m)));
  return r;
}

}  // namespace

Status diagnose_reconstruction(const PhantomTruth& truth, const VolumeGeometry& geometry,
                               const DiagnoseInputs& inputs, const ScoreParams& params,
                               Diagnosis* diagnosis) {
  AIRTREE_FAIL_IF(inputs.mask == nullptr, StatusCode::kInvalidArgument, "diagnose: null mask");
  Diagnosis out;
  AIRTREE_TRY(score_airway_mask(inputs.mask, geometry, truth, params, &out.score));
  try {
    const double ms = geometry.mean_spacing();
    const double min_sp =
        std::min(geometry.spacing[0], std::min(geometry.spacing[1], geometry.spacing[2]));
    PointGrid core, selected, filtered, wall;
    core.build(geometry, inputs.core);
    selected.build(geometry, inputs.selected);
    filtered.build(geometry, inputs.filtered);
    wall.build(geometry, inputs.wall);

    const size_t gens = out.score.per_generation.size();
    out.per_generation.resize(gens);
    std::vector<double> sum[4];
    for (auto& s : sum) s.assign(gens, 0.0);
    for (size_t g = 0; g < gens; ++g) {
      GenerationDiagnosis& gd = out.per_generation[g];
      const GenerationScore& gs = out.score.per_generation[g];
      gd.generation = int32_t(g);
      gd.branch_count = gs.branch_count;
      gd.length_mm = gs.length_mm;
      gd.carved = gs.tree_length_detected;
      gd.branches_detected_count = gs.branches_detected_count;
      gd.branches_detected = gs.branches_detected;
    }
    const double step_max = params.sample_step_vox * min_sp;
    out.per_branch.resize(truth.branches.size());
    for (const PhantomBranch& b : truth.branches) {
      const size_t g = size_t(b.generation);
      double bsum[4] = {0, 0, 0, 0}, blen = 0;
      const double tol = std::max(b.radius_mm, ms);
      for (size_t s = 0; s + 1 < b.centreline_mm.size(); ++s) {
        const V3 a = b.centreline_mm[s], e = b.centreline_mm[s + 1];
        const V3 ab = sub(e, a);
        const double len = norm(ab);
        if (!(len > 0)) continue;
        const V3 ax{ab[0] / len, ab[1] / len, ab[2] / len};
        V3 e1, e2;
        perpendicular_frame(ax, &e1, &e2);
        const int64_t n = std::max<int64_t>(1, int64_t(std::ceil(len / step_max)));
        const double piece = len / double(n);
        for (int64_t q = 0; q < n; ++q) {
          const double t = (double(q) + 0.5) / double(n);
          const V3 p{a[0] + ab[0] * t, a[1] + ab[1] * t, a[2] + ab[2] * t};
          const PointGrid* sets[3] = {&core, &selected, &filtered};
          for (int k = 0; k < 3; ++k) {
            bool hit = false;
            sets[k]->query(p, tol, [&](const V3&) { return !(hit = true); });
            if (hit) sum[k][g] += piece, bsum[k] += piece;
          }
          int quadrants = 0;
          const double axial = std::max(ms, 0.5 * b.radius_mm);
          wall.query(p, b.radius_mm + b.wall_mm + ms, [&](const V3& w) {
            const V3 d = sub(w, p);
            if (std::fabs(dot(d, ax)) > axial) return true;
            const double u = dot(d, e1), v = dot(d, e2);
            quadrants |= 1 << ((u >= 0 ? 0 : 1) + (v >= 0 ? 0 : 2));
            return quadrants != 15;
          });
          if (__builtin_popcount(unsigned(quadrants)) >= 3) sum[3][g] += piece, bsum[3] += piece;
          blen += piece;
        }
      }
      const size_t bi = size_t(&b - truth.branches.data());
      BranchDiagnosis& bd = out.per_branch[bi];
      bd.generation = b.generation;
      bd.radius_mm = b.radius_mm;
      bd.length_mm = blen;
      if (blen > 0) {
        bd.core = bsum[0] / blen;
        bd.selected = bsum[1] / blen;
        bd.filtered = bsum[2] / blen;
        bd.walled = bsum[3] / blen;
      }
      if (bi < out.score.branch_inside_share.size()) bd.carved = out.score.branch_inside_share[bi];
      bd.detected = blen > 0 && bd.carved >= params.detect_share;
    }
    for (size_t g = 0; g < gens; ++g) {
      GenerationDiagnosis& gd = out.per_generation[g];
      if (gd.length_mm > 0) {
        gd.core = sum[0][g] / gd.length_mm;
        gd.selected = sum[1][g] / gd.length_mm;
        gd.filtered = sum[2][g] / gd.length_mm;
        gd.walled = sum[3][g] / gd.length_mm;
      }
    }

    // Dice and volumes.
    std::vector<uint8_t> lumen;
    AIRTREE_TRY(phantom_lumen_mask(truth, geometry, &lumen));
    uint64_t both = 0, nm = 0, nl = 0;
    const uint64_t nv = geometry.voxel_count();
    for (uint64_t v = 0; v < nv; ++v) {
      const bool m = inputs.mask[v] != 0, l = lumen[v] != 0;
      nm += m, nl += l, both += (m && l);
    }
    const double voxel_ml =
        geometry.spacing[0] * geometry.spacing[1] * geometry.spacing[2] / 1000.0;
    out.dice = (nm + nl) > 0 ? 2.0 * double(both) / double(nm + nl) : 0.0;
    out.mask_volume_ml = double(nm) * voxel_ml;
    out.lumen_volume_ml = double(nl) * voxel_ml;

    // Radius bias per detected branch.
    std::vector<Seg> segs;
    for (const PhantomBranch& b : truth.branches)
      for (size_t s = 0; s + 1 < b.centreline_mm.size(); ++s)
        segs.push_back({b.centreline_mm[s], b.centreline_mm[s + 1], b.radius_mm, b.id});
    const double pad = 3.0 * ms;
    const SegGrid grid(segs, pad + 1.0);
    std::vector<std::vector<double>> bias(gens);
    std::vector<double> volume_mm3(truth.branches.size(), 0.0), mid_len(truth.branches.size(), 0.0);
    const double voxel_mm3 = voxel_ml * 1000.0;
    for (const Seg& q : segs) {
      const double len = norm(sub(q.b, q.a));
      if (!(len > 0)) continue;
      mid_len[size_t(q.branch)] += 0.6 * len;
      double lo_w[3], hi_w[3];
      for (int d = 0; d < 3; ++d) {
        lo_w[d] = std::min(q.a[size_t(d)], q.b[size_t(d)]) - q.radius - pad;
        hi_w[d] = std::max(q.a[size_t(d)], q.b[size_t(d)]) + q.radius + pad;
      }
      int64_t i0[3], i1[3];
      bool empty = false;
      for (int d = 0; d < 3; ++d) {
        double a_ijk[3], b_ijk[3];
        double wa[3] = {lo_w[0], lo_w[1], lo_w[2]}, wb[3] = {hi_w[0], hi_w[1], hi_w[2]};
        geometry.world_to_index(wa, a_ijk);
        geometry.world_to_index(wb, b_ijk);
        i0[d] = std::max<int64_t>(0, int64_t(std::floor(std::min(a_ijk[d], b_ijk[d]))));
        i1[d] = std::min<int64_t>(geometry.dims[d] - 1,
                                  int64_t(std::ceil(std::max(a_ijk[d], b_ijk[d]))));
        empty |= i0[d] > i1[d];
      }
      if (empty) continue;
      for (int64_t k = i0[2]; k <= i1[2]; ++k)
        for (int64_t j = i0[1]; j <= i1[1]; ++j)
          for (int64_t i = i0[0]; i <= i1[0]; ++i) {
            const uint64_t v = (uint64_t(k) * uint64_t(geometry.dims[1]) + uint64_t(j)) *
                                   uint64_t(geometry.dims[0]) +
                               uint64_t(i);
            if (!inputs.mask[v]) continue;
            const double ijk[3] = {double(i), double(j), double(k)};
            double w[3];
            geometry.index_to_world(ijk, w);
            const V3 p{w[0], w[1], w[2]};
            double t = 0;
            const double dist = segment_distance(p, q.a, q.b, &t);
            if (t < 0.2 || t > 0.8 || dist > q.radius + pad) continue;
            double sd = 0;
            if (grid.nearest(p, &sd) != q.branch) continue;
            volume_mm3[size_t(q.branch)] += voxel_mm3;
          }
    }
    for (const PhantomBranch& b : truth.branches) {
      const size_t id = size_t(b.id);
      if (id >= out.score.branch_inside_share.size() ||
          out.score.branch_inside_share[id] < params.detect_share)
        continue;
      if (!(mid_len[id] > 0)) continue;
      const double r = std::sqrt(volume_mm3[id] / (kPi * mid_len[id]));
      bias[size_t(b.generation)].push_back(r - b.radius_mm);
    }
    for (size_t g = 0; g < gens; ++g) {
      out.per_generation[g].radius_branch_count = int64_t(bias[g].size());
      out.per_generation[g].radius_bias_mm = median(bias[g]);
    }

    if (inputs.wall && !inputs.wall->empty()) {
      const SegGrid near(segs, 3.0 * ms + 1.0);
      std::vector<std::vector<double>> off(gens);
      std::vector<double> inside(gens, 0.0);
      for (const WallPoint& w : *inputs.wall) {
        const double ijk[3] = {w.x, w.y, w.z};
        double p[3];
        geometry.index_to_world(ijk, p);
        double sd = 0;
        const int32_t b = near.nearest(V3{p[0], p[1], p[2]}, &sd);
        if (b < 0 || std::fabs(sd) > 3.0 * ms) continue;
        const PhantomBranch& br = truth.branches[size_t(b)];
        off[size_t(br.generation)].push_back(sd);
        if (sd < -0.5 * br.radius_mm) inside[size_t(br.generation)] += 1;
      }
      for (size_t g = 0; g < gens; ++g) {
        out.per_generation[g].wall_offset_mm = median(off[g]);
        out.per_generation[g].wall_inside =
            off[g].empty() ? 0.0 : inside[g] / double(off[g].size());
      }
    }
    if (inputs.selected && !inputs.selected->empty()) {
      const SegGrid far(segs, 3.0 * ms + 1.0);
      uint64_t outside = 0;
      for (const CorePoint& c : *inputs.selected) {
        const double ijk[3] = {c.x, c.y, c.z};
        double w[3];
        geometry.index_to_world(ijk, w);
        double sd = 0;
        if (far.nearest(V3{w[0], w[1], w[2]}, &sd) < 0 || sd > 3.0 * ms) ++outside;
      }
      out.selected_outside_share = double(outside) / double(inputs.selected->size());
    }
  } catch (const std::bad_alloc&) {
    return Status::Error(StatusCode::kLimitExceeded, "diagnose: out of memory");
  }
  *diagnosis = std::move(out);
  return Status::Ok();
}

}  // namespace airtree
