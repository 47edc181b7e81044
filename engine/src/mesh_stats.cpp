// Mesh statistics in world space: enclosed volume (divergence theorem), area, closedness.
#include <algorithm>
#include <cmath>
#include <new>
#include <vector>

#include "airtree/mesh_stats.h"

namespace airtree {

MeshStats mesh_stats(const TriMesh& mesh, const VolumeGeometry& geometry) {
  MeshStats st;
  st.triangle_count = mesh.triangle_count();
  st.vertex_count = mesh.vertex_count();
  // ijk -> world is affine with matrix direction * diag(spacing); a negative determinant mirrors,
  // which turns an outward (in ijk) mesh inward in world space: compensate the volume's sign.
  const double* d = geometry.direction;
  const double det = d[0] * (d[4] * d[8] - d[5] * d[7]) - d[1] * (d[3] * d[8] - d[5] * d[6]) +
                     d[2] * (d[3] * d[7] - d[4] * d[6]);
  const double mirror = det < 0 ? -1.0 : 1.0;
  const size_t nv = st.vertex_count;
  double six_volume = 0, twice_area = 0;
  auto world = [&](uint32_t v, double w[3]) {
    const double ijk[3] = {mesh.vertices[3 * size_t(v)], mesh.vertices[3 * size_t(v) + 1],
                           mesh.vertices[3 * size_t(v) + 2]};
    geometry.index_to_world(ijk, w);
    // Relative to the origin keeps the divergence sum well conditioned far from world zero.
    for (int a = 0; a < 3; ++a) w[a] -= geometry.origin[a];
  };
  bool indices_ok = true;
  for (size_t t = 0; t < st.triangle_count; ++t) {
    const uint32_t* tri = &mesh.triangles[3 * t];
    if (tri[0] >= nv || tri[1] >= nv || tri[2] >= nv) {
      indices_ok = false;
      continue;
    }
    double a[3], b[3], c[3];
    world(tri[0], a);
    world(tri[1], b);
    world(tri[2], c);
    const double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
    const double v[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    const double n[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2],
                         u[0] * v[1] - u[1] * v[0]};
    twice_area += std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    six_volume += a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) +
                  a[2] * (b[0] * c[1] - b[1] * c[0]);
  }
  st.area_mm2 = 0.5 * twice_area;
  st.volume_ml = mirror * six_volume / 6.0 / 1000.0;

  // Closed (watertight, consistently oriented): every directed edge a->b is matched by as many
  // b->a. Manifold as well: every undirected edge is used by exactly two triangles. The carved
  // surface is always closed; where two airway pieces touch along an edge it is not manifold.
  if (!indices_ok || st.triangle_count == 0) return st;
  try {
    std::vector<uint64_t> edges;  // undirected key << 1 | (a > b)
    edges.reserve(3 * st.triangle_count);
    for (size_t t = 0; t < st.triangle_count; ++t)
      for (int c = 0; c < 3; ++c) {
        const uint64_t a = mesh.triangles[3 * t + c], b = mesh.triangles[3 * t + (c + 1) % 3];
        edges.push_back((std::min(a, b) << 32 | std::max(a, b)) << 1 | (a > b ? 1 : 0));
      }
    std::sort(edges.begin(), edges.end());
    bool closed = true, manifold = true;
    for (size_t e = 0; e < edges.size();) {
      size_t f = e;
      int64_t balance = 0;
      while (f < edges.size() && (edges[f] >> 1) == (edges[e] >> 1))
        balance += (edges[f++] & 1) ? 1 : -1;
      closed &= balance == 0;
      manifold &= (f - e) == 2;
      e = f;
    }
    st.closed = closed;
    st.manifold = closed && manifold;
  } catch (const std::bad_alloc&) {
    st.closed = st.manifold = false;
  }
  return st;
}

}  // namespace airtree
