// The synthetic airway phantom: a random but reproducible bronchial tree inside a simple thorax,
// rendered with partial-volume blur, slice gain drift and noise (see phantom.h for the model).
#include "airtree/phantom.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <new>

namespace airtree {
namespace {

using V3 = std::array<double, 3>;

constexpr double kPi = 3.14159265358979323846;

inline V3 add(const V3& a, const V3& b) { return {a[0] + b[0], a[1] + b[1], a[2] + b[2]}; }
inline V3 sub(const V3& a, const V3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
inline V3 mul(const V3& a, double s) { return {a[0] * s, a[1] * s, a[2] * s}; }
inline double dot(const V3& a, const V3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
inline V3 cross(const V3& a, const V3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
inline V3 normalized(const V3& a) {
  const double n = std::sqrt(dot(a, a));
  return n > 0 ? mul(a, 1.0 / n) : V3{0, 0, 1};
}
// Rodrigues rotation of v about the unit axis by angle (radians).
inline V3 rotate(const V3& v, const V3& axis, double angle) {
  const double c = std::cos(angle), s = std::sin(angle);
  return add(add(mul(v, c), mul(cross(axis, v), s)), mul(axis, dot(axis, v) * (1 - c)));
}

inline double point_segment_distance(const V3& p, const V3& a, const V3& b) {
  const V3 ab = sub(b, a), ap = sub(p, a);
  const double l2 = dot(ab, ab);
  double t = l2 > 0 ? dot(ap, ab) / l2 : 0.0;
  t = std::min(1.0, std::max(0.0, t));
  const V3 d = sub(ap, mul(ab, t));
  return std::sqrt(dot(d, d));
}

// splitmix64: a portable, seedable generator (std distributions differ between libraries).
inline uint64_t mix64(uint64_t z) {
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}
struct Rng {
  uint64_t state;
  explicit Rng(uint64_t seed, uint64_t stream) : state(mix64(seed * 0x9E3779B97F4A7C15ull + stream)) {}
  uint64_t next() { return mix64(state += 0x9E3779B97F4A7C15ull); }
  double uniform() { return double(next() >> 11) * (1.0 / 9007199254740992.0); }
  double range(double lo, double hi) { return lo + (hi - lo) * uniform(); }
};

// ---- Anatomy (mm, world centred on the field of view) ------------------------------------------

constexpr double kBodyAx = 92, kBodyAy = 76, kBodyCy = 4;  // elliptic body (all z)
constexpr double kLungCx = 46, kLungCy = 4, kLungCz = -2;   // lungs at x = -46 (right), +46 (left)
constexpr double kLungAx = 33, kLungAy = 60, kLungAz = 90;
constexpr double kFatAx = 27, kFatAy = 30, kFatCy = 12;     // mediastinal fat, above kFatBottomZ
constexpr double kCarinaZ = 25;
constexpr double kFatBottomZ = kCarinaZ - 15;
constexpr double kEsoX = 6, kEsoY = 20, kEsoR = 7;           // esophagus: vertical tube
constexpr double kHuAir = -1000, kHuTissue = 40, kHuFat = -90, kHuLung = -860, kHuEso = 45;
constexpr double kHuVessel = 40;
constexpr double kBranchMarginMm = 1.0;  // clearance between unrelated airway walls

struct Node {
  PhantomBranch branch;
  V3 dir{0, 0, -1};
  V3 normal{0, 1, 0};  // normal of the plane the children branch in
  int side = 0;        // -1 right lung (x < 0), +1 left lung
  double wall_hu = 40;
};

struct Anatomy {
  std::vector<Node> nodes;
  std::vector<PhantomVessel> vessels;  // beside-bronchus arteries first, then the lung trees
};

double lung_value(int side, const V3& p, double margin) {
  const double dx = (p[0] - side * kLungCx) / std::max(1.0, kLungAx - margin);
  const double dy = (p[1] - kLungCy) / std::max(1.0, kLungAy - margin);
  const double dz = (p[2] - kLungCz) / std::max(1.0, kLungAz - margin);
  return dx * dx + dy * dy + dz * dz;
}

double wall_for(double r) { return std::max(0.6, 0.18 * r); }

// Distance from p to the centreline of node n (all its segments).
double node_distance(const Node& n, const V3& p) {
  const auto& c = n.branch.centreline_mm;
  double best = 1e300;
  for (size_t s = 0; s + 1 < c.size(); ++s) best = std::min(best, point_segment_distance(p, c[s], c[s + 1]));
  return best;
}

// A child candidate is kept when its distal part stays inside its lung (shrunk by its outer radius
// and a margin) and clear of every other branch except its parent and sibling. The proximal part
// may cross the mediastinum (main bronchi end there; the hilum is where children enter the lung).
bool candidate_ok(const std::vector<Node>& nodes, int32_t parent, int32_t sibling, int side,
                  int generation, const V3& a, const V3& b, double outer) {
  // Lobar bronchi (generation 2) start at the hilum, so only their distal half must be inside.
  for (double t : {0.5, 0.75, 1.0}) {
    if (generation <= 2 && t < 0.7) continue;
    const V3 p = add(a, mul(sub(b, a), t));
    if (lung_value(side, p, outer + 2.0) > 1.0) return false;
  }
  for (const Node& o : nodes) {
    if (o.branch.id == parent || o.branch.id == sibling) continue;
    const double need = outer + o.branch.radius_mm + o.branch.wall_mm + kBranchMarginMm;
    for (int s = 0; s <= 6; ++s) {
      const double t = 0.35 + 0.65 * s / 6.0;
      if (node_distance(o, add(a, mul(sub(b, a), t))) < need) return false;
    }
  }
  return true;
}

// ---- Pulmonary vascular tree (lung parenchyma) ---------------------------------------------------
//
// Why: the paper's core points (III-A) are centroids of hole-free dark 2D components. In real CT
// every lung cross-section is riddled with bright vessel sections (holes), so only airway lumina
// are hole-free; a homogeneous phantom lung would be one big hole-free component. The tree below
// fills each lung by recursive territory splitting (a simplified constrained constructive
// optimization): a branch serves a cloud of sample points of the lung, its radius follows Murray's
// law from the number of points it serves (r = r_min * cbrt(n / k), so a split at share q gives the
// ratio cbrt(q), ~0.79 for q = 1/2), it grows toward its territory's centroid, and the territory is
// split at a random quantile along its principal axis for the two children.

constexpr int kPointsPerTerminal = 6;          // k: territory sample points per terminal vessel
constexpr double kVesselAirwayClearanceMm = 1.0;  // beyond the airway wall (tested)
constexpr double kVesselLungMarginMm = 1.0;    // vessel surface to the lung boundary
constexpr double kLungVolumeMl = 4.0 / 3.0 * kPi * kLungAx * kLungAy * kLungAz / 1000.0;

// Ericson, Real-Time Collision Detection 5.1.9: distance between segments p1q1 and p2q2.
double segment_segment_distance(const V3& p1, const V3& q1, const V3& p2, const V3& q2) {
  const V3 d1 = sub(q1, p1), d2 = sub(q2, p2), r = sub(p1, p2);
  const double a = dot(d1, d1), e = dot(d2, d2), f = dot(d2, r);
  const double eps = 1e-18;
  auto clamp01 = [](double t) { return t < 0 ? 0.0 : (t > 1 ? 1.0 : t); };
  double s = 0, t = 0;
  if (a <= eps && e <= eps) {
    s = t = 0;
  } else if (a <= eps) {
    t = clamp01(f / e);
  } else {
    const double c = dot(d1, r);
    if (e <= eps) {
      s = clamp01(-c / a);
    } else {
      const double b = dot(d1, d2), denom = a * e - b * b;
      s = denom > 0 ? clamp01((b * f - c * e) / denom) : 0.0;
      t = (b * s + f) / e;
      if (t < 0) {
        t = 0, s = clamp01(-c / a);
      } else if (t > 1) {
        t = 1, s = clamp01((b - c) / a);
      }
    }
  }
  const V3 d = sub(add(p1, mul(d1, s)), add(p2, mul(d2, t)));
  return std::sqrt(dot(d, d));
}

struct AirwaySegment {
  V3 a, b, mid;
  double half = 0;  // half length
  double need = 0;  // airway radius + wall + clearance (the vessel radius is added per query)
};

class VascularBuilder {
 public:
  VascularBuilder(const PhantomParams& params, const std::vector<Node>& airways, int side,
                  std::vector<PhantomVessel>* out)
      : side_(side), r_min_(params.vessel_min_radius_mm), out_(out),
        rng_(params.seed, uint64_t(20 + side)) {
    for (const Node& n : airways) {
      const auto& c = n.branch.centreline_mm;
      for (size_t s = 0; s + 1 < c.size(); ++s) {
        AirwaySegment a;
        a.a = c[s], a.b = c[s + 1], a.mid = mul(add(c[s], c[s + 1]), 0.5);
        a.half = 0.5 * std::sqrt(dot(sub(c[s + 1], c[s]), sub(c[s + 1], c[s])));
        a.need = n.branch.radius_mm + n.branch.wall_mm + kVesselAirwayClearanceMm;
        segs_.push_back(a);
      }
    }
    main_bronchus_end_ = airways[side < 0 ? 1 : 2].branch.centreline_mm.back();
    const int64_t terminals = std::max<int64_t>(1, int64_t(std::llround(params.vessel_density * kLungVolumeMl)));
    sample_points(terminals * kPointsPerTerminal);
  }

  void build(int roots) {
    // Hilar entry points: around the end of the main bronchus, anterior/posterior and
    // superior/inferior of it (arteries and veins enter the lung there), 2 mm inside the
    // mediastinum so that the trunks emerge from the soft tissue.
    std::vector<V3> hilum;
    for (int r = 0; r < roots; ++r) {
      // Retry around the nominal spot until a trunk of 5 mm fits beside the bronchi.
      V3 h{0, 0, 0};
      for (int attempt = 0; attempt < 32; ++attempt) {
        const double ang = 2 * kPi * (double(r) + 0.5) / double(roots) + rng_.range(-0.3, 0.3) * (1 + 0.1 * attempt);
        const double dist = rng_.range(14, 20) + 0.7 * attempt;
        const double y = main_bronchus_end_[1] + dist * std::cos(ang);
        const double z = main_bronchus_end_[2] + 1.3 * dist * std::sin(ang);
        const double ly = (y - kLungCy) / kLungAy, lz = (z - kLungCz) / kLungAz;
        const double medial = kLungCx - kLungAx * std::sqrt(std::max(0.0, 1 - ly * ly - lz * lz));
        h = V3{side_ * (medial - 2.0), y, z};
        // Probe: a 5 mm trunk heading laterally into the lung, toward this root's sector.
        const V3 probe = add(h, mul(normalized(V3{double(side_), 0.5 * std::cos(ang), 0.8 * std::sin(ang)}), 20.0));
        if (clear_of_airways(h, probe, 5.0)) break;
      }
      hilum.push_back(h);
    }
    // Territories: nearest hilar point (a sort by owner keeps each territory contiguous).
    std::vector<int> owner(pts_.size());
    for (size_t p = 0; p < pts_.size(); ++p) {
      double best = 1e300;
      for (int r = 0; r < roots; ++r) {
        const V3 d = sub(pts_[p], hilum[size_t(r)]);
        const double d2 = dot(d, d);
        if (d2 < best) best = d2, owner[p] = r;
      }
    }
    std::vector<uint32_t> order(pts_.size());
    for (size_t p = 0; p < order.size(); ++p) order[p] = uint32_t(p);
    std::stable_sort(order.begin(), order.end(), [&](uint32_t x, uint32_t y) { return owner[x] < owner[y]; });
    idx_ = order;
    size_t begin = 0;
    for (int r = 0; r < roots; ++r) {
      size_t end = begin;
      while (end < idx_.size() && owner[idx_[end]] == r) ++end;
      if (end - begin >= size_t(kPointsPerTerminal)) {
        const V3 c = centroid(begin, end);
        grow(hilum[size_t(r)], normalized(sub(c, hilum[size_t(r)])), V3{0, 0, 0}, begin, end, -1, 0);
      }
      begin = end;
    }
  }

 private:
  double radius_for(size_t n) const {
    return std::max(r_min_, r_min_ * std::cbrt(double(n) / double(kPointsPerTerminal)));
  }

  // Lung sample points, uniform in the lung (shrunk by 2 mm) and away from the airways, so that
  // no territory pulls a vessel into a bronchus.
  void sample_points(int64_t count) {
    const double m = 2.0;
    int64_t tries = 0;
    while (int64_t(pts_.size()) < count && tries < 40 * count) {
      ++tries;
      const V3 p{side_ * kLungCx + rng_.range(-1, 1) * (kLungAx - m), kLungCy + rng_.range(-1, 1) * (kLungAy - m),
                 kLungCz + rng_.range(-1, 1) * (kLungAz - m)};
      if (lung_value(side_, p, m) > 1.0) continue;
      bool near = false;
      for (const AirwaySegment& s : segs_) {
        const V3 d = sub(p, s.mid);
        const double lim = s.half + s.need + 2.0;
        if (dot(d, d) > lim * lim) continue;
        if (point_segment_distance(p, s.a, s.b) < s.need + 2.0) {
          near = true;
          break;
        }
      }
      if (!near) pts_.push_back(p);
    }
  }

  V3 centroid(size_t begin, size_t end) const {
    V3 c{0, 0, 0};
    for (size_t q = begin; q < end; ++q) c = add(c, pts_[idx_[q]]);
    return mul(c, 1.0 / double(end - begin));
  }

  // Principal axis of the territory (power iteration on the covariance; deterministic start).
  V3 principal_axis(size_t begin, size_t end, const V3& c) const {
    double m[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
    for (size_t q = begin; q < end; ++q) {
      const V3 d = sub(pts_[idx_[q]], c);
      for (int r = 0; r < 3; ++r)
        for (int s = 0; s < 3; ++s) m[3 * r + s] += d[size_t(r)] * d[size_t(s)];
    }
    V3 v = normalized(V3{1, 0.7, 1.3});
    for (int it = 0; it < 24; ++it) {
      const V3 w{m[0] * v[0] + m[1] * v[1] + m[2] * v[2], m[3] * v[0] + m[4] * v[1] + m[5] * v[2],
                 m[6] * v[0] + m[7] * v[1] + m[8] * v[2]};
      if (dot(w, w) < 1e-30) break;
      v = normalized(w);
    }
    return v;
  }

  // Splits the territory at a random quantile along its principal axis (ties broken by index: a
  // total order, so the result is the same with any sort implementation). Returns the cut.
  size_t split(size_t begin, size_t end, const V3& c, V3* axis_out) {
    const size_t n = end - begin;
    const V3 axis = principal_axis(begin, end, c);
    std::vector<std::pair<double, uint32_t>> key(n);
    for (size_t q = 0; q < n; ++q) key[q] = {dot(sub(pts_[idx_[begin + q]], c), axis), idx_[begin + q]};
    std::sort(key.begin(), key.end());
    for (size_t q = 0; q < n; ++q) idx_[begin + q] = key[q].second;
    if (axis_out) *axis_out = axis;
    return begin + std::max<size_t>(1, std::min(n - 1, size_t(std::llround(rng_.range(0.35, 0.65) * double(n)))));
  }

  bool clear_of_airways(const V3& a, const V3& b, double r) const {
    const V3 mid = mul(add(a, b), 0.5);
    const double half = 0.5 * std::sqrt(dot(sub(b, a), sub(b, a)));
    for (const AirwaySegment& s : segs_) {
      const double need = s.need + r;
      const double lim = half + s.half + need;
      const V3 d = sub(mid, s.mid);
      if (dot(d, d) > lim * lim) continue;
      if (segment_segment_distance(a, b, s.a, s.b) < need) return false;
    }
    return true;
  }

  // Places the branch serving idx_[begin, end) from start along nominal (rolled about parent_dir
  // and shortened when it would leave the lung or come near an airway), then splits its territory.
  void grow(const V3& start, const V3& nominal, const V3& parent_dir, size_t begin, size_t end,
            int32_t parent, int32_t generation) {
    const size_t n = end - begin;
    const double r = radius_for(n);
    const V3 c = centroid(begin, end);
    const double reach = std::sqrt(dot(sub(c, start), sub(c, start)));
    const double len = std::min(6 * r, std::max(4 * r, rng_.range(0.85, 1.0) * reach));
    // Candidate directions: a child keeps its bifurcation angle and rolls about the parent axis;
    // a trunk tilts by 25 degrees around its nominal direction.
    std::vector<V3> cands;
    if (parent >= 0) {
      for (double roll : {0, 30, -30, 60, -60, 90, -90, 135, -135, 180})
        cands.push_back(normalized(rotate(nominal, parent_dir, roll * kPi / 180)));
    } else {
      cands.push_back(nominal);
      V3 perp = cross(nominal, V3{0, 0, 1});
      perp = normalized(dot(perp, perp) < 1e-12 ? V3{1, 0, 0} : perp);
      for (double tilt : {20.0, 40.0}) {
        const V3 tilted = rotate(nominal, perp, tilt * kPi / 180);
        for (int roll = 0; roll < 8; ++roll) cands.push_back(normalized(rotate(tilted, nominal, roll * kPi / 4)));
      }
    }
    V3 end_pt{0, 0, 0}, dir{0, 0, 0};
    bool placed = false;
    for (int attempt = 0; attempt < 3 && !placed; ++attempt) {
      const double l = len * (attempt == 0 ? 1.0 : attempt == 1 ? 0.7 : 0.5);
      for (const V3& d : cands) {
        const V3 e = add(start, mul(d, l));
        if (lung_value(side_, e, r + kVesselLungMarginMm) > 1.0) continue;
        if (!clear_of_airways(start, e, r)) continue;
        end_pt = e, dir = d, placed = true;
        break;
      }
    }
    if (!placed) {
      // Blocked (next to a bronchus or the lung boundary): serve the two halves of the territory
      // by thinner branches from the same point, so that no lung region is left without vessels.
      if (n < size_t(2 * kPointsPerTerminal)) return;
      const size_t cut = split(begin, end, c, nullptr);
      grow(start, nominal, parent_dir, begin, cut, parent, generation);
      grow(start, nominal, parent_dir, cut, end, parent, generation);
      return;
    }
    PhantomVessel v;
    v.parent = parent;
    v.generation = generation;
    v.radius_mm = r;
    v.a_mm = start;
    v.b_mm = end_pt;
    const int32_t id = int32_t(out_->size());
    out_->push_back(v);
    if (n < size_t(2 * kPointsPerTerminal)) return;  // children would be below r_min: terminal
    V3 axis;
    const size_t cut = split(begin, end, c, &axis);
    const size_t range[2][2] = {{begin, cut}, {cut, end}};
    V3 child_dir[2];
    for (int ch = 0; ch < 2; ++ch) {
      const V3 u = normalized(sub(centroid(range[ch][0], range[ch][1]), end_pt));
      const double cosang = std::max(-1.0, std::min(1.0, dot(u, dir)));
      // Bifurcation angle toward the child's territory, limited to 20..50 degrees.
      const double ang = std::min(50.0, std::max(20.0, std::acos(cosang) * 180 / kPi + rng_.range(-5, 5)));
      V3 ax = cross(dir, u);
      if (dot(ax, ax) < 1e-12) ax = cross(dir, ch == 0 ? axis : mul(axis, -1));
      if (dot(ax, ax) < 1e-12) ax = cross(dir, std::fabs(dir[0]) < 0.9 ? V3{1, 0, 0} : V3{0, 1, 0});
      child_dir[ch] = normalized(rotate(dir, normalized(ax), ang * kPi / 180));
    }
    for (int ch = 0; ch < 2; ++ch)
      grow(end_pt, child_dir[ch], dir, range[ch][0], range[ch][1], id, generation + 1);
  }

  int side_;
  double r_min_;
  std::vector<PhantomVessel>* out_;
  Rng rng_;
  std::vector<AirwaySegment> segs_;
  V3 main_bronchus_end_{0, 0, 0};
  std::vector<V3> pts_;
  std::vector<uint32_t> idx_;
};

void build_vascular_tree(const PhantomParams& params, const std::vector<Node>& airways, int side,
                         std::vector<PhantomVessel>* out) {
  VascularBuilder b(params, airways, side, out);
  b.build(params.vessel_roots);
}

// Builds the tree breadth-first so that ids are in generation order (parents before children).
// Only the seed and the anatomical parameters are used: the tree is independent of the grid.
Anatomy build_anatomy(const PhantomParams& params, double top_z) {
  Anatomy an;
  Rng rng(params.seed, 1);
  const double r0 = params.trachea_radius_mm;

  Node trachea;
  trachea.branch.id = 0;
  trachea.branch.parent = -1;
  trachea.branch.generation = 0;
  trachea.branch.radius_mm = r0;
  trachea.branch.wall_mm = wall_for(r0);
  // The trachea runs slightly posterior as it descends (as in a real thorax).
  trachea.branch.centreline_mm = {V3{0, -2, top_z}, V3{0, 0, 0.5 * (top_z + kCarinaZ)}, V3{0, 4, kCarinaZ}};
  trachea.dir = normalized(sub(trachea.branch.centreline_mm[2], trachea.branch.centreline_mm[1]));
  trachea.normal = {0, 1, 0};  // the main bronchi branch in the coronal plane
  trachea.wall_hu = rng.range(20, 60);
  an.nodes.push_back(trachea);

  // Main bronchi: right steeper and shorter, left more horizontal and longer (as in adults).
  {
    const V3 carina = trachea.branch.centreline_mm.back();
    const double angle_r = (28 + rng.range(-3, 3)) * kPi / 180, angle_l = (45 + rng.range(-3, 3)) * kPi / 180;
    const double rr = r0 * rng.range(0.76, 0.80), rl = r0 * rng.range(0.70, 0.74);
    const V3 dr = normalized(V3{-std::sin(angle_r), 0.08, -std::cos(angle_r)});
    const V3 dl = normalized(V3{std::sin(angle_l), 0.08, -std::cos(angle_l)});
    const double lr = 4.5 * rr, ll = 5.5 * rl;
    for (int s = 0; s < 2; ++s) {
      Node m;
      m.branch.id = int32_t(an.nodes.size());
      m.branch.parent = 0;
      m.branch.generation = 1;
      m.branch.radius_mm = s == 0 ? rr : rl;
      m.branch.wall_mm = wall_for(m.branch.radius_mm);
      m.dir = s == 0 ? dr : dl;
      m.side = s == 0 ? -1 : 1;
      m.branch.centreline_mm = {carina, add(carina, mul(m.dir, s == 0 ? lr : ll))};
      m.normal = rotate(V3{0, 1, 0}, m.dir, (90 + rng.range(-20, 20)) * kPi / 180);
      m.wall_hu = rng.range(20, 60);
      an.nodes.push_back(m);
    }
  }

  for (size_t q = 1; q < an.nodes.size(); ++q) {
    if (an.nodes[q].branch.generation >= params.generations) continue;
    const Node parent = an.nodes[q];  // copy: nodes grows below
    const V3 start = parent.branch.centreline_mm.back();
    // In-plane direction perpendicular to the parent axis.
    V3 u = cross(parent.normal, parent.dir);
    if (dot(u, u) < 1e-12) u = cross(V3{1, 0, 0}, parent.dir);
    u = normalized(u);
    // Major child: larger, smaller angle; minor child: smaller, larger angle (flow-split rule).
    const double ratio[2] = {rng.range(0.80, 0.88), rng.range(0.70, 0.80)};
    const double angle[2] = {rng.range(25, 33) * kPi / 180, rng.range(33, 45) * kPi / 180};
    const double len_factor[2] = {rng.range(2.6, 3.4), rng.range(2.6, 3.4)};
    const double child_roll = (90 + rng.range(-25, 25)) * kPi / 180;
    const double hu[2] = {rng.range(20, 60), rng.range(20, 60)};
    const int first = rng.next() & 1 ? 1 : 0;  // which side of the plane the major child takes
    int32_t sibling = -1;
    for (int c = 0; c < 2; ++c) {
      const double r = parent.branch.radius_mm * ratio[c];
      if (r < params.min_radius_mm) continue;
      const double w = wall_for(r);
      const double len = len_factor[c] * r;
      const double sign = (c == first) ? 1.0 : -1.0;
      const V3 nominal = normalized(add(mul(parent.dir, std::cos(angle[c])), mul(u, sign * std::sin(angle[c]))));
      // Try the nominal direction, then rolls about the parent axis, then a shorter branch.
      static const double kRolls[] = {0, 30, -30, 60, -60, 90, -90, 120, -120, 150, -150, 180};
      bool placed = false;
      for (int attempt = 0; attempt < 2 && !placed; ++attempt) {
        const double l = attempt == 0 ? len : 0.7 * len;
        for (double roll : kRolls) {
          const V3 d = normalized(rotate(nominal, parent.dir, roll * kPi / 180));
          const V3 end = add(start, mul(d, l));
          if (!candidate_ok(an.nodes, parent.branch.id, sibling, parent.side, parent.branch.generation + 1, start,
                            end, r + w)) continue;
          Node n;
          n.branch.id = int32_t(an.nodes.size());
          n.branch.parent = parent.branch.id;
          n.branch.generation = parent.branch.generation + 1;
          n.branch.radius_mm = r;
          n.branch.wall_mm = w;
          n.branch.centreline_mm = {start, end};
          n.dir = d;
          n.side = parent.side;
          n.normal = normalized(rotate(parent.normal, d, child_roll));
          n.wall_hu = hu[c];
          sibling = n.branch.id;
          an.nodes.push_back(n);
          placed = true;
          break;
        }
      }
    }
  }

  // Pulmonary arteries: one vessel beside each bronchus from generation 1, continuous from the
  // parent's vessel, on the side of the branch's own plane normal.
  if (params.vessels) {
    std::vector<int32_t> artery_of(an.nodes.size(), -1);
    for (const Node& n : an.nodes) {
      if (n.branch.generation < 1) continue;
      V3 o = sub(n.normal, mul(n.dir, dot(n.normal, n.dir)));
      o = normalized(dot(o, o) < 1e-12 ? cross(n.dir, V3{0, 0, 1}) : o);
      PhantomVessel v;
      v.radius_mm = 0.8 * n.branch.radius_mm;
      v.beside_bronchus = true;
      const double off = n.branch.radius_mm + n.branch.wall_mm + v.radius_mm + 0.8;
      const int32_t pa = artery_of[size_t(n.branch.parent)];
      v.parent = pa;
      v.generation = pa >= 0 ? an.vessels[size_t(pa)].generation + 1 : 0;
      v.a_mm = pa >= 0 ? an.vessels[size_t(pa)].b_mm : add(n.branch.centreline_mm.front(), mul(o, off));
      v.b_mm = add(n.branch.centreline_mm.back(), mul(o, off));
      artery_of[size_t(n.branch.id)] = int32_t(an.vessels.size());
      an.vessels.push_back(v);
    }
    if (params.vessel_density > 0)
      for (int side = -1; side <= 1; side += 2) build_vascular_tree(params, an.nodes, side, &an.vessels);
  }
  return an;
}

// ---- Rasterization ------------------------------------------------------------------------------

// Calls fn(voxel_index) for every voxel whose centre is within radius of segment ab (world mm),
// visiting only the capsule's bounding box in index space.
template <typename Fn>
void for_each_in_capsule(const VolumeGeometry& g, const V3& a, const V3& b, double radius, Fn&& fn) {
  double lo[3] = {1e300, 1e300, 1e300}, hi[3] = {-1e300, -1e300, -1e300};
  for (int c = 0; c < 8; ++c) {
    const double w[3] = {((c & 1) ? std::max(a[0], b[0]) + radius : std::min(a[0], b[0]) - radius),
                         ((c & 2) ? std::max(a[1], b[1]) + radius : std::min(a[1], b[1]) - radius),
                         ((c & 4) ? std::max(a[2], b[2]) + radius : std::min(a[2], b[2]) - radius)};
    double ijk[3];
    if (!g.world_to_index(w, ijk)) return;
    for (int d = 0; d < 3; ++d) lo[d] = std::min(lo[d], ijk[d]), hi[d] = std::max(hi[d], ijk[d]);
  }
  int64_t i0[3], i1[3];
  for (int d = 0; d < 3; ++d) {
    i0[d] = std::max<int64_t>(0, int64_t(std::floor(lo[d])));
    i1[d] = std::min<int64_t>(g.dims[d] - 1, int64_t(std::ceil(hi[d])));
    if (i0[d] > i1[d]) return;
  }
  const V3 ab = sub(b, a);
  const double l2 = dot(ab, ab);
  const double r2 = radius * radius;
  const V3 step{g.direction[0] * g.spacing[0], g.direction[3] * g.spacing[0], g.direction[6] * g.spacing[0]};
  const uint64_t nx = uint64_t(g.dims[0]), nxy = nx * uint64_t(g.dims[1]);
  for (int64_t k = i0[2]; k <= i1[2]; ++k) {
    for (int64_t j = i0[1]; j <= i1[1]; ++j) {
      const double ijk[3] = {double(i0[0]), double(j), double(k)};
      double w0[3];
      g.index_to_world(ijk, w0);
      V3 ap{w0[0] - a[0], w0[1] - a[1], w0[2] - a[2]};
      const uint64_t row = uint64_t(k) * nxy + uint64_t(j) * nx;
      for (int64_t i = i0[0]; i <= i1[0]; ++i, ap = add(ap, step)) {
        double t = l2 > 0 ? dot(ap, ab) / l2 : 0.0;
        t = t < 0 ? 0 : (t > 1 ? 1 : t);
        const double dx = ap[0] - ab[0] * t, dy = ap[1] - ab[1] * t, dz = ap[2] - ab[2] * t;
        if (dx * dx + dy * dy + dz * dz <= r2) fn(row + uint64_t(i));
      }
    }
  }
}

template <typename Fn>
void for_each_in_polyline(const VolumeGeometry& g, const std::vector<V3>& line, double radius, Fn&& fn) {
  for (size_t s = 0; s + 1 < line.size(); ++s) for_each_in_capsule(g, line[s], line[s + 1], radius, fn);
}

inline int16_t to_i16(double v) {
  const double r = std::nearbyint(v);
  return int16_t(r < -1024 ? -1024 : (r > 3071 ? 3071 : r));
}

// Value noise on a lattice of the given pitch (mm), values in [-1, 1], smoothstep interpolation.
// For a row at fixed (y, z) the (y, z) interpolation is done once per lattice column.
struct ValueNoise {
  uint64_t seed;
  double pitch;
  double lattice(int64_t ix, int64_t iy, int64_t iz) const {
    const uint64_t h = mix64(seed ^ (uint64_t(ix + 4096) * 0x9E3779B97F4A7C15ull) ^
                             (uint64_t(iy + 4096) * 0xC2B2AE3D27D4EB4Full) ^
                             (uint64_t(iz + 4096) * 0x165667B19E3779F9ull));
    return double(h >> 11) * (2.0 / 9007199254740992.0) - 1.0;
  }
  static double smooth(double f) { return f * f * (3 - 2 * f); }
  // Fills col[c] for lattice x indices ix0 .. ix0 + count - 1 at (y, z).
  void row(double y, double z, int64_t ix0, int64_t count, std::vector<double>* col) const {
    const double fy = y / pitch, fz = z / pitch;
    const int64_t iy = int64_t(std::floor(fy)), iz = int64_t(std::floor(fz));
    const double ty = smooth(fy - double(iy)), tz = smooth(fz - double(iz));
    col->resize(size_t(count));
    for (int64_t c = 0; c < count; ++c) {
      const int64_t ix = ix0 + c;
      const double v00 = lattice(ix, iy, iz), v10 = lattice(ix, iy + 1, iz);
      const double v01 = lattice(ix, iy, iz + 1), v11 = lattice(ix, iy + 1, iz + 1);
      (*col)[size_t(c)] = (v00 * (1 - ty) + v10 * ty) * (1 - tz) + (v01 * (1 - ty) + v11 * ty) * tz;
    }
  }
};

// Row span [i_lo, i_hi] of voxel centres whose x lies within [x_lo, x_hi]; false when empty.
bool x_span(const VolumeGeometry& g, double x_lo, double x_hi, int64_t* i_lo, int64_t* i_hi) {
  const double a = (x_lo - g.origin[0]) / g.spacing[0], b = (x_hi - g.origin[0]) / g.spacing[0];
  *i_lo = std::max<int64_t>(0, int64_t(std::ceil(a)));
  *i_hi = std::min<int64_t>(g.dims[0] - 1, int64_t(std::floor(b)));
  return *i_lo <= *i_hi;
}

std::vector<float> gaussian_kernel(double sigma) {
  const int radius = std::max(1, int(std::ceil(3.0 * sigma)));
  std::vector<float> k(size_t(2 * radius + 1));
  double sum = 0;
  for (int t = -radius; t <= radius; ++t) sum += (k[size_t(t + radius)] = float(std::exp(-0.5 * t * t / (sigma * sigma))));
  for (float& v : k) v = float(v / sum);
  return k;
}

// Blurs n values spaced by `stride` floats in src into dst (same layout), edges replicated.
// The inner loop runs over `width` contiguous lanes so that rows or slices blur together.
void blur_lanes(const float* src, float* dst, int64_t n, int64_t stride, int64_t width,
                const std::vector<float>& kern) {
  const int64_t radius = int64_t(kern.size() / 2);
  for (int64_t p = 0; p < n; ++p) {
    float* out = dst + p * stride;
    for (int64_t x = 0; x < width; ++x) out[x] = 0;
    for (int64_t t = -radius; t <= radius; ++t) {
      const int64_t q = std::min(n - 1, std::max<int64_t>(0, p + t));
      const float w = kern[size_t(t + radius)];
      const float* in = src + q * stride;
      for (int64_t x = 0; x < width; ++x) out[x] += w * in[x];
    }
  }
}

// Separable Gaussian blur of the int16 volume in place: x and y per slice through a float slice,
// then z per row j through a float block of (dims[2] x dims[0]) values.
void blur_volume(const VolumeGeometry& g, const double sigma_vox, int16_t* vol) {
  const int64_t nx = g.dims[0], ny = g.dims[1], nz = g.dims[2];
  const std::vector<float> kern = gaussian_kernel(sigma_vox);
  const int64_t radius = int64_t(kern.size() / 2);
  std::vector<float> a(size_t(nx * ny)), b(size_t(nx * ny));
  std::vector<float> line(size_t(nx + 2 * radius));
  for (int64_t k = 0; k < nz; ++k) {
    int16_t* s = vol + k * nx * ny;
    for (int64_t v = 0; v < nx * ny; ++v) a[size_t(v)] = s[v];
    // x: per row through a padded line (replicated edges).
    for (int64_t j = 0; j < ny; ++j) {
      const float* in = a.data() + j * nx;
      for (int64_t i = 0; i < nx + 2 * radius; ++i) line[size_t(i)] = in[std::min(nx - 1, std::max<int64_t>(0, i - radius))];
      float* out = b.data() + j * nx;
      for (int64_t i = 0; i < nx; ++i) {
        float acc = 0;
        for (int64_t t = 0; t <= 2 * radius; ++t) acc += kern[size_t(t)] * line[size_t(i + t)];
        out[i] = acc;
      }
    }
    blur_lanes(b.data(), a.data(), ny, nx, nx, kern);  // y
    for (int64_t v = 0; v < nx * ny; ++v) s[v] = int16_t(std::nearbyint(a[size_t(v)]));
  }
  std::vector<float> c(size_t(nx * nz)), d(size_t(nx * nz));
  for (int64_t j = 0; j < ny; ++j) {
    for (int64_t k = 0; k < nz; ++k) {
      const int16_t* row = vol + (k * ny + j) * nx;
      for (int64_t i = 0; i < nx; ++i) c[size_t(k * nx + i)] = row[i];
    }
    blur_lanes(c.data(), d.data(), nz, nx, nx, kern);  // z
    for (int64_t k = 0; k < nz; ++k) {
      int16_t* row = vol + (k * ny + j) * nx;
      for (int64_t i = 0; i < nx; ++i) row[i] = int16_t(std::nearbyint(d[size_t(k * nx + i)]));
    }
  }
}

void paint(const PhantomParams& params, const VolumeGeometry& g, const Anatomy& an,
           const PhantomTruth& truth, int16_t* vol) {
  const int64_t nx = g.dims[0], ny = g.dims[1], nz = g.dims[2];
  const uint64_t nxy = uint64_t(nx) * uint64_t(ny);
  std::fill(vol, vol + nxy * uint64_t(nz), int16_t(kHuAir));
  const ValueNoise tex[2] = {{mix64(params.seed * 31 + 2), 11.0}, {mix64(params.seed * 31 + 3), 3.8}};
  const double amp[2] = {0.65 * params.lung_texture_hu, 0.35 * params.lung_texture_hu};
  std::vector<double> col[2];
  for (int64_t k = 0; k < nz; ++k) {
    const double z = g.origin[2] + g.spacing[2] * double(k);
    for (int64_t j = 0; j < ny; ++j) {
      const double y = g.origin[1] + g.spacing[1] * double(j);
      int16_t* row = vol + uint64_t(k) * nxy + uint64_t(j) * uint64_t(nx);
      int64_t lo, hi;
      const double by = (y - kBodyCy) / kBodyAy;
      if (by * by >= 1) continue;
      const double bx = kBodyAx * std::sqrt(1 - by * by);
      if (x_span(g, -bx, bx, &lo, &hi)) std::fill(row + lo, row + hi + 1, int16_t(kHuTissue));
      const double fy = (y - kFatCy) / kFatAy;
      if (z >= kFatBottomZ && fy * fy < 1) {
        const double fx = kFatAx * std::sqrt(1 - fy * fy);
        if (x_span(g, -fx, fx, &lo, &hi)) std::fill(row + lo, row + hi + 1, int16_t(kHuFat));
      }
      const double ly = (y - kLungCy) / kLungAy, lz = (z - kLungCz) / kLungAz;
      const double l2 = 1 - ly * ly - lz * lz;
      if (l2 <= 0) continue;
      const double lx = kLungAx * std::sqrt(l2);
      for (int side = -1; side <= 1; side += 2) {
        if (!x_span(g, side * kLungCx - lx, side * kLungCx + lx, &lo, &hi)) continue;
        // Texture: per octave, interpolate the lattice in (y, z) once per lattice column.
        int64_t ix0[2];
        for (int o = 0; o < 2; ++o) {
          const double x_lo = g.origin[0] + g.spacing[0] * double(lo), x_hi = g.origin[0] + g.spacing[0] * double(hi);
          ix0[o] = int64_t(std::floor(x_lo / tex[o].pitch));
          tex[o].row(y, z, ix0[o], int64_t(std::floor(x_hi / tex[o].pitch)) - ix0[o] + 2, &col[o]);
        }
        for (int64_t i = lo; i <= hi; ++i) {
          const double x = g.origin[0] + g.spacing[0] * double(i);
          double v = kHuLung;
          for (int o = 0; o < 2; ++o) {
            const double fx = x / tex[o].pitch;
            const int64_t ix = int64_t(std::floor(fx));
            const double t = ValueNoise::smooth(fx - double(ix));
            const size_t c = size_t(ix - ix0[o]);
            v += amp[o] * (col[o][c] * (1 - t) + col[o][c + 1] * t);
          }
          row[i] = to_i16(v);
        }
      }
    }
  }
  const double zmax = 0.5 * double(nz) * g.spacing[2] + 20;
  for (const PhantomVessel& s : an.vessels)
    for_each_in_capsule(g, s.a_mm, s.b_mm, s.radius_mm, [&](uint64_t v) { vol[v] = int16_t(kHuVessel); });
  if (params.esophagus)
    for_each_in_capsule(g, V3{kEsoX, kEsoY, -zmax}, V3{kEsoX, kEsoY, zmax}, kEsoR,
                        [&](uint64_t v) { vol[v] = int16_t(kHuEso); });
  // Walls of every branch first, then every lumen, so that no wall covers a neighbour's lumen at a
  // junction: the painted lumen is exactly phantom_lumen_mask().
  for (const Node& n : an.nodes) {
    const int16_t w = to_i16(n.wall_hu);
    for_each_in_polyline(g, n.branch.centreline_mm, n.branch.radius_mm + n.branch.wall_mm, [&](uint64_t v) { vol[v] = w; });
  }
  for (const Node& n : an.nodes)
    for_each_in_polyline(g, n.branch.centreline_mm, n.branch.radius_mm, [&](uint64_t v) { vol[v] = int16_t(kHuAir); });
  if (truth.has_esophagus_air)
    for_each_in_capsule(g, truth.esophagus_air_mm[0], truth.esophagus_air_mm[1], truth.esophagus_air_radius_mm,
                        [&](uint64_t v) { vol[v] = int16_t(kHuAir); });
}

Status check_params(const PhantomParams& p) {
  for (int d = 0; d < 3; ++d) {
    AIRTREE_FAIL_IF(p.dims[d] < 8 || p.dims[d] > 4096, StatusCode::kInvalidArgument,
                    "phantom: dims[" + std::to_string(d) + "] = " + std::to_string(p.dims[d]) + " (8..4096)");
    AIRTREE_FAIL_IF(!(std::isfinite(p.spacing[d]) && p.spacing[d] > 0 && p.spacing[d] < 100),
                    StatusCode::kInvalidArgument, "phantom: spacing[" + std::to_string(d) + "] out of range");
  }
  AIRTREE_FAIL_IF(p.generations < 0 || p.generations > 12, StatusCode::kInvalidArgument,
                  "phantom: generations = " + std::to_string(p.generations) + " (0..12)");
  AIRTREE_FAIL_IF(!(p.trachea_radius_mm >= 2 && p.trachea_radius_mm <= 15), StatusCode::kInvalidArgument,
                  "phantom: trachea_radius_mm out of range (2..15)");
  AIRTREE_FAIL_IF(!(p.min_radius_mm > 0), StatusCode::kInvalidArgument, "phantom: min_radius_mm must be > 0");
  AIRTREE_FAIL_IF(!(p.vessel_density >= 0 && p.vessel_density <= 20 && p.vessel_min_radius_mm >= 0.2 &&
                    p.vessel_min_radius_mm <= 5 && p.vessel_roots >= 1 && p.vessel_roots <= 12),
                  StatusCode::kInvalidArgument, "phantom: a vessel parameter is out of range");
  AIRTREE_FAIL_IF(!(p.noise_hu >= 0 && p.noise_hu <= 1000 && p.blur_sigma_vox >= 0 && p.blur_sigma_vox <= 10 &&
                    p.gain_drift >= 0 && p.gain_drift <= 0.5 && p.lung_texture_hu >= 0 && p.lung_texture_hu <= 500),
                  StatusCode::kInvalidArgument, "phantom: an image-effect parameter is out of range");
  return Status::Ok();
}

}  // namespace

PhantomParams phantom_params_for_dims(int64_t nx, int64_t ny, int64_t nz) {
  PhantomParams p;
  const int64_t d[3] = {nx, ny, nz};
  for (int a = 0; a < 3; ++a) {
    p.dims[a] = d[a];
    p.spacing[a] = d[a] > 0 ? kPhantomFieldOfViewMm[a] / double(d[a]) : 1.0;
  }
  return p;
}

std::array<double, 3> phantom_to_ijk(const VolumeGeometry& geometry, const std::array<double, 3>& mm) {
  std::array<double, 3> ijk{0, 0, 0};
  geometry.world_to_index(mm.data(), ijk.data());
  return ijk;
}

Status phantom_geometry(const PhantomParams& params, VolumeGeometry* geometry) {
  AIRTREE_TRY(check_params(params));
  VolumeGeometry g;
  for (int d = 0; d < 3; ++d) {
    g.dims[d] = params.dims[d];
    g.spacing[d] = params.spacing[d];
    g.origin[d] = -0.5 * double(params.dims[d] - 1) * params.spacing[d];
  }
  *geometry = g;
  return Status::Ok();
}

namespace {

void fill_truth(const PhantomParams& params, const VolumeGeometry& g, const Anatomy& an, PhantomTruth* truth) {
  truth->branches.clear();
  for (const Node& n : an.nodes) truth->branches.push_back(n.branch);
  truth->vessels = an.vessels;
  // Slice gain: a slow wave along z (in mm, grid-independent) plus slice-to-slice jitter.
  truth->slice_gain.assign(size_t(g.dims[2]), 1.0f);
  Rng rng(params.seed, 4);
  const double phase = rng.range(0, 2 * kPi);
  for (int64_t k = 0; k < g.dims[2]; ++k) {
    const double z = g.origin[2] + g.spacing[2] * double(k);
    const double wave = std::sin(2 * kPi * 1.3 * z / kPhantomFieldOfViewMm[2] + phase);
    truth->slice_gain[size_t(k)] = float(1.0 + params.gain_drift * (0.7 * wave + 0.3 * rng.range(-1, 1)));
  }
  truth->has_esophagus_air = params.esophagus;
  truth->esophagus_air_mm[0] = {kEsoX, kEsoY, kCarinaZ + 20};
  truth->esophagus_air_mm[1] = {kEsoX, kEsoY, kCarinaZ - 10};
  truth->esophagus_air_radius_mm = params.esophagus ? 3.5 : 0.0;
}

}  // namespace

Status make_phantom_truth(const PhantomParams& params, PhantomTruth* truth, VolumeGeometry* geometry) {
  VolumeGeometry g;
  AIRTREE_TRY(phantom_geometry(params, &g));
  try {
    // The trachea starts on the top face of the field of view, wherever the voxels fall.
    const Anatomy an = build_anatomy(params, 0.5 * double(g.dims[2]) * g.spacing[2]);
    fill_truth(params, g, an, truth);
  } catch (const std::bad_alloc&) {
    return Status::Error(StatusCode::kLimitExceeded, "phantom: out of memory");
  }
  *geometry = g;
  return Status::Ok();
}

Status make_phantom(const PhantomParams& params, std::vector<int16_t>* hu, VolumeGeometry* geometry,
                    PhantomTruth* truth) {
  VolumeGeometry g;
  AIRTREE_TRY(phantom_geometry(params, &g));
  try {
    const Anatomy an = build_anatomy(params, 0.5 * double(g.dims[2]) * g.spacing[2]);
    fill_truth(params, g, an, truth);
    hu->assign(size_t(g.voxel_count()), 0);
    int16_t* vol = hu->data();
    paint(params, g, an, *truth, vol);
    if (params.blur_sigma_vox > 0) blur_volume(g, params.blur_sigma_vox, vol);
    // Gain drift on HU + 1024, then scanner noise (counter-based: voxel v always gets the same
    // draw for a given seed). Sum of four 16-bit uniforms: mean 2, variance 1/3.
    const uint64_t nxy = uint64_t(g.dims[0]) * uint64_t(g.dims[1]);
    const uint64_t noise_seed = mix64(params.seed * 31 + 5);
    const double noise_scale = params.noise_hu * std::sqrt(3.0) / 65536.0;
    for (int64_t k = 0; k < g.dims[2]; ++k) {
      const double gain = truth->slice_gain[size_t(k)];
      int16_t* s = vol + uint64_t(k) * nxy;
      const uint64_t base = uint64_t(k) * nxy;
      for (uint64_t v = 0; v < nxy; ++v) {
        double x = (double(s[v]) + 1024.0) * gain - 1024.0;
        if (params.noise_hu > 0) {
          const uint64_t h = mix64(noise_seed ^ ((base + v) * 0x9E3779B97F4A7C15ull));
          const double sum = double(h & 0xFFFF) + double((h >> 16) & 0xFFFF) + double((h >> 32) & 0xFFFF) +
                             double(h >> 48) - 2.0 * 65535.0;
          x += noise_scale * sum;
        }
        s[v] = to_i16(x);
      }
    }
  } catch (const std::bad_alloc&) {
    hu->clear();
    hu->shrink_to_fit();
    return Status::Error(StatusCode::kLimitExceeded, "phantom: cannot allocate " +
                                                         std::to_string(g.voxel_count() * 2) + " bytes");
  }
  *geometry = g;
  return Status::Ok();
}

Status phantom_lumen_mask(const PhantomTruth& truth, const VolumeGeometry& geometry, std::vector<uint8_t>* mask) {
  for (int d = 0; d < 3; ++d)
    AIRTREE_FAIL_IF(geometry.dims[d] <= 0, StatusCode::kInvalidArgument, "phantom: empty geometry");
  double probe[3];
  const double zero[3] = {0, 0, 0};
  AIRTREE_FAIL_IF(!geometry.world_to_index(zero, probe), StatusCode::kInvalidArgument,
                  "phantom: singular direction matrix");
  try {
    mask->assign(size_t(geometry.voxel_count()), 0);
  } catch (const std::bad_alloc&) {
    return Status::Error(StatusCode::kLimitExceeded, "phantom: cannot allocate the lumen mask");
  }
  uint8_t* m = mask->data();
  for (const PhantomBranch& b : truth.branches)
    for_each_in_polyline(geometry, b.centreline_mm, b.radius_mm, [&](uint64_t v) { m[v] = 1; });
  return Status::Ok();
}

}  // namespace airtree
