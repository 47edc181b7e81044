// smooth_mesh (Taubin lambda/mu): on a noisy icosphere and a noisy closed tube the surface gets
// closer to the analytic shape, the enclosed volume stays within 1 % of the noise-free mesh's,
// the mesh stays closed and manifold; 0 iterations change nothing; bad factors and a cancel are
// refused.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <random>
#include <utility>
#include <vector>

#include "airtree/mesh_stats.h"
#include "airtree/smooth.h"

using namespace airtree;

namespace {

// Unit icosphere: an icosahedron subdivided `levels` times, vertices projected on the sphere,
// outward (counter-clockwise seen from outside).
TriMesh icosphere(int levels) {
  const double t = (1 + std::sqrt(5.0)) / 2;
  std::vector<double> v = {-1, t,  0,  1, t, 0,  -1, -t, 0,  1, -t, 0, 0,  -1, t,  0,  1, t,
                           0,  -1, -t, 0, 1, -t, t,  0,  -1, t, 0,  1, -t, 0,  -1, -t, 0, 1};
  std::vector<uint32_t> f = {0, 11, 5,  0, 5,  1, 0, 1, 7, 0, 7,  10, 0, 10, 11, 1, 5, 9, 5, 11,
                             4, 11, 10, 2, 10, 7, 6, 7, 1, 8, 3,  9,  4, 3,  4,  2, 3, 2, 6, 3,
                             6, 8,  3,  8, 9,  4, 9, 5, 2, 4, 11, 6,  2, 10, 8,  6, 7, 9, 8, 1};
  for (int l = 0; l < levels; ++l) {
    std::map<std::pair<uint32_t, uint32_t>, uint32_t> mid;
    auto midpoint = [&](uint32_t a, uint32_t b) {
      const auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      const uint32_t id = uint32_t(v.size() / 3);
      for (int c = 0; c < 3; ++c) v.push_back((v[3 * a + c] + v[3 * b + c]) / 2);
      mid[key] = id;
      return id;
    };
    std::vector<uint32_t> g;
    for (size_t k = 0; k < f.size(); k += 3) {
      const uint32_t a = f[k], b = f[k + 1], c = f[k + 2];
      const uint32_t ab = midpoint(a, b), bc = midpoint(b, c), ca = midpoint(c, a);
      for (uint32_t x : {a, ab, ca, b, bc, ab, c, ca, bc, ab, bc, ca}) g.push_back(x);
    }
    f.swap(g);
  }
  TriMesh m;
  for (size_t k = 0; k < v.size(); k += 3) {
    const double r = std::sqrt(v[k] * v[k] + v[k + 1] * v[k + 1] + v[k + 2] * v[k + 2]);
    for (int c = 0; c < 3; ++c) m.vertices.push_back(float(v[k + c] / r));
  }
  m.triangles = f;
  return m;
}

// Closed tube of radius r along z, length len: `around` vertices per ring, rings every `step`,
// each end closed by a fan to a centre vertex; outward.
TriMesh closed_tube(double r, double len, int around, double step) {
  TriMesh m;
  const int rings = int(std::lround(len / step)) + 1;
  const double pi = std::acos(-1.0);
  for (int k = 0; k < rings; ++k)
    for (int i = 0; i < around; ++i) {
      const double a = 2 * pi * i / around;
      m.vertices.insert(m.vertices.end(),
                        {float(r * std::cos(a)), float(r * std::sin(a)), float(k * step)});
    }
  const uint32_t bottom = uint32_t(m.vertex_count()), top = bottom + 1;
  m.vertices.insert(m.vertices.end(), {0.f, 0.f, 0.f, 0.f, 0.f, float((rings - 1) * step)});
  auto id = [&](int k, int i) { return uint32_t(k * around + i % around); };
  for (int k = 0; k + 1 < rings; ++k)
    for (int i = 0; i < around; ++i) {
      // (around, along) is right-handed with the outward radius.
      m.triangles.insert(m.triangles.end(), {id(k, i), id(k, i + 1), id(k + 1, i + 1)});
      m.triangles.insert(m.triangles.end(), {id(k, i), id(k + 1, i + 1), id(k + 1, i)});
    }
  for (int i = 0; i < around; ++i) {
    m.triangles.insert(m.triangles.end(), {bottom, id(0, i + 1), id(0, i)});
    m.triangles.insert(m.triangles.end(), {top, id(rings - 1, i), id(rings - 1, i + 1)});
  }
  return m;
}

// Every vertex moved along its direction from the axis (or centre) by a uniform random amount in
// [-amp, amp] (fixed seed).
void add_noise(TriMesh* m, double amp, bool radial_from_axis) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-amp, amp);
  for (size_t v = 0; v < m->vertex_count(); ++v) {
    float* p = &m->vertices[3 * v];
    const double d[3] = {p[0], p[1], radial_from_axis ? 0.0 : double(p[2])};
    const double n = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    const double e = u(rng);
    if (n > 0)
      for (int c = 0; c < 3; ++c) p[c] = float(p[c] + e * d[c] / n);
  }
}

// RMS of the distance to the sphere of radius r about the origin.
double sphere_rms(const TriMesh& m, double r) {
  double s = 0;
  for (size_t v = 0; v < m.vertex_count(); ++v) {
    const float* p = &m.vertices[3 * v];
    const double d = std::sqrt(double(p[0]) * p[0] + double(p[1]) * p[1] + double(p[2]) * p[2]);
    s += (d - r) * (d - r);
  }
  return std::sqrt(s / double(m.vertex_count()));
}

// RMS of the distance to the cylinder of radius r about z, over the side vertices [begin, end)
// (away from the ends, whose rim the smoothing rounds, as it should).
double tube_rms(const TriMesh& m, double r, size_t begin, size_t end) {
  double s = 0;
  for (size_t v = begin; v < end; ++v) {
    const float* p = &m.vertices[3 * v];
    const double d = std::sqrt(double(p[0]) * p[0] + double(p[1]) * p[1]);
    s += (d - r) * (d - r);
  }
  return std::sqrt(s / double(end - begin));
}

}  // namespace

TEST_CASE("Taubin smoothing brings a noisy sphere back to the sphere and keeps its volume") {
  const double r = 10;
  TriMesh clean = icosphere(4);  // 2562 vertices, edges about 0.08 r
  for (float& x : clean.vertices) x *= float(r);
  const VolumeGeometry g;
  const MeshStats s0 = mesh_stats(clean, g);
  REQUIRE(s0.closed);
  REQUIRE(s0.manifold);
  TriMesh noisy = clean;
  add_noise(&noisy, 0.3, false);
  const double rough_before = sphere_rms(noisy, r);
  for (int n : {5, 10, 20}) {
    CAPTURE(n);
    TriMesh m = noisy;
    SmoothParams p;
    p.smooth_iterations = n;
    SmoothStats st;
    REQUIRE(smooth_mesh(&m, p, Progress{}, &st).ok());
    CHECK(st.iterations == n);
    CHECK(m.triangles == noisy.triangles);
    const MeshStats s = mesh_stats(m, g);
    CHECK(s.closed);
    CHECK(s.manifold);
    const double rough = sphere_rms(m, r);
    MESSAGE("sphere, N = ", n, ": RMS distance to the sphere ", rough_before, " -> ", rough,
            " mm, volume ", s0.volume_ml * 1000, " -> ", s.volume_ml * 1000, " mm3");
    CHECK(rough < 0.5 * rough_before);
    CHECK(std::fabs(s.volume_ml / s0.volume_ml - 1) < 0.01);
  }
}

TEST_CASE("Taubin smoothing of a noisy closed tube at airway scale keeps its volume") {
  // A 3 mm radius tube sampled about every 0.7 mm, the scale of a segmental bronchus's mesh.
  const double r = 3;
  TriMesh clean = closed_tube(r, 30, 28, 0.7);
  const size_t side = clean.vertex_count() - 2;      // 43 rings of 28
  const size_t begin = 8 * 28, end = side - 8 * 28;  // 5.6 mm from either end
  const VolumeGeometry g;
  const MeshStats s0 = mesh_stats(clean, g);
  REQUIRE(s0.closed);
  REQUIRE(s0.manifold);
  REQUIRE(s0.volume_ml > 0);
  TriMesh m = clean;
  add_noise(&m, 0.2, true);
  const double rough_before = tube_rms(m, r, begin, end);
  SmoothParams p;
  p.smooth_iterations = 10;
  REQUIRE(smooth_mesh(&m, p, Progress{}, nullptr).ok());
  const MeshStats s = mesh_stats(m, g);
  CHECK(s.closed);
  CHECK(s.manifold);
  const double rough = tube_rms(m, r, begin, end);
  MESSAGE("tube: RMS distance to the cylinder ", rough_before, " -> ", rough, " mm, volume ",
          s0.volume_ml * 1000, " -> ", s.volume_ml * 1000, " mm3");
  CHECK(rough < 0.5 * rough_before);
  CHECK(std::fabs(s.volume_ml / s0.volume_ml - 1) < 0.02);
}

TEST_CASE("Zero smoothing iterations leave the mesh as it is; bad factors are refused") {
  TriMesh m = icosphere(1);
  const TriMesh before = m;
  SmoothParams p;
  REQUIRE(smooth_mesh(&m, p, Progress{}, nullptr).ok());
  CHECK(m.vertices == before.vertices);
  p.smooth_iterations = 3;
  for (auto bad : {std::pair{0.0, -0.53}, std::pair{0.5, 0.1}, std::pair{1.5, -0.53}}) {
    p.smooth_lambda = bad.first;
    p.smooth_mu = bad.second;
    CHECK(smooth_mesh(&m, p, Progress{}, nullptr).code == StatusCode::kInvalidArgument);
  }
  CHECK(m.vertices == before.vertices);
  p = SmoothParams{};
  p.smooth_iterations = 1;
  m.triangles.push_back(99999);
  m.triangles.push_back(0);
  m.triangles.push_back(1);
  CHECK(smooth_mesh(&m, p, Progress{}, nullptr).code == StatusCode::kInvalidArgument);
}

TEST_CASE("A cancel during smoothing stops it with kCancelled") {
  TriMesh m = icosphere(2);
  SmoothParams p;
  p.smooth_iterations = 50;
  int calls = 0;
  Progress progress;
  progress.user = &calls;
  progress.fn = [](void* user, Stage stage, uint64_t, uint64_t) {
    CHECK(stage == Stage::kCarve);
    return ++*static_cast<int*>(user) < 3;
  };
  SmoothStats st;
  const Status s = smooth_mesh(&m, p, progress, &st);
  CHECK(s.code == StatusCode::kCancelled);
  CHECK(st.iterations == 3);
}
