// airtree — per-generation, per-stage diagnosis of a reconstruction against the phantom's truth
// (issue 10): where along the pipeline does each generation of bronchi get lost?
//
// For every branch the centreline is sampled as by score_airway_mask (midpoints of equal
// sub-intervals of at most sample_step_vox x the smallest spacing). A sample of a branch of lumen
// radius r counts as
//   (a) core:     some core point of the full (unselected) set lies within max(r, one mean spacing);
//   (b) selected: the same for the K lowest-uncertainty core points (the filter's input);
//   (c) filtered: the same for the filtered core points;
//   (d) walled:   wall points lie around it: within r + wall + one mean spacing of the sample and
//                 within max(one mean spacing, r / 2) of its cross-section plane, in at least three
//                 of the four quadrants about the branch axis;
//   (e) carved:   the mask voxel nearest to it is set (score_airway_mask's tree length detected).
// Shares are of the centreline length of each generation. Any point set may be empty (its share is
// then 0), so a caller without the full core-point set can still diagnose the rest.
//
// Lumen: Dice of the mask with phantom_lumen_mask(), the mask and true lumen volumes, and per
// generation the median radius bias of the detected branches (>= detect_share carved): for each
// branch the mask voxels whose nearest true lumen surface is this branch's, lying within r + 3
// mean spacings of its axis and projecting into the middle 60 % of one of its segments, give the
// radius of the cylinder of that volume, sqrt(volume / (pi x 0.6 x length)); bias = that - r.
// Voxelization averages out along the branch, so the estimate is unbiased for a straight tube to
// well below a voxel (tested on rasterized cylinders).
//
// Cost: point sets go into a hash grid of 2 mm cells; one pass over the mask per branch region.
#pragma once

#include <cstdint>
#include <vector>

#include "airtree/points.h"
#include "airtree/status.h"
#include "airtree/volume.h"
#include "phantom/phantom.h"
#include "phantom/score.h"

namespace airtree {

struct DiagnoseInputs {
  // Point sets in ijk on the phantom grid (not owned; null = not available, share 0).
  const std::vector<CorePoint>* core = nullptr;      // every core point (max_points = 0)
  const std::vector<CorePoint>* selected = nullptr;  // the K lowest-uncertainty ones
  const std::vector<CorePoint>* filtered = nullptr;
  const std::vector<WallPoint>* wall = nullptr;  // before decimation
  const uint8_t* mask = nullptr;                 // geometry.voxel_count() bytes; required
};

struct GenerationDiagnosis {
  int32_t generation = 0;
  int64_t branch_count = 0;
  double length_mm = 0;
  double core = 0, selected = 0, filtered = 0, walled = 0, carved = 0;  // shares of length_mm
  int64_t branches_detected_count = 0;
  double branches_detected = 0;
  int64_t radius_branch_count = 0;  // detected branches with a radius estimate
  double radius_bias_mm = 0;        // median over them of (mask radius - true radius); 0 if none
  // Median signed distance (mm) of the wall points to the true lumen surface of this generation's
  // branches (wall points within 3 mean spacings of a lumen surface, assigned to the nearest one;
  // positive = outside the lumen); 0 when none.
  double wall_offset_mm = 0;
  // Share of those wall points deeper than half the lumen radius inside the lumen (rays stopped
  // by noise or partial volume inside the airway: they split its tetrahedra).
  double wall_inside = 0;
};

// One branch's shares of its centreline (the columns of GenerationDiagnosis, for one branch).
struct BranchDiagnosis {
  int32_t generation = 0;
  double radius_mm = 0;
  double length_mm = 0;
  double core = 0, selected = 0, filtered = 0, walled = 0, carved = 0;
  bool detected = false;  // carved >= ScoreParams::detect_share
};

struct Diagnosis {
  std::vector<GenerationDiagnosis> per_generation;  // index = generation
  std::vector<BranchDiagnosis> per_branch;  // index in PhantomTruth::branches (the phantom's id)
  AirwayScore score;                        // score_airway_mask on the mask
  double dice = 0;
  double mask_volume_ml = 0, lumen_volume_ml = 0;
  // Selected core points farther than 3 mean spacings from every true lumen (not airway).
  double selected_outside_share = 0;
};

// Returns kInvalidArgument when inputs.mask is null (or as score_airway_mask), kLimitExceeded when
// an allocation fails.
Status diagnose_reconstruction(const PhantomTruth& truth, const VolumeGeometry& geometry,
                               const DiagnoseInputs& inputs, const ScoreParams& params,
                               Diagnosis* diagnosis);

}  // namespace airtree
