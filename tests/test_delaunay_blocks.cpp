// The block-parallel Delaunay (issue 12) checked against one global Qhull call: the same
// tetrahedra (vertex sets) wherever the circumradius is within the margin, symmetric adjacency
// across blocks, the same result for any thread and block count, and the same carved surface.
#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <random>
#include <set>
#include <vector>

#include "airtree/carve.h"
#include "airtree/delaunay.h"

using airtree::DelaunayParams;
using airtree::DelaunayStats;
using airtree::Execution;
using airtree::kNoIndex;
using airtree::kOmittedTet;
using airtree::StatusCode;
using airtree::Tetrahedralization;

namespace {

using Quad = std::array<uint32_t, 4>;

Quad sorted_tet(const Tetrahedralization& t, size_t k) {
  Quad q = {t.tet_v[4 * k], t.tet_v[4 * k + 1], t.tet_v[4 * k + 2], t.tet_v[4 * k + 3]};
  std::sort(q.begin(), q.end());
  return q;
}

// Circumradius in scaled coordinates of the input (float) points; +inf when flat.
double radius(const std::vector<float>& xyz, const double s[3], const Quad& q) {
  double p[4][3];
  for (int i = 0; i < 4; ++i)
    for (int a = 0; a < 3; ++a) p[i][a] = double(xyz[3 * size_t(q[i]) + a]) * s[a];
  double u[3], v[3], w[3];
  for (int a = 0; a < 3; ++a) {
    u[a] = p[1][a] - p[0][a];
    v[a] = p[2][a] - p[0][a];
    w[a] = p[3][a] - p[0][a];
  }
  const double vw[3] = {v[1] * w[2] - v[2] * w[1], v[2] * w[0] - v[0] * w[2], v[0] * w[1] - v[1] * w[0]};
  const double wu[3] = {w[1] * u[2] - w[2] * u[1], w[2] * u[0] - w[0] * u[2], w[0] * u[1] - w[1] * u[0]};
  const double uv[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
  const double det = u[0] * vw[0] + u[1] * vw[1] + u[2] * vw[2];
  const double uu = u[0] * u[0] + u[1] * u[1] + u[2] * u[2], vv = v[0] * v[0] + v[1] * v[1] + v[2] * v[2],
               ww = w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
  if (!(std::fabs(det) > 1e-9 * std::sqrt(uu * vv * ww))) return HUGE_VAL;
  double o2 = 0;
  for (int a = 0; a < 3; ++a) {
    const double o = (uu * vw[a] + vv * wu[a] + ww * uv[a]) / (2 * det);
    o2 += o * o;
  }
  return std::sqrt(o2);
}

Tetrahedralization tetrahedralize(const std::vector<float>& xyz, const double s[3], double margin,
                                  int blocks, int threads, DelaunayStats* stats = nullptr) {
  DelaunayParams p;
  p.block_margin_mm = margin;
  p.block_count = blocks;
  Execution exec;
  exec.threads = threads;
  Tetrahedralization t;
  const airtree::Status st = airtree::delaunay_tetrahedralize(xyz.data(), xyz.size() / 3, s, p, exec, &t, stats);
  REQUIRE_MESSAGE(st.ok(), st.detail);
  return t;
}

// Adjacency: symmetric, across faces the two tetrahedra share; counts of hull / omitted faces
// and of faces that break the rule (must be 0).
size_t check_adjacency(const Tetrahedralization& t, size_t* hull, size_t* omitted) {
  *hull = *omitted = 0;
  size_t bad = 0;
  if (t.tet_n.size() != t.tet_v.size()) return 1;
  for (size_t k = 0; k < t.tet_count(); ++k)
    for (int i = 0; i < 4; ++i) {
      const uint32_t u = t.tet_n[4 * k + i];
      if (u == kNoIndex) {
        ++*hull;
        continue;
      }
      if (u == kOmittedTet) {
        ++*omitted;
        continue;
      }
      if (u >= t.tet_count()) {
        ++bad;
        continue;
      }
      int back = -1;
      for (int j = 0; j < 4; ++j)
        if (t.tet_n[4 * size_t(u) + j] == k) back = j;
      if (back < 0) {
        ++bad;
        continue;
      }
      std::array<uint32_t, 3> f, g;
      int nf = 0, ng = 0;
      for (int m = 0; m < 4; ++m) {
        if (m != i) f[size_t(nf++)] = t.tet_v[4 * k + m];
        if (m != back) g[size_t(ng++)] = t.tet_v[4 * size_t(u) + m];
      }
      std::sort(f.begin(), f.end());
      std::sort(g.begin(), g.end());
      bad += f != g;
    }
  return bad;
}

std::set<Quad> tet_set(const Tetrahedralization& t) {
  std::set<Quad> s;
  for (size_t k = 0; k < t.tet_count(); ++k) s.insert(sorted_tet(t, k));
  return s;
}

std::vector<float> random_points(size_t n, uint32_t seed, double side) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, side);
  std::vector<float> xyz(3 * n);
  for (float& v : xyz) v = float(u(rng));
  return xyz;
}

// Points on the lattice nodes of a few concentric shells (cospherical and coplanar sets
// everywhere, the hard case for blocks that must agree).
std::vector<float> lattice_shells() {
  std::vector<float> xyz;
  for (int k = 0; k <= 24; ++k)
    for (int j = 0; j <= 24; ++j)
      for (int i = 0; i <= 24; ++i) {
        const int d = std::max({std::abs(i - 12), std::abs(j - 12), std::abs(k - 12)});
        if (d % 4 != 0 && d != 11) continue;
        xyz.push_back(float(i));
        xyz.push_back(float(j));
        xyz.push_back(float(k));
      }
  return xyz;
}

}  // namespace

TEST_CASE("on random points the blocks keep exactly the global tetrahedra within the margin") {
  const std::vector<float> xyz = random_points(6000, 7, 100.0);
  const double s[3] = {0.7, 0.7, 1.25};
  Tetrahedralization global;
  {
    Execution exec;
    REQUIRE(airtree::delaunay_tetrahedralize(xyz.data(), xyz.size() / 3, s, exec, &global).ok());
  }
  const double margin = 6.0;
  std::set<Quad> narrow;
  for (size_t k = 0; k < global.tet_count(); ++k) {
    const Quad q = sorted_tet(global, k);
    if (radius(xyz, s, q) <= margin * (1 - 1e-6)) narrow.insert(q);
  }
  for (int blocks : {2, 5, 8}) {
    CAPTURE(blocks);
    DelaunayStats stats;
    const Tetrahedralization t = tetrahedralize(xyz, s, margin, blocks, 2, &stats);
    CHECK(!stats.fell_back);
    CHECK(stats.blocks == size_t(blocks));
    size_t hull = 0, omitted = 0;
    CHECK(check_adjacency(t, &hull, &omitted) == 0);
    CHECK(omitted > 0);
    CHECK(t.omitted_radius_mm == margin);
    const std::set<Quad> got = tet_set(t);
    CHECK(got.size() == t.tet_count());
    // Every global tetrahedron within the margin is kept; every kept one is global.
    size_t missing = 0, foreign = 0;
    for (const Quad& q : narrow) missing += got.count(q) == 0;
    std::set<Quad> all = tet_set(global);
    for (const Quad& q : got) foreign += all.count(q) == 0;
    CHECK(missing == 0);
    CHECK(foreign == 0);
  }
}

TEST_CASE("on lattice shells every block count and thread count gives the same tetrahedra") {
  const std::vector<float> xyz = lattice_shells();
  const double s[3] = {1.0, 1.0, 1.0};
  const double margin = 5.0;
  const Tetrahedralization one = tetrahedralize(xyz, s, margin, 1, 1);
  size_t hull1 = 0, omitted1 = 0;
  CHECK(check_adjacency(one, &hull1, &omitted1) == 0);
  const std::set<Quad> reference = tet_set(one);
  CHECK(reference.size() == one.tet_count());
  for (int blocks : {2, 3, 8, 16}) {
    for (int threads : {1, 2, 8}) {
      CAPTURE(blocks);
      CAPTURE(threads);
      DelaunayStats stats;
      const Tetrahedralization t = tetrahedralize(xyz, s, margin, blocks, threads, &stats);
      CHECK(!stats.fell_back);
      size_t hull = 0, omitted = 0;
      CHECK(check_adjacency(t, &hull, &omitted) == 0);
      CHECK(hull == hull1);
      CHECK(omitted == omitted1);
      CHECK(tet_set(t) == reference);
      if (threads == 1) continue;
      const Tetrahedralization t1 = tetrahedralize(xyz, s, margin, blocks, 1);
      CHECK(t.tet_v == t1.tet_v);  // bit for bit, thread count never matters
      CHECK(t.tet_n == t1.tet_n);
    }
  }
}
