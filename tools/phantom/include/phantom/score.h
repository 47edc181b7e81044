// airtree — ATM'22-style scoring of an airway mask against the phantom's ground truth.
//
// Metrics (all shares in [0, 1]; see the EXACT'09 / ATM'22 challenge definitions):
//   tree length detected: share of the total centreline length whose samples fall inside the mask;
//   branches detected:    share of branches with at least detect_share of their centreline inside;
//   leakage:              share of mask voxels whose centre is farther than leak_distance_vox (in
//                         mean voxel spacings) from the true lumen surface, the distance being
//                         min over branch segments of (distance to the centreline segment - radius).
// Each metric is also given per generation: a centreline sample or a branch counts for its own
// generation, a mask voxel for the generation of the branch whose surface is nearest to it (so the
// per-generation leakage shares, all divided by the total mask voxel count, add up to the total).
//
// A centreline sample is inside when the voxel nearest to it (rounded ijk) is non-zero; samples in
// the field of view but within half a voxel of its faces use the border voxel, samples outside the
// field of view count as missed. Samples are taken every <= sample_step_vox of the smallest spacing.
//
// Cost: centreline sampling is proportional to the tree length; leakage visits every voxel once to
// find the non-zero ones (a byte compare) and then, for mask voxels only, the few branch segments
// that a coarse grid of cells lists as possible nearest ones for that cell.
#pragma once

#include <cstdint>
#include <vector>

#include "airtree/status.h"
#include "airtree/volume.h"
#include "phantom/phantom.h"

namespace airtree {

struct ScoreParams {
  double sample_step_vox = 0.5;    // centreline sampling step, in units of the smallest spacing
  double detect_share = 0.8;       // a branch is detected when this share of it is inside
  double leak_distance_vox = 2.0;  // leakage distance, in units of the mean spacing
};

struct GenerationScore {
  int32_t generation = 0;
  int64_t branch_count = 0;
  int64_t branches_detected_count = 0;
  double length_mm = 0;             // total centreline length of this generation
  double length_detected_mm = 0;    // the part inside the mask
  int64_t leak_voxel_count = 0;     // leaking mask voxels nearest to a branch of this generation
  double tree_length_detected = 0;  // length_detected_mm / length_mm (0 when no length)
  double branches_detected = 0;     // branches_detected_count / branch_count (0 when none)
  double leakage = 0;               // leak_voxel_count / total mask voxels (0 when mask empty)
};

struct AirwayScore {
  double tree_length_detected = 0;
  double branches_detected = 0;
  double leakage = 0;
  int64_t mask_voxel_count = 0;
  int64_t leak_voxel_count = 0;
  int64_t branch_count = 0;
  int64_t branches_detected_count = 0;
  double length_mm = 0;
  double length_detected_mm = 0;
  std::vector<GenerationScore> per_generation;  // index = generation, 0 .. deepest
  std::vector<double> branch_inside_share;      // per branch id: share of its centreline inside
};

// Scores mask (geometry.voxel_count() bytes, i fastest, non-zero = airway; not owned, read only)
// on the phantom grid against truth. Works for any geometry (general direction).
// Returns kInvalidArgument for a null mask, an empty geometry, a singular direction, parameters out
// of range (sample_step_vox in (0, 1], detect_share in [0, 1], leak_distance_vox >= 0) or a truth
// without branches; kLimitExceeded when an allocation fails.
Status score_airway_mask(const uint8_t* mask, const VolumeGeometry& geometry,
                         const PhantomTruth& truth, const ScoreParams& params, AirwayScore* score);

}  // namespace airtree
