// airtree — the whole reconstruction as one call, for the CLI and for hosts that embed the engine.
//
//   VolumeView ─▶ equalize [IV] ─▶ core points [III-A] ─▶ filter [III-B] ─▶ wall points [III-C]
//              ─▶ decimate ─▶ Delaunay (Qhull) ─▶ carve [III-D] ─▶ TriMesh (ijk)
//
// reconstruct() is the only composer of the stages; every stage is also a plain function of its
// own header (equalize.h, core_points.h, core_filter.h, wall_points.h, decimate.h, delaunay.h,
// carve.h, manifold.h and smooth.h, self_check.h; then mesh_stats.h, rasterize.h). reconstruct() owns no files: the caller opens the
// volume (airtree::io) and writes the outputs.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "airtree/carve.h"
#include "airtree/core_filter.h"
#include "airtree/core_points.h"
#include "airtree/decimate.h"
#include "airtree/delaunay.h"
#include "airtree/equalize.h"
#include "airtree/execution.h"
#include "airtree/manifold.h"
#include "airtree/mesh.h"
#include "airtree/mesh_stats.h"
#include "airtree/points.h"
#include "airtree/progress.h"
#include "airtree/self_check.h"
#include "airtree/smooth.h"
#include "airtree/status.h"
#include "airtree/tree.h"
#include "airtree/volume.h"
#include "airtree/wall_points.h"

namespace airtree {

// Every tunable of the method, one struct per stage. The defaults are the paper's values plus our
// additions (each of which has a value that restores the paper; see the README's table and
// parameters.h, which names each one once for the CLI, the report and the C API).
struct ReconstructParams {
  EqualizeParams equalize;
  CorePointParams core;
  CoreFilterParams filter;
  WallPointParams wall;
  DecimateParams decimate;
  CarveParams carve;
  SmoothParams smooth;  // optional Taubin smoothing after the manifold repair (smooth.h)
  SelfCheckParams check;
  // Optional last stage: the airway tree of the carved mesh (airtree/tree.h) into
  // ReconstructResult::tree.
  bool analyze_tree = false;
  TreeParams tree;

  // Seeds for carving (paper III-D): the seed_count lowest-uncertainty filtered core points
  // (carve_seed_points), unless seed_points_ijk (3 floats per seed, ijk) is given, which then
  // replaces them.
  int seed_count = 100;
  std::vector<float> seed_points_ijk;
  // Ours, beyond the paper (issue 17, thick slices): when the automatic seeds give a surface the
  // self-check refuses, the carving runs once more from the retry_seed_count highest filtered
  // core points (most superior, world LPS z) whose slice component is at least
  // retry_seed_area_mm2 (carve_top_seed_points): the trachea, which enters a chest scan at the
  // top and is the widest airway. The second surface replaces the first only when it passes. On
  // 5 mm slices of LIDC-IDRI-0001 the 100 lowest-uncertainty points are one-pixel minima in the
  // lungs and the stomach, and the carving kept a 7 mL gas pocket; a result that passes is never
  // carved again, so every scan that passed before is unchanged. 0: no retry (the paper).
  double retry_seed_area_mm2 = 100.0;
  int retry_seed_count = 10;
  // That second carving splits a cavity set at its necks (CarveParams::cavity_split), since its
  // O, the trachea, is airway: on 7.5 mm slices of LIDC-IDRI-0001 the lower trachea, which merged
  // with a parenchyma pocket before both met the upper trachea through a sliver, no longer joins B
  // with the pocket (trachea covered 0.90-0.97 on seeds 1-5, 0.86-0.97 before;
  // docs/thick_slices.md). false: cavity sets join B whole.
  bool retry_cavity_split = true;
  // Ours, beyond the paper (the paper's "combining several runs"; issue 17): on scans whose
  // largest spacing exceeds runs_min_spacing_mm, the random stages (filter to self-check) run
  // `runs` times, with the seeds exec.seed, exec.seed + 1, ..., on the same core points, and the
  // result kept is the run that passes the self-check with the most enclosed air (the volume of
  // the mesh darker than -500 HU: SelfCheck::volume_ml x dark_share). A later run replaces the
  // one kept so far only with more than runs_min_gain (a share) more air: equally good runs differ
  // by up to 2 %, a lost main bronchus costs more (at 5 mm seeds 5 and 6 lose the left one; with
  // three runs every seed 1-6 keeps it). Air, not lumen (darker than -900 HU): a 7.5 mm slab
  // averages a main bronchus to -600..-800 HU, so the run that loses its lower 25 mm (trachea
  // label covered 0.899 against 0.96) has as much lumen as the others but 5 % less air
  // (LIDC-IDRI-0001, seeds 1-8; docs/thick_slices.md). When none
  // passes, the first run's result is kept. Thin-slice scans, where a run costs the most and
  // varies the least, run once. Needs the self-check (check.enabled and last_stage kCheck); else
  // one run. 1: one run (the paper).
  int runs = 3;
  double runs_min_spacing_mm = 3.0;
  double runs_min_gain = 0.03;

  // The last stage run: kEqualize, kCorePoints, kFilter, kWallPoints, kDecimate, kDelaunay,
  // kCarve or kCheck (the default, the whole reconstruction and its self-check). The output of the last stage run is always
  // kept in the result (see ReconstructResult); the mesh only from kCarve on.
  Stage last_stage = Stage::kCheck;
  // When false, each intermediate set is released as soon as the next stage has it; when true,
  // every one is kept in the result.
  bool keep_intermediates = false;

  // Optional: called once, right after the wall points (the last read of voxels) and before the
  // Delaunay stage, which holds the memory peak. From then on reconstruct() never touches the
  // volume or its view again, so a host that owns the mapping may unmap it or drop its pages
  // here (the CLI closes the input file). Not called when a stage before it fails or when
  // last_stage comes before kWallPoints. With several runs (`runs`), after the last run instead.
  void (*volume_done)(void* user) = nullptr;
  void* volume_done_user = nullptr;
};

struct StageRecord {
  double seconds = 0;  // wall time
  uint64_t items_in = 0;
  uint64_t items_out = 0;
};

// What the scan's spacing made of the parameters: the resampling factor and streak counts the
// stages used, and for every rule that applies only to thin-slice scans (a *_max_spacing_mm
// parameter), whether it applied to this scan: on (its parameter not 0) and the largest spacing
// at most its *_max_spacing_mm. Each is decided by the same predicate the stage asks, from the
// geometry and the parameters alone, before any stage runs: a flag of a stage that did not run
// (an earlier last_stage, or a failure) says what that stage would have applied.
struct AppliedRules {
  // The factor the core points' slices were resampled by (core_upsample_factor): 1 = none, else
  // CorePointParams::upsample lowered so no fine pixel is below upsample_min_pixel_mm and no
  // fine axis exceeds 32768 samples.
  double upsample_factor = 1;
  int streak_min_count = 0;     // N as filter_core_points got it: round(N x upsample_factor)
  int continue_min_count = 0;   // the continuation's count, likewise scaled
  bool min_area = false;        // CorePointParams::min_component_area_mm2
  bool refine = false;          // CoreFilterParams::streak_refine
  bool band = false;            // CoreFilterParams::band_share (a quota in (0, 1))
  bool continuation = false;    // CoreFilterParams::continue_min_count (below N)
  bool ridge_shift = false;     // WallPointParams::ridge_shift
  bool lumen_seeds = false;     // CarveParams::lumen_seed_factor
  bool limit_radius = false;    // CarveParams::limit_radius_mm
  bool wall_face = false;       // CarveParams::wall_face_min_tets
  bool surface_offset = false;  // CarveParams::surface_offset_mm
};

struct ReconstructResult {
  AppliedRules applied;  // filled once the parameters and the volume's geometry are accepted
  TriMesh mesh;          // ijk, outward oriented, largest component (last_stage kCarve)
  MeshStats mesh_stats;
  CarveStats carve_stats;
  ManifoldStats manifold_stats;     // what make_manifold split (carve.manifold)
  SmoothStats smooth_stats;         // smooth_mesh's passes (smooth.smooth_iterations)
  double unsmoothed_volume_ml = 0;  // enclosed volume before smoothing (when it ran)
  SelfCheck check;                  // the self-check's measurements and verdict (check.ran)
  StageRecord stages[int(Stage::kCount_)];
  size_t tet_count = 0;
  std::vector<float> slice_gains;  // per k slice (all 1 when equalization is off)
  std::vector<float> seeds_ijk;    // the seeds used, 3 floats each (once the filter has run)
  bool seeds_retried = false;      // the surface is the retry's (retry_seed_area_mm2)
  AirwayTree tree;                 // filled when ReconstructParams::analyze_tree is true
  // ReconstructParams::runs: the runs made (1 unless the scan is thick), the one kept (0-based;
  // its seed is exec.seed + kept_run), each run's enclosed air (mL darker than -500 HU, what the
  // choice compares; -1: refused or failed) and its enclosed lumen (darker than -900 HU).
  int runs = 1;
  int kept_run = 0;
  std::vector<double> run_air_ml;
  std::vector<double> run_lumen_ml;

  // Each filled when keep_intermediates is true or when its stage is the last one run.
  std::vector<CorePoint> core_points;       // compute_core_points (only the K lowest unless kept)
  std::vector<CorePoint> filtered_points;   // filter_core_points
  std::vector<WallPoint> wall_points;       // compute_wall_points
  std::vector<WallPoint> decimated_points;  // decimate_points
  std::vector<float> delaunay_points;       // delaunay_input_points (decimated + frame), ijk
  Tetrahedralization tets;                  // delaunay_tetrahedralize of delaunay_points with
                                            // DelaunayParams::block_margin_mm =
                                            // carve.max_tet_radius_mm (blocks, delaunay.h)
};

// Runs the stages from equalization to params.last_stage, each as the stage function of its own
// header called with `exec`, so a host calling them one by one with the same arguments gets the
// same sets. exec.threads is resolved once (Execution::thread_count) and the seed of every random
// stage derives from exec.seed. volume.slice_gain must be null (the pipeline computes and
// attaches its own gains to a private copy of the view). Never throws, prints or exits.
// Before each stage its memory need is estimated and checked against exec.memory_limit_bytes;
// the core-point slab budget is capped at a quarter of the limit.
// Returns kOk; kInvalidArgument (bad parameters or last_stage); kInvalidInput (a float volume
// with NaN or infinite voxels); kNoAirway (a volume one voxel
// thick, no core point, nothing survived the filter, no wall point, or an empty surface — the
// detail says which); kLimitExceeded (memory limit, or bad_alloc); kCancelled (progress returned
// false); kInternal (Qhull failure). On failure *result holds whatever was computed before the
// failing stage. With analyze_tree, also the statuses of analyze_tree (kNoAirway when the
// mesh holds no branch point). A result the self-check refuses (params.check.enforce) returns kNoAirway with
// "self-check: REASON" and keeps the mesh and result->check, so a host may still look at it.
// A surface the self-check refuses is first carved once more from carve_top_seed_points (the
// automatic seeds only, retry_seed_area_mm2 > 0) and replaced when that one passes
// (result->seeds_retried): a host composing the stages itself does the same.
Status reconstruct(const VolumeView& volume, const ReconstructParams& params, const Execution& exec,
                   ReconstructResult* result);

// A rough upper estimate of the engine's peak allocations for reconstruct() on this geometry
// (bytes, excluding the mapped volume); used for `airtree info` and the memory limit. Under a
// memory limit (exec.memory_limit_bytes) the Delaunay's term is its floor
// (delaunay_memory_floor), since it then plans its blocks within the limit.
uint64_t estimate_reconstruct_memory(const VolumeGeometry& geometry,
                                     const ReconstructParams& params, const Execution& exec);

}  // namespace airtree
