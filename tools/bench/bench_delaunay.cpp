// Benchmark: Delaunay (Qhull) + carving on points sampled on noisy tubes (measures, never asserts).
// Usage: bench_delaunay [points ...]   (default 100000 200000 300000)
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <vector>

#include "airtree/mesh.h"

namespace {

// A trachea-like tube along k splitting into two tilted branches, wall points with radial noise,
// plus 3% scattered outliers and the corners of the box.
std::vector<float> tube_points(size_t n, std::vector<float>* seeds) {
  std::mt19937 rng(12345);
  std::normal_distribution<double> noise(0, 0.3);
  std::uniform_real_distribution<double> u01(0, 1);
  std::vector<float> xyz;
  const double pi = 3.14159265358979323846;
  const size_t outliers = n * 3 / 100, wall = n - outliers - 8;
  struct Tube { double x0, y0, z0, dx, dy, dz, len, r; };
  const Tube tubes[3] = {{128, 128, 40, 0, 0, 1, 120, 9},
                         {128, 128, 160, 0.5, 0, 0.866, 90, 6},
                         {128, 128, 160, -0.5, 0, 0.866, 90, 6}};
  for (size_t p = 0; p < wall; ++p) {
    const Tube& t = tubes[p % 3];
    const double s = u01(rng) * t.len, phi = u01(rng) * 2 * pi, r = t.r + noise(rng);
    // Orthonormal frame around the axis.
    double ax[3] = {t.dx, t.dy, t.dz}, e1[3] = {ax[2], 0, -ax[0]};
    const double l1 = std::sqrt(e1[0] * e1[0] + e1[2] * e1[2]);
    for (double& v : e1) v /= l1;
    const double e2[3] = {ax[1] * e1[2] - ax[2] * e1[1], ax[2] * e1[0] - ax[0] * e1[2],
                          ax[0] * e1[1] - ax[1] * e1[0]};
    const double c = r * std::cos(phi), d = r * std::sin(phi);
    xyz.push_back(float(t.x0 + s * ax[0] + c * e1[0] + d * e2[0]));
    xyz.push_back(float(t.y0 + s * ax[1] + c * e1[1] + d * e2[1]));
    xyz.push_back(float(t.z0 + s * ax[2] + c * e1[2] + d * e2[2]));
  }
  for (size_t p = 0; p < outliers; ++p)
    for (int a = 0; a < 3; ++a) xyz.push_back(float(u01(rng) * 256));
  for (int c = 0; c < 8; ++c) {
    xyz.push_back(c & 1 ? 256.f : 0.f);
    xyz.push_back(c & 2 ? 256.f : 0.f);
    xyz.push_back(c & 4 ? 256.f : 0.f);
  }
  *seeds = {128, 128, 60, 128, 128, 100};
  return xyz;
}

double now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<size_t> sizes;
  for (int a = 1; a < argc; ++a) sizes.push_back(size_t(std::strtoull(argv[a], nullptr, 10)));
  if (sizes.empty()) sizes = {100000, 200000, 300000};
  airtree::VolumeGeometry g;
  g.dims[0] = g.dims[1] = g.dims[2] = 256;
  g.spacing[0] = g.spacing[1] = 0.7;
  g.spacing[2] = 1.0;
  std::printf("%10s %10s %10s %10s %12s %10s %10s %12s\n", "points", "tets", "delaunay_s",
              "carve_s", "points/s", "initial", "kept", "peak_rss_MB");
  for (size_t n : sizes) {
    std::vector<float> seeds;
    const std::vector<float> xyz = tube_points(n, &seeds);
    std::vector<double> td, tc;
    airtree::Tetrahedralization tets;
    airtree::TriMesh mesh;
    airtree::CarveStats st;
    for (int run = 0; run < 3; ++run) {
      const double t0 = now();
      airtree::Status s = airtree::delaunay_tetrahedralize(xyz.data(), xyz.size() / 3, g.spacing, &tets);
      const double t1 = now();
      if (!s.ok()) {
        std::fprintf(stderr, "delaunay: %s\n", s.detail.c_str());
        return 1;
      }
      s = airtree::carve_surface(xyz.data(), xyz.size() / 3, tets, seeds, g, airtree::CarveParams(),
                                 &mesh, &st);
      const double t2 = now();
      if (!s.ok()) std::fprintf(stderr, "carve: %s\n", s.detail.c_str());
      td.push_back(t1 - t0);
      tc.push_back(t2 - t1);
    }
    std::sort(td.begin(), td.end());
    std::sort(tc.begin(), tc.end());
    struct rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    std::printf("%10zu %10zu %10.3f %10.3f %12.0f %10zu %10zu %12.1f\n", xyz.size() / 3,
                tets.tet_count(), td[1], tc[1], double(xyz.size() / 3) / (td[1] + tc[1]),
                st.initial_triangles, st.kept_triangles, double(ru.ru_maxrss) / 1024.0);
    std::fflush(stdout);
  }
  return 0;
}
