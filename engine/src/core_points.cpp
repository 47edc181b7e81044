// Core points of every axis-aligned slice (paper III-A), streaming over the mapped volume.
//
// Slices perpendicular to k are read with VolumeView::read_slice and those perpendicular to j
// row by row (row (j, k) is contiguous): each worker reads its own slice. Slices perpendicular to
// i touch every row of the volume, so they are gathered B at a time in one pass over the volume
// (only the B needed voxels of each row are decoded), B from the memory budget. Memory is
// threads x (scratch + slice) plus the slab, independent of the number of slices.
#include "airtree/core_points.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <limits>
#include <new>
#include <string>
#include <system_error>
#include <thread>
#include <tuple>

#include "slice_topology.h"
#include "spacing.h"
#include "stage_ticker.h"
#include "thin_slice.h"
#include "voxel_decode.h"

namespace airtree {

struct SliceScratch {
  detail::SliceTopology topology;
};

SliceScratch* slice_scratch_create() { return new (std::nothrow) SliceScratch(); }
void slice_scratch_destroy(SliceScratch* scratch) { delete scratch; }

void slice_core_points(const float* pixels, int width, int height, float airway_upper,
                       SliceScratch* scratch, std::vector<SliceCorePoint>* out) {
  if (!pixels || !scratch || !out || width <= 0 || height <= 0) return;
  // Padded pixel indices and union-find links are 32-bit.
  if ((uint64_t(width) + 2) * (uint64_t(height) + 2) >= (uint64_t(1) << 31)) return;
  const size_t before = out->size();
  try {
    scratch->topology.reset(pixels, width, height);
    scratch->topology.run(airway_upper, out);
  } catch (const std::bad_alloc&) {
    out->resize(before);
  }
}

double core_upsample_factor(const CorePointParams& params, const VolumeGeometry& g) noexcept {
  if (!(params.upsample > 1) || !(params.upsample_min_pixel_mm > 0)) return 1;
  if (!(detail::max_spacing(g) <= params.upsample_max_spacing_mm)) return 1;
  double f =
      std::min({params.upsample, 4.0, detail::min_spacing(g) / params.upsample_min_pixel_mm});
  // No fine axis longer than the 32768 samples a slice's topology indexes.
  for (int a = 0; a < 3; ++a)
    if (g.dims[a] > 1) f = std::min(f, 32767.0 / double(g.dims[a] - 1));
  return f >= 1.05 ? f : 1;
}

void sort_core_points_canonical(std::vector<CorePoint>* points) {
  if (!points) return;
  std::sort(points->begin(), points->end(), [](const CorePoint& a, const CorePoint& b) {
    return std::tie(a.orientation, a.z, a.y, a.x, a.uncertainty, a.threshold, a.size) <
           std::tie(b.orientation, b.z, b.y, b.x, b.uncertainty, b.threshold, b.size);
  });
}

namespace {

// The total order of bounded output: uncertainty first, then the canonical order.
inline bool lower_uncertainty(const CorePoint& a, const CorePoint& b) noexcept {
  return std::tie(a.uncertainty, a.orientation, a.z, a.y, a.x, a.threshold, a.size) <
         std::tie(b.uncertainty, b.orientation, b.z, b.y, b.x, b.threshold, b.size);
}

// Keeps the m lowest of *v under lower_uncertainty (m > 0). The m lowest of a union are among
// the union of the m lowest of its parts, so trimming per worker and again after the merge
// gives the m lowest overall, whatever the split into workers and slabs.
void keep_lowest(std::vector<CorePoint>* v, size_t m) {
  if (v->size() <= m) return;
  std::nth_element(v->begin(), v->begin() + std::ptrdiff_t(m - 1), v->end(), lower_uncertainty);
  v->resize(m);
}

using detail::host_big_endian;

template <typename T>
inline T load(const unsigned char* p, bool swap) noexcept {
  return detail::load_voxel<T>(p, swap);
}

template <typename T>
void scatter_span(const unsigned char* p, int64_t n, bool swap, float a, float b, float* out,
                  size_t stride) noexcept {
  for (int64_t i = 0; i < n; ++i)
    out[size_t(i) * stride] = float(load<T>(p + size_t(i) * sizeof(T), swap)) * a + b;
}

// Voxels i0 .. i0+n-1 of row (j, k), with read_row's arithmetic (so values are bitwise those of
// read_row), written to out[0], out[stride], ... (one slab slice each).
void read_span(const VolumeView& vol, int64_t j, int64_t k, int64_t i0, int64_t n, float* out,
               size_t stride) noexcept {
  const size_t es = voxel_type_size(vol.type);
  const unsigned char* p =
      vol.slices[k] + (size_t(j) * size_t(vol.geometry.dims[0]) + size_t(i0)) * es;
  const bool swap = vol.big_endian != host_big_endian();
  const double g = vol.slice_gain ? double(vol.slice_gain[k]) : 1.0;
  const float a = float(vol.slope * g);
  const float b =
      vol.slice_gain ? float((vol.intercept + 1024.0) * g - 1024.0) : float(vol.intercept);
  switch (vol.type) {
    case VoxelType::kU8:
      scatter_span<uint8_t>(p, n, swap, a, b, out, stride);
      break;
    case VoxelType::kI8:
      scatter_span<int8_t>(p, n, swap, a, b, out, stride);
      break;
    case VoxelType::kU16:
      scatter_span<uint16_t>(p, n, swap, a, b, out, stride);
      break;
    case VoxelType::kI16:
      scatter_span<int16_t>(p, n, swap, a, b, out, stride);
      break;
    case VoxelType::kU32:
      scatter_span<uint32_t>(p, n, swap, a, b, out, stride);
      break;
    case VoxelType::kI32:
      scatter_span<int32_t>(p, n, swap, a, b, out, stride);
      break;
    case VoxelType::kF32:
      scatter_span<float>(p, n, swap, a, b, out, stride);
      break;
    case VoxelType::kF64:
      scatter_span<double>(p, n, swap, a, b, out, stride);
      break;
  }
}

struct Worker {
  detail::SliceTopology topology;
  std::vector<float> image;               // a slice of the volume's grid
  std::vector<float> fine, coarse2, row;  // resampled slices only (CorePointParams::upsample)
  std::vector<SliceCorePoint> slice_points;
  std::vector<CorePoint> points;
  bool failed = false;  // bad_alloc inside the thread
};

// Cancellation inside a block of slices: the calling thread (worker 0) asks the host between its
// items, at most every 50 ms (StageTicker); a cancel stops every worker at its next item.
struct BlockPoll {
  detail::StageTicker* ticker;
  uint64_t done, total;  // slices finished before the block, all slices
  std::atomic<bool> cancelled{false};
};

// Runs body(worker, item) for items [0, count) on the first `active` workers (dynamic scheduling;
// the result does not depend on which worker took which item after the canonical sort).
template <typename Body>
void parallel_for(std::vector<Worker>& workers, size_t active, int64_t count, const Body& body,
                  BlockPoll* poll) {
  std::atomic<int64_t> next{0};
  auto loop = [&](Worker& w) {
    try {
      for (int64_t s;
           !poll->cancelled.load(std::memory_order_relaxed) && (s = next.fetch_add(1)) < count;) {
        body(w, s);
        if (&w == &workers[0] && !poll->ticker->report_if_due(poll->done, poll->total).ok())
          poll->cancelled.store(true, std::memory_order_relaxed);
      }
    } catch (const std::bad_alloc&) {
      w.failed = true;
    }
  };
  const int64_t n_threads = std::min<int64_t>(int64_t(std::min(workers.size(), active)), count);
  if (n_threads <= 1) {
    if (count > 0) loop(workers[0]);
    return;
  }
  std::vector<std::thread> threads;
  threads.reserve(size_t(n_threads - 1));
  for (int64_t t = 1; t < n_threads; ++t) threads.emplace_back(loop, std::ref(workers[size_t(t)]));
  loop(workers[0]);
  for (auto& t : threads) t.join();
}

// One axis of a resampled slice grid: fine sample q lies at index q / F of the volume's axis,
// interpolated linearly between lo[q] and lo[q] + 1 with weight w[q] on the second (w = 0 at
// the last index). F = 1 is the identity (lo[q] = q, w = 0).
struct FineAxis {
  std::vector<int32_t> lo;
  std::vector<float> w;
  int64_t size() const noexcept { return int64_t(lo.size()); }
};

FineAxis fine_axis(int64_t n, double f) {
  FineAxis a;
  const int64_t count = f == 1 ? n : int64_t(std::floor(double(n - 1) * f + 1e-9)) + 1;
  a.lo.resize(size_t(count));
  a.w.resize(size_t(count));
  for (int64_t q = 0; q < count; ++q) {
    const double x = f == 1 ? double(q) : double(q) / f;
    const int64_t i = std::min<int64_t>(int64_t(std::floor(x)), n - 1);
    a.lo[size_t(q)] = int32_t(i);
    a.w[size_t(q)] = i == n - 1 ? 0.0f : float(x - double(i));
  }
  return a;
}

// The fine image (nu x nv) of a coarse image (cu columns), bilinear: rows first into *row.
void upsample_image(const float* coarse, int64_t cu, const FineAxis& u, const FineAxis& v,
                    std::vector<float>* row, float* out) noexcept {
  const int64_t nu = u.size();
  for (int64_t q = 0; q < v.size(); ++q) {
    const float* r0 = coarse + size_t(v.lo[size_t(q)]) * size_t(cu);
    const float wv = v.w[size_t(q)];
    float* r = row->data();
    if (wv == 0) {
      std::memcpy(r, r0, size_t(cu) * sizeof(float));
    } else {
      const float* r1 = r0 + cu;
      for (int64_t i = 0; i < cu; ++i) r[i] = r0[i] + wv * (r1[i] - r0[i]);
    }
    float* o = out + size_t(q) * size_t(nu);
    for (int64_t p = 0; p < nu; ++p) {
      const int32_t i = u.lo[size_t(p)];
      const float wu = u.w[size_t(p)];
      o[p] = wu == 0 ? r[i] : r[i] + wu * (r[i + 1] - r[i]);
    }
  }
}

// a + w (b - a) over n values, into a (w > 0).
void blend_into(float* a, const float* b, float w, size_t n) noexcept {
  for (size_t i = 0; i < n; ++i) a[i] += w * (b[i] - a[i]);
}

// Maps a slice point of orientation o at fine slice index s to ijk (fine coordinates / f).
inline CorePoint to_core_point(const SliceCorePoint& q, int o, int64_t s, double f) {
  const float inv = float(1.0 / f);
  const float u = f == 1 ? q.u : q.u * inv, v = f == 1 ? q.v : q.v * inv;
  const float w = f == 1 ? float(s) : float(double(s) / f);
  CorePoint c;
  if (o == kSlicePerpK) {
    c.x = u;
    c.y = v;
    c.z = w;
  } else if (o == kSlicePerpJ) {
    c.x = u;
    c.y = w;
    c.z = v;
  } else {
    c.x = w;
    c.y = u;
    c.z = v;
  }
  c.uncertainty = q.uncertainty;
  c.threshold = q.threshold;
  // In pixels of the volume's own grid (fine pixels are 1 / f^2 of its pixel area).
  c.size = f == 1 ? q.size : uint32_t(std::max(1.0, std::round(double(q.size) / (f * f))));
  c.orientation = uint8_t(o);
  return c;
}

void process_slice(Worker& w, const float* image, int width, int height, float upper,
                   float stop_above, int o, int64_t s, double f, size_t max_points,
                   uint64_t max_size, uint32_t min_size) {
  w.slice_points.clear();
  w.topology.reset(image, width, height, stop_above);  // sorts only what the sweep reaches
  // The area cap also lets the sweep stop tracking components too large to yield a kept point.
  const uint32_t cap = max_size > 0 && max_size < UINT32_MAX ? uint32_t(max_size) : 0;
  w.topology.run(upper, &w.slice_points, stop_above, cap);
  if (max_size > 0 || min_size > 1)
    w.slice_points.erase(std::remove_if(w.slice_points.begin(), w.slice_points.end(),
                                        [&](const SliceCorePoint& q) {
                                          return (max_size > 0 && q.size > max_size) ||
                                                 q.size < min_size;
                                        }),
                         w.slice_points.end());
  const size_t need = w.points.size() + w.slice_points.size();
  if (max_points > 0 && need > w.points.capacity()) {
    // Geometric growth, but never past what trimming needs (2 x max_points + one slice).
    const size_t cap = std::max(need, 2 * max_points + w.slice_points.size());
    w.points.reserve(std::min(cap, std::max(need, 2 * w.points.capacity())));
  }
  for (const SliceCorePoint& q : w.slice_points) w.points.push_back(to_core_point(q, o, s, f));
  if (max_points > 0 && w.points.size() > 2 * max_points) keep_lowest(&w.points, max_points);
}

// "2.3 MB": a byte count as users read it, in messages.
std::string megabytes(uint64_t bytes) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f MB", double(bytes) / double(1 << 20));
  return buf;
}

Status run_core_points(const VolumeView& vol, const CorePointParams& params, const Execution& exec,
                       std::vector<CorePoint>* out) {
  const int64_t* d = vol.geometry.dims;
  const double f = core_upsample_factor(params, vol.geometry);
  const bool fine = f != 1;
  const FineAxis axis[3] = {fine_axis(d[0], f), fine_axis(d[1], f), fine_axis(d[2], f)};
  const int threads = std::min(exec.thread_count(), 256);
  const Progress& progress = exec.progress;
  // Clamped so that 2 x max_points + one slice's points cannot overflow size_t.
  const size_t max_points = size_t(std::min<uint64_t>(params.max_points, uint64_t(1) << 40));
  const float stop_above = std::isfinite(params.stop_above_hu)
                               ? params.stop_above_hu
                               : std::numeric_limits<float>::infinity();
  // Largest admissible component per orientation, in (fine) pixels (0 = no limit).
  uint64_t max_size[3] = {0, 0, 0};
  // Smallest admitted component per orientation ((fine) pixels): min_component_area_mm2 over the
  // pixel area.
  uint32_t min_size[3] = {0, 0, 0};
  for (int o = 0; o < 3; ++o) {
    const double* sp = vol.geometry.spacing;
    const double pixel_area = sp[0] * sp[1] * sp[2] / sp[o] / (f * f);
    if (pixel_area > 0 && detail::min_area_applies(params, vol.geometry))
      min_size[o] = uint32_t(std::min(1e9, std::ceil(params.min_component_area_mm2 / pixel_area)));
    if (params.max_component_area_mm2 > 0)
      max_size[o] = uint64_t(std::max(1.0, std::floor(params.max_component_area_mm2 / pixel_area)));
  }
  uint64_t total = 0;
  for (int o = 0; o < 3; ++o)
    if (params.orientations[o]) total += uint64_t(axis[o].size());
  uint64_t done = 0;
  detail::StageTicker ticker(progress, Stage::kCorePoints);
  AIRTREE_TRY(ticker.report(0, total));
  std::vector<Worker> workers(static_cast<size_t>(threads));

  for (int o = 0; o < 3; ++o) {
    if (!params.orientations[o]) continue;
    // Image axes (u, v) of a slice perpendicular to axis o, on the volume's grid and the fine one.
    const int ua = o == kSlicePerpI ? 1 : 0, va = o == kSlicePerpK ? 1 : 2;
    const int64_t width = d[ua], height = d[va];
    const int64_t fw = axis[ua].size(), fh = axis[va].size();
    const size_t pixels = size_t(width) * size_t(height);
    const size_t fine_pixels = size_t(fw) * size_t(fh);
    const size_t slice_bytes = pixels * sizeof(float);
    // Per worker: the topology's scratch and a slice of the volume's grid (slices perpendicular
    // to i come from the slab instead); resampled, also the fine image, a second slice (the
    // upper neighbour, or the blend of two slab slices) and a row.
    const size_t scratch = detail::SliceTopology::scratch_bytes(int(fw), int(fh));
    const size_t own = fine ? fine_pixels * sizeof(float) + size_t(width) * sizeof(float) : 0;
    const size_t per_thread =
        scratch + own + (o == kSlicePerpI ? 0 : slice_bytes) + (fine ? slice_bytes : 0);
    // Workers: as many as the budget holds, at most the thread count (the output does not depend
    // on it), each counted with a slice of its own; a resampled slab holds one slice more.
    const size_t budget = params.memory_budget_bytes;
    const size_t per_worker = scratch + own + slice_bytes * (fine ? 2 : 1);
    const size_t extra = fine ? slice_bytes : 0;
    const size_t fit = budget > extra ? (budget - extra) / per_worker : 0;
    AIRTREE_FAIL_IF(fit == 0, StatusCode::kLimitExceeded,
                    "core points: a memory budget of " + megabytes(budget) + " cannot hold one " +
                        std::to_string(fw) + "x" + std::to_string(fh) + " slice (needs " +
                        megabytes(per_worker + extra) + ")");
    const size_t active = std::min(size_t(threads), fit);
    int64_t block;  // slices of the volume's grid per pass
    std::vector<float> slab;
    if (o == kSlicePerpI) {
      // Resampled, the slab holds one more slice: the upper neighbour of its last fine slices.
      const int64_t extra_slices = fine ? 1 : 0;
      block = int64_t((budget - active * per_thread) / slice_bytes) - extra_slices;
      if (params.max_slab_slices > 0) block = std::min<int64_t>(block, params.max_slab_slices);
      block = std::max<int64_t>(1, std::min(block, d[0]));
      slab.resize(size_t(block + extra_slices) * pixels);
    } else {
      // Progress granularity only: each worker reads its own slices.
      block = std::max<int64_t>(1, std::min<int64_t>(d[o], 8 * int64_t(active)));
    }
    for (size_t t = 0; t < active; ++t) {
      Worker& w = workers[t];
      w.image.resize(o == kSlicePerpI ? 0 : pixels);
      if (fine) {
        w.fine.resize(fine_pixels);
        w.coarse2.resize(pixels);
        w.row.resize(size_t(width));
      }
    }
    // Reads slice s (perpendicular to j or k) of the volume's grid into out.
    auto read_coarse = [&](int64_t s, float* img) {
      if (o == kSlicePerpK) {
        vol.read_slice(s, img);
      } else {
        for (int64_t k = 0; k < d[2]; ++k) vol.read_row(s, k, img + size_t(k) * size_t(d[0]));
      }
    };
    const FineAxis& along = axis[o];
    int64_t q_begin = 0;  // first fine slice not yet done
    for (int64_t s0 = 0; s0 < d[o]; s0 += block) {
      const int64_t count = std::min(block, d[o] - s0);
      // The fine slices whose lower neighbour lies in [s0, s0 + count).
      int64_t q_end = q_begin;
      while (q_end < along.size() && along.lo[size_t(q_end)] < s0 + count) ++q_end;
      BlockPoll poll{&ticker, done, total};
      if (o == kSlicePerpI) {
        // One pass over the volume fills the slab: slice b holds (u = j, v = k) of i = s0 + b.
        const int64_t filled = std::min(count + (fine ? 1 : 0), d[0] - s0);
        float* sl = slab.data();
        parallel_for(
            workers, active, d[2],
            [&](Worker&, int64_t k) {
              for (int64_t j = 0; j < d[1]; ++j)
                read_span(vol, j, k, s0, filled, sl + size_t(k) * size_t(d[1]) + size_t(j), pixels);
            },
            &poll);
        parallel_for(
            workers, active, q_end - q_begin,
            [&](Worker& w, int64_t b) {
              const int64_t q = q_begin + b;
              const float* img = sl + size_t(along.lo[size_t(q)] - s0) * pixels;
              if (fine) {
                // The volume's slice at the fine position (blended into coarse2 when between).
                const float wq = along.w[size_t(q)];
                const float* lo = img;
                if (wq != 0) {
                  std::memcpy(w.coarse2.data(), img, slice_bytes);
                  blend_into(w.coarse2.data(), img + pixels, wq, pixels);
                  lo = w.coarse2.data();
                }
                upsample_image(lo, width, axis[ua], axis[va], &w.row, w.fine.data());
                img = w.fine.data();
              }
              process_slice(w, img, int(fw), int(fh), params.airway_max_hu, stop_above, o, q, f,
                            max_points, max_size[o], min_size[o]);
            },
            &poll);
      } else {
        parallel_for(
            workers, active, q_end - q_begin,
            [&](Worker& w, int64_t b) {
              const int64_t q = q_begin + b;
              const int64_t s = along.lo[size_t(q)];
              read_coarse(s, w.image.data());
              const float* img = w.image.data();
              if (fine) {
                const float wq = along.w[size_t(q)];
                if (wq != 0) {
                  read_coarse(s + 1, w.coarse2.data());
                  blend_into(w.image.data(), w.coarse2.data(), wq, pixels);
                }
                upsample_image(w.image.data(), width, axis[ua], axis[va], &w.row, w.fine.data());
                img = w.fine.data();
              }
              process_slice(w, img, int(fw), int(fh), params.airway_max_hu, stop_above, o, q, f,
                            max_points, max_size[o], min_size[o]);
            },
            &poll);
      }
      for (const Worker& w : workers)
        if (w.failed) throw std::bad_alloc();
      if (poll.cancelled.load())
        return Status::Error(StatusCode::kCancelled, "core points: cancelled");
      done += uint64_t(q_end - q_begin);
      q_begin = q_end;
      AIRTREE_TRY(ticker.report(done, total));
    }
    for (Worker& w : workers) {
      std::vector<float>().swap(w.image);
      std::vector<float>().swap(w.fine);
      std::vector<float>().swap(w.coarse2);
    }
  }
  size_t n = 0;
  for (const Worker& w : workers) n += w.points.size();
  out->clear();
  // Merge into the largest worker's vector: the peak is the output plus the smaller vectors.
  size_t big = 0;
  for (size_t t = 1; t < workers.size(); ++t)
    if (workers[t].points.size() > workers[big].points.size()) big = t;
  out->swap(workers[big].points);
  out->reserve(n);
  for (size_t t = 0; t < workers.size(); ++t) {
    if (t == big) continue;
    Worker& w = workers[t];
    out->insert(out->end(), w.points.begin(), w.points.end());
    std::vector<CorePoint>().swap(w.points);
  }
  if (max_points > 0) keep_lowest(out, max_points);
  sort_core_points_canonical(out);
  return Status::Ok();
}

}  // namespace

Status compute_core_points(const VolumeView& volume, const CorePointParams& params,
                           const Execution& exec, std::vector<CorePoint>* out) {
  AIRTREE_FAIL_IF(out == nullptr, StatusCode::kInvalidArgument, "core points: out is null");
  const int64_t* d = volume.geometry.dims;
  AIRTREE_FAIL_IF(d[0] <= 0 || d[1] <= 0 || d[2] <= 0 || volume.slices == nullptr,
                  StatusCode::kInvalidArgument, "core points: empty volume");
  AIRTREE_FAIL_IF(
      d[0] > (int64_t(1) << 15) || d[1] > (int64_t(1) << 15) || d[2] > (int64_t(1) << 15),
      StatusCode::kLimitExceeded, "core points: a dimension exceeds 32768");
  try {
    return run_core_points(volume, params, exec, out);
  } catch (const std::bad_alloc&) {
    out->clear();
    return Status::Error(StatusCode::kLimitExceeded, "core points: out of memory");
  } catch (const std::system_error& e) {
    out->clear();
    return Status::Error(StatusCode::kInternal, std::string("core points: thread: ") + e.what());
  }
}

}  // namespace airtree
