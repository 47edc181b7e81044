// Decimation against a naive O(n^2) implementation of the paper's procedure (III-C).
#include <doctest/doctest.h>

#include <algorithm>
#include <numeric>
#include <vector>

#include "airtree/random.h"
#include "airtree/wall_points.h"

using namespace airtree;

namespace {

// The paper's description, literally: all valid; scan by increasing uncertainty; each valid
// point invalidates the others closer than r. Returns kept indices in scan order.
std::vector<size_t> naive(const std::vector<WallPoint>& in, const VolumeGeometry& g, double radius) {
  const double r = radius * g.mean_spacing();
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
      const double ex = px - double(in[j].x) * g.spacing[0], ey = py - double(in[j].y) * g.spacing[1],
                   ez = pz - double(in[j].z) * g.spacing[2];
      if (ex * ex + ey * ey + ez * ez < r * r) valid[j] = 0;
    }
  }
  return kept;
}

bool same_point(const WallPoint& a, const WallPoint& b) {
  return a.x == b.x && a.y == b.y && a.z == b.z && a.uncertainty == b.uncertainty;
}

void compare(const std::vector<WallPoint>& in, const VolumeGeometry& g, double radius) {
  std::vector<WallPoint> out;
  DecimateParams p;
  p.radius = radius;
  REQUIRE(decimate_points(in, g, p, &out).ok());
  const std::vector<size_t> want = naive(in, g, radius);
  REQUIRE(out.size() == want.size());
  for (size_t i = 0; i < want.size(); ++i) REQUIRE(same_point(out[i], in[want[i]]));
}

}  // namespace

TEST_CASE("decimation of random points keeps the same set as the naive scan") {
  VolumeGeometry g;
  g.spacing[0] = 0.7, g.spacing[1] = 0.7, g.spacing[2] = 1.25;  // anisotropic
  Rng rng(99);
  std::vector<WallPoint> in(4000);
  for (WallPoint& w : in) {
    w.x = float(20 * rng.uniform()), w.y = float(20 * rng.uniform()), w.z = float(10 * rng.uniform());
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
  REQUIRE(decimate_points(in, g, DecimateParams{}, &out).ok());
  REQUIRE(out.size() == 2);
  CHECK(out[0].uncertainty == 2);
  CHECK(out[1].uncertainty == 7);
}

TEST_CASE("decimation rejects a non-positive radius and non-finite points") {
  VolumeGeometry g;
  std::vector<WallPoint> in = {{1, 1, 1, 0}}, out;
  DecimateParams p;
  p.radius = 0;
  CHECK(decimate_points(in, g, p, &out).code == StatusCode::kInvalidArgument);
  in[0].y = NAN;
  CHECK(decimate_points(in, g, DecimateParams{}, &out).code == StatusCode::kInvalidArgument);
  std::vector<WallPoint> empty;
  CHECK(decimate_points(empty, g, DecimateParams{}, &out).ok());
  CHECK(out.empty());
}
