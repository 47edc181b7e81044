// airtree — core points from the topology of every axis-aligned slice (paper III-A).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "airtree/points.h"
#include "airtree/progress.h"
#include "airtree/status.h"
#include "airtree/volume.h"

namespace airtree {

struct CorePointParams {
  // A component whose minimum intensity is above this bound (HU, equalized scale) yields no core
  // point. Conservative: real airway lumen is below -900 HU; partial-volume small airways
  // keep a darkest pixel well below -500 HU.
  float airway_upper_hu = -500.0f;
  bool orientations[3] = {true, true, true};  // slices perpendicular to i, j, k
  size_t memory_budget_bytes = size_t(64) << 20;  // for slabs and per-thread scratch
  int threads = 1;  // worker threads (>= 1); the output does not depend on it
  // Upper bound on the slices perpendicular to i gathered per pass (0: as many as the budget
  // allows). Only for tests and tuning: the output does not depend on it.
  int max_slab_slices = 0;
};

// One core point found in a 2D image (u = column, v = row, pixel centres at integers).
struct SliceCorePoint {
  float u = 0, v = 0;
  float uncertainty = 0;
  float threshold = 0;
  uint32_t size = 0;
};

// Core points of one 2D image of width*height pixels (row-major, u fastest). Appends to *out.
// Reusable scratch lives in *scratch (opaque, grows to O(width*height)).
struct SliceScratch;
SliceScratch* slice_scratch_create();
void slice_scratch_destroy(SliceScratch* scratch);
void slice_core_points(const float* pixels, int width, int height, float airway_upper,
                       SliceScratch* scratch, std::vector<SliceCorePoint>* out);

// All slices of the volume in the enabled orientations, with volume.value() semantics (so
// equalization applies when slice_gain is set). Output is in canonical order (see
// sort_core_points_canonical), identical for any thread count.
// Returns kOk, kCancelled, or kLimitExceeded when the budget cannot hold one slice per thread.
Status compute_core_points(const VolumeView& volume, const CorePointParams& params,
                           const Progress& progress, std::vector<CorePoint>* out);

// Sorts by (orientation, z, y, x, uncertainty, threshold, size): a total order on values.
void sort_core_points_canonical(std::vector<CorePoint>* points);

}  // namespace airtree
