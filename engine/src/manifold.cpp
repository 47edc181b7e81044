// Making the carved surface a manifold (manifold.h): half-edges paired around every edge, then one
// vertex per fan of triangles around it.
#include "airtree/manifold.h"

#include <algorithm>
#include <cmath>
#include <new>
#include <numeric>
#include <string>
#include <vector>

#include "disjoint_set.h"

namespace airtree {
namespace {

struct Vec {
  double x, y, z;
};
Vec sub(const Vec& a, const Vec& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
double dot(const Vec& a, const Vec& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
Vec cross(const Vec& a, const Vec& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}

struct HalfEdge {
  uint32_t lo, hi;  // the undirected edge
  uint32_t h;       // 3 * triangle + corner: from corner to corner + 1
};

Status run(TriMesh* m, ManifoldStats* st) {
  const size_t nt = m->triangle_count(), nv = m->vertex_count();
  const std::vector<uint32_t>& tri = m->triangles;
  for (size_t k = 0; k < tri.size(); ++k)
    AIRTREE_FAIL_IF(tri[k] >= nv, StatusCode::kInvalidArgument,
                    "manifold: triangle index " + std::to_string(tri[k]) + " out of range");
  AIRTREE_FAIL_IF(3 * nt >= size_t(kNoIndex), StatusCode::kLimitExceeded,
                  "manifold: too many triangles");
  const auto from = [&](uint32_t h) { return tri[h]; };
  const auto to = [&](uint32_t h) { return tri[3 * (h / 3) + (h % 3 + 1) % 3]; };
  const auto opposite = [&](uint32_t h) { return tri[3 * (h / 3) + (h % 3 + 2) % 3]; };
  const auto pos = [&](uint32_t v) {
    return Vec{m->vertices[3 * size_t(v)], m->vertices[3 * size_t(v) + 1],
               m->vertices[3 * size_t(v) + 2]};
  };

  // Half-edges grouped by undirected edge.
  std::vector<HalfEdge> hes(3 * nt);
  for (uint32_t h = 0; h < 3 * nt; ++h)
    hes[h] = {std::min(from(h), to(h)), std::max(from(h), to(h)), h};
  std::sort(hes.begin(), hes.end(), [](const HalfEdge& a, const HalfEdge& b) {
    return a.lo != b.lo ? a.lo < b.lo : a.hi != b.hi ? a.hi < b.hi : a.h < b.h;
  });
  std::vector<uint32_t> twin(3 * nt, kNoIndex);
  struct Spoke {
    double angle;
    uint32_t h;
    bool along;  // the half-edge runs lo -> hi
  };
  std::vector<Spoke> spokes;
  for (size_t b = 0; b < hes.size();) {
    size_t e = b;
    while (e < hes.size() && hes[e].lo == hes[b].lo && hes[e].hi == hes[b].hi) ++e;
    const uint32_t lo = hes[b].lo, hi = hes[b].hi;
    if (e - b == 2) {
      if (from(hes[b].h) != from(hes[b + 1].h))
        twin[hes[b].h] = hes[b + 1].h, twin[hes[b + 1].h] = hes[b].h;
    } else if (e - b > 2) {
      ++st->nonmanifold_edges;
      // Around the axis u = lo -> hi: a triangle whose half-edge runs against u bounds, on its
      // counter-clockwise side, the solid wedge that the next triangle (running along u) closes.
      const Vec a = pos(lo), u = sub(pos(hi), a);
      Vec x = cross(u, std::fabs(u.x) < std::fabs(u.y) ? Vec{1, 0, 0} : Vec{0, 1, 0});
      const Vec y = cross(u, x);
      spokes.clear();
      for (size_t k = b; k < e; ++k) {
        const Vec d = sub(pos(opposite(hes[k].h)), a);
        spokes.push_back({std::atan2(dot(d, y), dot(d, x)), hes[k].h, from(hes[k].h) == lo});
      }
      std::sort(spokes.begin(), spokes.end(), [](const Spoke& p, const Spoke& q) {
        return p.angle != q.angle ? p.angle < q.angle : p.h < q.h;
      });
      const size_t n = spokes.size();
      bool alternating = n % 2 == 0;
      for (size_t k = 0; k < n && alternating; ++k)
        alternating = spokes[k].along != spokes[(k + 1) % n].along;
      if (alternating) {
        for (size_t k = 0; k < n; ++k) {
          if (spokes[k].along) continue;
          const Spoke& next = spokes[(k + 1) % n];
          twin[spokes[k].h] = next.h;
          twin[next.h] = spokes[k].h;
        }
      } else {
        // Not a clean arrangement (coplanar spokes, a misoriented piece): pair in order of the
        // half-edges, each along with one against, so that the surface stays closed.
        std::vector<uint32_t> along, against;
        for (size_t k = b; k < e; ++k) (from(hes[k].h) == lo ? along : against).push_back(hes[k].h);
        for (size_t k = 0; k < std::min(along.size(), against.size()); ++k)
          twin[along[k]] = against[k], twin[against[k]] = along[k];
      }
    }
    b = e;
  }
  std::vector<HalfEdge>().swap(hes);

  // Fans: corners (3 * triangle + corner) united across paired half-edges at both ends.
  DisjointSet fans(3 * nt);
  for (uint32_t h = 0; h < 3 * nt; ++h) {
    const uint32_t g = twin[h];
    if (g == kNoIndex || g < h) continue;
    const uint32_t t = h / 3, s = g / 3;
    // h runs p -> q in t, g runs q -> p in s.
    const uint32_t hp = h, hq = 3 * t + (h % 3 + 1) % 3;
    const uint32_t gq = g, gp = 3 * s + (g % 3 + 1) % 3;
    fans.unite(hp, gp);
    fans.unite(hq, gq);
  }
  // One output vertex per fan: the first fan met at a vertex keeps its index, others get copies.
  std::vector<uint32_t> fan_vertex(3 * nt, kNoIndex);
  std::vector<uint8_t> used(nv, 0);
  std::vector<uint32_t> out = tri;
  for (uint32_t c = 0; c < 3 * nt; ++c) {
    const uint32_t r = fans.find(c);
    if (fan_vertex[r] == kNoIndex) {
      const uint32_t v = tri[c];
      if (!used[v]) {
        used[v] = 1;
        fan_vertex[r] = v;
      } else {
        fan_vertex[r] = uint32_t(m->vertices.size() / 3);
        m->vertices.insert(m->vertices.end(),
                           {m->vertices[3 * size_t(v)], m->vertices[3 * size_t(v) + 1],
                            m->vertices[3 * size_t(v) + 2]});
        ++st->split_vertices;
      }
    }
    out[c] = fan_vertex[r];
  }
  m->triangles.swap(out);
  return Status::Ok();
}

}  // namespace

Status make_manifold(TriMesh* mesh, ManifoldStats* stats) {
  AIRTREE_FAIL_IF(mesh == nullptr, StatusCode::kInvalidArgument, "manifold: mesh is null");
  ManifoldStats local;
  ManifoldStats* st = stats ? stats : &local;
  *st = ManifoldStats{};
  try {
    return run(mesh, st);
  } catch (const std::bad_alloc&) {
    return Status::Error(StatusCode::kLimitExceeded, "manifold: out of memory");
  }
}

}  // namespace airtree
