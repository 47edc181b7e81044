// airtree — the mesh types shared by the stages and by io: triangle meshes and tetrahedralizations.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace airtree {

constexpr uint32_t kNoIndex = 0xffffffffu;

// Indexed triangle mesh; vertices in ijk, shared between triangles; triangles counter-clockwise
// seen from outside in ijk space (right-handed normal (b-a)x(c-a) points outward in ijk). A
// direction matrix with negative determinant mirrors ijk into world space: writers and
// mesh_stats account for that (io::write_mesh flips the winding so normals stay outward in
// world coordinates).
struct TriMesh {
  std::vector<float> vertices;      // 3 per vertex
  std::vector<uint32_t> triangles;  // 3 per triangle
  size_t vertex_count() const noexcept { return vertices.size() / 3; }
  size_t triangle_count() const noexcept { return triangles.size() / 3; }
};

// Delaunay tetrahedralization, geogram style: tet t has vertices tet_v[4t..4t+3] and neighbours
// tet_n[4t+i] across the face opposite vertex i (kNoIndex on the convex hull). Every tet is
// positively oriented: det(v1-v0, v2-v0, v3-v0) > 0 in physical ijk, except zero-volume tets
// (cospherical input), which carry the combinatorial orientation consistent with their
// neighbours. Adjacency is symmetric.
struct Tetrahedralization {
  std::vector<uint32_t> tet_v;
  std::vector<uint32_t> tet_n;
  size_t tet_count() const noexcept { return tet_v.size() / 4; }
};

}  // namespace airtree
