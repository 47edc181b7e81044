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
  // Ours, beyond the paper: after the D random directions, also try the principal axis of the
  // core points near q (both ways) and, twice, the principal axis of the points counted by the
  // best segment so far, oriented towards them. The random search then only has to come near a
  // streak, not hit it, so whether a point passes depends far less on the seed
  // (docs/stability.md). 0 = the D random directions only (the paper).
  int streak_refine = 1;
  // The refinement applies when the largest spacing is at most this (mm). On 5 mm slices the
  // neighbourhood (a ball of radius lambda, 43 mm there) spans several branches, its axis is not
  // a branch's, and the phantom at 0.7 x 0.7 x 5 mm lost lobar and segmental branches with it
  // (generation 2: 2 -> 1 of 4, generation 3 length 0.30 -> 0.11); the 2.5 mm scans it was
  // measured on (LIDC-IDRI-0001, the bundled crop) keep it.
  double refine_max_spacing_mm = 3.0;
  // Ours, beyond the paper (issue 17, thick slices): on an anisotropic grid the segment is at
  // least this many times the excess of the largest spacing over the smallest long,
  // lambda = max(streak_length * mean spacing, streak_slices * (largest - smallest spacing)).
  // Along the slice normal the axial slices' core points come one per slab: on 0.7 x 0.7 x 5 mm
  // a 10-mean-spacing segment (21 mm) along the trachea held 4-5 of them, never more than N = 8,
  // and the trachea's were all dropped (the phantom at 5 mm lost its upper 34 mm). 10 x 4.3 mm
  // holds N + 1 slabs of a slightly tilted trachea. Where in-plane pixels are coarse too the
  // other orientations fill the streak and the mean-spacing length holds: nothing changes on
  // the thin-slice phantoms, COPDGene (4.2 x 4.2 x 4 mm), ct_small (1.4 x 1.4 x 2.5 mm) or the
  // hemithorax (2.7 x 2.7 x 5 mm, where 8.5 x the largest spacing made it leak, 254 mL); on
  // LIDC-IDRI-0001 (0.7 x 0.7 x 2.5 mm) lambda grows from 13.0 to 18.0 mm. 0: the paper.
  double streak_slices = 10.0;
  // Ours, beyond the paper: continuation. A point whose best count exceeds only this (not N), but
  // that lies within lambda of a point already marked, also marks its best streak; repeated
  // until nothing changes, so the accepted tree grows along the short streaks (3-8 points) of
  // thin branches that continue it. 0 = off (the paper); no effect unless below N.
  int continue_min_count = 0;
  // Continuation applies only to thin-slice scans, whose largest spacing is at most this (mm).
  double continue_max_spacing_mm = 1.25;
  // Ours (issue 10, fifth round): the continuation's wall band. A candidate that lies within
  // lambda and within 1.5 r + 2 mean spacings of a point the paper's rule accepted, whose
  // component radius r (in-plane disk) is at least this x the candidate's, is not continued: it
  // lies just outside a much wider bronchus's wall (the dark crevice along it, between wall and
  // artery), not on a thin branch continuing the tree. Those streaks were most of the
  // continuation's leak (beside generation 1-5 bronchi on the phantom). Acts only with the
  // continuation (continue_min_count > 0); 0 = no band (the continuation as first written).
  double continue_wide_ratio = 2.0;
  // Ours, beyond the paper (issue 10): a scale-aware selection. The K points are still taken by
  // increasing uncertainty, but no size band (floor(log2 of the component size in pixels): 1,
  // 2-3, 4-7, ... pixels) takes more than ceil(band_share x K) of them; a point of a full band is
  // skipped and the next one taken (when every band is full, the skipped points fill K in
  // uncertainty order, so C still holds K points). On thin-slice scans the smallest band (noise minima of the
  // lung, 1 pixel at 1 mm, 2-3 pixels at 0.65 mm once min_component_area_mm2 drops single
  // pixels) held 45-70 % of K. Needs every core point, not only the K lowest (reconstruct() then
  // keeps them all). 0 = off (the paper: the K lowest); 1 = the same.
  double band_share = 0.0;
  // The quota applies only to thin-slice scans, whose largest spacing is at most this (mm).
  double band_max_spacing_mm = 1.25;
};

// K used for a volume of voxel_count voxels when selected_count == 0:
// round(15000 * cbrt(voxel_count / 80e6)), at least 100 (so that small volumes keep a usable C).
int64_t default_selected_count(uint64_t voxel_count) noexcept;

// The size-band share in effect on this grid: params.band_share on thin-slice scans (largest
// spacing <= band_max_spacing_mm) when it is in (0, 1), else 0 (the K lowest).
double band_share(const VolumeGeometry& geometry, const CoreFilterParams& params) noexcept;

// The selection C of filter_core_points: indices into `in` in selection order (increasing
// uncertainty, then the canonical order): the K lowest, or with band_share (band_share()) the
// per-band quota, min(K, in.size()) points either way. *order is replaced. Returns kOk, kInvalidArgument (as filter_core_points),
// kLimitExceeded (out of memory).
Status select_core_points(const std::vector<CorePoint>& in, const VolumeGeometry& geometry,
                          const CoreFilterParams& params, std::vector<uint32_t>* order);

// Selects the K lowest-uncertainty points of `in` (select_core_points) and keeps those marked by a best segment.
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
