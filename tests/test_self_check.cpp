// The self-check: every rule refuses the shape it is meant for, with its reason, and passes an
// airway-like tube; the image classes are checked against a from-scratch count.
#include <doctest/doctest.h>

#include <cmath>
#include <string>
#include <vector>

#include "airtree/mesh_stats.h"
#include "airtree/rasterize.h"
#include "airtree/self_check.h"
#include "e2e_util.h"
#include "mesh_test_shapes.h"

using namespace airtree;

namespace {

// A 60 x 60 x 60 volume of 1 mm voxels: tissue (40 HU) everywhere but where `air` says -1000 HU.
template <typename Air>
airtree_test::MemoryVolume make_volume(Air air) {
  airtree_test::MemoryVolume v;
  VolumeGeometry g;
  g.dims[0] = g.dims[1] = g.dims[2] = 60;
  v.voxels.resize(60 * 60 * 60);
  for (int k = 0; k < 60; ++k)
    for (int j = 0; j < 60; ++j)
      for (int i = 0; i < 60; ++i)
        v.voxels[size_t(i + 60 * (j + 60 * k))] = air(i, j, k) ? -1000 : 40;
  v.attach(g);
  return v;
}

// The mesh's own vertices as the "wall points" that bound the classes' box.
std::vector<WallPoint> vertices_of(const TriMesh& m) {
  std::vector<WallPoint> w;
  for (size_t i = 0; i < m.vertex_count(); ++i)
    w.push_back({m.vertices[3 * i], m.vertices[3 * i + 1], m.vertices[3 * i + 2], 0.0f, 0.0f});
  return w;
}

SelfCheck run_check(const airtree_test::MemoryVolume& v, const TriMesh& mesh,
                    const SelfCheckParams& p = {}) {
  IntensityClasses classes;
  REQUIRE(classify_intensities(v.view, vertices_of(mesh), 2, p, Execution{}, &classes).ok());
  SelfCheck c;
  REQUIRE(self_check(mesh, classes, v.view.geometry, p, &c).ok());
  return c;
}

// A square tube along k from the top face down to k = 10.3, cross-section [25.3, 35.3]^2 (off the
// voxel centres, where the rasterizer's tie rule depends on rounding).
TriMesh tube() {
  const float lo[3] = {25.3f, 25.3f, 10.3f}, hi[3] = {35.3f, 35.3f, 59};
  return airtree_test::box_mesh(lo, hi);
}

}  // namespace

TEST_CASE("an air-filled tube reaching the top of the field passes the self-check") {
  const auto v = make_volume(
      [](int i, int j, int k) { return i > 25 && i < 36 && j > 25 && j < 36 && k > 10; });
  SelfCheckParams p;
  p.min_volume_ml = 1.0;
  const SelfCheck c = run_check(v, tube(), p);
  CHECK(c.passed);
  CHECK(c.reason.empty());
  CHECK(c.dark_share == doctest::Approx(1.0));
  CHECK(c.bright_share == 0);
  CHECK(c.edge_gap_mm == 0);
  CHECK(c.volume_ml == doctest::Approx(10.0 * 10 * 48.7 / 1000));
  CHECK(c.surface_to_volume == doctest::Approx((4.0 * 10 * 48.7 + 2 * 100) / (10.0 * 10 * 48.7)));
  // The enclosed voxels are those the rasterizer finds on the whole grid.
  std::vector<uint8_t> mask;
  REQUIRE(rasterize_mesh(tube(), v.view.geometry, &mask).ok());
  uint64_t n = 0;
  for (uint8_t m : mask) n += m;
  CHECK(c.voxels == n);
}

TEST_CASE("a surface through tissue is refused as tissue") {
  // Half of the tube is air, half tissue: 50 % tissue.
  const auto v = make_volume(
      [](int i, int j, int k) { return i > 25 && i < 31 && j > 25 && j < 36 && k > 10; });
  const SelfCheck c = run_check(v, tube());
  CHECK_FALSE(c.passed);
  CHECK(c.bright_share == doctest::Approx(0.5).epsilon(0.1));
  CHECK(c.reason.find("tissue") != std::string::npos);
}

TEST_CASE("a surface around lung parenchyma is refused for too little air") {
  // Dense (expiratory or diseased) parenchyma at -450 HU: neither air nor tissue.
  airtree_test::MemoryVolume v = make_volume([](int, int, int) { return false; });
  for (int16_t& x : v.voxels) x = -450;
  const SelfCheck c = run_check(v, tube());
  CHECK_FALSE(c.passed);
  CHECK(c.dark_share == 0);
  CHECK(c.bright_share == 0);
  CHECK(c.reason.find("air") != std::string::npos);
}

TEST_CASE("a surface around inflated lung parenchyma is refused as parenchyma, not lumen") {
  // -850 HU: "air" for the dark rule, but no darker than lumen_hu: a leak into the lung.
  airtree_test::MemoryVolume v = make_volume([](int, int, int) { return false; });
  for (int16_t& x : v.voxels) x = -850;
  const SelfCheck c = run_check(v, tube());
  CHECK_FALSE(c.passed);
  CHECK(c.dark_share == doctest::Approx(1.0));
  CHECK(c.lumen_share == 0);
  CHECK(c.reason.find("parenchyma") != std::string::npos);
}

TEST_CASE("a closed pocket far from every edge of the field is refused") {
  const auto v = make_volume([](int i, int j, int k) {
    return (i - 30) * (i - 30) + (j - 30) * (j - 30) + (k - 30) * (k - 30) < 100;
  });
  const double c0[3] = {30, 30, 30};
  const TriMesh ball = airtree_test::sphere_mesh(c0, 9.5, 16, 24);
  const SelfCheck c = run_check(v, ball);
  CHECK_FALSE(c.passed);
  CHECK(c.edge_gap_mm == doctest::Approx(19.5).epsilon(0.02));  // 59 - (30 + 9.5)
  CHECK(c.reason.find("edge of the field of view") != std::string::npos);
  // With that rule off, the same pocket passes on air alone ... and the volume rule takes over
  // when asked for a larger least volume.
  SelfCheckParams p;
  p.max_edge_gap_mm = 0;
  CHECK(run_check(v, ball, p).passed);
  p.min_volume_ml = 10;
  const SelfCheck small = run_check(v, ball, p);
  CHECK_FALSE(small.passed);
  CHECK(small.reason.find("encloses") != std::string::npos);
}

TEST_CASE("a pocket 8 mm from the field's nearest face is refused: 5 mm and one slice at most") {
  // The ball of the test above, moved down so that it comes 8 mm from the bottom face (k = 0):
  // 1 mm slices allow 5 + 1 mm. The former 15 mm let such a pocket pass (a 5 mm LIDC result of
  // 17.5 mL without the trachea, 11.7 mm from the edge, passed it).
  const auto v = make_volume([](int i, int j, int k) {
    return (i - 30) * (i - 30) + (j - 30) * (j - 30) + (k - 17.5) * (k - 17.5) < 100;
  });
  const double c0[3] = {30, 30, 17.5};
  const TriMesh ball = airtree_test::sphere_mesh(c0, 9.5, 16, 24);
  const SelfCheck c = run_check(v, ball);
  CHECK(c.edge_gap_mm == doctest::Approx(8.0).epsilon(0.02));  // 17.5 - 9.5
  CHECK_FALSE(c.passed);
  CAPTURE(c.reason);
  CHECK(c.reason.find("at most 6.0 mm") != std::string::npos);
  SelfCheckParams p;
  p.max_edge_gap_mm = 7.5;  // 7.5 + 1 mm: the same pocket passes
  CHECK(run_check(v, ball, p).passed);
}

TEST_CASE("a compact blob is refused by its surface-to-volume ratio, and thick slices are named") {
  const auto v = make_volume([](int, int, int) { return true; });  // all air
  const float lo[3] = {0, 0, 0}, hi[3] = {59, 59, 59};
  SelfCheckParams p;
  p.max_volume_ml = 0;  // the volume rule off: 205 mL is in range anyway
  const SelfCheck c = run_check(v, airtree_test::box_mesh(lo, hi), p);
  CHECK(c.surface_to_volume == doctest::Approx(6.0 / 59).epsilon(1e-6));
  CHECK(c.passed);  // 0.102 >= 0.10
  p.min_surface_to_volume = 0.2;
  const SelfCheck blob = run_check(v, airtree_test::box_mesh(lo, hi), p);
  CHECK_FALSE(blob.passed);
  CHECK(blob.reason.find("compact blob") != std::string::npos);
  // The same on 5 mm slices: the reason says so first.
  airtree_test::MemoryVolume thick = make_volume([](int, int, int) { return true; });
  VolumeGeometry g = thick.view.geometry;
  g.spacing[2] = 5.0;
  thick.attach(g);
  const SelfCheck t = run_check(thick, airtree_test::box_mesh(lo, hi), p);
  CHECK_FALSE(t.passed);
  CHECK(t.reason.rfind("5 mm slices: ", 0) == 0);
}
