// Benchmark and exactness check of the block-parallel Delaunay (issue 12; measures, never asserts).
// Usage: bench_delaunay_blocks VOLUME [--threads 1,2,4,8] [--blocks 2,4,8,16] [--runs N] [--only-blocks]
//        [--cache FILE]  (the decimated points, seeds and geometry: written once, then read
//                         instead of running reconstruct() to the decimation again)
//        [--margin MM]   (block margin; default CarveParams::max_tet_radius_mm)
//        [--no-carve]    (times and DelaunayStats only: no one-call reference, no carving)
//        [--memory-mb N] (Execution::memory_limit_bytes of the Delaunay calls)
//        bench_delaunay_blocks VOLUME --rules   (the points each thin-slice rule adds: core,
//                         filtered, wall and decimated counts with one rule off at a time)
//        [--cancel-latency]   (progress gaps and cancel-to-return time on the volume's points)
//        bench_delaunay_blocks --random N[,N...]   (uniform points in a 300 mm cube: scaling)
// On a volume: runs reconstruct() to the decimated wall points, then the Delaunay of
// delaunay_input_points as one Qhull call and by blocks (automatic count on each thread count,
// then explicit counts on 2 threads), carves each with the default CarveParams and compares the
// carved mesh with the one-call mesh: triangle counts, triangles in one but not the other (as
// vertex-coordinate triples), volume, and the symmetric vertex Hausdorff distance (mm).
// Times: wall and CPU seconds of the Delaunay call (median of --runs), CPU time being the figure
// to trust on a shared machine; peak RSS is the process's (getrusage).
#include <sys/resource.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <map>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "airtree/carve.h"
#include "airtree/delaunay.h"
#include "airtree/io/volume_file.h"
#include "airtree/mesh_stats.h"
#include "airtree/pipeline.h"

using namespace airtree;

namespace {

double cpu_now() {
  timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}
double wall_now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
long peak_rss_mb() {
  rusage u;
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss / 1024;
}

std::vector<int> parse_list(const char* s) {
  std::vector<int> v;
  for (const char* p = s; *p;) {
    v.push_back(std::atoi(p));
    while (*p && *p != ',') ++p;
    if (*p == ',') ++p;
  }
  return v;
}

struct Timed {
  double wall = 0, cpu = 0;
  Tetrahedralization tets;
  DelaunayStats stats;
  Status status;
};

uint64_t g_memory_limit = 0;  // --memory-mb

Timed run(const std::vector<float>& xyz, const double s[3], double margin, int blocks, int threads,
          int runs) {
  std::vector<double> w, c;
  Timed t;
  for (int r = 0; r < runs; ++r) {
    DelaunayParams p;
    p.block_margin_mm = margin;
    p.block_count = blocks;
    Execution exec;
    exec.threads = threads;
    exec.memory_limit_bytes = g_memory_limit;
    const double w0 = wall_now(), c0 = cpu_now();
    t.status = delaunay_tetrahedralize(xyz.data(), xyz.size() / 3, s, p, exec, &t.tets, &t.stats);
    w.push_back(wall_now() - w0);
    c.push_back(cpu_now() - c0);
  }
  std::sort(w.begin(), w.end());
  std::sort(c.begin(), c.end());
  t.wall = w[w.size() / 2];
  t.cpu = c[c.size() / 2];
  return t;
}

using Tri = std::array<float, 9>;
std::set<Tri> triangle_set(const TriMesh& m) {
  std::set<Tri> s;
  for (size_t t = 0; t < m.triangle_count(); ++t) {
    std::array<std::array<float, 3>, 3> v;
    for (int c = 0; c < 3; ++c)
      for (int a = 0; a < 3; ++a)
        v[size_t(c)][size_t(a)] = m.vertices[3 * m.triangles[3 * t + c] + a];
    std::sort(v.begin(), v.end());
    Tri k;
    for (int c = 0; c < 3; ++c)
      for (int a = 0; a < 3; ++a) k[size_t(3 * c + a)] = v[size_t(c)][size_t(a)];
    s.insert(k);
  }
  return s;
}

// Largest distance (mm) from a vertex of a to the nearest vertex of b (grid of 4 mm cells).
double directed_hausdorff(const TriMesh& a, const TriMesh& b, const double sp[3]) {
  const double cell = 4.0;
  std::map<std::array<long, 3>, std::vector<size_t>> grid;
  for (size_t v = 0; v < b.vertex_count(); ++v) {
    std::array<long, 3> k;
    for (int x = 0; x < 3; ++x)
      k[size_t(x)] = long(std::floor(b.vertices[3 * v + x] * sp[x] / cell));
    grid[k].push_back(v);
  }
  double worst = 0;
  for (size_t v = 0; v < a.vertex_count(); ++v) {
    double p[3];
    std::array<long, 3> k;
    for (int x = 0; x < 3; ++x) {
      p[x] = a.vertices[3 * v + x] * sp[x];
      k[size_t(x)] = long(std::floor(p[x] / cell));
    }
    double best = HUGE_VAL;
    for (int ring = 1; ring < 64 && !(best <= (ring - 1) * cell); ++ring) {
      best = HUGE_VAL;
      for (long dx = -ring; dx <= ring; ++dx)
        for (long dy = -ring; dy <= ring; ++dy)
          for (long dz = -ring; dz <= ring; ++dz) {
            auto it = grid.find({k[0] + dx, k[1] + dy, k[2] + dz});
            if (it == grid.end()) continue;
            for (size_t u : it->second) {
              double d2 = 0;
              for (int x = 0; x < 3; ++x) {
                const double d = p[x] - b.vertices[3 * u + x] * sp[x];
                d2 += d * d;
              }
              best = std::min(best, std::sqrt(d2));
            }
          }
    }
    worst = std::max(worst, best);
  }
  return worst;
}

int random_scaling(const std::vector<int>& sizes, const std::vector<int>& threads, int runs) {
  std::printf(
      "| points | threads | blocks | block points (max / total) | wall s | CPU s | kpoints/CPU s | "
      "peak RSS MB |\n");
  std::printf("|---|---|---|---|---|---|---|---|\n");
  for (int n : sizes) {
    std::mt19937 rng(1);
    std::uniform_real_distribution<double> u(0, 300);
    std::vector<float> xyz(3 * size_t(n));
    for (float& v : xyz) v = float(u(rng));
    const double s[3] = {1, 1, 1};
    for (int t : threads) {
      Timed r = run(xyz, s, 20.0, 0, t, runs);
      if (!r.status.ok()) {
        std::printf("error: %s\n", r.status.detail.c_str());
        return 1;
      }
      std::printf("| %d | %d | %zu | %zu / %zu | %.2f | %.2f | %.0f | %ld |\n", n, t,
                  r.stats.blocks, r.stats.max_block_points, r.stats.total_block_points, r.wall,
                  r.cpu, n / r.cpu / 1000, peak_rss_mb());
      std::fflush(stdout);
    }
  }
  return 0;
}

// Points per stage with each thin-slice rule off in turn (default parameters otherwise).
int rule_counts(const char* volume) {
  io::VolumeFile file;
  Status s = io::open_volume(volume, io::ReadOptions{}, &file);
  if (!s.ok()) {
    std::fprintf(stderr, "%s\n", s.detail.c_str());
    return 1;
  }
  struct Variant {
    const char* name;
    void (*apply)(ReconstructParams*);
  };
  const Variant variants[] = {
      {"defaults", [](ReconstructParams*) {}},
      {"ridge_shift 0", [](ReconstructParams* p) { p->wall.ridge_shift = 0; }},
      {"min_component_area_mm2 0",
       [](ReconstructParams* p) { p->core.min_component_area_mm2 = 0; }},
      {"feature_fraction 0", [](ReconstructParams* p) { p->decimate.feature_fraction = 0; }},
      {"feature_fraction 0.15", [](ReconstructParams* p) { p->decimate.feature_fraction = 0.15; }},
      {"feature_fraction 0.2", [](ReconstructParams* p) { p->decimate.feature_fraction = 0.2; }},
      {"decimate_radius 0.5", [](ReconstructParams* p) { p->decimate.decimate_radius = 0.5; }},
  };
  std::printf("| variant | core points | filtered | wall points | decimated | CPU s |\n");
  std::printf("|---|---:|---:|---:|---:|---:|\n");
  for (const Variant& v : variants) {
    ReconstructParams params;
    params.last_stage = Stage::kDecimate;
    v.apply(&params);
    ReconstructResult r;
    Execution exec;
    exec.threads = 2;
    const double c0 = cpu_now();
    s = reconstruct(file.view(), params, exec, &r);
    if (!s.ok()) {
      std::printf("| %s | error: %s |\n", v.name, s.detail.c_str());
      continue;
    }
    auto out = [&r](Stage st) { return (unsigned long long)r.stages[int(st)].items_out; };
    std::printf("| %s | %llu | %llu | %llu | %llu | %.1f |\n", v.name, out(Stage::kCorePoints),
                out(Stage::kFilter), out(Stage::kWallPoints), out(Stage::kDecimate),
                cpu_now() - c0);
    std::fflush(stdout);
  }
  return 0;
}

// The cache: "ATDC1", geometry, point and seed counts, then the floats.
bool load_cache(const char* path, VolumeGeometry* g, std::vector<float>* xyz,
                std::vector<float>* seeds) {
  if (!path) return false;
  FILE* f = std::fopen(path, "rb");
  if (!f) return false;
  char magic[5];
  uint64_t n = 0, m = 0;
  bool ok = std::fread(magic, 1, 5, f) == 5 && std::memcmp(magic, "ATDC1", 5) == 0 &&
            std::fread(g, sizeof *g, 1, f) == 1 && std::fread(&n, 8, 1, f) == 1 &&
            std::fread(&m, 8, 1, f) == 1;
  if (ok) {
    xyz->resize(n);
    seeds->resize(m);
    ok = std::fread(xyz->data(), 4, n, f) == n && std::fread(seeds->data(), 4, m, f) == m;
  }
  std::fclose(f);
  if (ok) std::printf("points from the cache %s\n", path);
  return ok;
}
void save_cache(const char* path, const VolumeGeometry& g, const std::vector<float>& xyz,
                const std::vector<float>& seeds) {
  FILE* f = std::fopen(path, "wb");
  if (!f) return;
  const uint64_t n = xyz.size(), m = seeds.size();
  std::fwrite("ATDC1", 1, 5, f);
  std::fwrite(&g, sizeof g, 1, f);
  std::fwrite(&n, 8, 1, f);
  std::fwrite(&m, 8, 1, f);
  std::fwrite(xyz.data(), 4, n, f);
  std::fwrite(seeds.data(), 4, m, f);
  std::fclose(f);
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<int> threads = {1, 2, 4, 8}, blocks = {2, 4, 8, 16};
  int runs = 1;
  const char* volume = nullptr;
  std::vector<int> random_sizes;
  bool only_blocks = false;  // no one-call reference: the peak RSS is then the blocks' own
  bool cancel_latency = false, no_carve = false, rules = false;
  const char* cache = nullptr;
  double margin_arg = 0;
  for (int a = 1; a < argc; ++a) {
    if (!std::strcmp(argv[a], "--memory-mb") && a + 1 < argc) {
      g_memory_limit = uint64_t(std::strtoull(argv[++a], nullptr, 10)) << 20;
      continue;
    }
    if (!std::strcmp(argv[a], "--rules")) {
      rules = true;
      continue;
    }
    if (!std::strcmp(argv[a], "--no-carve")) {
      no_carve = true;
      continue;
    }
    if (!std::strcmp(argv[a], "--cache") && a + 1 < argc) {
      cache = argv[++a];
      continue;
    }
    if (!std::strcmp(argv[a], "--margin") && a + 1 < argc) {
      margin_arg = std::strtod(argv[++a], nullptr);
      continue;
    }
    if (!std::strcmp(argv[a], "--cancel-latency")) {
      cancel_latency = true;
      continue;
    }
    if (!std::strcmp(argv[a], "--only-blocks")) {
      only_blocks = true;
      continue;
    }
    if (!std::strcmp(argv[a], "--threads") && a + 1 < argc)
      threads = parse_list(argv[++a]);
    else if (!std::strcmp(argv[a], "--blocks") && a + 1 < argc)
      blocks = parse_list(argv[++a]);
    else if (!std::strcmp(argv[a], "--runs") && a + 1 < argc)
      runs = std::max(1, std::atoi(argv[++a]));
    else if (!std::strcmp(argv[a], "--random") && a + 1 < argc)
      random_sizes = parse_list(argv[++a]);
    else
      volume = argv[a];
  }
  if (!random_sizes.empty()) return random_scaling(random_sizes, threads, runs);
  if (rules && volume) return rule_counts(volume);
  if (!volume) {
    std::fprintf(stderr,
                 "usage: bench_delaunay_blocks VOLUME [--threads L] [--blocks L] [--runs N] | "
                 "--random N,...\n");
    return 2;
  }
  VolumeGeometry g;
  std::vector<float> xyz, seeds_ijk;
  if (!load_cache(cache, &g, &xyz, &seeds_ijk)) {
    io::VolumeFile file;
    Status s = io::open_volume(volume, io::ReadOptions{}, &file);
    if (!s.ok()) {
      std::fprintf(stderr, "%s\n", s.detail.c_str());
      return 1;
    }
    g = file.view().geometry;
    ReconstructParams params;
    params.last_stage = Stage::kDecimate;
    ReconstructResult r;
    Execution exec;
    exec.threads = 2;
    s = reconstruct(file.view(), params, exec, &r);
    if (!s.ok()) {
      std::fprintf(stderr, "%s\n", s.detail.c_str());
      return 1;
    }
    delaunay_input_points(r.decimated_points, g, &xyz);
    seeds_ijk = r.seeds_ijk;
    if (cache) save_cache(cache, g, xyz, seeds_ijk);
  }
  const CarveParams carve;
  const double margin = margin_arg > 0 ? margin_arg : carve.max_tet_radius_mm;
  std::printf("%s: %zu Delaunay points, margin %.1f mm\n\n", volume, xyz.size() / 3, margin);
  auto carve_it = [&](const Tetrahedralization& t, TriMesh* m) {
    CarveStats st;
    Status cs =
        carve_surface(xyz.data(), xyz.size() / 3, t, seeds_ijk, g, carve, Execution{}, m, &st);
    if (!cs.ok()) std::printf("carve: %s\n", cs.detail.c_str());
  };
  if (cancel_latency) {
    // Progress gaps and the time from a cancel (asked 1 s into the stage) to the return, for the
    // one call and for blocks on 2 threads (wall clock: on a loaded machine these are upper bounds).
    struct Probe {
      double start = 0, last = 0, max_gap = 0, cancel_at = 0;
      int calls = 0;
    };
    auto fn = [](void* user, Stage, uint64_t, uint64_t) {
      Probe* p = static_cast<Probe*>(user);
      const double t = wall_now();
      if (p->calls++ > 0) p->max_gap = std::max(p->max_gap, t - p->last);
      p->last = t;
      if (t - p->start < 1.0) return true;
      if (p->cancel_at == 0) p->cancel_at = t;
      return false;
    };
    for (int blocks_on : {0, 1}) {
      Probe probe;
      Execution exec;
      exec.threads = 2;
      exec.progress.fn = fn;
      exec.progress.user = &probe;
      DelaunayParams p;
      p.block_margin_mm = blocks_on ? margin : 0;
      Tetrahedralization t;
      probe.start = wall_now();
      Status st =
          delaunay_tetrahedralize(xyz.data(), xyz.size() / 3, g.spacing, p, exec, &t, nullptr);
      const double end = wall_now();
      std::printf(
          "%s: %s after %.3f s; cancel to return %.3f s; %d progress calls, largest gap %.3f s\n",
          blocks_on ? "blocks, 2 threads" : "one call", st.ok() ? "ok" : st.detail.c_str(),
          end - probe.start, probe.cancel_at > 0 ? end - probe.cancel_at : -1.0, probe.calls,
          probe.max_gap);
    }
    return 0;
  }
  if (no_carve) {
    std::printf(
        "| threads | blocks | in flight | block points (max / total) | tets | omitted faces | "
        "fell back | wall s | CPU s | blocks' CPU s (sum / largest) |\n"
        "|---|---|---|---|---|---|---|---|---|---|\n");
    std::vector<std::pair<int, int>> plan;  // (blocks, threads)
    for (int b : blocks)
      for (int t : threads) plan.push_back({b, t});
    for (const auto& bt : plan) {
      Timed b =
          run(xyz, g.spacing, bt.first < 0 ? 0 : margin, std::max(0, bt.first), bt.second, runs);
      if (!b.status.ok()) {
        std::printf("error: %s\n", b.status.detail.c_str());
        continue;
      }
      std::printf("| %d | %zu%s | %zu | %zu / %zu | %zu | %zu | %s | %.2f | %.2f | %.2f / %.2f |\n",
                  bt.second, b.stats.blocks,
                  bt.first == 0  ? " (auto)"
                  : bt.first < 0 ? " (one call)"
                                 : "",
                  b.stats.blocks_in_flight, b.stats.max_block_points, b.stats.total_block_points,
                  b.tets.tet_count(), b.stats.omitted_faces, b.stats.fell_back ? "yes" : "no",
                  b.wall, b.cpu, b.stats.blocks_cpu_seconds, b.stats.largest_block_cpu_seconds);
      std::fflush(stdout);
    }
    std::printf("\npeak RSS %ld MB\n", peak_rss_mb());
    return 0;
  }
  if (only_blocks) {
    const long before = peak_rss_mb();
    for (int t : threads) {
      Timed b = run(xyz, g.spacing, margin, 0, t, runs);
      std::printf(
          "blocks, %d threads: %s, %zu blocks (max %zu points), %zu tets, wall %.2f s, CPU %.2f s, "
          "peak RSS %ld MB (%ld MB before the Delaunay)\n",
          t, b.status.ok() ? "ok" : b.status.detail.c_str(), b.stats.blocks,
          b.stats.max_block_points, b.tets.tet_count(), b.wall, b.cpu, peak_rss_mb(), before);
    }
    return 0;
  }
  Timed one = run(xyz, g.spacing, 0, 0, 1, runs);
  if (!one.status.ok()) {
    std::fprintf(stderr, "%s\n", one.status.detail.c_str());
    return 1;
  }
  TriMesh ref;
  carve_it(one.tets, &ref);
  const std::set<Tri> ref_set = triangle_set(ref);
  const MeshStats ref_stats = mesh_stats(ref, g);
  std::printf(
      "| Delaunay | threads | blocks | block points (max / total) | tets | wall s | CPU s | "
      "triangles | not in one-call mesh / missing | volume mL | Hausdorff mm |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|\n");
  std::printf("| one call | 1 | 1 | %zu / %zu | %zu | %.2f | %.2f | %zu | - | %.2f | - |\n",
              xyz.size() / 3, xyz.size() / 3, one.tets.tet_count(), one.wall, one.cpu,
              ref.triangle_count(), ref_stats.volume_ml);
  std::fflush(stdout);
  std::vector<std::pair<int, int>> plan;  // (blocks, threads)
  for (int t : threads) plan.push_back({0, t});
  for (int b : blocks) plan.push_back({b, 2});
  for (const auto& bt : plan) {
    Timed b = run(xyz, g.spacing, margin, bt.first, bt.second, runs);
    if (!b.status.ok()) {
      std::printf("error: %s\n", b.status.detail.c_str());
      continue;
    }
    TriMesh m;
    carve_it(b.tets, &m);
    const std::set<Tri> got = triangle_set(m);
    size_t extra = 0, missing = 0;
    for (const Tri& t : got) extra += ref_set.count(t) == 0;
    for (const Tri& t : ref_set) missing += got.count(t) == 0;
    const double hd =
        std::max(directed_hausdorff(m, ref, g.spacing), directed_hausdorff(ref, m, g.spacing));
    std::printf(
        "| blocks%s | %d | %zu | %zu / %zu | %zu | %.2f | %.2f | %zu | %zu / %zu | %.2f | %.2f |\n",
        b.stats.fell_back ? " (fell back)" : "", bt.second, b.stats.blocks,
        b.stats.max_block_points, b.stats.total_block_points, b.tets.tet_count(), b.wall, b.cpu,
        m.triangle_count(), extra, missing, mesh_stats(m, g).volume_ml, hd);
    std::fflush(stdout);
  }
  std::printf("\npeak RSS %ld MB\n", peak_rss_mb());
  return 0;
}
