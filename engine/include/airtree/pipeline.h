// airtree — the whole reconstruction as one call, for the CLI and for hosts that embed the engine.
//
//   VolumeView ─▶ equalize [IV] ─▶ core points [III-A] ─▶ filter [III-B] ─▶ wall points [III-C]
//              ─▶ decimate ─▶ Delaunay (Qhull) ─▶ carve [III-D] ─▶ TriMesh (ijk)
//
// Every stage is also callable on its own (see the stage headers). reconstruct() owns no files:
// the caller opens the volume (airtree::io) and writes the outputs.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "airtree/core_filter.h"
#include "airtree/core_points.h"
#include "airtree/equalize.h"
#include "airtree/mesh.h"
#include "airtree/points.h"
#include "airtree/progress.h"
#include "airtree/status.h"
#include "airtree/tree.h"
#include "airtree/volume.h"
#include "airtree/wall_points.h"

namespace airtree {

struct ReconstructParams {
  EqualizeParams equalize;
  CorePointParams core;
  CoreFilterParams filter;
  WallPointParams wall;
  DecimateParams decimate;
  CarveParams carve;
  // Optional last stage: the airway tree of the carved mesh (airtree/tree.h) into
  // ReconstructResult::tree.
  bool analyze_tree = false;
  TreeParams tree;

  uint64_t seed = 1;  // one seed for every random choice; per-stage seeds are derived from it
  int threads = 0;    // 0 = all hardware threads; results do not depend on it
  // Hard limit on the engine's own allocations (estimated before each stage); 0 = none.
  // The mapped volume is not counted. Exceeding it gives kLimitExceeded before the stage runs.
  uint64_t memory_limit_bytes = 0;

  // Seeds for carving (paper III-D): the seed_count lowest-uncertainty filtered core points,
  // unless seed_points_ijk (3 floats per seed, ijk) is given, which then replaces them.
  int seed_count = 100;
  std::vector<float> seed_points_ijk;

  // When false, the intermediate point sets are released as soon as the next stage has them.
  bool keep_intermediates = false;

  // Optional: called once, right after the wall points (the last read of voxels) and before the
  // Delaunay stage, which holds the memory peak. From then on reconstruct() never touches the
  // volume or its view again, so a host that owns the mapping may unmap it or drop its pages
  // here (the CLI closes the input file). Not called when a stage before it fails.
  void (*volume_done)(void* user) = nullptr;
  void* volume_done_user = nullptr;
};

struct StageRecord {
  double seconds = 0;   // wall time
  uint64_t items_in = 0;
  uint64_t items_out = 0;
};

struct ReconstructResult {
  TriMesh mesh;                    // ijk, outward oriented, largest component
  MeshStats mesh_stats;
  CarveStats carve_stats;
  StageRecord stages[int(Stage::kCount_)];
  size_t tet_count = 0;
  std::vector<float> slice_gains;  // per k slice (all 1 when equalization is off)
  std::vector<float> seeds_ijk;    // the seeds used, 3 floats each
  AirwayTree tree;                 // filled when ReconstructParams::analyze_tree is true

  // Filled only when ReconstructParams::keep_intermediates is true.
  std::vector<CorePoint> core_points;
  std::vector<CorePoint> filtered_points;
  std::vector<WallPoint> wall_points;
  std::vector<WallPoint> decimated_points;
};

// Runs the pipeline. volume.slice_gain must be null (the pipeline computes and attaches its own
// gains to a private copy of the view). Never throws, prints or exits.
// Returns kOk; kInvalidArgument (bad parameters); kNoAirway (a volume one voxel thick, no core
// point, nothing survived the filter, no wall point, or an empty surface — the detail says which); kLimitExceeded (memory
// limit, or bad_alloc); kCancelled (progress returned false); kInternal (Qhull failure); with
// analyze_tree, also the statuses of analyze_tree (kNoAirway when the mesh holds no branch point).
// On failure *result holds whatever was computed before the failing stage.
Status reconstruct(const VolumeView& volume, const ReconstructParams& params,
                   const Progress& progress, ReconstructResult* result);

// The seed of stage `stage` (1 = filter, 2 = wall points) derived from the user's seed; the
// pipeline uses it, and so must any host that runs the stages one by one to get the same output.
uint64_t derive_stage_seed(uint64_t seed, uint64_t stage) noexcept;

// A rough upper estimate of the engine's peak allocations for reconstruct() on this geometry
// (bytes, excluding the mapped volume); used for `airtree info` and the memory limit.
uint64_t estimate_reconstruct_memory(const VolumeGeometry& geometry,
                                     const ReconstructParams& params);

}  // namespace airtree
