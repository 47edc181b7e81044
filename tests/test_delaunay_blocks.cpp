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
#include <thread>
#include <vector>

#include "airtree/carve.h"
#include "airtree/delaunay.h"

using airtree::delaunay_memory_floor;
using airtree::DelaunayParams;
using airtree::DelaunayStats;
using airtree::Execution;
using airtree::kDelaunayBytesPerBlockPoint;
using airtree::kDelaunayBytesPerPoint;
using airtree::kNoIndex;
using airtree::kOmittedTet;
using airtree::Status;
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
  const double vw[3] = {v[1] * w[2] - v[2] * w[1], v[2] * w[0] - v[0] * w[2],
                        v[0] * w[1] - v[1] * w[0]};
  const double wu[3] = {w[1] * u[2] - w[2] * u[1], w[2] * u[0] - w[0] * u[2],
                        w[0] * u[1] - w[1] * u[0]};
  const double uv[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2],
                        u[0] * v[1] - u[1] * v[0]};
  const double det = u[0] * vw[0] + u[1] * vw[1] + u[2] * vw[2];
  const double uu = u[0] * u[0] + u[1] * u[1] + u[2] * u[2],
               vv = v[0] * v[0] + v[1] * v[1] + v[2] * v[2],
               ww = w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
  if (!(std::fabs(det) > 1e-9 * std::sqrt(uu * vv * ww))) return HUGE_VAL;
  double o2 = 0;
  for (int a = 0; a < 3; ++a) {
    const double o = (uu * vw[a] + vv * wu[a] + ww * uv[a]) / (2 * det);
    o2 += o * o;
  }
  return std::sqrt(o2);
}

// Tetrahedra with det(v1-v0, v2-v0, v3-v0) <= 0 in physical coordinates (random points: none
// is flat, so every one must be positive).
size_t negative_tets(const std::vector<float>& xyz, const double s[3],
                     const Tetrahedralization& t) {
  size_t bad = 0;
  for (size_t k = 0; k < t.tet_count(); ++k) {
    double p[4][3];
    for (int i = 0; i < 4; ++i)
      for (int a = 0; a < 3; ++a) p[i][a] = double(xyz[3 * size_t(t.tet_v[4 * k + i]) + a]) * s[a];
    double u[3], v[3], w[3];
    for (int a = 0; a < 3; ++a) {
      u[a] = p[1][a] - p[0][a];
      v[a] = p[2][a] - p[0][a];
      w[a] = p[3][a] - p[0][a];
    }
    const double det = u[0] * (v[1] * w[2] - v[2] * w[1]) - u[1] * (v[0] * w[2] - v[2] * w[0]) +
                       u[2] * (v[0] * w[1] - v[1] * w[0]);
    bad += det <= 0;
  }
  return bad;
}

Tetrahedralization tetrahedralize(const std::vector<float>& xyz, const double s[3], double margin,
                                  int blocks, int threads, DelaunayStats* stats = nullptr) {
  DelaunayParams p;
  p.block_margin_mm = margin;
  p.block_count = blocks;
  Execution exec;
  exec.threads = threads;
  Tetrahedralization t;
  const airtree::Status st =
      airtree::delaunay_tetrahedralize(xyz.data(), xyz.size() / 3, s, p, exec, &t, stats);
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
  for (int k = 0; k <= 16; ++k)
    for (int j = 0; j <= 16; ++j)
      for (int i = 0; i <= 16; ++i) {
        const int d = std::max({std::abs(i - 8), std::abs(j - 8), std::abs(k - 8)});
        if (d % 4 != 0 && d != 7) continue;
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
  {
    // Below kDelaunayBlockPathPoints the automatic block count is one plain call: the complete
    // Delaunay.
    DelaunayStats stats;
    const Tetrahedralization small = tetrahedralize(xyz, s, margin, 0, 2, &stats);
    CHECK(stats.blocks == 1);
    CHECK(small.tet_v == global.tet_v);
    CHECK(small.tet_n == global.tet_n);
    CHECK(small.omitted_radius_mm == 0);
  }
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
    CHECK(negative_tets(xyz, s, t) == 0);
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
  for (int blocks : {2, 3, 8}) {
    CAPTURE(blocks);
    DelaunayStats stats;
    const Tetrahedralization t1 = tetrahedralize(xyz, s, margin, blocks, 1, &stats);
    CHECK(!stats.fell_back);
    CHECK(stats.blocks == size_t(blocks));
    size_t hull = 0, omitted = 0;
    CHECK(check_adjacency(t1, &hull, &omitted) == 0);
    CHECK(hull == hull1);
    CHECK(omitted == omitted1);
    CHECK(tet_set(t1) == reference);
    // Bit for bit, whatever the block count: the sewn tetrahedra are in a canonical order.
    CHECK(t1.tet_v == one.tet_v);
    CHECK(t1.tet_n == one.tet_n);
    for (int threads : {2, 8}) {
      CAPTURE(threads);
      const Tetrahedralization t = tetrahedralize(xyz, s, margin, blocks, threads);
      CHECK(t.tet_v == t1.tet_v);  // bit for bit: the thread count never matters
      CHECK(t.tet_n == t1.tet_n);
    }
  }
  // A memory limit that holds the output and one block (not two) runs one block at a time,
  // with the same result; two blocks' worth runs two; less than one block fails at once.
  DelaunayParams p;
  p.block_margin_mm = margin;
  p.block_count = 8;
  Execution exec;
  exec.threads = 8;
  DelaunayStats free_stats;
  const Tetrahedralization eight = tetrahedralize(xyz, s, margin, 8, 8, &free_stats);
  const size_t n = xyz.size() / 3;
  const uint64_t block = kDelaunayBytesPerBlockPoint * free_stats.max_block_points;
  const uint64_t output = kDelaunayBytesPerPoint * n;
  for (int in_flight : {1, 2}) {
    CAPTURE(in_flight);
    exec.memory_limit_bytes = output + uint64_t(in_flight) * block + block / 2;
    Tetrahedralization limited;
    DelaunayStats stats;
    REQUIRE(airtree::delaunay_tetrahedralize(xyz.data(), n, s, p, exec, &limited, &stats).ok());
    CHECK(stats.blocks_in_flight == size_t(in_flight));
    CHECK(tet_set(limited) == reference);
    CHECK(limited.tet_v == eight.tet_v);
    CHECK(limited.tet_n == eight.tet_n);
  }
  exec.memory_limit_bytes = output + block - 1;
  Tetrahedralization refused;
  const Status st = airtree::delaunay_tetrahedralize(xyz.data(), n, s, p, exec, &refused, nullptr);
  CHECK(st.code == StatusCode::kLimitExceeded);
  CHECK(st.detail.find("over the memory limit") != std::string::npos);
  CHECK(refused.tet_count() == 0);
  // The floor the pipeline checks first: the output and one eighth of the points in flight.
  CHECK(delaunay_memory_floor(n, p) == output + kDelaunayBytesPerBlockPoint * ((n + 7) / 8));
  CHECK(delaunay_memory_floor(n, p) <= output + block);
}

TEST_CASE("the one-call path refuses a memory limit below its need, and meets one above") {
  const std::vector<float> xyz = lattice_shells();
  const size_t n = xyz.size() / 3;
  const double s[3] = {1.0, 1.0, 1.0};
  const DelaunayParams one_call;  // no margin: one Qhull call on the unmoved points
  const uint64_t need = delaunay_memory_floor(n, one_call);
  CHECK(need == (kDelaunayBytesPerBlockPoint + kDelaunayBytesPerPoint) * n);
  Execution exec;
  exec.memory_limit_bytes = need - 1;
  Tetrahedralization t;
  const Status st = airtree::delaunay_tetrahedralize(xyz.data(), n, s, one_call, exec, &t, nullptr);
  CHECK(st.code == StatusCode::kLimitExceeded);
  CHECK(st.detail.find("one Qhull call on") != std::string::npos);
  exec.memory_limit_bytes = need;
  CHECK(airtree::delaunay_tetrahedralize(xyz.data(), n, s, one_call, exec, &t, nullptr).ok());
  CHECK(t.tet_count() > 0);
}

namespace {

const double kPi = 3.14159265358979323846;

// A jittered Fibonacci sphere (the airway) inside a box of noise points (the lung), corners on
// the box: the synthetic case of test_carve, larger.
void sphere_in_noise(std::vector<float>* xyz, std::vector<float>* seeds) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> jitter(-0.02, 0.02), u(0, 60);
  const double golden = kPi * (3 - std::sqrt(5.0));
  const int n = 1500;
  for (int i = 0; i < n; ++i) {
    const double z = 1 - 2 * (i + 0.5) / n, rho = std::sqrt(1 - z * z), phi = golden * i;
    const double r = 4 * (1 + jitter(rng));
    xyz->insert(xyz->end(), {float(30 + r * rho * std::cos(phi)),
                             float(30 + r * rho * std::sin(phi)), float(30 + r * z)});
  }
  for (int c = 0; c < 8; ++c)
    xyz->insert(xyz->end(), {c & 1 ? 60.f : 0.f, c & 2 ? 60.f : 0.f, c & 4 ? 60.f : 0.f});
  for (int added = 0; added < 6000;) {
    const double p[3] = {u(rng), u(rng), u(rng)};
    const double d = std::sqrt((p[0] - 30) * (p[0] - 30) + (p[1] - 30) * (p[1] - 30) +
                               (p[2] - 30) * (p[2] - 30));
    if (d < 5) continue;
    xyz->insert(xyz->end(), {float(p[0]), float(p[1]), float(p[2])});
    ++added;
  }
  *seeds = {30.f, 30.f, 30.f, 31.f, 30.f, 29.f, 29.f, 31.f, 30.f};
}

using Tri = std::array<uint32_t, 3>;
std::set<Tri> triangles_by_input_index(const std::vector<float>& xyz, const airtree::TriMesh& m) {
  std::map<std::array<float, 3>, uint32_t> index;
  for (size_t p = 0; p < xyz.size() / 3; ++p)
    index.insert({{xyz[3 * p], xyz[3 * p + 1], xyz[3 * p + 2]}, uint32_t(p)});
  std::set<Tri> s;
  for (size_t t = 0; t < m.triangle_count(); ++t) {
    Tri k;
    for (int c = 0; c < 3; ++c) {
      const float* v = &m.vertices[3 * m.triangles[3 * t + c]];
      k[size_t(c)] = index.at({v[0], v[1], v[2]});
    }
    // Rotate so the smallest index comes first (keeps the orientation).
    std::rotate(k.begin(), std::min_element(k.begin(), k.end()), k.end());
    s.insert(k);
  }
  return s;
}

airtree::TriMesh carve(const std::vector<float>& xyz, const Tetrahedralization& t,
                       const std::vector<float>& seeds, const airtree::CarveParams& cp,
                       airtree::CarveStats* stats = nullptr) {
  airtree::VolumeGeometry g;
  g.dims[0] = g.dims[1] = g.dims[2] = 61;
  airtree::TriMesh m;
  const airtree::Status s =
      airtree::carve_surface(xyz.data(), xyz.size() / 3, t, seeds, g, cp, Execution{}, &m, stats);
  REQUIRE_MESSAGE(s.ok(), s.detail);
  return m;
}

}  // namespace

TEST_CASE(
    "leaving out the tetrahedra wider than max_tet_radius_mm does not change the carved surface") {
  std::vector<float> xyz, seeds;
  sphere_in_noise(&xyz, &seeds);
  const double s[3] = {1, 1, 1};
  Tetrahedralization full;
  REQUIRE(airtree::delaunay_tetrahedralize(xyz.data(), xyz.size() / 3, s, Execution{}, &full).ok());
  airtree::CarveParams cp;
  cp.max_tet_radius_mm = 6.0;
  airtree::CarveStats full_stats;
  const std::set<Tri> expected =
      triangles_by_input_index(xyz, carve(xyz, full, seeds, cp, &full_stats));
  REQUIRE(full_stats.oversized_tets > 0);
  // Remove every tetrahedron wider than the bound by hand; faces toward them become kOmittedTet.
  for (double bound : {6.0, 9.0}) {
    CAPTURE(bound);
    std::vector<uint32_t> renum(full.tet_count(), kNoIndex);
    Tetrahedralization part;
    for (size_t k = 0; k < full.tet_count(); ++k) {
      if (radius(xyz, s, sorted_tet(full, k)) > bound) continue;
      renum[k] = uint32_t(part.tet_count());
      part.tet_v.insert(part.tet_v.end(), full.tet_v.begin() + ptrdiff_t(4 * k),
                        full.tet_v.begin() + ptrdiff_t(4 * k + 4));
    }
    for (size_t k = 0; k < full.tet_count(); ++k) {
      if (renum[k] == kNoIndex) continue;
      for (int i = 0; i < 4; ++i) {
        const uint32_t u = full.tet_n[4 * k + i];
        part.tet_n.push_back(u == kNoIndex          ? kNoIndex
                             : renum[u] == kNoIndex ? kOmittedTet
                                                    : renum[u]);
      }
    }
    part.omitted_radius_mm = bound;
    CHECK(part.tet_count() < full.tet_count());
    CHECK(triangles_by_input_index(xyz, carve(xyz, part, seeds, cp)) == expected);
    // The carving refuses a partial tetrahedralization it cannot treat the same way.
    airtree::CarveParams wider = cp;
    wider.max_tet_radius_mm = bound + 1;
    airtree::TriMesh m;
    airtree::VolumeGeometry g;
    g.dims[0] = g.dims[1] = g.dims[2] = 61;
    CHECK(airtree::carve_surface(xyz.data(), xyz.size() / 3, part, seeds, g, wider, Execution{}, &m,
                                 nullptr)
              .code == StatusCode::kInvalidArgument);
    wider.max_tet_radius_mm = 0;
    CHECK(airtree::carve_surface(xyz.data(), xyz.size() / 3, part, seeds, g, wider, Execution{}, &m,
                                 nullptr)
              .code == StatusCode::kInvalidArgument);
  }
}

TEST_CASE("the surface carved from blocks equals the one carved from one Qhull call") {
  std::vector<float> xyz, seeds;
  sphere_in_noise(&xyz, &seeds);
  const double s[3] = {1, 1, 1};
  Tetrahedralization full;
  REQUIRE(airtree::delaunay_tetrahedralize(xyz.data(), xyz.size() / 3, s, Execution{}, &full).ok());
  airtree::CarveParams cp;
  cp.max_tet_radius_mm = 6.0;
  const std::set<Tri> expected = triangles_by_input_index(xyz, carve(xyz, full, seeds, cp));
  REQUIRE(expected.size() > 1000);
  for (int blocks : {2, 8}) {
    for (int threads : {1, 8}) {
      CAPTURE(blocks);
      CAPTURE(threads);
      DelaunayStats stats;
      const Tetrahedralization t =
          tetrahedralize(xyz, s, cp.max_tet_radius_mm, blocks, threads, &stats);
      CHECK(!stats.fell_back);
      CHECK(stats.omitted_faces > 0);
      CHECK(triangles_by_input_index(xyz, carve(xyz, t, seeds, cp)) == expected);
    }
  }
}

namespace {
struct CancelProbe {
  uint64_t cancelled_at = 0, total = 0;
  int calls = 0;
};
bool cancel_inside_qhull(void* user, airtree::Stage, uint64_t done, uint64_t total) {
  CancelProbe* p = static_cast<CancelProbe*>(user);
  ++p->calls;
  if (done == 0) return true;
  p->cancelled_at = done;
  p->total = total;
  return false;
}
}  // namespace

TEST_CASE("a cancel stops Qhull itself, in one call and in blocks") {
  const std::vector<float> xyz = random_points(60000, 11, 300.0);
  const double s[3] = {1, 1, 1};
  for (int blocks : {0, 4}) {
    CAPTURE(blocks);
    CancelProbe probe;
    DelaunayParams p;
    p.block_margin_mm = blocks ? 20.0 : 0.0;
    p.block_count = blocks;
    Execution exec;
    exec.threads = 2;
    exec.progress.fn = cancel_inside_qhull;
    exec.progress.user = &probe;
    Tetrahedralization t;
    const airtree::Status st =
        airtree::delaunay_tetrahedralize(xyz.data(), xyz.size() / 3, s, p, exec, &t, nullptr);
    CHECK(st.code == StatusCode::kCancelled);
    CHECK(t.tet_count() == 0);
    // Progress units: 3 per point Qhull has added, then the bookkeeping: the cancel came while
    // Qhull was still adding points.
    CHECK(probe.cancelled_at > 0);
    CHECK(probe.cancelled_at < probe.total * 3 / 4);
  }
}

TEST_CASE(
    "from kDelaunayBlockPathPoints on the automatic count takes the block path, the same "
    "for 1 and 2 threads") {
  // Just above the threshold and just below it: the block path leaves the wide tetrahedra out
  // (omitted_radius_mm is the margin), one plain call keeps them all.
  const double s[3] = {0.7, 0.7, 1.25};
  const double margin = 6.0;
  const std::vector<float> above =
      random_points(airtree::kDelaunayBlockPathPoints + 500, 11, 100.0);
  DelaunayStats one_stats, two_stats;
  const Tetrahedralization one = tetrahedralize(above, s, margin, 0, 1, &one_stats);
  const Tetrahedralization two = tetrahedralize(above, s, margin, 0, 2, &two_stats);
  CHECK(one.omitted_radius_mm == margin);
  CHECK(two.omitted_radius_mm == margin);
  CHECK(one_stats.blocks == 1);
  if (std::thread::hardware_concurrency() >= 2) CHECK(two_stats.blocks == 2);
  CHECK(one.tet_v == two.tet_v);  // canonical order: the threads change only the time
  CHECK(one.tet_n == two.tet_n);
  const std::vector<float> below =
      random_points(airtree::kDelaunayBlockPathPoints - 500, 11, 100.0);
  DelaunayStats below_stats;
  const Tetrahedralization plain = tetrahedralize(below, s, margin, 0, 2, &below_stats);
  CHECK(plain.omitted_radius_mm == 0);
  CHECK(below_stats.blocks == 1);
}
