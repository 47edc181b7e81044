// Benchmark of the core-points stage (paper III-A) on an in-memory synthetic chest-like volume:
// 512 x 512 x 400 int16 (105 M voxels): air outside, a body at ~40 HU, two lungs at ~-850 HU with
// noise, dark tubes with bright walls in several directions. Runs compute_core_points with 1 and 2
// threads (3 runs each, slice equalization attached as in the pipeline) and prints the median
// wall time, voxels/s/core, the core point count and the peak RSS.
//
// Usage: bench_core_points [nx ny nz] [runs]
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "airtree/core_points.h"
#include "airtree/equalize.h"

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

long peak_rss_kb() {
  struct rusage ru;
  getrusage(RUSAGE_SELF, &ru);
  return ru.ru_maxrss;
}

}  // namespace

int main(int argc, char** argv) {
  int64_t nx = 512, ny = 512, nz = 400;
  int runs = 3;
  if (argc >= 4) {
    nx = std::atoll(argv[1]);
    ny = std::atoll(argv[2]);
    nz = std::atoll(argv[3]);
  }
  if (argc >= 5) runs = std::max(1, std::atoi(argv[4]));
  std::printf("building %lldx%lldx%lld int16 volume...\n", (long long)nx, (long long)ny, (long long)nz);
  std::vector<int16_t> vox(static_cast<size_t>(nx * ny * nz));
  std::vector<Tube> tubes;
  const double cx = nx / 2.0, cy = ny / 2.0, cz = nz / 2.0;
  // Tubes: one along each axis, and oblique ones, inside the lungs.
  const double dirs[6][3] = {{0, 0, 1}, {1, 0, 0}, {0, 1, 0}, {0.6, 0.3, 0.74}, {-0.5, 0.7, 0.5}, {0.7, -0.7, 0.14}};
  for (int t = 0; t < 6; ++t) {
    Tube tb;
    const double side = (t % 2 == 0) ? -1 : 1;
    tb.p[0] = cx + side * nx * 0.2;
    tb.p[1] = cy + (t - 2.5) * ny * 0.03;
    tb.p[2] = cz;
    const double n = std::sqrt(dirs[t][0] * dirs[t][0] + dirs[t][1] * dirs[t][1] + dirs[t][2] * dirs[t][2]);
    for (int a = 0; a < 3; ++a) tb.d[a] = dirs[t][a] / n;
    tb.r = 3 + t;
    tubes.push_back(tb);
  }
  uint32_t seed = 12345;
  for (int64_t k = 0; k < nz; ++k)
    for (int64_t j = 0; j < ny; ++j) {
      int16_t* row = vox.data() + size_t((k * ny + j) * nx);
      for (int64_t i = 0; i < nx; ++i) {
        const double x = (i - cx) / (nx * 0.45), y = (j - cy) / (ny * 0.35);
        const double noise = (double(xorshift(&seed) % 1000) - 500.0) * 0.08;  // ~ +-40 HU
        double v;
        if (x * x + y * y > 1) {
          v = -1000 + noise * 0.5;
        } else {
          v = 40 + noise;
          for (int s = -1; s <= 1; s += 2) {
            const double lx = (i - (cx + s * nx * 0.2)) / (nx * 0.16), ly = (j - cy) / (ny * 0.27);
            const double lz = (k - cz) / (nz * 0.48);
            if (lx * lx + ly * ly + lz * lz < 1) v = -850 + noise;
          }
          for (const Tube& tb : tubes) {
            const double q[3] = {i - tb.p[0], j - tb.p[1], k - tb.p[2]};
            const double along = q[0] * tb.d[0] + q[1] * tb.d[1] + q[2] * tb.d[2];
            const double e[3] = {q[0] - along * tb.d[0], q[1] - along * tb.d[1], q[2] - along * tb.d[2]};
            const double dist = std::sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
            if (dist < tb.r) v = -1000 + noise * 0.5;
            else if (dist < tb.r + 1.5) v = 100 + noise;
          }
        }
        row[i] = int16_t(std::lround(v));
      }
    }
  std::vector<const unsigned char*> slices(static_cast<size_t>(nz));
  for (int64_t k = 0; k < nz; ++k)
    slices[size_t(k)] = reinterpret_cast<const unsigned char*>(vox.data() + size_t(k * nx * ny));
  airtree::VolumeView view;
  view.geometry.dims[0] = nx;
  view.geometry.dims[1] = ny;
  view.geometry.dims[2] = nz;
  view.type = airtree::VoxelType::kI16;
  view.slices = slices.data();
  const double vol_mb = double(vox.size() * 2) / 1048576.0;
  const long rss_volume_kb = peak_rss_kb();

  std::vector<float> gains;
  double t0 = now();
  airtree::compute_slice_gains(view, airtree::EqualizeParams{}, airtree::Progress{}, &gains);
  std::printf("slice gains: %.3f s\n", now() - t0);
  view.slice_gain = gains.data();

  const uint64_t voxels = view.geometry.voxel_count();
  for (int threads : {1, 2}) {
    std::vector<double> times;
    size_t count = 0;
    for (int r = 0; r < runs; ++r) {
      airtree::CorePointParams params;
      params.threads = threads;
      std::vector<airtree::CorePoint> pts;
      t0 = now();
      const airtree::Status st = airtree::compute_core_points(view, params, airtree::Progress{}, &pts);
      times.push_back(now() - t0);
      if (!st.ok()) {
        std::printf("error: %s\n", st.detail.c_str());
        return 1;
      }
      count = pts.size();
    }
    std::sort(times.begin(), times.end());
    const double med = times[times.size() / 2];
    std::printf("threads %d: median %.3f s over %d runs (min %.3f), %.1f M voxels/s/core "
                "(each voxel is visited in 3 orientations), %zu core points\n",
                threads, med, runs, times.front(), double(voxels) / med / threads / 1e6, count);
  }
  const long rss = peak_rss_kb();
  std::printf("volume %.1f MB; peak RSS %.1f MB (after building the volume %.1f MB); "
              "peak RSS - volume = %.1f MB\n",
              vol_mb, rss / 1024.0, rss_volume_kb / 1024.0, rss / 1024.0 - vol_mb);
  return 0;
}
