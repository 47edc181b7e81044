// Decimation against a naive O(n^2) implementation of the paper's procedure (III-C).
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <vector>

#include "../engine/src/random.h"
#include "airtree/decimate.h"

using namespace airtree;

namespace {

// The paper's description, literally: all valid; scan by increasing uncertainty; each valid
// point invalidates the others closer than r. Returns kept indices in scan order.
std::vector<size_t> naive(const std::vector<WallPoint>& in, const VolumeGeometry& g, double radius,
                          double feature_fraction = 0, double min_radius_mm = 0) {
  const double r0 = std::max(radius * g.mean_spacing(), min_radius_mm);
  auto r_of = [&](size_t i) { return std::max(r0, feature_fraction * double(in[i].feature_mm)); };
  std::vector<size_t> order(in.size());
  std::iota(order.begin(), order.end(), size_t(0));
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return in[a].uncertainty < in[b].uncertainty; });
  std::vector<uint8_t> valid(in.size(), 1);
  std::vector<size_t> kept;
  for (size_t i : order) {
    if (!valid[i]) continue;
    kept.push_back(i);
    const double px = double(in[i].x) * g.spacing[0], py = double(in[i].y) * g.spacing[1],
                 pz = double(in[i].z) * g.spacing[2];
    for (size_t j = 0; j < in.size(); ++j) {
      if (j == i) continue;
      const double ex = px - double(in[j].x) * g.spacing[0],
                   ey = py - double(in[j].y) * g.spacing[1],
                   ez = pz - double(in[j].z) * g.spacing[2];
      const double r = std::min(r_of(i), r_of(j));
      if (ex * ex + ey * ey + ez * ez < r * r) valid[j] = 0;
    }
  }
  return kept;
}

bool same_point(const WallPoint& a, const WallPoint& b) {
  return a.x == b.x && a.y == b.y && a.z == b.z && a.uncertainty == b.uncertainty;
}

// The oracle's set, with min_radius_mm at the library's default unless given.
size_t compare(const std::vector<WallPoint>& in, const VolumeGeometry& g, double radius,
               double feature_fraction = 0, double min_radius_mm = DecimateParams{}.min_radius_mm) {
  std::vector<WallPoint> out;
  DecimateParams p;
  p.decimate_radius = radius;
  p.feature_fraction = feature_fraction;
  p.min_radius_mm = min_radius_mm;
  REQUIRE(decimate_points(in, g, p, Execution{}, &out).ok());
  const std::vector<size_t> want = naive(in, g, radius, feature_fraction, min_radius_mm);
  REQUIRE(out.size() == want.size());
  for (size_t i = 0; i < want.size(); ++i) REQUIRE(same_point(out[i], in[want[i]]));
  return out.size();
}

}  // namespace

TEST_CASE("decimation of random points keeps the same set as the naive scan") {
  VolumeGeometry g;
  g.spacing[0] = 0.7, g.spacing[1] = 0.7, g.spacing[2] = 1.25;  // anisotropic
  Rng rng(99);
  std::vector<WallPoint> in(4000);
  for (WallPoint& w : in) {
    w.x = float(20 * rng.uniform()), w.y = float(20 * rng.uniform()),
    w.z = float(10 * rng.uniform());
    w.uncertainty = float(rng.next_u64() % 50);  // many ties: stable order by index matters
  }
  compare(in, g, 1.0 / 3.0);
  compare(in, g, 1.0);
  compare(in, g, 2.5);
}

TEST_CASE("decimation of duplicated and lattice points keeps the same set as the naive scan") {
  VolumeGeometry g;
  std::vector<WallPoint> in;
  Rng rng(5);
  for (int z = 0; z < 8; ++z)
    for (int y = 0; y < 8; ++y)
      for (int x = 0; x < 8; ++x)
        for (int dup = 0; dup < 2; ++dup)
          in.push_back(WallPoint{x * 0.5f, y * 0.5f, z * 0.5f, float(rng.next_u64() % 4)});
  // Lattice step 0.5: radius 0.5 keeps neighbours at exactly 0.5 (strictly closer is dropped).
  compare(in, g, 0.5);
  compare(in, g, 0.5001);
  compare(in, g, 1.0 / 3.0);
  // Negative coordinates (cells below zero).
  for (WallPoint& w : in) w.x -= 3.0f, w.z -= 2.1f;
  compare(in, g, 0.7);
}

TEST_CASE("decimation keeps the lowest-uncertainty point of a tight cluster") {
  VolumeGeometry g;
  std::vector<WallPoint> in = {{1, 1, 1, 5}, {1.1f, 1, 1, 2}, {1, 1.05f, 1, 9}, {3, 3, 3, 7}};
  std::vector<WallPoint> out;
  REQUIRE(decimate_points(in, g, DecimateParams{}, Execution{}, &out).ok());
  REQUIRE(out.size() == 2);
  CHECK(out[0].uncertainty == 2);
  CHECK(out[1].uncertainty == 7);
}

TEST_CASE("decimation rejects a non-positive radius and non-finite points") {
  VolumeGeometry g;
  std::vector<WallPoint> in = {{1, 1, 1, 0}}, out;
  DecimateParams p;
  p.decimate_radius = 0;
  CHECK(decimate_points(in, g, p, Execution{}, &out).code == StatusCode::kInvalidArgument);
  in[0].y = NAN;
  CHECK(decimate_points(in, g, DecimateParams{}, Execution{}, &out).code ==
        StatusCode::kInvalidArgument);
  std::vector<WallPoint> empty;
  CHECK(decimate_points(empty, g, DecimateParams{}, Execution{}, &out).ok());
  CHECK(out.empty());
}

TEST_CASE("decimation by local feature size keeps the same set as the naive scan") {
  VolumeGeometry g;
  g.spacing[0] = 0.7, g.spacing[1] = 0.7, g.spacing[2] = 1.25;
  Rng rng(17);
  std::vector<WallPoint> in(5000);
  for (size_t i = 0; i < in.size(); ++i) {
    WallPoint& w = in[i];
    w.x = float(30 * rng.uniform()), w.y = float(30 * rng.uniform()),
    w.z = float(15 * rng.uniform());
    w.uncertainty = float(rng.next_u64() % 40);
    // Feature sizes from 0 to 40 mm spanning several radius classes, some exactly on a class
    // boundary (0.1 * 2.667 mm = the grid radius 0.2667 mm times 1).
    const uint64_t kind = rng.next_u64() % 4;
    w.feature_mm = kind == 0   ? 0.0f
                   : kind == 1 ? 2.6666667f
                               : float(40 * rng.uniform() * rng.uniform());
  }
  for (double ff : {0.05, 0.1, 0.3, 1.0}) {
    CAPTURE(ff);
    compare(in, g, 1.0 / 3.0, ff);
  }
  // feature_fraction 0 ignores the feature sizes: the paper's rule.
  compare(in, g, 1.0 / 3.0, 0.0);
  std::vector<WallPoint> out_paper, out_zero;
  DecimateParams p0;
  p0.feature_fraction = 0;
  REQUIRE(decimate_points(in, g, p0, Execution{}, &out_paper).ok());
  std::vector<WallPoint> flat = in;
  for (WallPoint& w : flat) w.feature_mm = 0;
  REQUIRE(decimate_points(flat, g, DecimateParams{}, Execution{}, &out_zero).ok());
  CHECK(out_paper.size() == out_zero.size());
  // ... and a positive fraction really thins the set (the comparisons above are not vacuous).
  std::vector<WallPoint> out_ff;
  DecimateParams p3;
  p3.feature_fraction = 0.3;
  REQUIRE(decimate_points(in, g, p3, Execution{}, &out_ff).ok());
  CHECK(out_ff.size() < out_paper.size() * 9 / 10);
}

TEST_CASE("on fine voxels the least radius in mm decides, as in the naive scan") {
  VolumeGeometry g;
  g.spacing[0] = 0.39, g.spacing[1] = 0.35, g.spacing[2] = 0.5;  // grid radius 0.138 mm
  Rng rng(23);
  std::vector<WallPoint> in(5000);
  for (WallPoint& w : in) {
    w.x = float(10 * rng.uniform()), w.y = float(10 * rng.uniform()),
    w.z = float(6 * rng.uniform());  // about 0.2 mm apart
    w.uncertainty = float(rng.next_u64() % 40);
    w.feature_mm = float(6 * rng.uniform());
  }
  const size_t grid = compare(in, g, 1.0 / 3.0, 0.1, 0.0);  // the paper's radius (and features)
  const size_t floor25 = compare(in, g, 1.0 / 3.0, 0.1, 0.25);
  const size_t floor40 = compare(in, g, 1.0 / 3.0, 0.1, 0.4);
  CHECK(floor25 < grid * 8 / 10);  // the floor really thins the set
  CHECK(floor40 < floor25);
  // Below the grid radius the floor changes nothing.
  CHECK(compare(in, g, 1.0, 0.1, 0.25) == compare(in, g, 1.0, 0.1, 0.0));
  DecimateParams bad;
  bad.min_radius_mm = -1;
  std::vector<WallPoint> out;
  CHECK(decimate_points(in, g, bad, Execution{}, &out).code == StatusCode::kInvalidArgument);
  bad.min_radius_mm = NAN;
  CHECK(decimate_points(in, g, bad, Execution{}, &out).code == StatusCode::kInvalidArgument);
}

TEST_CASE("a wide-lumen point thins its neighbourhood but never a thin branch's own samples") {
  VolumeGeometry g;  // 1 mm voxels: grid radius 1/3 mm
  DecimateParams p;
  p.feature_fraction = 0.1;
  // u: kept first (lowest uncertainty), shot from a 20 mm lumen: r_u = 2 mm.
  // a: 1 mm from u, also from the wide lumen: removed. b: 1 mm from u but from a 2 mm branch
  // (r_b = 1/3 mm): kept. c: 0.2 mm from b, same thin branch: removed by b.
  std::vector<WallPoint> in = {
      {10, 10, 10, 0, 20}, {11, 10, 10, 1, 20}, {10, 11, 10, 2, 2}, {10, 11.2f, 10, 3, 2}};
  std::vector<WallPoint> out;
  REQUIRE(decimate_points(in, g, p, Execution{}, &out).ok());
  REQUIRE(out.size() == 2);
  CHECK(out[0].uncertainty == 0);
  CHECK(out[1].uncertainty == 2);
}

TEST_CASE("decimation rejects a negative feature fraction and non-finite feature sizes") {
  VolumeGeometry g;
  std::vector<WallPoint> in = {{1, 1, 1, 0, 1}}, out;
  DecimateParams p;
  p.feature_fraction = -1;
  CHECK(decimate_points(in, g, p, Execution{}, &out).code == StatusCode::kInvalidArgument);
  in[0].feature_mm = INFINITY;
  CHECK(decimate_points(in, g, DecimateParams{}, Execution{}, &out).code ==
        StatusCode::kInvalidArgument);
  in[0].feature_mm = -2;
  CHECK(decimate_points(in, g, DecimateParams{}, Execution{}, &out).code ==
        StatusCode::kInvalidArgument);
  // Coordinates: up to 2^20 grid radii (1 mm voxels: radius 1/3 mm) from the origin, even with
  // feature sizes that put points in coarse radius classes.
  in = {{1e5f, 1, 1, 0, 50}, {-1e5f, 2, 2, 1, 0}};
  REQUIRE(decimate_points(in, g, DecimateParams{}, Execution{}, &out).ok());
  CHECK(out.size() == 2);
  in[1].x = -4e5f;  // 1.2 M radii
  CHECK(decimate_points(in, g, DecimateParams{}, Execution{}, &out).code ==
        StatusCode::kInvalidArgument);
}
