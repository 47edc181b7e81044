// Wall points by ray casting (paper III-C).
//
// From every filtered core point q, R rays with uniform random directions (uniform in physical
// space, then mapped to ijk by dividing by the spacing; with ray_pattern 1, ours, the rotated
// Fibonacci lattice, a stratified sample of the same distribution). Each ray is sampled with a fixed
// physical step; at the first sample whose trilinear intensity reaches q's separating threshold,
// bisection between it and the previous sample locates the crossing. A ray that reaches the
// volume box [0, dims-1]^3 without crossing yields its exact exit point on the box.
#include "airtree/wall_points.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <new>
#include <string>

#include "points_parallel.h"
#include "random.h"
#include "spacing.h"
#include "thin_slice.h"
#include "trilinear.h"

namespace airtree {

namespace {

Status validate(const VolumeView& v, const std::vector<CorePoint>& cores,
                const WallPointParams& p) {
  const VolumeGeometry& g = v.geometry;
  for (int a = 0; a < 3; ++a) {
    AIRTREE_FAIL_IF(g.dims[a] < 1, StatusCode::kInvalidArgument,
                    "wall points: dims[" + std::to_string(a) + "] = " + std::to_string(g.dims[a]));
    AIRTREE_FAIL_IF(
        !(std::isfinite(g.spacing[a]) && g.spacing[a] > 0), StatusCode::kInvalidArgument,
        "wall points: spacing[" + std::to_string(a) + "] = " + std::to_string(g.spacing[a]));
  }
  AIRTREE_FAIL_IF(v.slices == nullptr, StatusCode::kInvalidArgument,
                  "wall points: volume has no slices");
  AIRTREE_FAIL_IF(p.rays < 1 || p.rays > 100000, StatusCode::kInvalidArgument,
                  "wall points: rays = " + std::to_string(p.rays));
  AIRTREE_FAIL_IF(p.ray_pattern != 0 && p.ray_pattern != 1, StatusCode::kInvalidArgument,
                  "wall points: ray_pattern = " + std::to_string(p.ray_pattern));
  // Bounds keep the work per ray finite: at most diagonal / step samples.
  AIRTREE_FAIL_IF(!(p.ray_step >= 1e-3 && p.ray_step <= 1e3), StatusCode::kInvalidArgument,
                  "wall points: ray_step = " + std::to_string(p.ray_step));
  AIRTREE_FAIL_IF(!(p.ray_tolerance >= 1e-9 && p.ray_tolerance <= 1e3),
                  StatusCode::kInvalidArgument,
                  "wall points: ray_tolerance = " + std::to_string(p.ray_tolerance));
  AIRTREE_FAIL_IF(!(p.ray_length_factor >= 0 && p.ray_length_factor < 1e6),
                  StatusCode::kInvalidArgument,
                  "wall points: ray_length_factor = " + std::to_string(p.ray_length_factor));
  AIRTREE_FAIL_IF(!(p.edge_window >= 0 && p.edge_window <= 100), StatusCode::kInvalidArgument,
                  "wall points: edge_window = " + std::to_string(p.edge_window));
  AIRTREE_FAIL_IF(!(p.fine_edge_window >= 0 && p.fine_edge_window <= 100),
                  StatusCode::kInvalidArgument,
                  "wall points: fine_edge_window = " + std::to_string(p.fine_edge_window));
  AIRTREE_FAIL_IF(!(p.ray_fine_anisotropy >= 0 && p.ray_fine_anisotropy <= 1e3),
                  StatusCode::kInvalidArgument,
                  "wall points: ray_fine_anisotropy = " + std::to_string(p.ray_fine_anisotropy));
  AIRTREE_FAIL_IF(
      !(p.min_ray_length_factor >= 0 && p.min_ray_length_factor <= 100),
      StatusCode::kInvalidArgument,
      "wall points: min_ray_length_factor = " + std::to_string(p.min_ray_length_factor));
  AIRTREE_FAIL_IF(!(p.ridge_shift >= 0 && p.ridge_shift <= 1), StatusCode::kInvalidArgument,
                  "wall points: ridge_shift = " + std::to_string(p.ridge_shift));
  AIRTREE_FAIL_IF(cores.size() > (size_t(1) << 40) / size_t(p.rays), StatusCode::kLimitExceeded,
                  "wall points: " + std::to_string(cores.size()) + " core points x " +
                      std::to_string(p.rays) + " rays");
  return Status::Ok();
}

// Per-block maxima of value() over 8^3-voxel blocks, computed lazily on first use. Block b of an
// axis covers the sample positions whose (clamped) floor index lies in [8b, 8b+7]; trilinear
// samples there use voxels [8b, 8b+8], so the block's maximum is taken over that closed range.
// A convex combination never exceeds its largest corner, so a block whose maximum is below a
// threshold holds no sample at or above it. Threads may compute the same block concurrently;
// they store the same value, published through relaxed atomics (no torn floats, no locks).
template <typename Sampler>
class BlockGrid {
 public:
  static constexpr int kShift = 3, kSize = 1 << kShift;

  BlockGrid(const Sampler& sampler, const int64_t dims[3]) : sampler_(sampler) {
    for (int a = 0; a < 3; ++a) {
      dims_[a] = dims[a];
      nb_[a] = std::max<int64_t>(dims[a] - 2, 0) / kSize + 1;
    }
    max_ = std::vector<std::atomic<uint32_t>>(size_t(nb_[0] * nb_[1] * nb_[2]));
    for (auto& m : max_) m.store(kUnknown, std::memory_order_relaxed);
  }

  // Block of a position inside the box, and that block's [lo, up) index range per axis.
  int64_t block_of(const double p[3], int64_t b[3]) const noexcept {
    for (int a = 0; a < 3; ++a) {
      int64_t i = int64_t(std::floor(p[a]));
      if (i >= dims_[a] - 1) i = std::max<int64_t>(dims_[a] - 2, 0);
      b[a] = std::max<int64_t>(i, 0) >> kShift;
    }
    return (b[2] * nb_[1] + b[1]) * nb_[0] + b[0];
  }

  float max_of(int64_t index, const int64_t b[3]) const noexcept {
    uint32_t bits = max_[size_t(index)].load(std::memory_order_relaxed);
    if (bits == kUnknown) {
      float m = -INFINITY;
      int64_t lo[3], hi[3];
      for (int a = 0; a < 3; ++a) {
        lo[a] = b[a] << kShift;
        hi[a] = std::min(lo[a] + kSize, dims_[a] - 1);
      }
      for (int64_t k = lo[2]; k <= hi[2]; ++k)
        for (int64_t j = lo[1]; j <= hi[1]; ++j)
          for (int64_t i = lo[0]; i <= hi[0]; ++i) {
            const float v = sampler_.value(i, j, k);
            m = std::isnan(v) ? INFINITY : std::max(m, v);
          }
      std::memcpy(&bits, &m, 4);
      if (bits == kUnknown) bits = kUnknown - 1;  // that NaN pattern cannot come from max()
      max_[size_t(index)].store(bits, std::memory_order_relaxed);
    }
    float m;
    std::memcpy(&m, &bits, 4);
    return m;
  }

 private:
  static constexpr uint32_t kUnknown = 0xffffffffu;  // a NaN bit pattern
  const Sampler& sampler_;
  int64_t dims_[3], nb_[3];
  mutable std::vector<std::atomic<uint32_t>> max_;
};

// Casts one ray from q (ijk, inside the box) along dir (ijk units per unit physical length).
// Invariant of the march: sample(t_prev) < threshold (true at t = 0 by the caller's check);
// q_value is that sample at t = 0, the same for all rays of a core point.
template <typename Sampler>
bool cast_ray(const Sampler& v, const double q[3], const double dir[3], float threshold,
              double step, double tol, const double hi[3], const BlockGrid<Sampler>* grid,
              double t_min, double t_max, double edge_window, double ridge_shift, float q_value,
              WallPoint* w) {
  double t_exit = INFINITY;
  for (int a = 0; a < 3; ++a) {
    if (dir[a] > 0)
      t_exit = std::min(t_exit, (hi[a] - q[a]) / dir[a]);
    else if (dir[a] < 0)
      t_exit = std::min(t_exit, -q[a] / dir[a]);
  }
  t_exit = std::max(t_exit, 0.0);
  auto at = [&](double t, double p[3]) {
    for (int a = 0; a < 3; ++a) p[a] = std::min(std::max(q[a] + t * dir[a], 0.0), hi[a]);
  };
  // Bisection of [lo, up], sample(lo) < level <= sample(up), down to tol; the midpoint.
  auto bisect = [&](double lo, double up, float level) {
    double m[3];
    while (up - lo > tol) {
      const double mid = 0.5 * (lo + up);
      at(mid, m);
      if (v.sample(m[0], m[1], m[2]) >= level)
        up = mid;
      else
        lo = mid;
    }
    return 0.5 * (lo + up);
  };
  double p[3];
  double t_prev = 0.0;
  float low = q_value;  // darkest sample before the crossing (lumen side)
  bool crossed = false;
  double t_cross = 0.0;
  // First n with n * step >= t_exit, by the loop's own comparison (the exit sample).
  uint64_t n_exit = std::max<uint64_t>(1, uint64_t(std::ceil(t_exit / step)));
  while (n_exit > 1 && double(n_exit - 1) * step >= t_exit) --n_exit;
  while (double(n_exit) * step < t_exit) ++n_exit;
  // A lower threshold margin covers the rounding of the trilinear sums above the block maximum.
  const float skip_below = threshold - std::fabs(threshold) * 1e-5f - 1e-3f;
  // Most rays from airway centres end within a few voxels: skipping starts after kSkipAfter
  // samples, so short rays never pay for computing block maxima. A block that was found not
  // skippable is not looked up again while the ray stays in it.
  constexpr uint64_t kSkipAfter = 12;
  int64_t last_block = -1;
  for (uint64_t n = 1;; ++n) {
    double t = double(n) * step;
    const bool last = t >= t_exit;
    if (last) t = t_exit;
    at(t, p);
    if (grid != nullptr && !last && n >= kSkipAfter) {
      int64_t b[3];
      const int64_t bi = grid->block_of(p, b);
      if (bi != last_block && grid->max_of(bi, b) < skip_below) {
        // Leave-time of this block along the ray; samples strictly before (m - 1) * step, with
        // m = ceil(t_leave / step) - 1, are at least one step inside it: all below threshold.
        double t_leave = INFINITY;
        for (int a = 0; a < 3; ++a) {
          const double lo = double(b[a] * 8), up = double((b[a] + 1) * 8);
          if (dir[a] > 0)
            t_leave = std::min(t_leave, (up - q[a]) / dir[a]);
          else if (dir[a] < 0)
            t_leave = std::min(t_leave, (lo - q[a]) / dir[a]);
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
      last_block = bi;
    }
    const float value = v.sample(p[0], p[1], p[2]);
    if (value >= threshold) {
      t_cross = bisect(t_prev, t, threshold);
      if (t_cross < t_min) return false;  // inside the core point's own lumen: dropped
      at(t_cross, p);
      crossed = true;
      break;
    }
    low = std::min(low, value);
    if (last) break;              // p is the exit point on the box
    if (t > t_max) return false;  // too long for this core point's airway: dropped
    t_prev = t;
  }
  if (crossed && edge_window > 0) {
    // Half-maximum edge (ours, beyond the paper): the core point's threshold T is one value for
    // all its rays, often well below the midpoint of this ray's own lumen-to-wall rise (thin,
    // blurred walls), which puts the crossing inside the lumen; carving then follows the
    // innermost of these points and airways come out too narrow. Walk on to the first maximum
    // of the rise (at most edge_window), and move the point out to where the intensity reaches
    // the midpoint between the darkest sample before the crossing and that maximum, if that is
    // above T. A point never moves inward, nor past the first maximum.
    const double h = 0.5 * step;
    const double t_end = std::min(t_cross + edge_window, t_exit);
    float peak = threshold;
    double t_peak = t_cross;
    bool ridge = false;  // the intensity fell clearly after the maximum: a wall with lung beyond
    for (double t = t_cross + h; t <= t_end; t += h) {
      at(t, p);
      const float value = v.sample(p[0], p[1], p[2]);
      if (value > peak) {
        peak = value, t_peak = t;
      } else if (value < peak - 0.2f * (peak - threshold)) {  // clearly past the first maximum
        ridge = true;
        break;
      }
    }
    const float half = 0.5f * (low + peak);
    double t_edge = t_cross;
    if (half > threshold && t_peak > t_cross) {
      // First sample at or above `half` after t_cross, then bisection against the one before.
      double lo = t_cross, up = t_peak;
      for (double t = t_cross + h; t < t_peak; t += h) {
        at(t, p);
        if (v.sample(p[0], p[1], p[2]) >= half) {
          up = t;
          break;
        }
        lo = t;
      }
      t_edge = bisect(lo, up, half);
      // Ridge shift (ours, beyond the paper): where the wall is a ridge between the lumen and
      // the lung (thin bronchial wall, a fifth of the lumen diameter), the blur spreads it into a
      // bump whose inner half-maximum lies about 1.2 sigma inside the wall's centre, i.e. well
      // inside the true lumen edge once the wall is thinner than the blur (generation-4..7
      // bronchi came out 0.3-0.45 mm narrow at 0.65-1 mm voxels, wall points included). Move the
      // point the share ridge_shift of the way from that half maximum to the ridge's crest.
      // A wall backed by soft tissue (no fall after the maximum) is a step: the half maximum is
      // its edge and the point stays there.
    }
    if (ridge && ridge_shift > 0) t_edge += ridge_shift * std::max(0.0, t_peak - t_edge);
    at(t_edge, p);
  }
  w->x = float(p[0]);
  w->y = float(p[1]);
  w->z = float(p[2]);
  return true;
}

template <typename T>
Status run(const VolumeView& view, const std::vector<CorePoint>& cores, const WallPointParams& p,
           const Execution& exec, std::vector<WallPoint>* out) {
  const detail::TrilinearSampler<T> v(view);
  const VolumeGeometry& g = view.geometry;
  const bool skip = p.space_skipping != 0;
  const BlockGrid<detail::TrilinearSampler<T>> grid(v, g.dims);
  const double unit = g.mean_spacing();
  // The marching unit: the smallest spacing on strongly anisotropic grids (ray_fine_anisotropy).
  const double fine = detail::min_spacing(g);
  const bool fine_rays =
      p.ray_fine_anisotropy > 0 && detail::max_spacing(g) > p.ray_fine_anisotropy * fine;
  const double march_unit = fine_rays ? fine : unit;
  const double step = p.ray_step * march_unit, tol = p.ray_tolerance * unit;
  const double hi[3] = {double(g.dims[0] - 1), double(g.dims[1] - 1), double(g.dims[2] - 1)};
  const size_t rays = size_t(p.rays);
  const double edge_window =
      (fine_rays && p.edge_window > 0 && p.fine_edge_window > 0 ? p.fine_edge_window
                                                                : p.edge_window) *
      march_unit;
  // The ridge shift is for thin-slice scans only (see WallPointParams::ridge_max_spacing_mm).
  const double ridge_shift = detail::ridge_applies(p, g) ? p.ridge_shift : 0.0;
  std::vector<WallPoint> slots(cores.size() * rays);
  std::vector<uint32_t> emitted(cores.size(), 0);  // kept rays per core point
  const uint64_t seed = derive_stage_seed(exec.seed, 2);
  AIRTREE_TRY(detail::parallel_chunks(
      cores.size(), exec.thread_count(), Stage::kWallPoints, exec.progress, "wall points",
      [&](size_t b, size_t e) {
        for (size_t i = b; i < e; ++i) {
          const CorePoint& c = cores[i];
          const double q[3] = {c.x, c.y, c.z};
          // A core point outside the box, non-finite, or already at/above its own threshold (the
          // march invariant fails at t = 0) emits nothing: every ray would stop at q itself.
          if (!(std::isfinite(c.threshold) && view.contains(q[0], q[1], q[2]))) continue;
          const float q_value = v.sample(q[0], q[1], q[2]);  // every ray's sample at t = 0
          if (!(q_value < c.threshold)) continue;
          // The core point's component as a disk (physical), for the ray-length bounds.
          const double disk_radius = detail::disk_radius_mm(c, g);
          const double t_max =
              p.ray_length_factor > 0 ? p.ray_length_factor * disk_radius + 2.0 * unit : INFINITY;
          const double t_min = p.min_ray_length_factor * disk_radius;
          Rng rng(seed, i);
          double rot[9] = {};  // set (and read) only for ray_pattern 1
          if (p.ray_pattern == 1) rng.rotation(rot);
          uint32_t kept = 0;
          for (size_t r = 0; r < rays; ++r) {
            double d[3];
            if (p.ray_pattern == 1) {
              double f[3];
              fibonacci_direction(r, rays, f);
              for (int a = 0; a < 3; ++a)
                d[a] = rot[3 * a] * f[0] + rot[3 * a + 1] * f[1] + rot[3 * a + 2] * f[2];
            } else {
              rng.unit_vector(d);
            }
            const double dir[3] = {d[0] / g.spacing[0], d[1] / g.spacing[1], d[2] / g.spacing[2]};
            WallPoint& w = slots[i * rays + kept];
            if (cast_ray(v, q, dir, c.threshold, step, tol, hi, skip ? &grid : nullptr, t_min,
                         t_max, edge_window, ridge_shift, q_value, &w)) {
              w.uncertainty = c.uncertainty;
              w.feature_mm = float(disk_radius);
              ++kept;
            }
          }
          emitted[i] = kept;
        }
      }));
  size_t n = 0;
  for (uint32_t e : emitted) n += e;
  out->reserve(n);
  for (size_t i = 0; i < cores.size(); ++i)
    out->insert(out->end(), slots.begin() + std::ptrdiff_t(i * rays),
                slots.begin() + std::ptrdiff_t(i * rays + emitted[i]));
  return Status::Ok();
}

Status wall_impl(const VolumeView& v, const std::vector<CorePoint>& cores, const WallPointParams& p,
                 const Execution& exec, std::vector<WallPoint>* out) {
  AIRTREE_TRY(validate(v, cores, p));
  out->clear();
  switch (v.type) {
    case VoxelType::kU8:
      return run<uint8_t>(v, cores, p, exec, out);
    case VoxelType::kI8:
      return run<int8_t>(v, cores, p, exec, out);
    case VoxelType::kU16:
      return run<uint16_t>(v, cores, p, exec, out);
    case VoxelType::kI16:
      return run<int16_t>(v, cores, p, exec, out);
    case VoxelType::kU32:
      return run<uint32_t>(v, cores, p, exec, out);
    case VoxelType::kI32:
      return run<int32_t>(v, cores, p, exec, out);
    case VoxelType::kF32:
      return run<float>(v, cores, p, exec, out);
    case VoxelType::kF64:
      return run<double>(v, cores, p, exec, out);
  }
  return Status::Error(StatusCode::kInvalidArgument, "wall points: unknown voxel type");
}

}  // namespace

Status compute_wall_points(const VolumeView& volume, const std::vector<CorePoint>& cores,
                           const WallPointParams& params, const Execution& exec,
                           std::vector<WallPoint>* out) {
  if (out == nullptr)
    return Status::Error(StatusCode::kInvalidArgument, "wall points: out is null");
  try {
    return wall_impl(volume, cores, params, exec, out);
  } catch (const std::bad_alloc&) {
    out->clear();
    return Status::Error(StatusCode::kLimitExceeded, "wall points: out of memory");
  } catch (...) {
    out->clear();
    return Status::Error(StatusCode::kInternal, "wall points: unexpected exception");
  }
}

}  // namespace airtree
