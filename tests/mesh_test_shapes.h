// Closed test meshes built from scratch (for the mesh_stats, rasterize and mesh_io suites).
#pragma once

#include <cmath>
#include <vector>

#include "airtree/mesh.h"

namespace airtree_test {

// Axis-aligned box [lo, hi] in ijk, 12 triangles, outward (counter-clockwise seen from outside).
inline airtree::TriMesh box_mesh(const float lo[3], const float hi[3]) {
  airtree::TriMesh m;
  for (int c = 0; c < 8; ++c) {
    m.vertices.push_back(c & 1 ? hi[0] : lo[0]);
    m.vertices.push_back(c & 2 ? hi[1] : lo[1]);
    m.vertices.push_back(c & 4 ? hi[2] : lo[2]);
  }
  // Each quad (a, b, c, d) counter-clockwise from outside.
  const uint32_t quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                                {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& q : quads) {
    for (uint32_t v : {q[0], q[1], q[2], q[0], q[2], q[3]}) m.triangles.push_back(v);
  }
  return m;
}

// Regular octahedron |x-c|+|y-c|+|z-c| <= r, outward.
inline airtree::TriMesh octahedron_mesh(const float c[3], float r) {
  airtree::TriMesh m;
  const float v[6][3] = {{r, 0, 0}, {-r, 0, 0}, {0, r, 0}, {0, -r, 0}, {0, 0, r}, {0, 0, -r}};
  for (const auto& p : v)
    for (int a = 0; a < 3; ++a) m.vertices.push_back(c[a] + p[a]);
  for (uint32_t x : {0u, 1u})
    for (uint32_t y : {2u, 3u})
      for (uint32_t z : {4u, 5u}) {
        // Outward when (x, y, z) is a right-handed triple of the octant's signs.
        const int sign = (x == 0 ? 1 : -1) * (y == 2 ? 1 : -1) * (z == 4 ? 1 : -1);
        if (sign > 0) {
          m.triangles.insert(m.triangles.end(), {x, y, z});
        } else {
          m.triangles.insert(m.triangles.end(), {x, z, y});
        }
      }
  return m;
}

// UV sphere (stacks x slices), outward.
inline airtree::TriMesh sphere_mesh(const double c[3], double r, int stacks, int slices) {
  const double pi = 3.14159265358979323846;
  airtree::TriMesh m;
  auto add = [&](double x, double y, double z) {
    m.vertices.push_back(float(c[0] + x));
    m.vertices.push_back(float(c[1] + y));
    m.vertices.push_back(float(c[2] + z));
  };
  add(0, 0, r);  // north pole 0
  for (int s = 1; s < stacks; ++s) {
    const double th = pi * s / stacks;
    for (int l = 0; l < slices; ++l) {
      const double ph = 2 * pi * l / slices;
      add(r * std::sin(th) * std::cos(ph), r * std::sin(th) * std::sin(ph), r * std::cos(th));
    }
  }
  add(0, 0, -r);
  const uint32_t south = uint32_t(m.vertices.size() / 3 - 1);
  auto ring = [&](int s, int l) { return uint32_t(1 + (s - 1) * slices + (l % slices)); };
  for (int l = 0; l < slices; ++l)
    m.triangles.insert(m.triangles.end(), {0u, ring(1, l), ring(1, l + 1)});
  for (int s = 1; s + 1 < stacks; ++s)
    for (int l = 0; l < slices; ++l) {
      m.triangles.insert(m.triangles.end(), {ring(s, l), ring(s + 1, l), ring(s + 1, l + 1)});
      m.triangles.insert(m.triangles.end(), {ring(s, l), ring(s + 1, l + 1), ring(s, l + 1)});
    }
  for (int l = 0; l < slices; ++l)
    m.triangles.insert(m.triangles.end(), {south, ring(stacks - 1, l + 1), ring(stacks - 1, l)});
  return m;
}

}  // namespace airtree_test
