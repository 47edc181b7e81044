// airtree — core points from the topology of every axis-aligned slice (paper III-A).
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

#include "airtree/execution.h"
#include "airtree/points.h"
#include "airtree/status.h"
#include "airtree/volume.h"

namespace airtree {

struct CorePointParams {
  // A component whose minimum intensity is above this bound (HU, equalized scale) yields no core
  // point. Conservative: real airway lumen is below -900 HU; partial-volume small airways
  // keep a darkest pixel well below -500 HU.
  float airway_max_hu = -500.0f;
  bool orientations[3] = {true, true, true};      // slices perpendicular to i, j, k
  size_t memory_budget_bytes = size_t(64) << 20;  // for slabs and per-thread scratch
  // Upper bound on the slices perpendicular to i gathered per pass (0: as many as the budget
  // allows). Only for tests and tuning: the output does not depend on it.
  int max_slab_slices = 0;
  // Keep only the max_points core points of lowest uncertainty (0: keep all), under the total
  // order (uncertainty, then the canonical order of sort_core_points_canonical), so the kept set
  // does not depend on threads or slab size. Memory is then O(threads x max_points) for the
  // points instead of growing with the (noise-driven) number of emitted points. The core filter
  // only uses the K lowest, so the pipeline sets max_points = K.
  uint64_t max_points = 0;
  // Ours, beyond the paper: a component whose area (size pixels x the slice's pixel area, mm^2)
  // exceeds this yields no core point, like one above airway_max_hu. No airway cross-section is
  // larger (an adult trachea is at most ~27 mm wide, ~600 mm^2, ~750 mm^2 cut at 35 degrees),
  // while hole-free pockets of lung cut lengthwise by coronal or sagittal slices are, and the
  // rays of their core points reach the whole lung surface. 0 = no limit (the paper).
  double max_component_area_mm2 = 1200.0;
  // Ours, beyond the paper: stop each slice before its first pixel brighter than this (HU,
  // equalized scale) and end the components still admissible there as at an event. The bright
  // rest of a slice (tissue, bone) costs most of the insertions, and the components it would
  // still end are mostly large tissue-bounded regions. Measured against +inf (the paper): core
  // points 17-28 % faster, 20 % fewer wall points, and on the phantom tree length 0.82 -> 0.85,
  // branches 0.60 -> 0.66, leakage 0.010 -> 0; LIDC-IDRI-0001 32.6 -> 33.3 mL. +inf or NaN =
  // process every pixel.
  float stop_above_hu = -400.0f;
  // Ours, beyond the paper: a component whose area (size pixels x the slice's pixel area) is
  // below this yields no core point. A single pixel of a thin-slice scan (0.42 mm^2 at 0.65 mm)
  // at its slowest expansion is a local minimum: in the lung's noise there are hundreds of
  // thousands of them, and their low uncertainty took 60 % of the K selected points on the
  // 0.65 mm phantom, crowding out the 3-8 pixel sections of generation 6-7 bronchi. In mm^2, not
  // pixels: on coarse scans (2-4 mm pixels) one pixel is a segmental bronchus. 0 = every
  // component (the paper).
  double min_component_area_mm2 = 0.6;
  // ... applied only to thin-slice scans, whose largest spacing is at most this (mm): on
  // LIDC-IDRI-0001 (0.7 x 0.7 x 2.5 mm) the rule lost the right middle lobe bronchus.
  double min_area_max_spacing_mm = 1.25;
  // Ours, beyond the paper: the slices are resampled (trilinearly, one slice per thread at a
  // time) to a grid `upsample` times finer along every axis, over the same field of view, and
  // the core points are found on the finer pixels; their positions are mapped back to the
  // volume's ijk and their size to its pixels. A thin lumen gets more pixels per section, so
  // more small-airway sections become core points. The factor is lowered so that no fine pixel
  // is below upsample_min_pixel_mm, and it applies only to thin-slice scans (largest spacing at
  // most upsample_max_spacing_mm); below a factor of 1.05 nothing is resampled.
  // Cost: about factor^3 the stage's time and factor^2 its per-thread memory. 1 = the paper.
  double upsample = 1.3;
  double upsample_min_pixel_mm = 0.5;
  double upsample_max_spacing_mm = 1.25;
};

// The resampling factor compute_core_points applies to this geometry (1: none; never so large
// that a fine axis exceeds 32768 samples).
double core_upsample_factor(const CorePointParams& params, const VolumeGeometry& g) noexcept;

// One core point found in a 2D image (u = column, v = row, pixel centres at integers).
struct SliceCorePoint {
  float u = 0, v = 0;
  float uncertainty = 0;
  float threshold = 0;
  uint32_t size = 0;
};

// Core points of one 2D image of width*height pixels (row-major, u fastest). Appends to *out.
// Reusable scratch lives in *scratch (opaque, grows to O(width*height), about 60 bytes per
// pixel). Does nothing when an argument is null, a size is <= 0 or (width+2)(height+2) >= 2^31.
// Any float input is safe (non-finite values are clamped to [-1e7, 1e7], NaN to 1e7). Never
// throws: on allocation failure it appends nothing (compute_core_points reports kLimitExceeded).
//
// Decisions beyond the paper (see engine/src/slice_topology.h for the contour model):
// - R is measured only on growth steps without a topological event (p joins one admissible
//   component, its hole count unchanged, p not on the image border), with t1 < t2; the step
//   that causes an event is not measured. T = (t1 + t2) / 2; M and size are those of F before p
//   joins (F at threshold T).
// - Emission at the end of admissibility (merge, new hole, border pixel) if R was measured and
//   the component's minimum <= airway_upper. A component whose last hole closes becomes
//   admissible and starts afresh, as does the result of a merge.
// - The last pixel leaves one component touching the border, so no component is still
//   admissible at the end: nothing is flushed.
// - P(t) uses a chord approximation for one square configuration (worst relative error 5.2 %
//   measured on random images, most contours exact); A(t) is exact.
// Returns nullptr on allocation failure.
struct SliceScratch;
SliceScratch* slice_scratch_create();
void slice_scratch_destroy(SliceScratch* scratch);  // accepts nullptr
void slice_core_points(const float* pixels, int width, int height, float airway_upper,
                       SliceScratch* scratch, std::vector<SliceCorePoint>* out);

// All slices of the volume in the enabled orientations, with volume.value() semantics (so
// equalization applies when slice_gain is set). Output is in canonical order (see
// sort_core_points_canonical), identical for any thread count and slab size. *out is replaced.
// With params.max_points > 0 only the max_points lowest under (uncertainty, canonical order) are
// kept (all of them when fewer are found), still canonically sorted.
// Memory: within memory_budget_bytes: W workers x (scratch + one slice; resampled, the fine
// slice too) plus, for slices perpendicular to i, a slab of B slices filled in one pass over the
// volume (B from what the budget leaves), where W is the thread count or as many workers as the
// budget holds, if fewer (the output does not depend on W). It does not grow with the number of
// slices, only with the output (at most 2 x max_points per worker when bounded). The volume's
// bytes are only read.
// Progress: Stage::kCorePoints, counted in slices, from the calling thread between blocks.
// Threads: exec.thread_count(), fewer when the budget holds fewer workers. Returns kOk;
// kInvalidArgument (out null, empty volume); kLimitExceeded when the budget cannot hold one
// worker's slice and scratch, a dimension exceeds 32768, or memory runs out; kCancelled when the
// progress callback returns false; kInternal if a thread cannot be started.
Status compute_core_points(const VolumeView& volume, const CorePointParams& params,
                           const Execution& exec, std::vector<CorePoint>* out);

// Sorts by (orientation, z, y, x, uncertainty, threshold, size): a total order on values.
void sort_core_points_canonical(std::vector<CorePoint>* points);

}  // namespace airtree
