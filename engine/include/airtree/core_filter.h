// airtree — filtering core points by coherence along segments (paper III-B).
#pragma once

#include <cstdint>
#include <vector>

#include "airtree/execution.h"
#include "airtree/points.h"
#include "airtree/status.h"
#include "airtree/volume.h"

namespace airtree {

struct CoreFilterParams {
  int64_t selected_count = 0;   // K; 0 = 15000 * cbrt(voxels / 80e6)
  int directions = 100;         // D
  double streak_length = 10.0;  // lambda, in units of the mean voxel spacing
  double streak_epsilon = 1.0;  // epsilon, in units of the mean voxel spacing
  int streak_min_count = 8;     // N: the best count must exceed this
  // Ours, beyond the paper: continuation. A point whose best count exceeds only this (not N), but
  // that lies within lambda of a point already marked, also marks its best streak; repeated
  // until nothing changes, so the accepted tree grows along the short streaks (3-8 points) of
  // thin branches that continue it. 0 = off (the paper); no effect unless below N.
  int continue_min_count = 0;
  // Continuation applies only to thin-slice scans, whose largest spacing is at most this (mm).
  double continue_max_spacing_mm = 1.25;
};

// K used for a volume of voxel_count voxels when selected_count == 0:
// round(15000 * cbrt(voxel_count / 80e6)), at least 100 (so that small volumes keep a usable C).
int64_t default_selected_count(uint64_t voxel_count) noexcept;

// Selects the K lowest-uncertainty points of `in` and keeps those marked by a best segment.
// Distances are measured in physical ijk (ijk * spacing); a point is "within eps" when its
// squared distance is <= eps^2. Selection order: (uncertainty, then the canonical order of
// sort_core_points_canonical, then input index). The directions of the point of rank s come
// from Rng(derive_stage_seed(exec.seed, 1), s) (engine/src/random.h), uniform in physical space; the first best direction
// wins ties. Output order: selection order (increasing uncertainty), identical for any thread
// count and any permutation of distinct input points. Only `in` is read; *out is replaced.
// Returns kOk, kInvalidArgument (a parameter out of range, spacing not positive, a non-finite
// coordinate, uncertainty or threshold), kLimitExceeded (2^32 points or out of memory),
// kCancelled.
Status filter_core_points(const std::vector<CorePoint>& in, const VolumeGeometry& geometry,
                          const CoreFilterParams& params, const Execution& exec,
                          std::vector<CorePoint>* out);

}  // namespace airtree
