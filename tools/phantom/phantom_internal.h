// Internal to the phantom library: vector math, the seeded generator, the anatomy constants and
// the structures the anatomy (phantom_anatomy.cpp), the vessels (phantom_vessels.cpp) and the
// voxel rendering (phantom_render.cpp) share.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include "phantom/phantom.h"

namespace airtree {
namespace phantom_detail {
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
  explicit Rng(uint64_t seed, uint64_t stream)
      : state(mix64(seed * 0x9E3779B97F4A7C15ull + stream)) {}
  uint64_t next() { return mix64(state += 0x9E3779B97F4A7C15ull); }
  double uniform() { return double(next() >> 11) * (1.0 / 9007199254740992.0); }
  double range(double lo, double hi) { return lo + (hi - lo) * uniform(); }
};

// ---- Anatomy (mm, world centred on the field of view) ------------------------------------------

constexpr double kBodyAx = 92, kBodyAy = 76, kBodyCy = 4;  // elliptic body (all z)
constexpr double kLungCx = 46, kLungCy = 4, kLungCz = -2;  // lungs at x = -46 (right), +46 (left)
constexpr double kLungAx = 33, kLungAy = 60, kLungAz = 90;
constexpr double kFatAx = 27, kFatAy = 30, kFatCy = 12;  // mediastinal fat, above kFatBottomZ
constexpr double kCarinaZ = 25;
constexpr double kFatBottomZ = kCarinaZ - 15;
constexpr double kEsoX = 6, kEsoY = 20, kEsoR = 7;  // esophagus: vertical tube
// Densities (DESIGN.md, "Small airways"): inflated parenchyma about -850 HU, airway wall and
// vessels -100..+50 HU before blur.
constexpr double kHuAir = -1000, kHuTissue = 40, kHuFat = -90, kHuLung = -850, kHuEso = 45;
constexpr double kHuWallMin = -100, kHuWallMax = 50;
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

double lung_value(int side, const V3& p, double margin);

// Ericson, Real-Time Collision Detection 5.1.9: distance between segments p1q1 and p2q2.
double segment_segment_distance(const V3& p1, const V3& q1, const V3& p2, const V3& q2);

// The pulmonary vascular tree of one lung (side -1 right, +1 left), appended to out.
void build_vascular_tree(const PhantomParams& params, const std::vector<Node>& airways, int side,
                         std::vector<PhantomVessel>* out);

// The airway tree and its vessels (mm, independent of the grid); top_z is the top face.
Anatomy build_anatomy(const PhantomParams& params, double top_z);

// The truth derived from the anatomy (branches, vessels, slice gains, esophageal air).
void fill_truth(const PhantomParams& params, const VolumeGeometry& g, const Anatomy& an,
                PhantomTruth* truth);

// ---- Rasterization ------------------------------------------------------------------------------

// Calls fn(voxel_index) for every voxel whose centre is within radius of segment ab (world mm),
// visiting only the capsule's bounding box in index space.
template <typename Fn>
void for_each_in_capsule(const VolumeGeometry& g, const V3& a, const V3& b, double radius,
                         Fn&& fn) {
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
  const V3 step{g.direction[0] * g.spacing[0], g.direction[3] * g.spacing[0],
                g.direction[6] * g.spacing[0]};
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
void for_each_in_polyline(const VolumeGeometry& g, const std::vector<V3>& line, double radius,
                          Fn&& fn) {
  for (size_t s = 0; s + 1 < line.size(); ++s)
    for_each_in_capsule(g, line[s], line[s + 1], radius, fn);
}

inline int16_t to_i16(double v) {
  const double r = std::nearbyint(v);
  return int16_t(r < -1024 ? -1024 : (r > 3071 ? 3071 : r));
}

// Value noise on a lattice of the given pitch (mm), values in [-1, 1], smoothstep interpolation.

}  // namespace phantom_detail
}  // namespace airtree
