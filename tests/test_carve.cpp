// Carving (paper III-D) checked on synthetic point clouds with known surfaces and against a naive
// relabelling implementation of the same set-merging rules.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <random>
#include <set>
#include <vector>

#include "airtree/carve.h"
#include "airtree/delaunay.h"
#include "airtree/mesh_stats.h"

using airtree::CarveParams;
using airtree::CarveStats;
using airtree::kNoIndex;
using airtree::StatusCode;
using airtree::Tetrahedralization;
using airtree::TriMesh;
using airtree::VolumeGeometry;

namespace {

const double kPi = 3.14159265358979323846;

// Fibonacci sphere with a small radial jitter (keeps the input off exact cosphericity).
void add_sphere(std::vector<float>* xyz, double cx, double cy, double cz, double r, int n,
                std::mt19937* rng, double jitter = 0.02) {
  std::uniform_real_distribution<double> u(-jitter, jitter);
  const double golden = kPi * (3 - std::sqrt(5.0));
  for (int i = 0; i < n; ++i) {
    const double z = 1 - 2 * (i + 0.5) / n, rho = std::sqrt(1 - z * z), phi = golden * i;
    const double rr = r * (1 + u(*rng));
    xyz->push_back(float(cx + rr * rho * std::cos(phi)));
    xyz->push_back(float(cy + rr * rho * std::sin(phi)));
    xyz->push_back(float(cz + rr * z));
  }
}

// Hull points on a box's corners and faces, and noise points in the box away from the objects.
template <typename Outside>
void add_box_and_noise(std::vector<float>* xyz, double lo, double hi, int noise, Outside outside,
                       std::mt19937* rng) {
  for (int c = 0; c < 8; ++c) {
    xyz->push_back(float(c & 1 ? hi : lo));
    xyz->push_back(float(c & 2 ? hi : lo));
    xyz->push_back(float(c & 4 ? hi : lo));
  }
  std::uniform_real_distribution<double> u(lo, hi);
  for (int added = 0; added < noise;) {
    const double p[3] = {u(*rng), u(*rng), u(*rng)};
    if (!outside(p)) continue;
    for (double v : p) xyz->push_back(float(v));
    ++added;
  }
}

struct Result {
  airtree::Status status;
  TriMesh mesh;
  CarveStats stats;
};

Result carve(const std::vector<float>& xyz, const std::vector<float>& seeds,
             const VolumeGeometry& g, const CarveParams& params = CarveParams()) {
  Tetrahedralization t;
  Result r;
  r.status = airtree::delaunay_tetrahedralize(xyz.data(), xyz.size() / 3, g.spacing,
                                              airtree::Execution{}, &t);
  if (!r.status.ok()) return r;
  r.status = airtree::carve_surface(xyz.data(), xyz.size() / 3, t, seeds, g, params,
                                    airtree::Execution{}, &r.mesh, &r.stats);
  return r;
}

// Every undirected edge in exactly two triangles, used once in each direction (consistent
// orientation of a closed 2-manifold-with-pinches).
bool closed_and_consistent(const TriMesh& m) {
  std::map<std::pair<uint32_t, uint32_t>, int> directed;
  for (size_t t = 0; t < m.triangle_count(); ++t)
    for (int c = 0; c < 3; ++c)
      directed[{m.triangles[3 * t + c], m.triangles[3 * t + (c + 1) % 3]}]++;
  for (const auto& e : directed) {
    if (e.second != 1) return false;
    auto rev = directed.find({e.first.second, e.first.first});
    if (rev == directed.end() || rev->second != 1) return false;
  }
  return true;
}

// Signed enclosed volume in (scaled) ijk by the divergence theorem, computed here from scratch.
double signed_volume(const TriMesh& m, const double s[3]) {
  double v6 = 0;
  for (size_t t = 0; t < m.triangle_count(); ++t) {
    double p[3][3];
    for (int c = 0; c < 3; ++c)
      for (int a = 0; a < 3; ++a) p[c][a] = m.vertices[3 * m.triangles[3 * t + c] + a] * s[a];
    v6 += p[0][0] * (p[1][1] * p[2][2] - p[1][2] * p[2][1]) -
          p[0][1] * (p[1][0] * p[2][2] - p[1][2] * p[2][0]) +
          p[0][2] * (p[1][0] * p[2][1] - p[1][1] * p[2][0]);
  }
  return v6 / 6;
}

double max_radius_error(const TriMesh& m, const double c[3], double r, const double s[3]) {
  double worst = 0;
  for (size_t v = 0; v < m.vertex_count(); ++v) {
    double d2 = 0;
    for (int a = 0; a < 3; ++a) {
      const double d = (m.vertices[3 * v + a] - c[a]) * s[a];
      d2 += d * d;
    }
    worst = std::max(worst, std::fabs(std::sqrt(d2) - r));
  }
  return worst;
}

VolumeGeometry unit_geometry() {
  VolumeGeometry g;
  g.dims[0] = g.dims[1] = g.dims[2] = 64;
  return g;
}

double ball_volume(double r) { return 4.0 / 3.0 * kPi * r * r * r; }
// The cap of height h cut off a ball of radius r.
double cap_volume(double r, double h) { return kPi * h * h * (3 * r - h) / 3; }

}  // namespace

TEST_CASE("a sampled sphere inside a noisy box is carved into a closed outward surface") {
  std::mt19937 rng(2024);
  std::vector<float> xyz;
  const double c[3] = {30, 30, 30}, r = 10;
  add_sphere(&xyz, c[0], c[1], c[2], r, 2000, &rng);
  add_box_and_noise(
      &xyz, 0, 60, 300,
      [&](const double* p) {
        const double d = std::sqrt((p[0] - c[0]) * (p[0] - c[0]) + (p[1] - c[1]) * (p[1] - c[1]) +
                                   (p[2] - c[2]) * (p[2] - c[2]));
        return d > r + 3;
      },
      &rng);
  const VolumeGeometry g = unit_geometry();
  Result res = carve(xyz, {30.f, 30.f, 30.f}, g);
  REQUIRE_MESSAGE(res.status.ok(), res.status.detail);
  MESSAGE("triangles " << res.mesh.triangle_count() << " components " << res.stats.components
                       << " initial " << res.stats.initial_triangles);
  CHECK(closed_and_consistent(res.mesh));
  CHECK(res.stats.seed_tets == 1);
  CHECK(max_radius_error(res.mesh, c, r, g.spacing) < 0.03 * r);
  const double vol = signed_volume(res.mesh, g.spacing);
  CHECK(vol == doctest::Approx(4.0 / 3.0 * kPi * r * r * r).epsilon(0.03));
  // A sphere of 2000 samples is a closed surface with 2V - 4 triangles (Euler, genus 0).
  CHECK(res.mesh.triangle_count() == 2 * res.mesh.vertex_count() - 4);
}

TEST_CASE("offset_surface moves a carved sphere out by the offset, anisotropic spacing included") {
  for (double sz : {1.0, 2.0}) {
    std::mt19937 rng(99);
    VolumeGeometry g = unit_geometry();
    g.spacing[2] = sz;
    // The sphere of radius 10 mm around (30, 30, 30) mm, given in ijk.
    const double cmm[3] = {30, 30, 30}, r = 10;
    std::vector<float> mm;
    add_sphere(&mm, cmm[0], cmm[1], cmm[2], r, 2000, &rng, 0.005);
    add_box_and_noise(
        &mm, 0, 60, 300,
        [&](const double* p) {
          const double dx = p[0] - cmm[0], dy = p[1] - cmm[1], dz = p[2] - cmm[2];
          return std::sqrt(dx * dx + dy * dy + dz * dz) > r + 3;
        },
        &rng);
    std::vector<float> xyz(mm.size());
    for (size_t i = 0; i < mm.size(); ++i) xyz[i] = float(mm[i] / g.spacing[i % 3]);
    const float seed[3] = {30.f, 30.f, float(30 / sz)};
    Result res = carve(xyz, {seed[0], seed[1], seed[2]}, g);
    REQUIRE_MESSAGE(res.status.ok(), res.status.detail);
    const double cijk[3] = {30, 30, 30 / sz};
    for (double d : {0.3, -0.5}) {
      TriMesh m = res.mesh;
      airtree::offset_surface(&m, g, d);
      CHECK(max_radius_error(m, cijk, r + d, g.spacing) < 0.01 * r);
      const double r3 = (r + d) * (r + d) * (r + d);
      CHECK(signed_volume(m, g.spacing) == doctest::Approx(4.0 / 3.0 * kPi * r3).epsilon(0.02));
    }
    TriMesh same = res.mesh;
    airtree::offset_surface(&same, g, 0.0);
    CHECK(same.vertices == res.mesh.vertices);
  }
}

namespace {

double dist(const double* p, const double* c) {
  return std::sqrt((p[0] - c[0]) * (p[0] - c[0]) + (p[1] - c[1]) * (p[1] - c[1]) +
                   (p[2] - c[2]) * (p[2] - c[2]));
}

struct TwoSpheres {
  std::vector<float> xyz;
  double a[3] = {22, 30, 30}, b[3] = {45, 30, 30};
  double ra = 9, rb = 6;
  TwoSpheres() {
    std::mt19937 rng(77);
    add_sphere(&xyz, a[0], a[1], a[2], ra, 1600, &rng);
    add_sphere(&xyz, b[0], b[1], b[2], rb, 700, &rng);
    add_box_and_noise(
        &xyz, 0, 64, 300,
        [&](const double* p) { return dist(p, a) > ra + 2 && dist(p, b) > rb + 2; }, &rng);
  }
};

}  // namespace

TEST_CASE("of two separated spheres only the seeded, larger one is kept") {
  TwoSpheres s;
  const VolumeGeometry g = unit_geometry();
  Result res = carve(s.xyz, {22.f, 30.f, 30.f}, g);
  REQUIRE_MESSAGE(res.status.ok(), res.status.detail);
  CHECK(closed_and_consistent(res.mesh));
  CHECK(max_radius_error(res.mesh, s.a, s.ra, g.spacing) < 0.03 * s.ra);
  CHECK(signed_volume(res.mesh, g.spacing) ==
        doctest::Approx(4.0 / 3.0 * kPi * s.ra * s.ra * s.ra).epsilon(0.03));
  // The unseeded cavity has more than 100 tetrahedra, so the size limit keeps it out of B and it
  // is a second component of the initial reconstruction, dropped as the smaller one.
  CHECK(res.stats.components == 2);
  CHECK(res.stats.initial_triangles > res.stats.kept_triangles);
}

TEST_CASE("without the size limit the unseeded cavity is swallowed by the boundary set") {
  TwoSpheres s;
  const VolumeGeometry g = unit_geometry();
  CarveParams no_limit;
  no_limit.size_limit = 0xffffffffu;
  no_limit.keep_largest_component = false;
  Result res = carve(s.xyz, {22.f, 30.f, 30.f}, g, no_limit);
  REQUIRE_MESSAGE(res.status.ok(), res.status.detail);
  CHECK(res.stats.components == 1);
  CHECK(max_radius_error(res.mesh, s.a, s.ra, g.spacing) < 0.03 * s.ra);

  CarveParams limit;
  limit.keep_largest_component = false;
  Result kept = carve(s.xyz, {22.f, 30.f, 30.f}, g, limit);
  REQUIRE(kept.status.ok());
  CHECK(kept.stats.components == 2);
  CHECK(kept.mesh.triangle_count() == kept.stats.initial_triangles);
  CHECK(closed_and_consistent(kept.mesh));
  CHECK(signed_volume(kept.mesh, g.spacing) ==
        doctest::Approx(4.0 / 3.0 * kPi * (s.ra * s.ra * s.ra + s.rb * s.rb * s.rb)).epsilon(0.03));
}

namespace {

// Two sampled spheres (centres a, b on the x axis) with holes where a tube of radius `tube` along
// the x axis between them meets them.
void add_holed_spheres(std::vector<float>* xyz, const double a[3], double ra, const double b[3],
                       double rb, double tube, std::mt19937* rng) {
  std::vector<float> sphere;
  add_sphere(&sphere, a[0], a[1], a[2], ra, 4000, rng, 0.01);
  add_sphere(&sphere, b[0], b[1], b[2], rb, 1800, rng, 0.01);
  for (size_t i = 0; i < sphere.size(); i += 3) {
    const double p[3] = {sphere[i], sphere[i + 1], sphere[i + 2]};
    if (p[0] > a[0] && p[0] < b[0] && std::hypot(p[1] - a[1], p[2] - a[2]) < tube) continue;
    xyz->insert(xyz->end(), sphere.begin() + std::ptrdiff_t(i),
                sphere.begin() + std::ptrdiff_t(i + 3));
  }
}

// A ring of points 0.45 apart, radius r around the x axis through a, at x, turned by `phase`
// of a step, each coordinate jittered by 0.01.
void add_ring(std::vector<float>* xyz, double x, const double a[3], double r, double phase,
              std::mt19937* rng) {
  std::uniform_real_distribution<double> jitter(-0.01, 0.01);
  const int around = int(std::ceil(2 * kPi * r / 0.45));
  for (int k = 0; k < around; ++k) {
    const double phi = 2 * kPi * (k + phase) / around;
    xyz->push_back(float(x + jitter(*rng)));
    xyz->push_back(float(a[1] + r * (1 + jitter(*rng)) * std::cos(phi)));
    xyz->push_back(float(a[2] + r * (1 + jitter(*rng)) * std::sin(phi)));
  }
}

// The box and noise points outside both spheres and the tube between them (2 units of margin).
void add_noise_outside(std::vector<float>* xyz, const double a[3], double ra, const double b[3],
                       double rb, double tube, std::mt19937* rng) {
  add_box_and_noise(
      xyz, 0, 64, 300,
      [&](const double* p) {
        return dist(p, a) > ra + 2 && dist(p, b) > rb + 2 &&
               (std::hypot(p[1] - a[1], p[2] - a[2]) > tube + 2 || p[0] < a[0] || p[0] > b[0]);
      },
      rng);
}

// Two sampled spheres (the seeded chamber: radius 9 at x = 20; a second one: radius 6 at x = 42)
// joined by a sampled open tube of radius `tube` along the x axis through holes in both.
struct Chambers {
  std::vector<float> xyz;
  double a[3] = {20, 30, 30}, b[3] = {42, 30, 30};
  double ra = 9, rb = 6;
  explicit Chambers(double tube) {
    std::mt19937 rng(4242);
    add_holed_spheres(&xyz, a, ra, b, rb, tube, &rng);
    const double x0 = a[0] + std::sqrt(ra * ra - tube * tube),
                 x1 = b[0] - std::sqrt(rb * rb - tube * tube);
    for (double x = x0; x <= x1; x += 0.45)
      add_ring(&xyz, x, a, tube, 0.5 * (int(x / 0.45) % 2), &rng);
    add_noise_outside(&xyz, a, ra, b, rb, tube, &rng);
  }
};

}  // namespace

TEST_CASE("a cavity joined to the airway only through a narrow channel joins the boundary set") {
  const VolumeGeometry g = unit_geometry();
  const std::vector<float> seed = {20.f, 30.f, 30.f};
  CarveParams paper;
  paper.cavity_ratio = 0;
  // Volume of the union of both balls and the tube between them (minus the two spherical caps
  // that the tube's ends cut off inside the balls).
  auto union_volume = [](const Chambers& c, double tube) {
    const double x0 = c.a[0] + std::sqrt(c.ra * c.ra - tube * tube);
    const double x1 = c.b[0] - std::sqrt(c.rb * c.rb - tube * tube);
    return ball_volume(c.ra) + ball_volume(c.rb) + kPi * tube * tube * (x1 - x0) -
           cap_volume(c.ra, c.ra - (x0 - c.a[0])) - cap_volume(c.rb, c.rb - (c.b[0] - x1));
  };

  // Through a channel of radius 1 the second sphere (radius 6) is a cavity of its own: it joins
  // B and the airway is the seeded sphere alone. The paper's rules take both spheres.
  const Chambers narrow(1.0);
  Result res = carve(narrow.xyz, seed, g);
  REQUIRE_MESSAGE(res.status.ok(), res.status.detail);
  MESSAGE("narrow channel: volume " << signed_volume(res.mesh, g.spacing) << ", cavities "
                                    << res.stats.cavities << " (" << res.stats.cavity_tets
                                    << " tets)");
  CHECK(airtree::mesh_stats(res.mesh, g).closed);
  CHECK(res.stats.cavities >= 1);
  CHECK(signed_volume(res.mesh, g.spacing) ==
        doctest::Approx(4.0 / 3.0 * kPi * narrow.ra * narrow.ra * narrow.ra).epsilon(0.02));
  Result both = carve(narrow.xyz, seed, g, paper);
  REQUIRE(both.status.ok());
  CHECK(both.stats.cavities == 0);
  CHECK(signed_volume(both.mesh, g.spacing) ==
        doctest::Approx(union_volume(narrow, 1.0)).epsilon(0.02));

  // Through a channel of radius 3.5 (more than half the second sphere's radius) both spheres and
  // the channel are the airway. Here the paper's rules also leak into the sparse noise around the
  // junctions (a large unclassified set reaching O through the sampled wall); the rule sends it
  // to B.
  const Chambers wide(3.5);
  Result open = carve(wide.xyz, seed, g);
  REQUIRE(open.status.ok());
  Result leak = carve(wide.xyz, seed, g, paper);
  REQUIRE(leak.status.ok());
  MESSAGE("wide channel: volume " << signed_volume(open.mesh, g.spacing)
                                  << " (paper: " << signed_volume(leak.mesh, g.spacing)
                                  << "), union " << union_volume(wide, 3.5));
  CHECK(airtree::mesh_stats(open.mesh, g).closed);
  CHECK(signed_volume(open.mesh, g.spacing) ==
        doctest::Approx(union_volume(wide, 3.5)).epsilon(0.02));
  CHECK(signed_volume(leak.mesh, g.spacing) > 2 * union_volume(wide, 3.5));
}

TEST_CASE("a closed tube is carved with its cylinder volume, anisotropic spacing included") {
  // Cylinder of radius 5 mm, length 30 mm along k, with flat caps; spacing 0.8 x 0.8 x 1.5 mm.
  VolumeGeometry g = unit_geometry();
  g.spacing[0] = g.spacing[1] = 0.8;
  g.spacing[2] = 1.5;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> jit(-0.01, 0.01);
  std::vector<float> xyz;
  const double r = 5, z0 = 10, z1 = 40, cx = 25, cy = 25;  // mm
  auto push_mm = [&](double x, double y, double z) {
    xyz.push_back(float(x / g.spacing[0]));
    xyz.push_back(float(y / g.spacing[1]));
    xyz.push_back(float(z / g.spacing[2]));
  };
  const double step = 0.6;
  const int ring = int(2 * kPi * r / step);
  for (double z = z0; z <= z1 + 1e-9; z += step)
    for (int a = 0; a < ring; ++a) {
      const double phi = 2 * kPi * (a + 0.5 * (int(z / step) & 1)) / ring;
      push_mm(cx + r * (1 + jit(rng)) * std::cos(phi), cy + r * (1 + jit(rng)) * std::sin(phi), z);
    }
  for (double zc : {z0, z1})
    for (double x = -r; x <= r; x += step)
      for (double y = -r; y <= r; y += step)
        if (std::hypot(x, y) < r - step / 2)
          push_mm(cx + x + jit(rng), cy + y + jit(rng), zc + jit(rng));
  const size_t surface_points = xyz.size() / 3;
  std::uniform_real_distribution<double> u(0, 50);
  for (int c = 0; c < 8; ++c) push_mm(c & 1 ? 50 : 0, c & 2 ? 50 : 0, c & 4 ? 50 : 0);
  for (int n = 0; n < 200;) {
    const double p[3] = {u(rng), u(rng), u(rng)};
    if (std::hypot(p[0] - cx, p[1] - cy) < r + 2 && p[2] > z0 - 2 && p[2] < z1 + 2) continue;
    push_mm(p[0], p[1], p[2]);
    ++n;
  }
  const std::vector<float> seed = {float(cx / 0.8), float(cy / 0.8), float(25 / 1.5)};
  Result res = carve(xyz, seed, g);
  REQUIRE_MESSAGE(res.status.ok(), res.status.detail);
  CHECK(closed_and_consistent(res.mesh));
  CHECK(signed_volume(res.mesh, g.spacing) ==
        doctest::Approx(kPi * r * r * (z1 - z0)).epsilon(0.03));
  // Only surface samples are used as vertices.
  std::set<std::vector<float>> surf;
  for (size_t p = 0; p < surface_points; ++p)
    surf.insert({xyz[3 * p], xyz[3 * p + 1], xyz[3 * p + 2]});
  size_t foreign = 0;
  for (size_t v = 0; v < res.mesh.vertex_count(); ++v)
    foreign += !surf.count(
        {res.mesh.vertices[3 * v], res.mesh.vertices[3 * v + 1], res.mesh.vertices[3 * v + 2]});
  CHECK(foreign == 0);
}

TEST_CASE("carving is deterministic") {
  TwoSpheres s;
  const VolumeGeometry g = unit_geometry();
  Result a = carve(s.xyz, {22.f, 30.f, 30.f, 45.f, 30.f, 30.f}, g);
  Result b = carve(s.xyz, {22.f, 30.f, 30.f, 45.f, 30.f, 30.f}, g);
  REQUIRE(a.status.ok());
  REQUIRE(b.status.ok());
  CHECK(a.mesh.vertices == b.mesh.vertices);
  CHECK(a.mesh.triangles == b.mesh.triangles);
  CHECK(a.stats.seed_tets == 2);
}

TEST_CASE("seeds outside the hull or only on hull tetrahedra give no airway") {
  TwoSpheres s;
  const VolumeGeometry g = unit_geometry();
  Result outside = carve(s.xyz, {-5.f, 30.f, 30.f, 100.f, 100.f, 100.f}, g);
  CHECK(outside.status.code == StatusCode::kNoAirway);
  CHECK(outside.status.detail == "no seed point lies inside the wall-point hull");
  CHECK(outside.mesh.triangle_count() == 0);
  Result none = carve(s.xyz, {}, g);
  CHECK(none.status.code == StatusCode::kNoAirway);
  // Just above the middle of the box's bottom face (a hull face spanned by corners only): the
  // tetrahedron holding it has that hull face.
  Result corner = carve(s.xyz, {20.f, 30.f, 0.001f}, g);
  CHECK(corner.status.code == StatusCode::kNoAirway);
  CHECK(corner.stats.seeds_on_hull == 1);
}

TEST_CASE("malformed tetrahedralizations are rejected") {
  std::vector<float> xyz = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1};
  Tetrahedralization t;
  t.tet_v = {0, 1, 2, 7};
  t.tet_n = {kNoIndex, kNoIndex, kNoIndex, kNoIndex};
  TriMesh m;
  const VolumeGeometry g = unit_geometry();
  CHECK(airtree::carve_surface(xyz.data(), 4, t, {0.1f, 0.1f, 0.1f}, g, CarveParams(),
                               airtree::Execution{}, &m, nullptr)
            .code == StatusCode::kInvalidArgument);
  t.tet_v = {0, 1, 2, 3};
  t.tet_n = {5, kNoIndex, kNoIndex, kNoIndex};
  CHECK(airtree::carve_surface(xyz.data(), 4, t, {0.1f, 0.1f, 0.1f}, g, CarveParams(),
                               airtree::Execution{}, &m, nullptr)
            .code == StatusCode::kInvalidArgument);
  t.tet_n = {kNoIndex, kNoIndex, kNoIndex, kNoIndex};
  CHECK(airtree::carve_surface(xyz.data(), 4, t, {0.1f, 0.1f}, g, CarveParams(),
                               airtree::Execution{}, &m, nullptr)
            .code == StatusCode::kInvalidArgument);
}

namespace {

// Naive carving: one label per tetrahedron, merging by relabelling every tetrahedron and sizes
// by counting; circumradius from the circumcentre in the triangle's plane; O = every tetrahedron
// that contains a seed (brute force). Returns the oriented B-vs-rest triangles as point triples
// rotated to start at their smallest index.
std::multiset<std::vector<uint32_t>> naive_carve(const std::vector<float>& xyz,
                                                 const Tetrahedralization& t,
                                                 const std::vector<float>& seeds, uint32_t limit,
                                                 double max_tet_radius = 0, double cavity_ratio = 0,
                                                 double limit_radius = 0,
                                                 uint32_t limit_floor = 0) {
  const size_t n = t.tet_count();
  auto P = [&](uint32_t v, int a) { return double(xyz[3 * size_t(v) + a]); };
  auto orient = [&](const double* a, const double* b, const double* c, const double* d) {
    const double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
    const double v[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    const double w[3] = {d[0] - a[0], d[1] - a[1], d[2] - a[2]};
    return u[0] * (v[1] * w[2] - v[2] * w[1]) - u[1] * (v[0] * w[2] - v[2] * w[0]) +
           u[2] * (v[0] * w[1] - v[1] * w[0]);
  };
  enum { U = 0, O = 1, B = 2 };
  std::vector<uint32_t> label(n);
  std::vector<int> cls(n, U);
  for (size_t k = 0; k < n; ++k) label[k] = uint32_t(k);
  const uint32_t lb = uint32_t(n), lo = uint32_t(n + 1);
  for (size_t k = 0; k < n; ++k)
    for (int i = 0; i < 4; ++i)
      if (t.tet_n[4 * k + i] == kNoIndex) label[k] = lb;
  // Oversized tetrahedra join B: circumcentre x from the linear system 2 (p_c - p_0) . x =
  // |p_c|^2 - |p_0|^2 (c = 1..3), solved by Cramer's rule (the engine uses a closed form).
  if (max_tet_radius > 0)
    for (size_t k = 0; k < n; ++k) {
      if (label[k] == lb) continue;
      double A[3][3], r[3], p0[3];
      for (int a = 0; a < 3; ++a) p0[a] = P(t.tet_v[4 * k], a);
      for (int c = 1; c < 4; ++c) {
        r[c - 1] = 0;
        for (int a = 0; a < 3; ++a) {
          const double pc = P(t.tet_v[4 * k + c], a);
          A[c - 1][a] = 2 * (pc - p0[a]);
          r[c - 1] += pc * pc - p0[a] * p0[a];
        }
      }
      auto det3 = [](const double M[3][3]) {
        return M[0][0] * (M[1][1] * M[2][2] - M[1][2] * M[2][1]) -
               M[0][1] * (M[1][0] * M[2][2] - M[1][2] * M[2][0]) +
               M[0][2] * (M[1][0] * M[2][1] - M[1][1] * M[2][0]);
      };
      const double d = det3(A);
      if (d == 0) continue;
      double x[3];
      for (int col = 0; col < 3; ++col) {
        double M[3][3];
        for (int row = 0; row < 3; ++row)
          for (int a = 0; a < 3; ++a) M[row][a] = a == col ? r[row] : A[row][a];
        x[col] = det3(M) / d;
      }
      const double rad =
          std::sqrt((x[0] - p0[0]) * (x[0] - p0[0]) + (x[1] - p0[1]) * (x[1] - p0[1]) +
                    (x[2] - p0[2]) * (x[2] - p0[2]));
      if (rad > max_tet_radius) label[k] = lb;
    }
  for (size_t s = 0; s < seeds.size() / 3; ++s)
    for (size_t k = 0; k < n; ++k) {
      if (label[k] == lb) continue;
      double v[4][3], q[3] = {seeds[3 * s], seeds[3 * s + 1], seeds[3 * s + 2]};
      for (int c = 0; c < 4; ++c)
        for (int a = 0; a < 3; ++a) v[c][a] = P(t.tet_v[4 * k + c], a);
      bool inside = orient(v[0], v[1], v[2], v[3]) > 0;
      for (int c = 0; c < 4 && inside; ++c) {
        double w[4][3];
        std::copy(&v[0][0], &v[0][0] + 12, &w[0][0]);
        std::copy(q, q + 3, w[c]);
        inside = orient(w[0], w[1], w[2], w[3]) >= 0;
      }
      if (inside) label[k] = lo;
    }
  // As carve_surface: no seed in a non-B tetrahedron means no airway (kNoAirway, empty).
  if (std::find(label.begin(), label.end(), lo) == label.end()) return {};
  std::map<uint32_t, int> cls_of = {{lb, B}, {lo, O}};
  auto klass = [&](uint32_t l) {
    auto it = cls_of.find(l);
    return it == cls_of.end() ? U : it->second;
  };
  struct F {
    double r;
    size_t k;
    int i;
  };
  std::vector<F> faces;
  const int fv[4][3] = {{1, 2, 3}, {0, 3, 2}, {0, 1, 3}, {0, 2, 1}};
  for (size_t k = 0; k < n; ++k)
    for (int i = 0; i < 4; ++i) {
      const uint32_t m = t.tet_n[4 * k + i];
      if (m == kNoIndex || m < k) continue;
      // Circumcentre c = a + alpha u + beta v in the plane of (a, b, c).
      double a[3], u[3], v[3];
      for (int x = 0; x < 3; ++x) {
        a[x] = P(t.tet_v[4 * k + fv[i][0]], x);
        u[x] = P(t.tet_v[4 * k + fv[i][1]], x) - a[x];
        v[x] = P(t.tet_v[4 * k + fv[i][2]], x) - a[x];
      }
      const double uu = u[0] * u[0] + u[1] * u[1] + u[2] * u[2];
      const double vv = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
      const double uv = u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
      const double det = 2 * (uu * vv - uv * uv);
      const double alpha = (uu * vv - vv * uv) / det, beta = (vv * uu - uu * uv) / det;
      double r2 = 0;
      for (int x = 0; x < 3; ++x) r2 += (alpha * u[x] + beta * v[x]) * (alpha * u[x] + beta * v[x]);
      faces.push_back({std::sqrt(r2), k, i});
    }
  std::sort(faces.begin(), faces.end(), [](const F& x, const F& y) { return x.r > y.r; });
  std::map<uint32_t, double> widest;  // per unclassified label: widest triangle merged inside it
  for (const F& f : faces) {
    const uint32_t kl = label[f.k], ll = label[t.tet_n[4 * f.k + f.i]];
    if (kl == ll) continue;
    const int ck = klass(kl), cl = klass(ll);
    if (ck != U && cl != U) continue;
    auto size = [&](uint32_t l) { return size_t(std::count(label.begin(), label.end(), l)); };
    // The size limit following the local feature size: smaller for narrower triangles.
    uint32_t lim = limit;
    if (limit_radius > 0 && f.r < limit_radius)
      lim = std::max(std::min(limit, limit_floor), uint32_t(double(limit) * f.r / limit_radius));
    if (ck == B && size(ll) > lim) continue;
    if (cl == B && size(kl) > lim) continue;
    uint32_t keep = ck != U ? kl : ll, drop = keep == kl ? ll : kl;
    if (cavity_ratio > 0) {
      if (ck == U && cl == U) {
        widest[keep] = std::max({widest[kl], widest[ll], f.r});
      } else if (ck == O || cl == O) {
        // A large unclassified set meeting O through a triangle much narrower than itself: B.
        const uint32_t u = ck == U ? kl : ll;
        if (size(u) > limit && widest[u] > cavity_ratio * f.r) keep = lb, drop = u;
      }
    }
    for (uint32_t& l : label)
      if (l == drop) l = keep;
  }
  std::multiset<std::vector<uint32_t>> out;
  for (size_t k = 0; k < n; ++k) {
    if (label[k] == lb) continue;
    for (int i = 0; i < 4; ++i) {
      const uint32_t m = t.tet_n[4 * k + i];
      if (m == kNoIndex || label[m] != lb) continue;
      std::vector<uint32_t> tri = {t.tet_v[4 * k + fv[i][0]], t.tet_v[4 * k + fv[i][1]],
                                   t.tet_v[4 * k + fv[i][2]]};
      std::rotate(tri.begin(), std::min_element(tri.begin(), tri.end()), tri.end());
      out.insert(tri);
    }
  }
  return out;
}

}  // namespace

TEST_CASE("the disjoint-set carving matches a naive relabelling implementation") {
  const VolumeGeometry g = unit_geometry();
  int nonempty = 0;
  size_t oversized_seen = 0, cavities_seen = 0, splits_seen = 0;
  for (int trial = 0; trial < 40; ++trial) {
    std::mt19937 rng(1000 + trial);
    std::uniform_real_distribution<float> u(0.f, 10.f);
    std::vector<float> xyz;
    const int count = 60 + 5 * trial;
    for (int i = 0; i < 3 * count; ++i) xyz.push_back(u(rng));
    std::vector<float> seeds;
    std::uniform_real_distribution<float> us(3.f, 7.f);
    for (int s = 0; s < 1 + trial % 3; ++s)
      for (int a = 0; a < 3; ++a) seeds.push_back(us(rng));
    Tetrahedralization t;
    REQUIRE(airtree::delaunay_tetrahedralize(xyz.data(), count, g.spacing, airtree::Execution{}, &t)
                .ok());
    const uint32_t limit = uint32_t(trial % 4 == 0 ? 100 : 1 + trial % 7);
    CarveParams params;
    params.size_limit = limit;
    params.keep_largest_component = false;
    // Odd trials also exercise the oversized-tetrahedron rule (radii here span about 0.5..10).
    params.max_tet_radius_mm = trial % 2 ? 2.5 : 0.0;
    // The cavity rule: off, the default, and a ratio low enough to fire often in random clouds.
    params.cavity_ratio = trial % 3 == 0 ? 0.0 : trial % 3 == 1 ? CarveParams().cavity_ratio : 1.5;
    // The feature-size limit: off, or below the largest radii so that it changes merges.
    params.limit_radius_mm = trial % 5 < 2 ? 0.0 : 4.0;
    params.limit_floor = uint32_t(1 + trial % 3);
    params.limit_max_spacing_mm = 1e9;
    TriMesh m;
    CarveStats st;
    airtree::Status s = airtree::carve_surface(xyz.data(), count, t, seeds, g, params,
                                               airtree::Execution{}, &m, &st);
    const auto expected =
        naive_carve(xyz, t, seeds, limit, params.max_tet_radius_mm, params.cavity_ratio,
                    params.limit_radius_mm, params.limit_floor);
    if (trial % 2) oversized_seen += st.oversized_tets;
    if (params.cavity_ratio == 0) CHECK(st.cavities == 0);
    cavities_seen += st.cavities;
    // Map mesh vertices back to input indices by their (unique) coordinates.
    std::map<std::vector<float>, uint32_t> index;
    for (int p = 0; p < count; ++p)
      index[{xyz[3 * p], xyz[3 * p + 1], xyz[3 * p + 2]}] = uint32_t(p);
    std::multiset<std::vector<uint32_t>> got;
    for (size_t f = 0; f < m.triangle_count(); ++f) {
      std::vector<uint32_t> tri;
      for (int c = 0; c < 3; ++c) {
        const float* v = &m.vertices[3 * m.triangles[3 * f + c]];
        tri.push_back(index.at({v[0], v[1], v[2]}));
      }
      std::rotate(tri.begin(), std::min_element(tri.begin(), tri.end()), tri.end());
      got.insert(tri);
    }
    if (expected.empty()) {
      CHECK(s.code == StatusCode::kNoAirway);
    } else {
      REQUIRE_MESSAGE(s.ok(), s.detail);
      ++nonempty;
    }
    CHECK(got == expected);
    // The cavity split regroups sets in the disjoint-set forest: on the same cloud its surface
    // must still be the oriented boundary between B and the rest.
    if (params.cavity_ratio > 0 && s.ok()) {
      CarveParams sp = params;
      sp.cavity_split = true;
      TriMesh ms;
      CarveStats sst;
      const airtree::Status ss = airtree::carve_surface(xyz.data(), count, t, seeds, g, sp,
                                                        airtree::Execution{}, &ms, &sst);
      REQUIRE_MESSAGE(ss.ok(), ss.detail);
      // Closed as the boundary of a union of tetrahedra: each directed edge as often as its
      // reverse (an edge may hold four triangles where two pieces touch).
      std::map<std::pair<uint32_t, uint32_t>, int> directed;
      for (size_t f = 0; f < ms.triangle_count(); ++f)
        for (int c = 0; c < 3; ++c)
          directed[{ms.triangles[3 * f + c], ms.triangles[3 * f + (c + 1) % 3]}]++;
      bool balanced = true;
      for (const auto& e : directed) {
        const auto rev = directed.find({e.first.second, e.first.first});
        balanced = balanced && rev != directed.end() && rev->second == e.second;
      }
      CHECK(balanced);
      CHECK(ms.triangle_count() == sst.initial_triangles);
      splits_seen += sst.cavity_splits;
    }
  }
  CHECK(nonempty >= 10);  // the oracle must actually compare surfaces
  CHECK(oversized_seen > 0);
  CHECK(cavities_seen > 0);
  CHECK(splits_seen > 0);
}

TEST_CASE("a lattice cube shell (cospherical, zero-volume tets) is carved with the cube's volume") {
  std::vector<float> xyz;
  const int lo = 10, hi = 20;
  for (int k = lo; k <= hi; ++k)
    for (int j = lo; j <= hi; ++j)
      for (int i = lo; i <= hi; ++i) {
        const bool face = i == lo || i == hi || j == lo || j == hi || k == lo || k == hi;
        if (!face) continue;
        xyz.push_back(float(i));
        xyz.push_back(float(j));
        xyz.push_back(float(k));
      }
  // Lattice-like outside points (the box hull), away from the cube.
  for (int k = 0; k <= 30; k += 5)
    for (int j = 0; j <= 30; j += 5)
      for (int i = 0; i <= 30; i += 5)
        if (i < lo - 2 || i > hi + 2 || j < lo - 2 || j > hi + 2 || k < lo - 2 || k > hi + 2) {
          xyz.push_back(float(i));
          xyz.push_back(float(j));
          xyz.push_back(float(k));
        }
  const VolumeGeometry g = unit_geometry();
  Result res = carve(xyz, {15.2f, 14.9f, 15.1f}, g);
  REQUIRE_MESSAGE(res.status.ok(), res.status.detail);
  CHECK(closed_and_consistent(res.mesh));
  CHECK(signed_volume(res.mesh, g.spacing) == doctest::Approx(1000.0).epsilon(1e-6));
  for (size_t v = 0; v < res.mesh.vertex_count(); ++v) {
    const float* p = &res.mesh.vertices[3 * v];
    const bool on_shell =
        p[0] == lo || p[0] == hi || p[1] == lo || p[1] == hi || p[2] == lo || p[2] == hi;
    CHECK(on_shell);
  }
}

TEST_CASE("the retry seeds are the highest wide components, by world z") {
  // A flipped k axis (direction k = -z): the highest point in the world is the lowest k.
  VolumeGeometry g;
  g.dims[0] = g.dims[1] = g.dims[2] = 50;
  g.spacing[0] = g.spacing[1] = 0.5, g.spacing[2] = 4.0;
  g.direction[8] = -1;
  std::vector<airtree::CorePoint> f;
  auto add = [&](float z, uint8_t orientation, uint32_t size) {
    airtree::CorePoint c;
    c.x = 1, c.y = 2, c.z = z;
    c.orientation = orientation;
    c.size = size;
    f.push_back(c);
  };
  add(10, airtree::kSlicePerpK, 400);  // 400 x 0.25 = 100 mm2: wide enough
  add(3, airtree::kSlicePerpK, 399);   // 99.75 mm2: too small, though highest
  add(5, airtree::kSlicePerpI, 50);    // 50 x 0.5 x 4 = 100 mm2 in a slice perpendicular to i
  add(20, airtree::kSlicePerpJ, 60);   // 120 mm2, lowest in the world
  std::vector<float> seeds;
  airtree::carve_top_seed_points(f, g, 100.0, 2, &seeds);
  REQUIRE(seeds.size() == 6);
  CHECK(seeds[2] == 5);   // k = 5: world z = -20 mm, the highest qualifying
  CHECK(seeds[5] == 10);  // then k = 10
  airtree::carve_top_seed_points(f, g, 100.0, 10, &seeds);
  CHECK(seeds.size() == 9);  // fewer qualify than asked for
  airtree::carve_top_seed_points(f, g, 1000.0, 10, &seeds);
  CHECK(seeds.empty());
}

namespace {

// The seeded sphere (radius 9 at x = 20) and a wide pocket (radius 6 at x = 48), joined along the
// x axis by a sampled tube of radius 2.5 (the bronchus) that is closed at both ends by sampled
// disks with a central hole: radius `mouth` toward the seeded sphere, `neck` toward the pocket.
// With neck > mouth the scan by decreasing circumradius merges the tube and the pocket (through
// the neck) before either meets O (through the mouth).
struct TubeAndPocket {
  std::vector<float> xyz;
  double a[3] = {20, 30, 30}, b[3] = {48, 30, 30};
  double ra = 9, rb = 6, tube = 2.5, x0 = 0, x1 = 0;
  TubeAndPocket(double mouth, double neck) {
    std::mt19937 rng(77);
    add_holed_spheres(&xyz, a, ra, b, rb, tube, &rng);
    x0 = a[0] + std::sqrt(ra * ra - tube * tube);
    x1 = b[0] - std::sqrt(rb * rb - tube * tube);
    for (double x = x0; x <= x1; x += 0.45)
      add_ring(&xyz, x, a, tube, 0.5 * (int(x / 0.45) % 2), &rng);
    for (double r = mouth; r < tube - 0.2; r += 0.45) add_ring(&xyz, x0, a, r, 0.25, &rng);
    for (double r = neck; r < tube - 0.2; r += 0.45) add_ring(&xyz, x1, a, r, 0.25, &rng);
    add_noise_outside(&xyz, a, ra, b, rb, tube, &rng);
  }
};

}  // namespace

TEST_CASE("the cavity split keeps a tube that merged with a pocket before it met the airway") {
  // The mouth (radius 0.9) is narrower than 1/3.5 of the pocket (6) but wider than 1/3.5 of the
  // tube (2.5), the neck (1.3) narrower than 1/3.5 of the pocket: the cavity rule sends the tube
  // with the pocket to B; split at the neck, the tube joins O and the pocket B. The oracle is the
  // geometry: the volume of the sphere and the tube (the paper's rules: with the pocket too).
  const TubeAndPocket s(0.9, 1.3);
  const VolumeGeometry g = unit_geometry();
  const std::vector<float> seed = {20.f, 30.f, 30.f};
  const double sphere = ball_volume(s.ra) - cap_volume(s.ra, s.ra - (s.x0 - s.a[0]));
  const double tube = kPi * s.tube * s.tube * (s.x1 - s.x0);
  const double pocket = ball_volume(s.rb) - cap_volume(s.rb, s.rb - (s.b[0] - s.x1));
  CarveParams whole;  // the cavity rule, cavity sets join B whole
  CarveParams split;
  split.cavity_split = true;
  CarveParams paper;
  paper.cavity_ratio = 0;
  const Result old_rule = carve(s.xyz, seed, g, whole);
  const Result new_rule = carve(s.xyz, seed, g, split);
  const Result none = carve(s.xyz, seed, g, paper);
  REQUIRE_MESSAGE(old_rule.status.ok(), old_rule.status.detail);
  REQUIRE_MESSAGE(new_rule.status.ok(), new_rule.status.detail);
  REQUIRE_MESSAGE(none.status.ok(), none.status.detail);
  const double v_old = signed_volume(old_rule.mesh, g.spacing);
  const double v_new = signed_volume(new_rule.mesh, g.spacing);
  const double v_none = signed_volume(none.mesh, g.spacing);
  MESSAGE("sphere " << sphere << ", tube " << tube << ", pocket " << pocket << "; carved: whole "
                    << v_old << " (cavities " << old_rule.stats.cavities << "), split " << v_new
                    << " (splits " << new_rule.stats.cavity_splits << ", kept "
                    << new_rule.stats.split_kept_tets << " tets, cavities "
                    << new_rule.stats.cavities << "), paper " << v_none);
  // Without the split the tube is lost with the pocket; with it the tube is kept, the pocket not.
  CHECK(old_rule.stats.cavities >= 1);
  CHECK(v_old == doctest::Approx(sphere).epsilon(0.03));
  CHECK(new_rule.stats.cavity_splits >= 1);
  CHECK(v_new == doctest::Approx(sphere + tube).epsilon(0.03));
  CHECK(airtree::mesh_stats(new_rule.mesh, g).closed);
  CHECK(v_none == doctest::Approx(sphere + tube + pocket).epsilon(0.03));
}

namespace {

// Image classes over the box [0, 64]^3 (unit voxels): lumen (3) where `inside`, tissue (2)
// elsewhere.
template <typename Inside>
airtree::IntensityClasses classes_where(Inside inside) {
  airtree::IntensityClasses c;
  for (int a = 0; a < 3; ++a) c.dims[a] = 65;
  const uint64_t n = 65ull * 65 * 65;
  c.bits.assign(size_t((n + 3) / 4), 0);
  uint64_t v = 0;
  for (int k = 0; k < 65; ++k)
    for (int j = 0; j < 65; ++j)
      for (int i = 0; i < 65; ++i, ++v) {
        const double p[3] = {double(i), double(j), double(k)};
        const int cls = inside(p) ? 3 : 2;
        c.bits[size_t(v >> 2)] |= uint8_t(cls << (2 * (v & 3)));
      }
  return c;
}

Result carve_with_classes(const std::vector<float>& xyz, const std::vector<float>& seeds,
                          const airtree::IntensityClasses& classes, const CarveParams& params) {
  const VolumeGeometry g = unit_geometry();
  Tetrahedralization t;
  Result r;
  r.status = airtree::delaunay_tetrahedralize(xyz.data(), xyz.size() / 3, g.spacing,
                                              airtree::Execution{}, &t);
  if (!r.status.ok()) return r;
  r.status = airtree::carve_surface(xyz.data(), xyz.size() / 3, t, seeds, nullptr, &classes, g,
                                    params, airtree::Execution{}, &r.mesh, &r.stats);
  return r;
}

}  // namespace

TEST_CASE("a chamber behind the airway's wall joins B; one through an opening does not") {
  // Two sampled chambers joined by a sampled tube of radius 3.5 (the cavity rule keeps both). The
  // image decides: where the tube is air (an opening: a branch meeting its parent), both chambers
  // are the airway; where it is tissue (a wall the sampling left open), the second chamber lies
  // behind the wall and joins B. Oracles: the geometry's volumes; the paper's rules take both.
  const VolumeGeometry g = unit_geometry();
  const std::vector<float> seed = {20.f, 30.f, 30.f};
  const double tube = 3.5;
  const Chambers c(tube);
  const double x0 = c.a[0] + std::sqrt(c.ra * c.ra - tube * tube);
  const double x1 = c.b[0] - std::sqrt(c.rb * c.rb - tube * tube);
  const double first = ball_volume(c.ra) - cap_volume(c.ra, c.ra - (x0 - c.a[0]));
  const double both = first + kPi * tube * tube * (x1 - x0) + ball_volume(c.rb) -
                      cap_volume(c.rb, c.rb - (c.b[0] - x1));
  auto in_tube = [&](const double* q) {
    return q[0] > c.a[0] && q[0] < c.b[0] && std::hypot(q[1] - c.a[1], q[2] - c.a[2]) < tube;
  };
  auto in_chambers = [&](const double* q) { return dist(q, c.a) < c.ra || dist(q, c.b) < c.rb; };
  const airtree::IntensityClasses air =
      classes_where([&](const double* q) { return in_chambers(q) || in_tube(q); });
  const airtree::IntensityClasses wall = classes_where(in_chambers);
  CarveParams rule;
  CarveParams paper_rule = rule;
  paper_rule.wall_face_min_tets = 0;
  const Result opening = carve_with_classes(c.xyz, seed, air, rule);
  const Result behind = carve_with_classes(c.xyz, seed, wall, rule);
  const Result paper = carve_with_classes(c.xyz, seed, wall, paper_rule);
  REQUIRE_MESSAGE(opening.status.ok(), opening.status.detail);
  REQUIRE_MESSAGE(behind.status.ok(), behind.status.detail);
  REQUIRE_MESSAGE(paper.status.ok(), paper.status.detail);
  const double v_open = signed_volume(opening.mesh, g.spacing);
  const double v_behind = signed_volume(behind.mesh, g.spacing);
  const double v_paper = signed_volume(paper.mesh, g.spacing);
  MESSAGE("first chamber " << first << ", both " << both << "; carved: opening " << v_open
                           << " (wall-face sets " << opening.stats.wall_face_sets
                           << "), behind a wall " << v_behind << " (sets "
                           << behind.stats.wall_face_sets << ", tets "
                           << behind.stats.wall_face_tets << "), rule off " << v_paper);
  CHECK(v_open == doctest::Approx(both).epsilon(0.03));
  CHECK(v_behind == doctest::Approx(first).epsilon(0.03));
  CHECK(behind.stats.wall_face_sets >= 1);
  CHECK(airtree::mesh_stats(behind.mesh, g).closed);
  CHECK(v_paper == doctest::Approx(both).epsilon(0.03));
  CHECK(paper.stats.wall_face_sets == 0);
}
