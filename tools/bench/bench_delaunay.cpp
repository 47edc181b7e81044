// Benchmark: Delaunay (Qhull) + carving on points sampled on noisy tubes (measures, never asserts).
// Usage: bench_delaunay [--no-qdelaunay] [--ply FILE SX SY SZ] [points ...]
//   default sizes 50000 100000 200000; --ply times a binary little-endian PLY of float x y z [+
//   more floats] (e.g. the pipeline's decimated wall points) scaled by SX SY SZ instead.
// Delaunay and carving: median of 3 runs, wall and CPU seconds (the machine is shared, CPU time
// is the steadier figure), points/s of the Delaunay alone, peak RSS of this process. For each
// input the same scaled points are written to a temporary file and Qhull's own `qdelaunay` is
// timed on them with the options the library uses (child CPU time from getrusage).
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <random>
#include <string>
#include <vector>

#include "airtree/carve.h"
#include "airtree/delaunay.h"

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
  struct Tube {
    double x0, y0, z0, dx, dy, dz, len, r;
  };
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

// qdelaunay equivalent of the library's "qhull d Qbb Qt Qz Q5" (qdelaunay implies d and Qbb and
// rejects an explicit Qbb); Fv writes each tet's vertices, the work our extraction does.
const char* const kQdelaunayOptions = "Qt Qz Q5 Fv";

double now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

double cpu_now() {
  timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}

// Reads x y z of every vertex of a binary little-endian PLY whose vertex properties are all float.
bool read_ply(const char* path, std::vector<float>* xyz) {
  FILE* f = std::fopen(path, "rb");
  if (!f) return false;
  char line[512];
  size_t n = 0, props = 0;
  bool in_vertex = false;
  while (std::fgets(line, sizeof line, f)) {
    if (std::sscanf(line, "element vertex %zu", &n) == 1)
      in_vertex = true;
    else if (!std::strncmp(line, "element", 7))
      in_vertex = false;
    else if (in_vertex && !std::strncmp(line, "property float", 14))
      ++props;
    if (!std::strncmp(line, "end_header", 10)) break;
  }
  std::vector<float> raw(props * n);
  const bool ok = props >= 3 && std::fread(raw.data(), sizeof(float), raw.size(), f) == raw.size();
  std::fclose(f);
  if (!ok) return false;
  xyz->resize(3 * n);
  for (size_t i = 0; i < n; ++i)
    for (int a = 0; a < 3; ++a) (*xyz)[3 * i + a] = raw[props * i + a];
  return true;
}

// Times `qdelaunay OPTIONS` (output discarded) on the scaled points; returns {wall, cpu} or {-1,-1}.
std::pair<double, double> time_qdelaunay(const std::vector<float>& xyz, const double s[3],
                                         const char* options) {
  char path[] = "/tmp/bench_delaunay_XXXXXX";
  const int fd = mkstemp(path);
  if (fd < 0) return {-1, -1};
  FILE* f = fdopen(fd, "w");
  std::fprintf(f, "3\n%zu\n", xyz.size() / 3);
  for (size_t i = 0; i < xyz.size() / 3; ++i)
    std::fprintf(f, "%.17g %.17g %.17g\n", xyz[3 * i] * s[0], xyz[3 * i + 1] * s[1],
                 xyz[3 * i + 2] * s[2]);
  std::fclose(f);
  const std::string cmd = std::string("qdelaunay ") + options + " < " + path + " > /dev/null 2>&1";
  rusage before, after;
  getrusage(RUSAGE_CHILDREN, &before);
  const double t0 = now();
  const int rc = std::system(cmd.c_str());
  const double t1 = now();
  getrusage(RUSAGE_CHILDREN, &after);
  std::remove(path);
  if (rc != 0) return {-1, -1};
  auto sec = [](const timeval& t) { return double(t.tv_sec) + 1e-6 * double(t.tv_usec); };
  return {t1 - t0,
          sec(after.ru_utime) - sec(before.ru_utime) + sec(after.ru_stime) - sec(before.ru_stime)};
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<size_t> sizes;
  bool run_qdelaunay = true;
  const char* ply = nullptr;
  double ply_scale[3] = {1, 1, 1};
  for (int a = 1; a < argc; ++a) {
    if (!std::strcmp(argv[a], "--no-qdelaunay")) {
      run_qdelaunay = false;
    } else if (!std::strcmp(argv[a], "--ply") && a + 4 < argc) {
      ply = argv[++a];
      for (double& v : ply_scale) v = std::strtod(argv[++a], nullptr);
    } else {
      sizes.push_back(size_t(std::strtoull(argv[a], nullptr, 10)));
    }
  }
  if (sizes.empty() && !ply) sizes = {50000, 100000, 200000};
  if (ply) sizes.insert(sizes.begin(), 0);  // 0 stands for the PLY input
  std::printf("%9s %9s %8s %8s %9s %8s %8s %10s %9s %9s %8s\n", "points", "tets", "del_wall",
              "del_cpu", "pts/s_cpu", "carve_s", "kept", "rss_MB", "qd_wall", "qd_cpu", "qd/ours");
  for (size_t n : sizes) {
    airtree::VolumeGeometry g;
    std::vector<float> seeds, xyz;
    if (n == 0) {
      if (!read_ply(ply, &xyz)) {
        std::fprintf(stderr, "cannot read %s\n", ply);
        return 1;
      }
      for (int a = 0; a < 3; ++a) g.spacing[a] = ply_scale[a];
    } else {
      g.dims[0] = g.dims[1] = g.dims[2] = 256;
      g.spacing[0] = g.spacing[1] = 0.7;
      g.spacing[2] = 1.0;
      xyz = tube_points(n, &seeds);
    }
    std::vector<double> tw, tcpu, tc;
    airtree::Tetrahedralization tets;
    airtree::TriMesh mesh;
    airtree::CarveStats st;
    for (int run = 0; run < 3; ++run) {
      const double t0 = now(), c0 = cpu_now();
      airtree::Status s = airtree::delaunay_tetrahedralize(xyz.data(), xyz.size() / 3, g.spacing,
                                                           airtree::Execution{}, &tets);
      const double t1 = now(), c1 = cpu_now();
      if (!s.ok()) {
        std::fprintf(stderr, "delaunay: %s\n", s.detail.c_str());
        return 1;
      }
      tw.push_back(t1 - t0);
      tcpu.push_back(c1 - c0);
      if (!seeds.empty()) {
        s = airtree::carve_surface(xyz.data(), xyz.size() / 3, tets, seeds, g,
                                   airtree::CarveParams(), airtree::Execution{}, &mesh, &st);
        if (!s.ok()) std::fprintf(stderr, "carve: %s\n", s.detail.c_str());
        tc.push_back(now() - t1);
      }
    }
    std::sort(tw.begin(), tw.end());
    std::sort(tcpu.begin(), tcpu.end());
    std::sort(tc.begin(), tc.end());
    struct rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    std::pair<double, double> qd = {-1, -1};
    if (run_qdelaunay) qd = time_qdelaunay(xyz, g.spacing, kQdelaunayOptions);
    std::printf("%9zu %9zu %8.2f %8.2f %9.0f %8.2f %8zu %10.1f %9.2f %9.2f %8.2f\n", xyz.size() / 3,
                tets.tet_count(), tw[1], tcpu[1], double(xyz.size() / 3) / tcpu[1],
                tc.empty() ? 0.0 : tc[1], st.kept_triangles, double(ru.ru_maxrss) / 1024.0,
                qd.first, qd.second, qd.second > 0 ? qd.second / tcpu[1] : 0.0);
    std::fflush(stdout);
  }
  if (run_qdelaunay) std::printf("qdelaunay options: %s (output discarded)\n", kQdelaunayOptions);
  return 0;
}
