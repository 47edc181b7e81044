// make_manifold: touching boxes (along an edge, at a vertex) become a manifold with the same
// volume and area; a manifold mesh is unchanged; vertex manifoldness checked from scratch.
#include <doctest/doctest.h>

#include <map>
#include <set>
#include <vector>

#include "airtree/manifold.h"
#include "airtree/mesh_stats.h"
#include "mesh_test_shapes.h"

using namespace airtree;

namespace {

// Two boxes in one mesh with their coincident vertices merged (so that they share what touches).
TriMesh merged_boxes(const float lo1[3], const float hi1[3], const float lo2[3],
                     const float hi2[3]) {
  const TriMesh a = airtree_test::box_mesh(lo1, hi1), b = airtree_test::box_mesh(lo2, hi2);
  TriMesh m;
  std::map<std::vector<float>, uint32_t> index;
  auto vertex = [&](const TriMesh& src, uint32_t v) {
    std::vector<float> p(src.vertices.begin() + 3 * v, src.vertices.begin() + 3 * v + 3);
    auto it = index.find(p);
    if (it != index.end()) return it->second;
    const uint32_t id = uint32_t(m.vertices.size() / 3);
    m.vertices.insert(m.vertices.end(), p.begin(), p.end());
    index[p] = id;
    return id;
  };
  for (const TriMesh* s : {&a, &b})
    for (uint32_t t : s->triangles) m.triangles.push_back(vertex(*s, t));
  return m;
}

// True when every vertex's triangles form one fan (edge-connected around it).
bool vertices_manifold(const TriMesh& m) {
  std::vector<std::vector<uint32_t>> around(m.vertex_count());
  for (uint32_t t = 0; t < m.triangle_count(); ++t)
    for (int c = 0; c < 3; ++c) around[m.triangles[3 * t + c]].push_back(t);
  for (uint32_t v = 0; v < around.size(); ++v) {
    const std::vector<uint32_t>& ts = around[v];
    if (ts.empty()) continue;
    std::set<uint32_t> reached = {ts[0]};
    for (bool grew = true; grew;) {
      grew = false;
      for (uint32_t t : ts) {
        if (reached.count(t)) continue;
        for (uint32_t r : reached) {
          int shared = 0;  // t and r share v and one more vertex: an edge at v
          for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 3; ++j) shared += m.triangles[3 * t + i] == m.triangles[3 * r + j];
          if (shared >= 2) {
            reached.insert(t);
            grew = true;
            break;
          }
        }
      }
    }
    if (reached.size() != ts.size()) return false;
  }
  return true;
}

}  // namespace

TEST_CASE("two boxes touching along an edge become a manifold with the same volume and area") {
  const float lo1[3] = {0, 0, 0}, hi1[3] = {1, 1, 1}, lo2[3] = {1, 1, 0}, hi2[3] = {2, 2, 1};
  TriMesh m = merged_boxes(lo1, hi1, lo2, hi2);
  VolumeGeometry g;
  const MeshStats before = mesh_stats(m, g);
  CHECK(before.closed);
  CHECK_FALSE(before.manifold);
  CHECK(m.vertex_count() == 14);
  ManifoldStats st;
  REQUIRE(make_manifold(&m, &st).ok());
  const MeshStats after = mesh_stats(m, g);
  CHECK(st.nonmanifold_edges == 1);
  CHECK(st.split_vertices == 2);
  CHECK(m.vertex_count() == 16);
  CHECK(after.closed);
  CHECK(after.manifold);
  CHECK(vertices_manifold(m));
  CHECK(after.volume_ml == doctest::Approx(before.volume_ml));
  CHECK(after.area_mm2 == doctest::Approx(before.area_mm2));
}

TEST_CASE("two boxes touching at a corner get their own copy of it") {
  const float lo1[3] = {0, 0, 0}, hi1[3] = {1, 1, 1}, lo2[3] = {1, 1, 1}, hi2[3] = {2, 2, 2};
  TriMesh m = merged_boxes(lo1, hi1, lo2, hi2);
  CHECK(m.vertex_count() == 15);
  CHECK_FALSE(vertices_manifold(m));
  ManifoldStats st;
  REQUIRE(make_manifold(&m, &st).ok());
  CHECK(st.nonmanifold_edges == 0);
  CHECK(st.split_vertices == 1);
  CHECK(vertices_manifold(m));
  CHECK(mesh_stats(m, VolumeGeometry{}).manifold);
}

TEST_CASE("a manifold mesh is unchanged and bad indices are refused") {
  const double c[3] = {5, 5, 5};
  TriMesh m = airtree_test::sphere_mesh(c, 3, 12, 16);
  const TriMesh before = m;
  ManifoldStats st;
  REQUIRE(make_manifold(&m, &st).ok());
  CHECK(m.vertices == before.vertices);
  CHECK(m.triangles == before.triangles);
  CHECK(st.split_vertices == 0);
  m.triangles[4] = 100000;
  CHECK(make_manifold(&m, &st).code == StatusCode::kInvalidArgument);
}
