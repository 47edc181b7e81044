// rasterize_mesh against analytic insides: a ball, a box with vertices on voxel centres.
#include <doctest/doctest.h>

#include <cmath>

#include "airtree/rasterize.h"
#include "mesh_test_shapes.h"

namespace {
airtree::VolumeGeometry grid(int n) {
  airtree::VolumeGeometry g;
  g.dims[0] = g.dims[1] = g.dims[2] = n;
  return g;
}
}  // namespace

TEST_CASE("a rasterized sphere mesh agrees with the analytic ball") {
  const airtree::VolumeGeometry g = grid(48);
  const double c[3] = {23.3, 22.7, 24.1}, r = 15;
  const airtree::TriMesh m = airtree_test::sphere_mesh(c, r, 64, 128);
  std::vector<uint8_t> mask;
  REQUIRE(airtree::rasterize_mesh(m, g, &mask).ok());
  REQUIRE(mask.size() == 48u * 48u * 48u);
  size_t ball = 0, differ = 0;
  for (int k = 0; k < 48; ++k)
    for (int j = 0; j < 48; ++j)
      for (int i = 0; i < 48; ++i) {
        const double d =
            std::sqrt((i - c[0]) * (i - c[0]) + (j - c[1]) * (j - c[1]) + (k - c[2]) * (k - c[2]));
        const bool in = d < r;
        ball += in;
        differ += in != (mask[i + 48 * (j + 48 * size_t(k))] != 0);
      }
  MESSAGE("ball voxels " << ball << ", differing " << differ);
  CHECK(ball > 14000);
  CHECK(double(differ) <= 0.01 * double(ball));
}

TEST_CASE("a box with vertices on voxel centres follows the half-open tie rule exactly") {
  const airtree::VolumeGeometry g = grid(12);
  const float lo[3] = {2, 3, 4}, hi[3] = {6, 8, 10};
  const airtree::TriMesh m = airtree_test::box_mesh(lo, hi);
  std::vector<uint8_t> mask;
  REQUIRE(airtree::rasterize_mesh(m, g, &mask).ok());
  // Voxel centres on the faces: inside on the lo side for j, k and on the hi side for i
  // (lo < i <= hi, lo <= j, k < hi): 4 x 5 x 6 voxels, each exactly where expected.
  size_t count = 0, wrong = 0;
  for (int k = 0; k < 12; ++k)
    for (int j = 0; j < 12; ++j)
      for (int i = 0; i < 12; ++i) {
        const bool expect = i > 2 && i <= 6 && j >= 3 && j < 8 && k >= 4 && k < 10;
        const bool got = mask[i + 12 * (j + 12 * k)] != 0;
        count += got;
        wrong += got != expect;
      }
  CHECK(count == 4 * 5 * 6);
  CHECK(wrong == 0);
}

TEST_CASE("a mesh partly outside the grid is clipped, an empty mesh gives an empty mask") {
  const airtree::VolumeGeometry g = grid(10);
  const float lo[3] = {-5, -5, -5}, hi[3] = {4.5f, 20, 4.5f};
  std::vector<uint8_t> mask;
  REQUIRE(airtree::rasterize_mesh(airtree_test::box_mesh(lo, hi), g, &mask).ok());
  size_t count = 0;
  for (uint8_t v : mask) count += v;
  CHECK(count == 5 * 10 * 5);
  REQUIRE(airtree::rasterize_mesh(airtree::TriMesh(), g, &mask).ok());
  CHECK(mask.size() == 1000);
  size_t any = 0;
  for (uint8_t v : mask) any += v;
  CHECK(any == 0);
}

TEST_CASE("invalid grids and indices are rejected") {
  airtree::VolumeGeometry g = grid(4);
  airtree::TriMesh m;
  m.vertices = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  m.triangles = {0, 1, 3};
  std::vector<uint8_t> mask;
  CHECK(airtree::rasterize_mesh(m, g, &mask).code == airtree::StatusCode::kInvalidArgument);
  g.dims[1] = 0;
  CHECK(airtree::rasterize_mesh(airtree::TriMesh(), g, &mask).code ==
        airtree::StatusCode::kInvalidArgument);
  g.dims[0] = g.dims[1] = g.dims[2] = 1 << 20;
  CHECK(airtree::rasterize_mesh(airtree::TriMesh(), g, &mask).code ==
        airtree::StatusCode::kLimitExceeded);
}
