// mesh_stats against closed-form volumes and areas of boxes and octahedra in world space.
#include <doctest/doctest.h>

#include <cmath>

#include "airtree/mesh_stats.h"
#include "mesh_test_shapes.h"

TEST_CASE("a box with anisotropic spacing has its closed-form volume and area") {
  airtree::VolumeGeometry g;
  g.spacing[0] = 0.5;
  g.spacing[1] = 1.0;
  g.spacing[2] = 2.0;
  g.origin[0] = -100;
  g.origin[1] = 250;
  g.origin[2] = 40;
  const float lo[3] = {1, 2, 3}, hi[3] = {21, 12, 8};  // 10 x 10 x 10 mm
  const airtree::TriMesh m = airtree_test::box_mesh(lo, hi);
  const airtree::MeshStats st = airtree::mesh_stats(m, g);
  CHECK(st.triangle_count == 12);
  CHECK(st.vertex_count == 8);
  CHECK(st.closed);
  CHECK(st.manifold);
  CHECK(st.volume_ml == doctest::Approx(1.0).epsilon(1e-9));
  CHECK(st.area_mm2 == doctest::Approx(600.0).epsilon(1e-9));
}

TEST_CASE("a mirroring direction matrix keeps the volume of an outward mesh positive") {
  airtree::VolumeGeometry g;
  // Rotation about z by 30 degrees, then x negated: determinant -1.
  const double c = std::cos(0.5235987755982988), s = std::sin(0.5235987755982988);
  const double d[9] = {-c, s, 0, s, c, 0, 0, 0, 1};
  for (int k = 0; k < 9; ++k) g.direction[k] = d[k];
  const float centre[3] = {5, 5, 5};
  const airtree::TriMesh m = airtree_test::octahedron_mesh(centre, 3);
  const airtree::MeshStats st = airtree::mesh_stats(m, g);
  CHECK(st.closed);
  CHECK(st.manifold);
  CHECK(st.volume_ml == doctest::Approx(4.0 / 3.0 * 27 / 1000).epsilon(1e-9));
  CHECK(st.area_mm2 == doctest::Approx(4 * std::sqrt(3.0) * 9).epsilon(1e-9));
}

TEST_CASE("an inward mesh has negative volume and a mesh with a hole is not closed") {
  airtree::VolumeGeometry g;
  const float centre[3] = {0, 0, 0};
  airtree::TriMesh m = airtree_test::octahedron_mesh(centre, 10);
  for (size_t t = 0; t < m.triangle_count(); ++t)
    std::swap(m.triangles[3 * t + 1], m.triangles[3 * t + 2]);
  CHECK(airtree::mesh_stats(m, g).volume_ml == doctest::Approx(-4.0 / 3.0).epsilon(1e-9));
  m.triangles.resize(m.triangles.size() - 3);
  const airtree::MeshStats st = airtree::mesh_stats(m, g);
  CHECK_FALSE(st.closed);
  CHECK(st.triangle_count == 7);
  const airtree::MeshStats empty = airtree::mesh_stats(airtree::TriMesh(), g);
  CHECK(empty.volume_ml == 0);
  CHECK_FALSE(empty.closed);
}

TEST_CASE("two boxes sharing one edge are closed but not manifold; a flipped face is not closed") {
  // Box A = [0,1]^3 and box B = [1,2] x [1,2] x [0,1] touch along the edge x = y = 1.
  const float alo[3] = {0, 0, 0}, ahi[3] = {1, 1, 1}, blo[3] = {1, 1, 0}, bhi[3] = {2, 2, 1};
  airtree::TriMesh a = airtree_test::box_mesh(alo, ahi), b = airtree_test::box_mesh(blo, bhi);
  airtree::TriMesh both = a;
  const uint32_t off = uint32_t(both.vertex_count());
  both.vertices.insert(both.vertices.end(), b.vertices.begin(), b.vertices.end());
  for (uint32_t t : b.triangles) both.triangles.push_back(t + off);
  // Weld the shared edge's vertices so that the edge is really shared.
  for (size_t v = off; v < both.vertex_count(); ++v)
    for (size_t u = 0; u < off; ++u)
      if (both.vertices[3 * v] == both.vertices[3 * u] &&
          both.vertices[3 * v + 1] == both.vertices[3 * u + 1] &&
          both.vertices[3 * v + 2] == both.vertices[3 * u + 2])
        for (uint32_t& t : both.triangles)
          if (t == v) t = uint32_t(u);
  airtree::VolumeGeometry g;
  airtree::MeshStats st = airtree::mesh_stats(both, g);
  CHECK(st.closed);
  CHECK_FALSE(st.manifold);
  CHECK(st.volume_ml == doctest::Approx(2e-3));
  std::swap(a.triangles[0], a.triangles[1]);
  st = airtree::mesh_stats(a, g);
  CHECK_FALSE(st.closed);
  CHECK_FALSE(st.manifold);
}
