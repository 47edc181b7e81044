// Wall points by ray casting (paper III-C).
//
// From every filtered core point q, R rays with uniform random directions (uniform in physical
// space, then mapped to ijk by dividing by the spacing). Each ray is sampled with a fixed
// physical step; at the first sample whose trilinear intensity reaches q's separating threshold,
// bisection between it and the previous sample locates the crossing. A ray that reaches the
// volume box [0, dims-1]^3 without crossing yields its exact exit point on the box.
#include "airtree/wall_points.h"

#include <algorithm>
#include <cmath>
#include <new>
#include <string>

#include "airtree/random.h"
#include "points_parallel.h"
#include "trilinear.h"

namespace airtree {

namespace {

Status validate(const VolumeView& v, const std::vector<CorePoint>& cores, const WallPointParams& p) {
  const VolumeGeometry& g = v.geometry;
  for (int a = 0; a < 3; ++a) {
    AIRTREE_FAIL_IF(g.dims[a] < 1, StatusCode::kInvalidArgument,
                    "wall points: dims[" + std::to_string(a) + "] = " + std::to_string(g.dims[a]));
    AIRTREE_FAIL_IF(!(std::isfinite(g.spacing[a]) && g.spacing[a] > 0), StatusCode::kInvalidArgument,
                    "wall points: spacing[" + std::to_string(a) + "] = " + std::to_string(g.spacing[a]));
  }
  AIRTREE_FAIL_IF(v.slices == nullptr, StatusCode::kInvalidArgument, "wall points: volume has no slices");
  AIRTREE_FAIL_IF(p.rays < 1 || p.rays > 100000, StatusCode::kInvalidArgument,
                  "wall points: rays = " + std::to_string(p.rays));
  // Bounds keep the work per ray finite: at most diagonal / step samples.
  AIRTREE_FAIL_IF(!(p.step >= 1e-3 && p.step <= 1e3), StatusCode::kInvalidArgument,
                  "wall points: step = " + std::to_string(p.step));
  AIRTREE_FAIL_IF(!(p.tolerance >= 1e-9 && p.tolerance <= 1e3), StatusCode::kInvalidArgument,
                  "wall points: tolerance = " + std::to_string(p.tolerance));
  AIRTREE_FAIL_IF(p.threads < 1 || p.threads > 1024, StatusCode::kInvalidArgument,
                  "wall points: threads = " + std::to_string(p.threads));
  AIRTREE_FAIL_IF(cores.size() > (size_t(1) << 40) / size_t(p.rays), StatusCode::kLimitExceeded,
                  "wall points: " + std::to_string(cores.size()) + " core points x " +
                      std::to_string(p.rays) + " rays");
  return Status::Ok();
}

// Per-block maxima of value() over 8^3-voxel blocks. Block b of an axis covers the sample
// positions whose (clamped) floor index lies in [8b, 8b+7]; trilinear samples there use voxels
// [8b, 8b+8], so the block's maximum is taken over that closed range (shared faces counted in both
// neighbours). A convex combination never exceeds its largest corner, so a block whose maximum is
// below a threshold holds no sample at or above it.
struct BlockGrid {
  static constexpr int kShift = 3, kSize = 1 << kShift;
  std::vector<float> max;
  int64_t nb[3] = {0, 0, 0};
  int64_t dims[3] = {0, 0, 0};

  int64_t block_index(const double p[3]) const noexcept {
    int64_t b[3];
    for (int a = 0; a < 3; ++a) {
      int64_t i = int64_t(std::floor(p[a]));
      if (i >= dims[a] - 1) i = std::max<int64_t>(dims[a] - 2, 0);
      b[a] = std::max<int64_t>(i, 0) >> kShift;
    }
    return (b[2] * nb[1] + b[1]) * nb[0] + b[0];
  }
};

Status build_block_grid(const VolumeView& v, int threads, BlockGrid* grid) {
  const VolumeGeometry& g = v.geometry;
  for (int a = 0; a < 3; ++a) {
    grid->dims[a] = g.dims[a];
    grid->nb[a] = std::max<int64_t>(g.dims[a] - 2, 0) / BlockGrid::kSize + 1;
  }
  const int64_t nbx = grid->nb[0], nby = grid->nb[1];
  // Pass 1 (parallel over slices): per-slice 2D block maxima. read_row's rounding differs from
  // value()'s by a few ulps, hence the small upward margin.
  std::vector<float> slice_max(size_t(g.dims[2] * nbx * nby), -INFINITY);
  AIRTREE_TRY(detail::parallel_chunks(size_t(g.dims[2]), threads, Stage::kWallPoints, Progress{},
                                      "wall points", [&](size_t b, size_t e) {
    std::vector<float> row(size_t(g.dims[0]));
    for (size_t k = b; k < e; ++k) {
      float* sm = &slice_max[k * size_t(nbx * nby)];
      for (int64_t j = 0; j < g.dims[1]; ++j) {
        v.read_row(j, int64_t(k), row.data());
        const int64_t by0 = std::min(j >> BlockGrid::kShift, nby - 1);
        const bool shared_j = (j & (BlockGrid::kSize - 1)) == 0 && j > 0;
        for (int64_t i = 0; i < g.dims[0]; ++i) {
          const float x = row[size_t(i)];
          const float m = std::isnan(x) ? INFINITY : x + std::fabs(x) * 1e-5f + 1e-3f;
          const int64_t bx0 = std::min(i >> BlockGrid::kShift, nbx - 1);
          const bool shared_i = (i & (BlockGrid::kSize - 1)) == 0 && i > 0;
          for (int dj = 0; dj <= (shared_j ? 1 : 0); ++dj)
            for (int di = 0; di <= (shared_i ? 1 : 0); ++di) {
              float& c = sm[size_t((by0 - dj) * nbx + (bx0 - di))];
              c = std::max(c, m);
            }
        }
      }
    }
  }));
  grid->max.assign(size_t(grid->nb[2] * nbx * nby), -INFINITY);
  for (int64_t k = 0; k < g.dims[2]; ++k) {
    const int64_t bz0 = std::min(k >> BlockGrid::kShift, grid->nb[2] - 1);
    const bool shared_k = (k & (BlockGrid::kSize - 1)) == 0 && k > 0;
    for (int dk = 0; dk <= (shared_k ? 1 : 0); ++dk) {
      float* dst = &grid->max[size_t((bz0 - dk) * nbx * nby)];
      const float* src = &slice_max[size_t(k * nbx * nby)];
      for (int64_t n = 0; n < nbx * nby; ++n) dst[n] = std::max(dst[n], src[n]);
    }
  }
  return Status::Ok();
}

// Casts one ray from q (ijk, inside the box) along dir (ijk units per unit physical length).
// Invariant of the march: sample(t_prev) < threshold (true at t = 0 by the caller's check).
template <typename Sampler>
void cast_ray(const Sampler& v, const double q[3], const double dir[3], float threshold,
              double step, double tol, const double hi[3], const BlockGrid* grid, WallPoint* w) {
  double t_exit = INFINITY;
  for (int a = 0; a < 3; ++a) {
    if (dir[a] > 0) t_exit = std::min(t_exit, (hi[a] - q[a]) / dir[a]);
    else if (dir[a] < 0) t_exit = std::min(t_exit, -q[a] / dir[a]);
  }
  t_exit = std::max(t_exit, 0.0);
  auto at = [&](double t, double p[3]) {
    for (int a = 0; a < 3; ++a) p[a] = std::min(std::max(q[a] + t * dir[a], 0.0), hi[a]);
  };
  double p[3];
  double t_prev = 0.0;
  // First n with n * step >= t_exit, by the loop's own comparison (the exit sample).
  uint64_t n_exit = std::max<uint64_t>(1, uint64_t(std::ceil(t_exit / step)));
  while (n_exit > 1 && double(n_exit - 1) * step >= t_exit) --n_exit;
  while (double(n_exit) * step < t_exit) ++n_exit;
  // A lower threshold margin covers the rounding of the trilinear sums above the block maximum.
  const float skip_below = threshold - std::fabs(threshold) * 1e-5f - 1e-3f;
  for (uint64_t n = 1;; ++n) {
    double t = double(n) * step;
    const bool last = t >= t_exit;
    if (last) t = t_exit;
    at(t, p);
    if (grid != nullptr && !last) {
      const int64_t bi = grid->block_index(p);
      if (grid->max[size_t(bi)] < skip_below) {
        // Leave-time of this block along the ray; samples strictly before (m - 1) * step, with
        // m = ceil(t_leave / step) - 1, are at least one step inside it: all below threshold.
        const int64_t b[3] = {bi % grid->nb[0], (bi / grid->nb[0]) % grid->nb[1], bi / (grid->nb[0] * grid->nb[1])};
        double t_leave = INFINITY;
        for (int a = 0; a < 3; ++a) {
          const double lo = double(b[a] << BlockGrid::kShift), up = double((b[a] + 1) << BlockGrid::kShift);
          if (dir[a] > 0) t_leave = std::min(t_leave, (up - q[a]) / dir[a]);
          else if (dir[a] < 0) t_leave = std::min(t_leave, (lo - q[a]) / dir[a]);
        }
        const double mf = std::ceil(t_leave / step) - 1.0;
        uint64_t m = mf > double(n_exit) ? n_exit : uint64_t(std::max(mf, 0.0));
        m = std::min(m, n_exit - 1);  // never skip the last regular sample before the exit
        if (m > n) {
          t_prev = double(m - 1) * step;
          n = m - 1;  // the loop's ++n evaluates sample m next
          continue;
        }
      }
    }
    if (v.sample(p[0], p[1], p[2]) >= threshold) {
      double lo = t_prev, up = t;
      while (up - lo > tol) {
        const double mid = 0.5 * (lo + up);
        at(mid, p);
        if (v.sample(p[0], p[1], p[2]) >= threshold) up = mid;
        else lo = mid;
      }
      at(0.5 * (lo + up), p);
      break;
    }
    if (last) break;  // p is the exit point on the box
    t_prev = t;
  }
  w->x = float(p[0]);
  w->y = float(p[1]);
  w->z = float(p[2]);
}

template <typename T>
Status run(const VolumeView& view, const std::vector<CorePoint>& cores, const WallPointParams& p,
           const Progress& progress, std::vector<WallPoint>* out) {
  const detail::TrilinearSampler<T> v(view);
  const VolumeGeometry& g = view.geometry;
  // Skipping pays for its one pass over the volume when rays are many per voxel: about one ray
  // per 200 voxels (the pass costs roughly what 200 voxels' worth of ray samples cost).
  BlockGrid grid;
  const uint64_t ray_count = uint64_t(cores.size()) * uint64_t(p.rays);
  const bool skip = p.space_skipping > 0 || (p.space_skipping < 0 && ray_count * 200 >= g.voxel_count());
  if (skip) AIRTREE_TRY(build_block_grid(view, p.threads, &grid));
  const double unit = g.mean_spacing();
  const double step = p.step * unit, tol = p.tolerance * unit;
  const double hi[3] = {double(g.dims[0] - 1), double(g.dims[1] - 1), double(g.dims[2] - 1)};
  const size_t rays = size_t(p.rays);
  std::vector<WallPoint> slots(cores.size() * rays);
  std::vector<uint8_t> emitted(cores.size(), 0);
  AIRTREE_TRY(detail::parallel_chunks(cores.size(), p.threads, Stage::kWallPoints, progress,
                                      "wall points", [&](size_t b, size_t e) {
    for (size_t i = b; i < e; ++i) {
      const CorePoint& c = cores[i];
      const double q[3] = {c.x, c.y, c.z};
      // A core point outside the box, non-finite, or already at/above its own threshold (the
      // march invariant fails at t = 0) emits nothing: every ray would stop at q itself.
      if (!(std::isfinite(c.threshold) && view.contains(q[0], q[1], q[2]))) continue;
      if (!(v.sample(q[0], q[1], q[2]) < c.threshold)) continue;
      Rng rng(p.seed, i);
      for (size_t r = 0; r < rays; ++r) {
        double d[3];
        rng.unit_vector(d);
        const double dir[3] = {d[0] / g.spacing[0], d[1] / g.spacing[1], d[2] / g.spacing[2]};
        WallPoint& w = slots[i * rays + r];
        cast_ray(v, q, dir, c.threshold, step, tol, hi, skip ? &grid : nullptr, &w);
        w.uncertainty = c.uncertainty;
      }
      emitted[i] = 1;
    }
  }));
  size_t n = 0;
  for (uint8_t e : emitted) n += e;
  out->reserve(n * rays);
  for (size_t i = 0; i < cores.size(); ++i)
    if (emitted[i]) out->insert(out->end(), slots.begin() + std::ptrdiff_t(i * rays),
                                slots.begin() + std::ptrdiff_t((i + 1) * rays));
  return Status::Ok();
}

Status wall_impl(const VolumeView& v, const std::vector<CorePoint>& cores, const WallPointParams& p,
                 const Progress& progress, std::vector<WallPoint>* out) {
  AIRTREE_TRY(validate(v, cores, p));
  out->clear();
  switch (v.type) {
    case VoxelType::kU8: return run<uint8_t>(v, cores, p, progress, out);
    case VoxelType::kI8: return run<int8_t>(v, cores, p, progress, out);
    case VoxelType::kU16: return run<uint16_t>(v, cores, p, progress, out);
    case VoxelType::kI16: return run<int16_t>(v, cores, p, progress, out);
    case VoxelType::kU32: return run<uint32_t>(v, cores, p, progress, out);
    case VoxelType::kI32: return run<int32_t>(v, cores, p, progress, out);
    case VoxelType::kF32: return run<float>(v, cores, p, progress, out);
    case VoxelType::kF64: return run<double>(v, cores, p, progress, out);
  }
  return Status::Error(StatusCode::kInvalidArgument, "wall points: unknown voxel type");
}

}  // namespace

Status compute_wall_points(const VolumeView& volume, const std::vector<CorePoint>& cores,
                           const WallPointParams& params, const Progress& progress,
                           std::vector<WallPoint>* out) {
  if (out == nullptr) return Status::Error(StatusCode::kInvalidArgument, "wall points: out is null");
  try {
    return wall_impl(volume, cores, params, progress, out);
  } catch (const std::bad_alloc&) {
    out->clear();
    return Status::Error(StatusCode::kLimitExceeded, "wall points: out of memory");
  } catch (...) {
    out->clear();
    return Status::Error(StatusCode::kInternal, "wall points: unexpected exception");
  }
}

}  // namespace airtree
