// Benchmark of the point stages (paper III-B, III-C): core filter, wall points, decimation.
//
// A synthetic airway tree (a trachea and five generations of binary branches, dark lumen,
// bright wall, lung-like background) in a 512x512x400 int16 volume held in memory; 150k core
// points: points along the branch axes (low uncertainty) and uniformly scattered outliers.
// Usage: bench_points [--phantom]. Reports the median of 5 runs (3 with --phantom) per stage for 1 and 2 threads (wall clock, and process CPU
// time, which is the better figure when the machine is shared). Measures only; asserts nothing.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <string>
#include <vector>

#include "../../engine/src/random.h"
#include "airtree/core_filter.h"
#include "airtree/core_points.h"
#include "airtree/decimate.h"
#include "airtree/equalize.h"
#include "airtree/wall_points.h"
#include "phantom/phantom.h"

using namespace airtree;

namespace {

struct Seg {
  double a[3], b[3], r;
};

void branches(const double a[3], const double dir[3], double len, double r, int depth, Rng* rng,
              std::vector<Seg>* out) {
  Seg s;
  for (int k = 0; k < 3; ++k) s.a[k] = a[k], s.b[k] = a[k] + len * dir[k];
  s.r = r;
  out->push_back(s);
  if (depth == 0) return;
  for (int c = 0; c < 2; ++c) {
    double d[3];
    rng->unit_vector(d);
    double nd[3], n = 0;
    for (int k = 0; k < 3; ++k) nd[k] = dir[k] + 0.8 * d[k], n += nd[k] * nd[k];
    n = std::sqrt(n);
    for (double& v : nd) v /= n;
    branches(s.b, nd, len * 0.75, std::max(1.5, r * 0.72), depth - 1, rng, out);
  }
}

double now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

double cpu() { return double(std::clock()) / CLOCKS_PER_SEC; }

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

void time_stages(const VolumeView& view, const std::vector<CorePoint>& cores, int runs) {
  for (int config = 0; config < 3; ++config) {
    const int threads = config == 1 ? 2 : 1;
    const int skipping = config == 2 ? 1 : 0;  // config 2: 1 thread, empty-space skipping on
    std::vector<double> tf, tw, td, tt, cf, cw, cd;
    size_t n_f = 0, n_w = 0, n_d = 0;
    for (int run = 0; run < runs; ++run) {
      CoreFilterParams fp;
      WallPointParams wp;
      Execution exec;
      exec.threads = threads;
      wp.space_skipping = skipping;
      std::vector<CorePoint> filtered;
      std::vector<WallPoint> wall, kept;
      const double t0 = now(), u0 = cpu();
      if (!filter_core_points(cores, view.geometry, fp, exec, &filtered).ok()) {
        std::printf("stage failed\n");
        return;
      }
      const double t1 = now(), u1 = cpu();
      if (!compute_wall_points(view, filtered, wp, exec, &wall).ok()) {
        std::printf("stage failed\n");
        return;
      }
      const double t2 = now(), u2 = cpu();
      if (!decimate_points(wall, view.geometry, DecimateParams{}, exec, &kept).ok()) {
        std::printf("stage failed\n");
        return;
      }
      const double t3 = now(), u3 = cpu();
      cf.push_back(u1 - u0), cw.push_back(u2 - u1), cd.push_back(u3 - u2);
      tf.push_back(t1 - t0), tw.push_back(t2 - t1), td.push_back(t3 - t2), tt.push_back(t3 - t0);
      n_f = filtered.size(), n_w = wall.size(), n_d = kept.size();
    }
    std::printf(
        "threads %d%s: filter %.3f s (%zu kept), wall %.3f s (%zu points), decimate %.3f s (%zu "
        "kept), "
        "total %.3f s (median of %d)\n",
        threads, skipping ? " (space skipping)" : "", median(tf), n_f, median(tw), n_w, median(td),
        n_d, median(tt), runs);
    std::printf("           process CPU: filter %.3f s, wall %.3f s, decimate %.3f s\n", median(cf),
                median(cw), median(cd));
  }
}

// --phantom: the project's synthetic chest CT (tools/phantom) at 512x512x400, core points from
// compute_core_points (with slice equalization), then the three stages; also reports the
// fraction of filtered core points inside the true lumen.
int run_phantom() {
  const PhantomParams pp = phantom_params_for_dims(512, 512, 400);
  std::vector<int16_t> hu;
  VolumeGeometry g;
  PhantomTruth truth;
  double t = now();
  if (!make_phantom(pp, &hu, &g, &truth).ok()) return 1;
  std::printf("phantom %.1f s\n", now() - t);
  std::vector<const unsigned char*> slices(static_cast<size_t>(g.dims[2]));
  for (int64_t k = 0; k < g.dims[2]; ++k)
    slices[size_t(k)] =
        reinterpret_cast<const unsigned char*>(&hu[size_t(k * g.dims[0] * g.dims[1])]);
  VolumeView view;
  view.geometry = g;
  view.type = VoxelType::kI16;
  view.slices = slices.data();
  std::vector<float> gains;
  if (!compute_slice_gains(view, EqualizeParams{}, Execution{}, &gains).ok()) return 1;
  view.slice_gain = gains.data();
  std::vector<CorePoint> cores;
  CorePointParams cp;
  Execution two;
  two.threads = 2;
  t = now();
  if (!compute_core_points(view, cp, two, &cores).ok()) return 1;
  std::printf("core points %.1f s: %zu, K = %lld\n", now() - t, cores.size(),
              (long long)default_selected_count(g.voxel_count()));
  std::vector<CorePoint> filtered;
  if (!filter_core_points(cores, g, CoreFilterParams{}, Execution{}, &filtered).ok()) return 1;
  std::vector<uint8_t> mask;
  if (phantom_lumen_mask(truth, g, &mask).ok()) {
    size_t inside = 0;
    for (const CorePoint& c : filtered) {
      const int64_t i = std::llround(c.x), j = std::llround(c.y), k = std::llround(c.z);
      inside += mask[size_t((k * g.dims[1] + j) * g.dims[0] + i)] != 0;
    }
    std::printf("filtered core points inside the true lumen: %zu of %zu\n", inside,
                filtered.size());
  }
  time_stages(view, cores, 3);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc > 1 && std::string(argv[1]) == "--phantom") return run_phantom();
  const int64_t n0 = 512, n1 = 512, n2 = 400;
  const double t_build = now();
  std::vector<int16_t> vox(size_t(n0 * n1 * n2), int16_t(-850));
  std::vector<Seg> segs;
  Rng rng(2024);
  const double top[3] = {256, 256, 390}, down[3] = {0, 0, -1};
  branches(top, down, 120, 9, 5, &rng, &segs);
  // Rasterize each segment: lumen -1000 inside r, wall 0 HU up to r + 2 (smooth edges).
  for (const Seg& s : segs) {
    int64_t lo[3], hi[3];
    const double dims[3] = {double(n0), double(n1), double(n2)};
    for (int k = 0; k < 3; ++k) {
      lo[k] = std::max<int64_t>(0, int64_t(std::floor(std::min(s.a[k], s.b[k]) - s.r - 3)));
      hi[k] = std::min<int64_t>(int64_t(dims[k]) - 1,
                                int64_t(std::ceil(std::max(s.a[k], s.b[k]) + s.r + 3)));
    }
    double ab[3], l2 = 0;
    for (int k = 0; k < 3; ++k) ab[k] = s.b[k] - s.a[k], l2 += ab[k] * ab[k];
    for (int64_t z = lo[2]; z <= hi[2]; ++z)
      for (int64_t y = lo[1]; y <= hi[1]; ++y)
        for (int64_t x = lo[0]; x <= hi[0]; ++x) {
          const double p[3] = {double(x), double(y), double(z)};
          double t = 0;
          for (int k = 0; k < 3; ++k) t += (p[k] - s.a[k]) * ab[k];
          t = std::min(1.0, std::max(0.0, t / l2));
          double d2 = 0;
          for (int k = 0; k < 3; ++k)
            d2 += (p[k] - s.a[k] - t * ab[k]) * (p[k] - s.a[k] - t * ab[k]);
          const double d = std::sqrt(d2);
          int16_t& v = vox[size_t((z * n1 + y) * n0 + x)];
          if (d < s.r)
            v = -1000;
          else if (d < s.r + 2 && v != -1000)
            v = 0;
        }
  }
  std::vector<const unsigned char*> slices(static_cast<size_t>(n2));
  for (int64_t k = 0; k < n2; ++k)
    slices[size_t(k)] = reinterpret_cast<const unsigned char*>(&vox[size_t(k * n1 * n0)]);
  VolumeView view;
  view.geometry.dims[0] = n0, view.geometry.dims[1] = n1, view.geometry.dims[2] = n2;
  view.geometry.spacing[0] = view.geometry.spacing[1] = 0.7, view.geometry.spacing[2] = 0.8;
  view.type = VoxelType::kI16;
  view.slices = slices.data();

  // Core points: every voxel step along each axis, three orientations' worth (jittered), with
  // uncertainty in [0, 1); outliers uniform in the volume with uncertainty in [0, 10).
  std::vector<CorePoint> cores;
  size_t axis_count = 0;
  for (const Seg& s : segs) {
    double l = 0;
    for (int k = 0; k < 3; ++k) l += (s.b[k] - s.a[k]) * (s.b[k] - s.a[k]);
    l = std::sqrt(l);
    for (int rep = 0; rep < 2; ++rep)
      for (double t = 0; t < l; t += 1.0) {
        CorePoint c;
        c.x = float(s.a[0] + (s.b[0] - s.a[0]) * t / l + 0.5 * rng.uniform() - 0.25);
        c.y = float(s.a[1] + (s.b[1] - s.a[1]) * t / l + 0.5 * rng.uniform() - 0.25);
        c.z = float(s.a[2] + (s.b[2] - s.a[2]) * t / l + 0.5 * rng.uniform() - 0.25);
        if (!view.contains(c.x, c.y, c.z)) continue;
        c.uncertainty = float(rng.uniform());
        c.threshold = -500;
        c.orientation = uint8_t(rep);
        cores.push_back(c);
        ++axis_count;
      }
  }
  while (cores.size() < 150000) {
    CorePoint c;
    c.x = float((n0 - 1) * rng.uniform()), c.y = float((n1 - 1) * rng.uniform()),
    c.z = float((n2 - 1) * rng.uniform());
    c.uncertainty = float(10 * rng.uniform());
    c.threshold = -500;
    c.orientation = 2;
    cores.push_back(c);
  }
  std::printf("setup %.1f s: %zu segments, %zu core points (%zu on axes), K = %lld\n",
              now() - t_build, segs.size(), cores.size(), axis_count,
              (long long)default_selected_count(view.geometry.voxel_count()));

  time_stages(view, cores, 5);
  return 0;
}
