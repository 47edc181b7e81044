// Benchmark of the core-points stage (paper III-A) on an in-memory synthetic chest-like volume:
// 512 x 512 x 400 int16 (105 M voxels): air outside, a body at ~40 HU, two lungs at ~-850 HU,
// dark tubes with bright walls in several directions, and spatially correlated noise. Runs
// compute_core_points with 1 and 2 threads (3 runs each, slice equalization attached as in the
// pipeline), first with max_points = 15000 cbrt(voxels / 80e6) (what the pipeline uses: the
// filter's K) then with max_points = 0 (all points), and prints for each the median wall time,
// voxels/s/core, the core points emitted and the peak RSS minus the volume's size (ru_maxrss is
// a process peak, so the bounded configuration is measured first).
//
// Usage: bench_core_points [nx ny nz] [runs]
//        bench_core_points [options] [nx ny nz] [runs]
//   --input PATH       a volume file (any format open_volume reads) instead of the synthetic one
//   --threads N        only this thread count (default: 1 and 2)
//   --max-points N     only this max_points (default: the pipeline's K, then 0 = all)
//   --stop-above-hu X  CorePointParams::stop_above_hu (inf: the paper's full sweep)
//   --no-equalize      no slice gains
//   --runs N           runs per configuration (default 3)
//   --dump FILE        writes the last run's core points, one per line with every field in hex
//                      floats ("%a"), to compare point sets bit for bit across versions (cmp)
// The single-configuration options make it usable under callgrind or perf.
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <string>
#include <vector>

#include "airtree/core_points.h"
#include "airtree/equalize.h"
#include "airtree/io/volume_file.h"

namespace {

struct Tube {
  double p[3], d[3], r;
};

uint32_t xorshift(uint32_t* s) {
  uint32_t x = *s;
  x ^= x << 13;
  x ^= x >> 17;
  x ^= x << 5;
  return *s = x;
}

double now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// User + system CPU seconds of the whole process (all threads): on a shared machine the CPU time
// of a run varies far less than its wall time.
double cpu_seconds() {
  struct rusage ru;
  getrusage(RUSAGE_SELF, &ru);
  return double(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) +
         1e-6 * double(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec);
}

long peak_rss_kb() {
  struct rusage ru;
  getrusage(RUSAGE_SELF, &ru);
  return ru.ru_maxrss;
}

}  // namespace

int main(int argc, char** argv) {
  int64_t nx = 512, ny = 512, nz = 400;
  int runs = 3;
  std::string input, dump;
  int only_threads = 0;
  long long only_max_points = -1;
  bool equalize = true;
  airtree::CorePointParams base_params;
  std::vector<const char*> pos;
  for (int a = 1; a < argc; ++a) {
    const std::string o = argv[a];
    const bool has = a + 1 < argc;
    if (o == "--input" && has) {
      input = argv[++a];
    } else if (o == "--dump" && has) {
      dump = argv[++a];
    } else if (o == "--threads" && has) {
      only_threads = std::max(1, std::atoi(argv[++a]));
    } else if (o == "--max-points" && has) {
      only_max_points = std::max(0LL, std::atoll(argv[++a]));
    } else if (o == "--stop-above-hu" && has) {
      base_params.stop_above_hu = std::strtof(argv[++a], nullptr);
    } else if (o == "--runs" && has) {
      runs = std::max(1, std::atoi(argv[++a]));
    } else if (o == "--no-equalize") {
      equalize = false;
    } else if (o.size() > 1 && o[0] == '-' && !(o[1] >= '0' && o[1] <= '9')) {
      std::fprintf(stderr, "bench_core_points: unknown option %s\n", o.c_str());
      return 2;
    } else {
      pos.push_back(argv[a]);
    }
  }
  if (pos.size() >= 3) {
    nx = std::atoll(pos[0]);
    ny = std::atoll(pos[1]);
    nz = std::atoll(pos[2]);
  }
  if (pos.size() >= 4) runs = std::max(1, std::atoi(pos[3]));
  airtree::io::VolumeFile file;
  std::vector<int16_t> vox;
  std::vector<const unsigned char*> slices;
  airtree::VolumeView view;
  if (!input.empty()) {
    const double w0 = now(), c0 = cpu_seconds();
    const airtree::Status st = airtree::io::open_volume(input, airtree::io::ReadOptions{}, &file);
    std::printf("open_volume: %.3f s wall, %.3f s CPU (a compressed input is inflated here)\n",
                now() - w0, cpu_seconds() - c0);
    if (!st.ok()) {
      std::fprintf(stderr, "bench_core_points: %s\n", st.detail.c_str());
      return 1;
    }
    view = file.view();
    std::printf("input %s: %lldx%lldx%lld\n", input.c_str(), (long long)view.geometry.dims[0],
                (long long)view.geometry.dims[1], (long long)view.geometry.dims[2]);
  } else {
    std::printf("building %lldx%lldx%lld int16 volume...\n", (long long)nx, (long long)ny,
                (long long)nz);
    vox.resize(static_cast<size_t>(nx * ny * nz));
    std::vector<Tube> tubes;
    const double cx = nx / 2.0, cy = ny / 2.0, cz = nz / 2.0;
    // Tubes: one along each axis, and oblique ones, inside the lungs.
    const double dirs[6][3] = {{0, 0, 1},        {1, 0, 0},        {0, 1, 0},
                               {0.6, 0.3, 0.74}, {-0.5, 0.7, 0.5}, {0.7, -0.7, 0.14}};
    for (int t = 0; t < 6; ++t) {
      Tube tb;
      const double side = (t % 2 == 0) ? -1 : 1;
      tb.p[0] = cx + side * nx * 0.2;
      tb.p[1] = cy + (t - 2.5) * ny * 0.03;
      tb.p[2] = cz;
      const double n =
          std::sqrt(dirs[t][0] * dirs[t][0] + dirs[t][1] * dirs[t][1] + dirs[t][2] * dirs[t][2]);
      for (int a = 0; a < 3; ++a) tb.d[a] = dirs[t][a] / n;
      tb.r = 3 + t;
      tubes.push_back(tb);
    }
    // Noise: reconstructed CT noise is spatially correlated (the reconstruction kernel filters the
    // projection noise; its correlation length is about a voxel), so white per-voxel noise would
    // overstate the local minima, and hence the union-find events and core points, of real scans.
    // White Gaussian-like noise (sum of 4 uniforms) is blurred with binomial kernels (about a
    // Gaussian of sigma 1 voxel in-plane, 0.7 through-plane) and rescaled to unit variance, then
    // scaled per tissue: ~20 HU in the body, ~25 HU in the lungs, ~10 HU in the air. Only three
    // in-plane fields are kept (a ring over k), so the bench's peak RSS stays the volume's.
    const size_t plane = size_t(nx * ny);
    std::vector<float> white(plane), tmp(plane), ring[3];
    for (auto& r : ring) r.resize(plane);
    uint32_t seed = 12345;
    auto blurred_plane = [&](std::vector<float>* dst) {
      for (float& w : white) {
        uint32_t acc = 0;
        for (int t = 0; t < 4; ++t) acc += xorshift(&seed) >> 20;
        w = float((double(acc) - 2.0 * 4095.0) / (4096.0 * std::sqrt(4.0 / 12.0)));  // ~N(0, 1)
      }
      const float kb[5] = {1 / 16.f, 4 / 16.f, 6 / 16.f, 4 / 16.f, 1 / 16.f};
      for (int64_t j = 0; j < ny; ++j)
        for (int64_t i = 0; i < nx; ++i) {
          float a = 0;
          for (int t = -2; t <= 2; ++t)
            a += kb[t + 2] * white[size_t(j * nx + std::min(nx - 1, std::max<int64_t>(0, i + t)))];
          tmp[size_t(j * nx + i)] = a;
        }
      for (int64_t j = 0; j < ny; ++j)
        for (int64_t i = 0; i < nx; ++i) {
          float a = 0;
          for (int t = -2; t <= 2; ++t)
            a += kb[t + 2] * tmp[size_t(std::min(ny - 1, std::max<int64_t>(0, j + t)) * nx + i)];
          (*dst)[size_t(j * nx + i)] = a;
        }
    };
    // Variance of the blur: (70/256)^2 in-plane, 6/16 through-plane.
    const float unit = float(1.0 / std::sqrt((70.0 / 256.0) * (70.0 / 256.0) * (6.0 / 16.0)));
    blurred_plane(&ring[0]);
    for (int64_t k = 0; k < nz; ++k) {
      // Plane m lives in ring[m % 3]; plane k+1 overwrites plane k-2.
      if (k + 1 < nz) blurred_plane(&ring[(k + 1) % 3]);
      const std::vector<float>& prev = ring[(k + 2) % 3];
      const std::vector<float>& cur = ring[k % 3];
      const std::vector<float>& next = k + 1 < nz ? ring[(k + 1) % 3] : cur;
      const std::vector<float>& before = k > 0 ? prev : cur;
      for (int64_t j = 0; j < ny; ++j) {
        int16_t* row = vox.data() + size_t((k * ny + j) * nx);
        for (int64_t i = 0; i < nx; ++i) {
          const size_t q = size_t(j * nx + i);
          const double noise = unit * (0.25f * before[q] + 0.5f * cur[q] + 0.25f * next[q]);
          const double x = (i - cx) / (nx * 0.45), y = (j - cy) / (ny * 0.35);
          double v;
          if (x * x + y * y > 1) {
            v = -1000 + 10 * noise;
          } else {
            v = 40 + 20 * noise;
            for (int s = -1; s <= 1; s += 2) {
              const double lx = (i - (cx + s * nx * 0.2)) / (nx * 0.16),
                           ly = (j - cy) / (ny * 0.27);
              const double lz = (k - cz) / (nz * 0.48);
              if (lx * lx + ly * ly + lz * lz < 1) v = -850 + 25 * noise;
            }
            for (const Tube& tb : tubes) {
              const double q3[3] = {i - tb.p[0], j - tb.p[1], k - tb.p[2]};
              const double along = q3[0] * tb.d[0] + q3[1] * tb.d[1] + q3[2] * tb.d[2];
              const double e[3] = {q3[0] - along * tb.d[0], q3[1] - along * tb.d[1],
                                   q3[2] - along * tb.d[2]};
              const double dist = std::sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
              if (dist < tb.r)
                v = -1000 + 10 * noise;
              else if (dist < tb.r + 1.5)
                v = 100 + 20 * noise;
            }
          }
          row[i] = int16_t(std::lround(std::min(3000.0, std::max(-1024.0, v))));
        }
      }
    }
    std::vector<float>().swap(white);
    std::vector<float>().swap(tmp);
    for (auto& r : ring) std::vector<float>().swap(r);
    slices.resize(static_cast<size_t>(nz));
    for (int64_t k = 0; k < nz; ++k)
      slices[size_t(k)] = reinterpret_cast<const unsigned char*>(vox.data() + size_t(k * nx * ny));
    view.geometry.dims[0] = nx;
    view.geometry.dims[1] = ny;
    view.geometry.dims[2] = nz;
    view.type = airtree::VoxelType::kI16;
    view.slices = slices.data();
  }
  const double vol_mb =
      double(view.geometry.voxel_count() * airtree::voxel_type_size(view.type)) / 1048576.0;
  const long rss_volume_kb = peak_rss_kb();

  std::vector<float> gains;
  double t0 = now();
  if (equalize) {
    airtree::compute_slice_gains(view, airtree::EqualizeParams{}, airtree::Execution{}, &gains);
    std::printf("slice gains: %.3f s\n", now() - t0);
    view.slice_gain = gains.data();
  }

  const uint64_t voxels = view.geometry.voxel_count();
  const uint64_t k_pipeline = uint64_t(std::lround(15000.0 * std::cbrt(double(voxels) / 80e6)));
  std::vector<uint64_t> max_points_list = {k_pipeline, 0};
  if (only_max_points >= 0) max_points_list = {uint64_t(only_max_points)};
  std::vector<int> thread_list = {1, 2};
  if (only_threads > 0) thread_list = {only_threads};
  for (uint64_t max_points : max_points_list) {
    for (int threads : thread_list) {
      std::vector<double> times, cpu;
      size_t count = 0;
      for (int r = 0; r < runs; ++r) {
        airtree::CorePointParams params = base_params;
        params.max_points = max_points;
        airtree::Execution exec;
        exec.threads = threads;
        std::vector<airtree::CorePoint> pts;
        t0 = now();
        const double c0 = cpu_seconds();
        const airtree::Status st = airtree::compute_core_points(view, params, exec, &pts);
        times.push_back(now() - t0);
        cpu.push_back(cpu_seconds() - c0);
        if (!st.ok()) {
          std::printf("error: %s\n", st.detail.c_str());
          return 1;
        }
        count = pts.size();
        if (!dump.empty() && r + 1 == runs) {
          FILE* f = std::fopen(dump.c_str(), "w");
          if (!f) {
            std::fprintf(stderr, "bench_core_points: cannot write %s\n", dump.c_str());
            return 1;
          }
          for (const airtree::CorePoint& c : pts)
            std::fprintf(f, "%d %a %a %a %a %a %u\n", int(c.orientation), double(c.x), double(c.y),
                         double(c.z), double(c.uncertainty), double(c.threshold), unsigned(c.size));
          std::fclose(f);
        }
      }
      std::sort(times.begin(), times.end());
      std::sort(cpu.begin(), cpu.end());
      const double med = times[times.size() / 2];
      std::printf(
          "max_points %llu, threads %d: median %.3f s over %d runs (min %.3f), %.2f M "
          "voxels/s/core (each voxel is visited in 3 orientations), %zu core points; CPU time "
          "(user + system, all threads) median %.3f s (min %.3f)\n",
          (unsigned long long)max_points, threads, med, runs, times.front(),
          double(voxels) / med / threads / 1e6, count, cpu[cpu.size() / 2], cpu.front());
      std::fflush(stdout);
    }
    const long rss = peak_rss_kb();
    std::printf(
        "after max_points %llu: peak RSS %.1f MB (%.1f MB after building the volume), "
        "peak RSS - volume = %.1f MB (volume %.1f MB)\n",
        (unsigned long long)max_points, rss / 1024.0, rss_volume_kb / 1024.0, rss / 1024.0 - vol_mb,
        vol_mb);
    std::fflush(stdout);
  }
  return 0;
}
