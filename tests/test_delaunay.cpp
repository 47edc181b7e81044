// Delaunay tetrahedralization (Qhull) checked against the empty-sphere property, an independent
// brute-force convex-hull volume, adjacency consistency and the error paths.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <set>
#include <vector>

#include "airtree/delaunay.h"

using airtree::kNoIndex;
using airtree::StatusCode;
using airtree::Tetrahedralization;

namespace {

struct P3 {
  double x, y, z;
};
P3 sub(P3 a, P3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
double dot(P3 a, P3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
P3 cross(P3 a, P3 b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
double orient(P3 a, P3 b, P3 c, P3 d) { return dot(sub(b, a), cross(sub(c, a), sub(d, a))); }

std::vector<P3> scaled(const std::vector<float>& xyz, const double s[3]) {
  std::vector<P3> p(xyz.size() / 3);
  for (size_t i = 0; i < p.size(); ++i)
    p[i] = {xyz[3 * i] * s[0], xyz[3 * i + 1] * s[1], xyz[3 * i + 2] * s[2]};
  return p;
}

// Circumcentre by Cramer's rule on 2 (x - a) . (v - a) = |v - a|^2; false when degenerate.
bool circumcentre(P3 a, P3 b, P3 c, P3 d, P3* centre) {
  const P3 u = sub(b, a), v = sub(c, a), w = sub(d, a);
  const double det = 2 * dot(u, cross(v, w));
  const double scale = std::sqrt(dot(u, u) * dot(v, v) * dot(w, w));
  if (!(std::fabs(det) > 1e-9 * scale)) return false;
  const P3 n = {dot(u, u), dot(v, v), dot(w, w)};
  const P3 vw = cross(v, w), wu = cross(w, u), uv = cross(u, v);
  *centre = {a.x + (n.x * vw.x + n.y * wu.x + n.z * uv.x) / det,
             a.y + (n.x * vw.y + n.y * wu.y + n.z * uv.y) / det,
             a.z + (n.x * vw.z + n.y * wu.z + n.z * uv.z) / det};
  return true;
}

// Brute-force convex hull volume: every triple with all points on one side is a hull face (points
// in general position); volume = sum of cones from the centroid.
double brute_hull_volume(const std::vector<P3>& p) {
  P3 g = {0, 0, 0};
  for (const P3& q : p) g = {g.x + q.x, g.y + q.y, g.z + q.z};
  g = {g.x / p.size(), g.y / p.size(), g.z / p.size()};
  double vol = 0;
  for (size_t i = 0; i < p.size(); ++i)
    for (size_t j = i + 1; j < p.size(); ++j)
      for (size_t k = j + 1; k < p.size(); ++k) {
        int pos = 0, neg = 0;
        for (size_t m = 0; m < p.size() && !(pos && neg); ++m) {
          if (m == i || m == j || m == k) continue;
          const double o = orient(p[i], p[j], p[k], p[m]);
          if (o > 0)
            ++pos;
          else if (o < 0)
            ++neg;
        }
        if (pos && neg) continue;
        vol += std::fabs(orient(p[i], p[j], p[k], g)) / 6.0;
      }
  return vol;
}

double total_volume(const Tetrahedralization& t, const std::vector<P3>& p) {
  double v = 0;
  for (size_t k = 0; k < t.tet_count(); ++k)
    v += orient(p[t.tet_v[4 * k]], p[t.tet_v[4 * k + 1]], p[t.tet_v[4 * k + 2]],
                p[t.tet_v[4 * k + 3]]) /
         6.0;
  return v;
}

// Checks orientation, distinct vertices, symmetric adjacency across matching faces, and that
// every face is shared by at most two tets (hull faces by exactly one).
void check_structure(const Tetrahedralization& t, const std::vector<P3>& p) {
  REQUIRE(t.tet_v.size() == t.tet_n.size());
  REQUIRE(t.tet_count() > 0);
  double max_abs = 0;
  for (size_t k = 0; k < t.tet_count(); ++k)
    max_abs = std::max(max_abs, std::fabs(orient(p[t.tet_v[4 * k]], p[t.tet_v[4 * k + 1]],
                                                 p[t.tet_v[4 * k + 2]], p[t.tet_v[4 * k + 3]])));
  std::multiset<std::vector<uint32_t>> faces;
  for (size_t k = 0; k < t.tet_count(); ++k) {
    const uint32_t* v = &t.tet_v[4 * k];
    std::set<uint32_t> distinct(v, v + 4);
    CHECK(distinct.size() == 4);
    CHECK(orient(p[v[0]], p[v[1]], p[v[2]], p[v[3]]) >= -1e-12 * max_abs);
    for (int i = 0; i < 4; ++i) {
      std::vector<uint32_t> f;
      for (int c = 0; c < 4; ++c)
        if (c != i) f.push_back(v[c]);
      std::sort(f.begin(), f.end());
      faces.insert(f);
      const uint32_t u = t.tet_n[4 * k + i];
      if (u == kNoIndex) continue;
      REQUIRE(u < t.tet_count());
      // u holds the face opposite v[i] and not v[i] itself, and points back at k across it.
      const uint32_t* w = &t.tet_v[4 * size_t(u)];
      int back = -1;
      for (int c = 0; c < 4; ++c) {
        if (std::find(v, v + 4, w[c]) == v + 4) back = c;
        CHECK(w[c] != v[i]);
      }
      REQUIRE(back >= 0);
      CHECK(t.tet_n[4 * size_t(u) + back] == k);
      // Consistent combinatorial orientation, zero-volume tets included: the shared face,
      // oriented outward from each tet, appears with opposite windings in the two.
      static const int fv[4][3] = {{1, 2, 3}, {0, 3, 2}, {0, 1, 3}, {0, 2, 1}};
      const uint32_t f0[3] = {v[fv[i][0]], v[fv[i][1]], v[fv[i][2]]};
      const uint32_t f1[3] = {w[fv[back][0]], w[fv[back][1]], w[fv[back][2]]};
      int start = -1;
      for (int c = 0; c < 3; ++c)
        if (f1[c] == f0[0]) start = c;
      REQUIRE(start >= 0);
      CHECK(f1[(start + 2) % 3] == f0[1]);  // reversed cyclic order
      CHECK(f1[(start + 1) % 3] == f0[2]);
    }
  }
  for (auto it = faces.begin(); it != faces.end(); it = faces.upper_bound(*it)) {
    const size_t n = faces.count(*it);
    CHECK(n <= 2);
  }
}

// No input point strictly inside any non-degenerate tet's circumsphere (relative tolerance).
size_t empty_sphere_violations(const Tetrahedralization& t, const std::vector<P3>& p) {
  size_t bad = 0;
  for (size_t k = 0; k < t.tet_count(); ++k) {
    const uint32_t* v = &t.tet_v[4 * k];
    P3 c;
    if (!circumcentre(p[v[0]], p[v[1]], p[v[2]], p[v[3]], &c)) continue;
    const double r2 = dot(sub(p[v[0]], c), sub(p[v[0]], c));
    for (size_t m = 0; m < p.size(); ++m) {
      if (m == v[0] || m == v[1] || m == v[2] || m == v[3]) continue;
      if (dot(sub(p[m], c), sub(p[m], c)) < r2 * (1 - 1e-9)) ++bad;
    }
  }
  return bad;
}

}  // namespace

TEST_CASE("random points give a Delaunay tetrahedralization that fills their convex hull") {
  std::mt19937 rng(12345);
  std::uniform_real_distribution<float> u(0.f, 20.f);
  std::vector<float> xyz;
  for (int i = 0; i < 60 * 3; ++i) xyz.push_back(u(rng));
  const double scale[3] = {1, 1, 1};
  Tetrahedralization t;
  airtree::Status s =
      airtree::delaunay_tetrahedralize(xyz.data(), 60, scale, airtree::Execution{}, &t);
  REQUIRE_MESSAGE(s.ok(), s.detail);
  const auto p = scaled(xyz, scale);
  check_structure(t, p);
  CHECK(empty_sphere_violations(t, p) == 0);
  CHECK(total_volume(t, p) == doctest::Approx(brute_hull_volume(p)).epsilon(1e-9));
  // Points in general position are all Delaunay vertices.
  std::set<uint32_t> used(t.tet_v.begin(), t.tet_v.end());
  CHECK(used.size() == 60);
}

TEST_CASE("anisotropic scale makes the tetrahedralization Delaunay in physical coordinates") {
  std::mt19937 rng(777);
  std::uniform_real_distribution<float> u(0.f, 10.f);
  std::vector<float> xyz;
  for (int i = 0; i < 80 * 3; ++i) xyz.push_back(u(rng));
  const double scale[3] = {0.7, 0.7, 2.5};
  Tetrahedralization t;
  REQUIRE(airtree::delaunay_tetrahedralize(xyz.data(), 80, scale, airtree::Execution{}, &t).ok());
  const auto p = scaled(xyz, scale);
  check_structure(t, p);
  CHECK(empty_sphere_violations(t, p) == 0);
  CHECK(total_volume(t, p) == doctest::Approx(brute_hull_volume(p)).epsilon(1e-9));
}

TEST_CASE("a cubic lattice (cospherical input) is tetrahedralized with the cube's volume") {
  std::vector<float> xyz;
  const int n = 5;
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        xyz.push_back(float(i));
        xyz.push_back(float(j));
        xyz.push_back(float(k));
      }
  const double scale[3] = {1.5, 1.5, 1.5};
  Tetrahedralization t;
  airtree::Status s =
      airtree::delaunay_tetrahedralize(xyz.data(), xyz.size() / 3, scale, airtree::Execution{}, &t);
  REQUIRE_MESSAGE(s.ok(), s.detail);
  const auto p = scaled(xyz, scale);
  check_structure(t, p);
  CHECK(empty_sphere_violations(t, p) == 0);
  const double side = (n - 1) * 1.5;
  CHECK(total_volume(t, p) == doctest::Approx(side * side * side).epsilon(1e-9));
  // The lattice is cospherical: Qhull's 'Qt' split must have produced zero-volume tets, which
  // check_structure above verified for consistent orientation.
  size_t flat = 0;
  for (size_t k = 0; k < t.tet_count(); ++k)
    flat += std::fabs(orient(p[t.tet_v[4 * k]], p[t.tet_v[4 * k + 1]], p[t.tet_v[4 * k + 2]],
                             p[t.tet_v[4 * k + 3]])) < 1e-9;
  CHECK(flat > 0);
  // Hull faces cover the cube's surface: 6 sides of (n-1)^2 squares, each 2 triangles, area check.
  double hull_area = 0;
  for (size_t k = 0; k < t.tet_count(); ++k)
    for (int i = 0; i < 4; ++i) {
      if (t.tet_n[4 * k + i] != kNoIndex) continue;
      P3 f[3];
      int c = 0;
      for (int m = 0; m < 4; ++m)
        if (m != i) f[c++] = p[t.tet_v[4 * k + m]];
      const P3 cr = cross(sub(f[1], f[0]), sub(f[2], f[0]));
      hull_area += 0.5 * std::sqrt(dot(cr, cr));
    }
  CHECK(hull_area == doctest::Approx(6 * side * side).epsilon(1e-9));
}

TEST_CASE("duplicate points are left out of the tetrahedralization without harm") {
  std::mt19937 rng(99);
  std::uniform_real_distribution<float> u(-5.f, 5.f);
  std::vector<float> xyz;
  for (int i = 0; i < 40 * 3; ++i) xyz.push_back(u(rng));
  for (int i = 0; i < 10 * 3; ++i) xyz.push_back(xyz[i]);  // points 40..49 duplicate 0..9
  const double scale[3] = {1, 1, 1};
  Tetrahedralization t;
  REQUIRE(airtree::delaunay_tetrahedralize(xyz.data(), 50, scale, airtree::Execution{}, &t).ok());
  const auto p = scaled(xyz, scale);
  check_structure(t, p);
  // Of each duplicate pair exactly one index is used: the lowest (duplicates are removed before
  // Qhull, keeping the first occurrence), and every distinct point in general position is used.
  std::set<uint32_t> used(t.tet_v.begin(), t.tet_v.end());
  for (uint32_t i = 0; i < 10; ++i) CHECK(used.count(i) + used.count(i + 40) == 1);
  for (uint32_t i = 0; i < 40; ++i) CHECK(used.count(i) == 1);
  std::vector<P3> first40(p.begin(), p.begin() + 40);
  CHECK(total_volume(t, p) == doctest::Approx(brute_hull_volume(first40)).epsilon(1e-9));
}

TEST_CASE("degenerate input returns a clear status and an empty result") {
  const double scale[3] = {1, 1, 1};
  Tetrahedralization t;
  SUBCASE("fewer than four points") {
    std::vector<float> xyz = {0, 0, 0, 1, 0, 0, 0, 1, 0};
    airtree::Status s =
        airtree::delaunay_tetrahedralize(xyz.data(), 3, scale, airtree::Execution{}, &t);
    CHECK(s.code == StatusCode::kInvalidArgument);
    CHECK(s.detail.find("at least 4") != std::string::npos);
  }
  SUBCASE("many points but fewer than four distinct ones") {
    std::vector<float> xyz;
    for (int r = 0; r < 20; ++r)
      for (float v : {0.f, 0.f, 0.f, 1.f, 0.f, 0.f, 0.f, 1.f, 0.f}) xyz.push_back(v);
    airtree::Status s =
        airtree::delaunay_tetrahedralize(xyz.data(), 60, scale, airtree::Execution{}, &t);
    CHECK(s.code == StatusCode::kInvalidArgument);
    CHECK(s.detail.find("3 distinct points") != std::string::npos);
  }
  SUBCASE("all points coplanar") {
    std::vector<float> xyz;
    for (int j = 0; j < 5; ++j)
      for (int i = 0; i < 5; ++i) {
        xyz.push_back(float(i) * 1.3f);
        xyz.push_back(float(j) + 0.1f * float(i * i));
        xyz.push_back(2.0f);
      }
    airtree::Status s =
        airtree::delaunay_tetrahedralize(xyz.data(), 25, scale, airtree::Execution{}, &t);
    CHECK(s.code == StatusCode::kInvalidArgument);
    CHECK(s.detail.find("qhull") != std::string::npos);
    MESSAGE(s.detail);
  }
  SUBCASE("all points collinear") {
    std::vector<float> xyz;
    for (int i = 0; i < 10; ++i) {
      xyz.push_back(float(i));
      xyz.push_back(float(2 * i));
      xyz.push_back(float(-i));
    }
    CHECK(airtree::delaunay_tetrahedralize(xyz.data(), 10, scale, airtree::Execution{}, &t).code ==
          StatusCode::kInvalidArgument);
  }
  SUBCASE("a non-finite coordinate") {
    std::vector<float> xyz = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, NAN, 1, 1, 1};
    CHECK(airtree::delaunay_tetrahedralize(xyz.data(), 5, scale, airtree::Execution{}, &t).code ==
          StatusCode::kInvalidArgument);
  }
  SUBCASE("a non-positive scale") {
    std::vector<float> xyz = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 1, 1, 1};
    const double bad[3] = {1, 0, 1};
    CHECK(airtree::delaunay_tetrahedralize(xyz.data(), 5, bad, airtree::Execution{}, &t).code ==
          StatusCode::kInvalidArgument);
  }
  CHECK(t.tet_count() == 0);
}

TEST_CASE("repeated runs give identical tetrahedralizations") {
  std::mt19937 rng(4242);
  std::uniform_real_distribution<float> u(0.f, 50.f);
  std::vector<float> xyz;
  for (int i = 0; i < 2000 * 3; ++i) xyz.push_back(u(rng));
  const double scale[3] = {0.8, 0.8, 1.25};
  Tetrahedralization a, b;
  REQUIRE(airtree::delaunay_tetrahedralize(xyz.data(), 2000, scale, airtree::Execution{}, &a).ok());
  REQUIRE(airtree::delaunay_tetrahedralize(xyz.data(), 2000, scale, airtree::Execution{}, &b).ok());
  CHECK(a.tet_v == b.tet_v);
  CHECK(a.tet_n == b.tet_n);
  check_structure(a, scaled(xyz, scale));
}
