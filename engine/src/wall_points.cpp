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

// Casts one ray from q (ijk, inside the box) along dir (ijk units per unit physical length).
// Invariant of the march: sample(t_prev) < threshold (true at t = 0 by the caller's check).
template <typename Sampler>
void cast_ray(const Sampler& v, const double q[3], const double dir[3], float threshold,
              double step, double tol, const double hi[3], WallPoint* w) {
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
  for (uint64_t n = 1;; ++n) {
    double t = double(n) * step;
    const bool last = t >= t_exit;
    if (last) t = t_exit;
    at(t, p);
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
        cast_ray(v, q, dir, c.threshold, step, tol, hi, &w);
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
