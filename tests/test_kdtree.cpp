// k-d tree queries against brute force (double precision oracles) on random and degenerate sets.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "../engine/src/kdtree.h"
#include "../engine/src/random.h"

using airtree::KdTree;
using airtree::Rng;

namespace {

double dist2(const float* p, const float* q) {
  double d = 0;
  for (int a = 0; a < 3; ++a) d += (double(p[a]) - q[a]) * (double(p[a]) - q[a]);
  return d;
}

double seg_dist2(const float* p, const float* a, const float* b) {
  double ab[3], ap[3], l2 = 0, t = 0;
  for (int k = 0; k < 3; ++k) {
    ab[k] = double(b[k]) - a[k];
    ap[k] = double(p[k]) - a[k];
    l2 += ab[k] * ab[k];
    t += ap[k] * ab[k];
  }
  t = l2 > 0 ? std::min(1.0, std::max(0.0, t / l2)) : 0.0;
  double d = 0;
  for (int k = 0; k < 3; ++k) d += (ap[k] - t * ab[k]) * (ap[k] - t * ab[k]);
  return d;
}

// The tree works in float: a point whose exact distance is within rel of the bound may fall on
// either side. Every other point must be classified exactly as the oracle does.
void check_same(std::vector<uint32_t> got, const std::vector<double>& d2, double bound2,
                double rel) {
  std::sort(got.begin(), got.end());
  REQUIRE(std::adjacent_find(got.begin(), got.end()) == got.end());  // no duplicates
  std::vector<uint8_t> in(d2.size(), 0);
  for (uint32_t g : got) {
    REQUIRE(g < d2.size());
    in[g] = 1;
  }
  for (size_t i = 0; i < d2.size(); ++i) {
    if (std::fabs(d2[i] - bound2) <= rel * (bound2 + 1e-12)) continue;  // ambiguous in float
    if ((d2[i] <= bound2) != bool(in[i])) {
      FAIL_CHECK("point " << i << " d2=" << d2[i] << " bound2=" << bound2
                          << " reported=" << int(in[i]));
      return;
    }
  }
}

void check_all_queries(const std::vector<float>& pts, uint64_t seed, float lo, float hi,
                       double rel) {
  const size_t n = pts.size() / 3;
  KdTree tree;
  tree.build(pts.data(), n);
  REQUIRE(tree.size() == n);
  Rng rng(seed);
  auto coord = [&] { return float(lo + (hi - lo) * rng.uniform()); };
  for (int it = 0; it < 60; ++it) {
    // Half the queries sit on data points, so exact ties and zero distances are exercised.
    float q[3];
    if (it % 2 == 0 && n > 0) {
      const size_t k = size_t(rng.next_u64() % n);
      for (int a = 0; a < 3; ++a) q[a] = pts[3 * k + a];
    } else {
      for (float& c : q) c = coord();
    }
    std::vector<double> d2(n);
    for (size_t i = 0; i < n; ++i) d2[i] = dist2(&pts[3 * i], q);

    const float r = float((hi - lo) * 0.15 * rng.uniform());
    std::vector<uint32_t> got;
    tree.radius_search(q, r * r, &got);
    check_same(got, d2, double(r * r), rel);

    uint32_t idx = 0;
    float best = 0;
    if (n == 0) {
      CHECK_FALSE(tree.nearest(q, &idx, &best));
    } else {
      REQUIRE(tree.nearest(q, &idx, &best));
      const double truth = *std::min_element(d2.begin(), d2.end());
      REQUIRE(idx < n);
      CHECK(std::fabs(d2[idx] - truth) <= rel * (truth + 1e-12) + 1e-12);
      CHECK(std::fabs(double(best) - truth) <= rel * (truth + 1e-12) + 1e-12);
    }

    float b[3];
    if (it % 3 == 0) {
      for (int a = 0; a < 3; ++a) b[a] = q[a];  // degenerate segment: a point
    } else {
      for (float& c : b) c = coord();
    }
    const float eps = float((hi - lo) * 0.1 * rng.uniform());
    std::vector<double> s2(n);
    for (size_t i = 0; i < n; ++i) s2[i] = seg_dist2(&pts[3 * i], q, b);
    std::vector<uint32_t> seg;
    tree.near_segment(q, b, eps * eps, &seg);
    check_same(seg, s2, double(eps * eps), rel);
    CHECK(tree.count_near_segment(q, b, eps * eps) == seg.size());
  }
}

}  // namespace

TEST_CASE("queries on random points agree with brute force") {
  for (size_t n : {0, 1, 5, 13, 100, 2000}) {
    CAPTURE(n);
    Rng rng(42, n);
    std::vector<float> pts(3 * n);
    for (float& c : pts) c = float(100.0 * rng.uniform());
    check_all_queries(pts, 7 + n, -10, 110, 1e-5);
  }
}

TEST_CASE("queries on clustered anisotropic points agree with brute force") {
  Rng rng(3);
  std::vector<float> pts;
  for (int c = 0; c < 20; ++c) {
    const double cx = 300 * rng.uniform(), cy = 300 * rng.uniform(), cz = 50 * rng.uniform();
    for (int i = 0; i < 150; ++i) {
      pts.push_back(float(cx + 3 * rng.uniform()));
      pts.push_back(float(cy + 3 * rng.uniform()));
      pts.push_back(float(cz + 0.5 * rng.uniform()));
    }
  }
  check_all_queries(pts, 11, 0, 300, 1e-5);
}

TEST_CASE("queries on a set where all points are equal agree with brute force") {
  std::vector<float> pts;
  for (int i = 0; i < 500; ++i) pts.insert(pts.end(), {5.f, -2.f, 7.f});
  check_all_queries(pts, 5, -5, 15, 1e-5);
  KdTree tree;
  tree.build(pts.data(), 500);
  std::vector<uint32_t> got;
  const float q[3] = {5, -2, 7};
  tree.radius_search(q, 0.0f, &got);
  CHECK(got.size() == 500);  // radius 0 includes exact equality
}

TEST_CASE("queries on collinear points agree with brute force") {
  std::vector<float> pts;
  for (int i = 0; i < 1000; ++i)
    pts.insert(pts.end(), {float(i) * 0.25f, 2.0f * float(i) * 0.25f, 3.0f});
  check_all_queries(pts, 9, -5, 260, 1e-5);
  // A segment along the line itself catches exactly the points of its span.
  KdTree tree;
  tree.build(pts.data(), 1000);
  const float a[3] = {10, 20, 3}, b[3] = {20, 40, 3};
  CHECK(tree.count_near_segment(a, b, 1e-6f) == 41);  // i = 40 .. 80
}

TEST_CASE("radius queries on an integer lattice with ties match brute force exactly") {
  // Integer coordinates and integer squared radii are exact in float: no ambiguous points, so
  // every tie on the sphere must be reported.
  std::vector<float> pts;
  for (int z = 0; z < 12; ++z)
    for (int y = 0; y < 12; ++y)
      for (int x = 0; x < 12; ++x) pts.insert(pts.end(), {float(x), float(y), float(z)});
  const size_t n = pts.size() / 3;
  KdTree tree;
  tree.build(pts.data(), n);
  Rng rng(17);
  for (int it = 0; it < 200; ++it) {
    const float q[3] = {float(rng.next_u64() % 14) - 1, float(rng.next_u64() % 14) - 1,
                        float(rng.next_u64() % 14) - 1};
    const float r2 = float(rng.next_u64() % 10);
    std::vector<uint32_t> got, want;
    tree.radius_search(q, r2, &got);
    for (size_t i = 0; i < n; ++i)
      if (dist2(&pts[3 * i], q) <= r2) want.push_back(uint32_t(i));
    std::sort(got.begin(), got.end());
    REQUIRE(got == want);
    uint32_t idx;
    float d2;
    REQUIRE(tree.nearest(q, &idx, &d2));
    double truth = 1e30;
    for (size_t i = 0; i < n; ++i) truth = std::min(truth, dist2(&pts[3 * i], q));
    CHECK(double(d2) == truth);
    CHECK(dist2(&pts[3 * idx], q) == truth);
  }
  // Axis-aligned segment queries with eps = 1 on the lattice: ties at exactly distance 1.
  check_all_queries(pts, 23, -1, 12, 1e-5);
}

TEST_CASE("segment queries on an integer lattice report every point at exactly eps") {
  // Axis-aligned segments with eps = 1 on the unit lattice: the ring of points at distance
  // exactly 1 (and the two end caps) evaluates to 1.0f exactly, so the inclusive bound must
  // report all of them. Oracle: double-precision brute force.
  std::vector<float> pts;
  for (int z = 0; z < 10; ++z)
    for (int y = 0; y < 10; ++y)
      for (int x = 0; x < 10; ++x) pts.insert(pts.end(), {float(x), float(y), float(z)});
  const size_t n = pts.size() / 3;
  KdTree tree;
  tree.build(pts.data(), n);
  const float segs[3][6] = {{2, 2, 2, 8, 2, 2}, {5, 1, 7, 5, 9, 7}, {3, 3, 0, 3, 3, 9}};
  for (const auto& s : segs) {
    std::vector<uint32_t> want, got;
    for (size_t i = 0; i < n; ++i)
      if (seg_dist2(&pts[3 * i], s, s + 3) <= 1.0) want.push_back(uint32_t(i));
    tree.near_segment(s, s + 3, 1.0f, &got);
    std::sort(got.begin(), got.end());
    CHECK(got == want);
    CHECK(tree.count_near_segment(s, s + 3, 1.0f) == want.size());
  }
  const float a[3] = {2, 2, 2}, b[3] = {8, 2, 2};
  CHECK(tree.count_near_segment(a, b, 1.0f) == 37);  // 7 x (centre + 4 ring) + 2 end caps
}
