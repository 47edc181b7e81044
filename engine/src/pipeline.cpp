// The pipeline: composes the stage functions, times them, checks the memory limit before each
// stage and derives per-stage seeds and thread counts. Holds no state between calls.
#include "airtree/pipeline.h"

#include <algorithm>
#include <chrono>
#include <new>
#include <string>
#include <thread>

namespace airtree {
namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

}  // namespace

uint64_t derive_stage_seed(uint64_t seed, uint64_t stage) noexcept {
  // splitmix64 finaliser: different stages get unrelated streams from one user seed.
  uint64_t z = seed + 0x9e3779b97f4a7c15ull * (stage + 1);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

namespace {

// Bytes per item, measured on the bundled CT and phantoms (rounded up): the estimate errs high.
constexpr uint64_t kCoreBytes = sizeof(CorePoint) * 2;           // vector growth
constexpr uint64_t kWallBytes = sizeof(WallPoint) * 2;
constexpr uint64_t kDelaunayBytesPerPoint = 2300;  // Qhull facets + our tets + carving (measured ~2.1 KB)
constexpr uint64_t kCoreFractionOfVoxels = 40;                    // at most 1 core point / 40 voxels

// Ours, beyond the paper: 26 points on a box a margin outside the volume (its corners, edge
// midpoints and face centres). Rays that leave the volume put their wall points on its faces
// (paper III-C), so where an airway is cut by the field of view (the trachea at the top slice)
// those exit points form a lid on the volume's face. Without the frame that lid lies on the
// convex hull, every lumen tetrahedron touching it starts in B, and B eats the lumen from the
// cut end inwards (a fifth of the trachea on the phantom). With the frame the hull lies outside
// the volume and the lid separates the lumen from B like any other wall.
void append_frame_points(const VolumeGeometry& g, std::vector<float>* xyz) {
  double lo[3], hi[3];
  for (int a = 0; a < 3; ++a) {
    const double margin = std::max(5.0, 0.1 * double(g.dims[a]));
    lo[a] = -margin;
    hi[a] = double(g.dims[a] - 1) + margin;
  }
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k) {
        if (i == 1 && j == 1 && k == 1) continue;
        const int c[3] = {i, j, k};
        for (int a = 0; a < 3; ++a) xyz->push_back(float(c[a] == 0 ? lo[a] : c[a] == 2 ? hi[a] : 0.5 * (lo[a] + hi[a])));
      }
}

// For the stages that report no progress of their own (one Qhull call, the carving).
Status report_or_cancel(const Progress& progress, Stage stage, uint64_t done) {
  if (!progress.report(stage, done, 1))
    return Status::Error(StatusCode::kCancelled, std::string(stage_name(stage)) + ": cancelled");
  return Status::Ok();
}

Status check_limit(const ReconstructParams& p, uint64_t need, const char* stage) {
  if (p.memory_limit_bytes != 0 && need > p.memory_limit_bytes)
    return Status::Error(StatusCode::kLimitExceeded,
                         std::string(stage) + ": needs about " + std::to_string(need >> 20) +
                             " MB, over the memory limit of " +
                             std::to_string(p.memory_limit_bytes >> 20) + " MB");
  return Status::Ok();
}

Status run(const VolumeView& input, const ReconstructParams& params, const Progress& progress,
           ReconstructResult* r) {
  AIRTREE_FAIL_IF(input.slices == nullptr, StatusCode::kInvalidArgument, "volume has no voxels");
  AIRTREE_FAIL_IF(input.slice_gain != nullptr, StatusCode::kInvalidArgument,
                  "reconstruct: the volume already carries slice gains");
  // A copy: the host may release the volume (and its view) in params.volume_done.
  const VolumeGeometry g = input.geometry;
  AIRTREE_FAIL_IF(g.dims[0] < 2 || g.dims[1] < 2 || g.dims[2] < 2, StatusCode::kNoAirway,
                  "the volume is a single voxel thick along an axis: no airway tree can be traced");
  AIRTREE_FAIL_IF(params.seed_points_ijk.size() % 3 != 0, StatusCode::kInvalidArgument,
                  "reconstruct: seed_points_ijk must hold 3 floats per seed");
  AIRTREE_FAIL_IF(params.seed_count < 1 && params.seed_points_ijk.empty(),
                  StatusCode::kInvalidArgument, "reconstruct: seed_count must be at least 1");
  int threads = params.threads;
  if (threads <= 0) threads = int(std::max(1u, std::thread::hardware_concurrency()));
  StageRecord* st = r->stages;

  // [IV] slice equalization: gains attached to a private copy of the view.
  auto t0 = Clock::now();
  AIRTREE_TRY(compute_slice_gains(input, params.equalize, progress, &r->slice_gains));
  VolumeView volume = input;
  volume.slice_gain = r->slice_gains.data();
  st[int(Stage::kEqualize)] = {seconds_since(t0), g.voxel_count(), uint64_t(g.dims[2])};

  // [III-A] core points.
  AIRTREE_TRY(check_limit(params, params.core.memory_budget_bytes, "core points"));
  t0 = Clock::now();
  std::vector<CorePoint> core;
  CorePointParams cp = params.core;
  cp.threads = threads;
  // The filter only reads the K lowest-uncertainty core points: keep no more (bounded memory,
  // identical output).
  if (cp.max_points == 0 && !params.keep_intermediates)
    cp.max_points = uint64_t(params.filter.selected_count > 0 ? params.filter.selected_count
                                                             : default_selected_count(g.voxel_count()));
  AIRTREE_TRY(compute_core_points(volume, cp, progress, &core));
  st[int(Stage::kCorePoints)] = {seconds_since(t0), g.voxel_count(), core.size()};
  AIRTREE_FAIL_IF(core.empty(), StatusCode::kNoAirway,
                  "no core points: no dark, simply connected slice component at or below " +
                      std::to_string(int(params.core.airway_upper_hu)) + " HU");

  // [III-B] filtering.
  t0 = Clock::now();
  std::vector<CorePoint> filtered;
  CoreFilterParams fp = params.filter;
  fp.seed = derive_stage_seed(params.seed, 1);
  fp.threads = threads;
  AIRTREE_TRY(filter_core_points(core, g, fp, progress, &filtered));
  st[int(Stage::kFilter)] = {seconds_since(t0), core.size(), filtered.size()};
  if (params.keep_intermediates) r->core_points = std::move(core);
  std::vector<CorePoint>().swap(core);
  AIRTREE_FAIL_IF(filtered.empty(), StatusCode::kNoAirway,
                  "no core point survived the filter: no streak of at least " +
                      std::to_string(params.filter.min_count + 1) + " aligned core points");

  // [III-C] wall points.
  AIRTREE_TRY(check_limit(params, uint64_t(filtered.size()) * uint64_t(std::max(0, params.wall.rays)) * kWallBytes,
                          "wall points"));
  t0 = Clock::now();
  std::vector<WallPoint> wall;
  WallPointParams wp = params.wall;
  wp.seed = derive_stage_seed(params.seed, 2);
  wp.threads = threads;
  AIRTREE_TRY(compute_wall_points(volume, filtered, wp, progress, &wall));
  // The last voxel read: from here on only point sets, so the host may drop the volume's pages
  // before the Delaunay stage, which holds the memory peak.
  // The tree stage measures calibres in the image: then the volume is held until it is done.
  const bool tree_reads_image = params.analyze_tree && params.tree.measure_in_image;
  if (params.volume_done && !tree_reads_image) params.volume_done(params.volume_done_user);
  st[int(Stage::kWallPoints)] = {seconds_since(t0), filtered.size(), wall.size()};
  AIRTREE_FAIL_IF(wall.empty(), StatusCode::kNoAirway, "no wall points were found");

  // Decimation.
  t0 = Clock::now();
  std::vector<WallPoint> decimated;
  AIRTREE_TRY(decimate_points(wall, g, params.decimate, &decimated));
  st[int(Stage::kDecimate)] = {seconds_since(t0), wall.size(), decimated.size()};
  if (params.keep_intermediates) r->wall_points = std::move(wall);
  std::vector<WallPoint>().swap(wall);
  AIRTREE_FAIL_IF(decimated.size() < 4, StatusCode::kNoAirway,
                  "fewer than 4 wall points remain after decimation");

  // Seeds: the paper's rule, or the caller's points.
  if (!params.seed_points_ijk.empty()) {
    r->seeds_ijk = params.seed_points_ijk;
  } else {
    const size_t n = std::min(filtered.size(), size_t(params.seed_count));
    r->seeds_ijk.clear();
    for (size_t i = 0; i < n; ++i) {  // filtered is ordered by increasing uncertainty
      r->seeds_ijk.push_back(filtered[i].x);
      r->seeds_ijk.push_back(filtered[i].y);
      r->seeds_ijk.push_back(filtered[i].z);
    }
  }
  if (params.keep_intermediates) r->filtered_points = std::move(filtered);
  std::vector<CorePoint>().swap(filtered);

  // [III-D] Delaunay.
  AIRTREE_TRY(check_limit(params, uint64_t(decimated.size()) * kDelaunayBytesPerPoint, "delaunay"));
  AIRTREE_TRY(report_or_cancel(progress, Stage::kDelaunay, 0));
  t0 = Clock::now();
  std::vector<float> xyz(decimated.size() * 3);
  for (size_t i = 0; i < decimated.size(); ++i) {
    xyz[3 * i] = decimated[i].x;
    xyz[3 * i + 1] = decimated[i].y;
    xyz[3 * i + 2] = decimated[i].z;
  }
  append_frame_points(g, &xyz);
  Tetrahedralization tets;
  AIRTREE_TRY(delaunay_tetrahedralize(xyz.data(), xyz.size() / 3, g.spacing, &tets));
  r->tet_count = tets.tet_count();
  st[int(Stage::kDelaunay)] = {seconds_since(t0), decimated.size(), tets.tet_count()};
  AIRTREE_TRY(report_or_cancel(progress, Stage::kDelaunay, 1));
  if (params.keep_intermediates) r->decimated_points = std::move(decimated);
  std::vector<WallPoint>().swap(decimated);

  // [III-D] carving.
  AIRTREE_TRY(report_or_cancel(progress, Stage::kCarve, 0));
  t0 = Clock::now();
  AIRTREE_TRY(carve_surface(xyz.data(), xyz.size() / 3, tets, r->seeds_ijk, g, params.carve,
                            &r->mesh, &r->carve_stats));
  st[int(Stage::kCarve)] = {seconds_since(t0), tets.tet_count(), r->mesh.triangle_count()};
  AIRTREE_TRY(report_or_cancel(progress, Stage::kCarve, 1));
  r->mesh_stats = mesh_stats(r->mesh, g);
  AIRTREE_FAIL_IF(r->mesh.triangle_count() == 0, StatusCode::kNoAirway, "the carved surface is empty");

  // The airway tree (optional).
  if (params.analyze_tree) {
    AIRTREE_TRY(report_or_cancel(progress, Stage::kTree, 0));
    t0 = Clock::now();
    AIRTREE_TRY(analyze_tree(r->mesh, g, params.tree, &r->tree, tree_reads_image ? &volume : nullptr));
    if (params.volume_done && tree_reads_image) params.volume_done(params.volume_done_user);
    st[int(Stage::kTree)] = {seconds_since(t0), r->mesh.triangle_count(), r->tree.branches.size()};
    AIRTREE_TRY(report_or_cancel(progress, Stage::kTree, 1));
  }
  return Status::Ok();
}

}  // namespace

Status reconstruct(const VolumeView& volume, const ReconstructParams& params,
                   const Progress& progress, ReconstructResult* result) {
  if (result == nullptr) return Status::Error(StatusCode::kInvalidArgument, "reconstruct: result is null");
  *result = ReconstructResult{};
  try {
    return run(volume, params, progress, result);
  } catch (const std::bad_alloc&) {
    return Status::Error(StatusCode::kLimitExceeded, "out of memory");
  } catch (...) {
    return Status::Error(StatusCode::kInternal, "unexpected exception in the engine");
  }
}

uint64_t estimate_reconstruct_memory(const VolumeGeometry& g, const ReconstructParams& p) {
  const uint64_t voxels = g.voxel_count();
  const int64_t k = p.filter.selected_count > 0 ? p.filter.selected_count : default_selected_count(voxels);
  // Core points are bounded by K (at most 2K per thread before each trim), unless all are kept.
  const uint64_t threads = uint64_t(p.threads > 0 ? p.threads : int(std::max(1u, std::thread::hardware_concurrency())));
  const uint64_t core = p.keep_intermediates ? voxels / kCoreFractionOfVoxels * kCoreBytes
                                             : (2 * threads + 1) * uint64_t(k) * sizeof(CorePoint);
  const uint64_t wall = uint64_t(k) * uint64_t(std::max(0, p.wall.rays)) * kWallBytes;
  // Decimation kept 15 % of K x rays on the phantoms (25-105 M voxels) and on LIDC-IDRI-0001;
  // a sixth errs high.
  const uint64_t delaunay = uint64_t(k) * uint64_t(std::max(0, p.wall.rays)) / 6 * kDelaunayBytesPerPoint;
  return p.core.memory_budget_bytes + core + std::max(wall, delaunay);
}

}  // namespace airtree
