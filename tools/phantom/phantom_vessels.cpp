// The pulmonary vascular tree that fills each lung (see phantom.h and the comment below).
#include "phantom_internal.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <new>

namespace airtree {
namespace phantom_detail {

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

constexpr int kPointsPerTerminal = 6;             // k: territory sample points per terminal vessel
constexpr double kVesselAirwayClearanceMm = 1.0;  // beyond the airway wall (tested)
constexpr double kVesselLungMarginMm = 1.0;       // vessel surface to the lung boundary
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
      : side_(side),
        r_min_(params.vessel_min_radius_mm),
        out_(out),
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
    const int64_t terminals =
        std::max<int64_t>(1, int64_t(std::llround(params.vessel_density * kLungVolumeMl)));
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
        const double ang = 2 * kPi * (double(r) + 0.5) / double(roots) +
                           rng_.range(-0.3, 0.3) * (1 + 0.1 * attempt);
        const double dist = rng_.range(14, 20) + 0.7 * attempt;
        const double y = main_bronchus_end_[1] + dist * std::cos(ang);
        const double z = main_bronchus_end_[2] + 1.3 * dist * std::sin(ang);
        const double ly = (y - kLungCy) / kLungAy, lz = (z - kLungCz) / kLungAz;
        const double medial = kLungCx - kLungAx * std::sqrt(std::max(0.0, 1 - ly * ly - lz * lz));
        h = V3{side_ * (medial - 2.0), y, z};
        // Probe: a 5 mm trunk heading laterally into the lung, toward this root's sector.
        const V3 probe = add(
            h, mul(normalized(V3{double(side_), 0.5 * std::cos(ang), 0.8 * std::sin(ang)}), 20.0));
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
    std::stable_sort(order.begin(), order.end(),
                     [&](uint32_t x, uint32_t y) { return owner[x] < owner[y]; });
    idx_ = order;
    size_t begin = 0;
    for (int r = 0; r < roots; ++r) {
      size_t end = begin;
      while (end < idx_.size() && owner[idx_[end]] == r) ++end;
      if (end - begin >= size_t(kPointsPerTerminal)) {
        const V3 c = centroid(begin, end);
        grow(hilum[size_t(r)], normalized(sub(c, hilum[size_t(r)])), V3{0, 0, 0}, begin, end, -1,
             0);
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
      const V3 p{side_ * kLungCx + rng_.range(-1, 1) * (kLungAx - m),
                 kLungCy + rng_.range(-1, 1) * (kLungAy - m),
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
    for (size_t q = 0; q < n; ++q)
      key[q] = {dot(sub(pts_[idx_[begin + q]], c), axis), idx_[begin + q]};
    std::sort(key.begin(), key.end());
    for (size_t q = 0; q < n; ++q) idx_[begin + q] = key[q].second;
    if (axis_out) *axis_out = axis;
    return begin +
           std::max<size_t>(
               1, std::min(n - 1, size_t(std::llround(rng_.range(0.35, 0.65) * double(n)))));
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
        for (int roll = 0; roll < 8; ++roll)
          cands.push_back(normalized(rotate(tilted, nominal, roll * kPi / 4)));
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
      const double ang =
          std::min(50.0, std::max(20.0, std::acos(cosang) * 180 / kPi + rng_.range(-5, 5)));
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

}  // namespace phantom_detail
}  // namespace airtree
