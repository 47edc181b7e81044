// The pipeline, the only composer of the stages: runs them in order up to last_stage, times them,
// checks the memory limit before each and resolves the thread count once. Holds no state between
// calls.
#include "airtree/pipeline.h"

#include "spacing.h"
#include "stage_ticker.h"
#include "thin_slice.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <new>
#include <string>
#include <thread>

namespace airtree {

namespace {

// Bytes per item, measured on the bundled CT and phantoms (rounded up): the estimate errs high.
constexpr uint64_t kCoreBytes = sizeof(CorePoint) * 2;  // vector growth
constexpr uint64_t kWallBytes = sizeof(WallPoint) * 2;
// The carving per tetrahedron: the tetrahedra themselves (32), the scanned faces (2 x 16), the
// disjoint set (8), the classes and the cavity rule's widths (9), rounded up.
constexpr uint64_t kCarveBytesPerTet = 96;
// The cavity split's merge history (CarveParams::cavity_split), per tetrahedron.
constexpr uint64_t kSplitBytesPerTet = 56;
constexpr uint64_t kTetsPerPoint = 7;  // 6.3 on the scans and phantoms (Delaunay of wall points)
constexpr uint64_t kCoreFractionOfVoxels = 40;  // at most 1 core point / 40 voxels

Status check_limit(const Execution& exec, uint64_t need, const char* stage) {
  if (exec.memory_limit_bytes != 0 && need > exec.memory_limit_bytes)
    return Status::Error(StatusCode::kLimitExceeded,
                         std::string(stage) + ": needs about " + std::to_string(need >> 20) +
                             " MB, over the memory limit of " +
                             std::to_string(exec.memory_limit_bytes >> 20) + " MB");
  return Status::Ok();
}

bool valid_last_stage(Stage s) { return s >= Stage::kEqualize && s <= Stage::kCheck; }

// The filter's parameters on this grid. Resampled slices (CorePointParams::upsample) lie F times
// closer along every axis, so a streak of the same length holds about F times as many core
// points: N and the continuation's count scale with F.
CoreFilterParams filter_params(const ReconstructParams& p, const VolumeGeometry& g) {
  CoreFilterParams fp = p.filter;
  const double f = core_upsample_factor(p.core, g);
  if (f != 1) {
    fp.streak_min_count = int(std::lround(double(fp.streak_min_count) * f));
    fp.continue_min_count = int(std::lround(double(fp.continue_min_count) * f));
  }
  return fp;
}

// ReconstructResult::applied: the stages' own predicates (thin_slice.h) on their parameters.
AppliedRules applied_rules(const ReconstructParams& p, const VolumeGeometry& g) {
  const CoreFilterParams fp = filter_params(p, g);
  AppliedRules a;
  a.upsample_factor = core_upsample_factor(p.core, g);
  a.streak_min_count = fp.streak_min_count;
  a.continue_min_count = fp.continue_min_count;
  a.min_area = detail::min_area_applies(p.core, g);
  a.refine = detail::refine_applies(fp, g);
  a.band = detail::band_applies(fp, g);
  a.continuation = detail::continuation_applies(fp, g);
  a.ridge_shift = detail::ridge_applies(p.wall, g);
  a.lumen_seeds = detail::lumen_seeds_apply(p.carve, g);
  a.limit_radius = detail::limit_applies(p.carve, g);
  a.wall_face = detail::wall_face_applies(p.carve, g);
  a.surface_offset = detail::offset_applies(p.carve, g);
  return a;
}

// One run of the stages; holds what stays alive between them.
class Pipeline {
 public:
  Pipeline(const ReconstructParams& params, const Execution& exec, ReconstructResult* r)
      : p_(params), exec_(exec), r_(r) {}

  Status run(const VolumeView& input) {
    AIRTREE_FAIL_IF(input.slices == nullptr, StatusCode::kInvalidArgument, "volume has no voxels");
    AIRTREE_FAIL_IF(input.slice_gain != nullptr, StatusCode::kInvalidArgument,
                    "reconstruct: the volume already carries slice gains");
    AIRTREE_FAIL_IF(!valid_last_stage(p_.last_stage), StatusCode::kInvalidArgument,
                    std::string("reconstruct: last_stage cannot be ") + stage_name(p_.last_stage));
    // A copy: the host may release the volume (and its view) in params.volume_done.
    g_ = input.geometry;
    AIRTREE_FAIL_IF(
        g_.dims[0] < 2 || g_.dims[1] < 2 || g_.dims[2] < 2, StatusCode::kNoAirway,
        "the volume is a single voxel thick along an axis: no airway tree can be traced");
    AIRTREE_FAIL_IF(p_.seed_points_ijk.size() % 3 != 0, StatusCode::kInvalidArgument,
                    "reconstruct: seed_points_ijk must hold 3 floats per seed");
    AIRTREE_FAIL_IF(p_.seed_count < 1 && p_.seed_points_ijk.empty(), StatusCode::kInvalidArgument,
                    "reconstruct: seed_count must be at least 1");
    AIRTREE_FAIL_IF(
        !(p_.retry_seed_area_mm2 >= 0 && p_.retry_seed_area_mm2 <= 1e6) || p_.retry_seed_count < 1,
        StatusCode::kInvalidArgument,
        "reconstruct: retry_seed_area_mm2 must be in [0, 1e6] and retry_seed_count "
        "at least 1");
    AIRTREE_FAIL_IF(!(p_.runs >= 1 && p_.runs <= 100 && p_.runs_min_spacing_mm >= 0 &&
                      p_.runs_min_gain >= 0 && p_.runs_min_gain <= 10),
                    StatusCode::kInvalidArgument,
                    "reconstruct: runs must be in [1, 100], runs_min_spacing_mm at least 0 and "
                    "runs_min_gain in [0, 10]");
    r_->applied = applied_rules(p_, g_);
    exec_.threads = exec_.thread_count();  // resolved once for every stage
    AIRTREE_TRY(check_finite(input));

    AIRTREE_TRY(equalize(input));
    if (done(Stage::kEqualize)) return Status::Ok();
    AIRTREE_TRY(core_points());
    if (done(Stage::kCorePoints)) return Status::Ok();
    const int runs = run_count();
    if (runs > 1) return best_of_runs(runs);
    AIRTREE_TRY(random_stages());
    if (p_.last_stage < Stage::kCheck) return Status::Ok();
    return finish(Status::Ok());
  }

 private:
  using Clock = std::chrono::steady_clock;

  // The stages after the core points, all of them seeded by exec_.seed, up to the self-check's
  // measurement (not its verdict).
  Status random_stages() {
    AIRTREE_TRY(filter());
    if (done(Stage::kFilter)) return Status::Ok();
    AIRTREE_TRY(wall_points());
    if (done(Stage::kWallPoints)) return Status::Ok();
    AIRTREE_TRY(decimate());
    if (done(Stage::kDecimate)) return Status::Ok();
    AIRTREE_TRY(delaunay());
    if (done(Stage::kDelaunay)) return Status::Ok();
    AIRTREE_TRY(carve());
    if (done(Stage::kCarve)) return Status::Ok();
    return check();
  }

  // ReconstructParams::runs.
  int run_count() const {
    if (p_.runs <= 1 || !check_runs()) return 1;
    return detail::max_spacing(g_) > p_.runs_min_spacing_mm ? p_.runs : 1;
  }

  // The random stages `runs` times on the same core points, seeds exec.seed + 0, 1, ...; the
  // result kept is the run that passes the self-check with the most enclosed air, where a later
  // run must hold runs_min_gain more than the one kept before it (the first when none passes).
  // A run that fails otherwise than by kNoAirway (cancelled, memory, Qhull) ends the
  // reconstruction with its status.
  Status best_of_runs(int runs) {
    const std::vector<CorePoint> core = core_;
    ReconstructResult* const out = r_;
    const uint64_t seed = exec_.seed;
    ReconstructResult best;
    Status best_status;
    double best_ml = 0;
    std::vector<double> air_ml, lumen_ml;
    for (int i = 0; i < runs; ++i) {
      ReconstructResult run = *out;  // what the equalization and the core points left
      r_ = &run;
      core_ = core;
      clear_run_state();
      exec_.seed = seed + uint64_t(i);
      const Status s = random_stages();
      if (!s.ok() && s.code != StatusCode::kNoAirway) {
        *out = std::move(run);
        r_ = out;
        release_volume();
        return s;
      }
      const bool passed = s.ok() && run.check.passed;
      const double ml = passed ? run.check.volume_ml * run.check.dark_share : -1.0;
      air_ml.push_back(ml);
      lumen_ml.push_back(passed ? run.check.volume_ml * run.check.lumen_share : -1.0);
      // A later run replaces the one kept only with clearly more air (runs_min_gain).
      if (i == 0 || (ml >= 0 && (best_ml < 0 || ml > best_ml * (1 + p_.runs_min_gain)))) {
        best = std::move(run);
        best_status = s;
        best_ml = ml;
        best.kept_run = i;
      }
    }
    r_ = out;
    *out = std::move(best);
    out->runs = runs;
    out->run_air_ml = std::move(air_ml);
    out->run_lumen_ml = std::move(lumen_ml);
    return finish(best_status);
  }

  // After the self-check's measurement of the result kept (status s of its stages): its verdict,
  // the airway tree on an accepted mesh, and the volume released.
  Status finish(Status s) {
    if (s.ok()) s = enforce_check();
    if (s.ok() && tree_wanted()) s = tree();
    release_volume();
    return s;
  }

  // What one run of the random stages leaves behind, cleared before the next.
  void clear_run_state() {
    std::vector<CorePoint>().swap(filtered_);
    std::vector<WallPoint>().swap(wall_);
    std::vector<WallPoint>().swap(decimated_);
    std::vector<float>().swap(xyz_);
    std::vector<float>().swap(retry_seeds_);
    free_lumen();
    tets_ = Tetrahedralization{};
    IntensityClasses().bits.swap(classes_.bits);
  }

  // Float volumes may hold NaN or infinite voxels, which have no place in the threshold order of
  // the slices: refused (one pass, floats only; integer types are always finite).
  Status check_finite(const VolumeView& v) const {
    if (v.type != VoxelType::kF32 && v.type != VoxelType::kF64) return Status::Ok();
    std::vector<float> row(size_t(g_.dims[0]));
    uint64_t bad = 0;
    detail::StageTicker ticker(exec_.progress, Stage::kEqualize);
    for (int64_t k = 0; k < g_.dims[2]; ++k) {
      for (int64_t j = 0; j < g_.dims[1]; ++j) {
        v.read_row(j, k, row.data());
        for (float x : row) bad += !std::isfinite(x);
      }
      AIRTREE_TRY(ticker.report_if_due(0, uint64_t(g_.dims[2])));
    }
    AIRTREE_FAIL_IF(bad != 0, StatusCode::kInvalidInput,
                    "volume: " + std::to_string(bad) +
                        " NaN or infinite voxels (the reconstruction needs finite intensities)");
    return Status::Ok();
  }

  bool done(Stage s) const { return p_.last_stage == s; }
  // The set a stage produced is kept in the result when asked for or when it is the last one.
  bool keep(Stage s) const { return p_.keep_intermediates || done(s); }
  void record(Stage s, Clock::time_point t0, uint64_t in, uint64_t out) {
    r_->stages[int(s)] = {std::chrono::duration<double>(Clock::now() - t0).count(), in, out};
  }

  // [IV] slice equalization: gains attached to a private copy of the view.
  Status equalize(const VolumeView& input) {
    const auto t0 = Clock::now();
    AIRTREE_TRY(compute_slice_gains(input, p_.equalize, exec_, &r_->slice_gains));
    volume_ = input;
    volume_.slice_gain = r_->slice_gains.data();
    record(Stage::kEqualize, t0, g_.voxel_count(), uint64_t(g_.dims[2]));
    return Status::Ok();
  }

  // [III-A] core points. The filter only reads the K lowest-uncertainty ones: unless all are
  // asked for, keep no more (bounded memory, identical output).
  Status core_points() {
    CorePointParams cp = p_.core;
    if (exec_.memory_limit_bytes != 0)
      cp.memory_budget_bytes =
          std::min<uint64_t>(cp.memory_budget_bytes, exec_.memory_limit_bytes / 4);
    AIRTREE_TRY(check_limit(exec_, cp.memory_budget_bytes, "core points"));
    // The size-band quota (CoreFilterParams::band_share) may reach past the K lowest.
    const bool quota = detail::band_applies(p_.filter, g_);
    if (cp.max_points == 0 && !keep(Stage::kCorePoints) && !quota)
      cp.max_points =
          uint64_t(p_.filter.selected_count > 0 ? p_.filter.selected_count
                                                : default_selected_count(g_.voxel_count()));
    const auto t0 = Clock::now();
    Status s = compute_core_points(volume_, cp, exec_, &core_);
    if (s.code == StatusCode::kLimitExceeded && exec_.memory_limit_bytes != 0)
      s.detail += " (its budget is a quarter of the memory limit of " +
                  std::to_string(exec_.memory_limit_bytes >> 20) + " MB)";
    AIRTREE_TRY(s);
    record(Stage::kCorePoints, t0, g_.voxel_count(), core_.size());
    AIRTREE_FAIL_IF(core_.empty(), StatusCode::kNoAirway,
                    "no core points: no dark, simply connected slice component at or below " +
                        std::to_string(int(p_.core.airway_max_hu)) + " HU");
    if (done(Stage::kCorePoints)) r_->core_points = std::move(core_);
    return Status::Ok();
  }

  // [III-B] filtering, and the automatic carving seeds from its output.
  Status filter() {
    const auto t0 = Clock::now();
    const CoreFilterParams fp = filter_params(p_, g_);
    AIRTREE_TRY(filter_core_points(core_, g_, fp, exec_, &filtered_));
    record(Stage::kFilter, t0, core_.size(), filtered_.size());
    if (keep(Stage::kCorePoints)) r_->core_points = std::move(core_);
    std::vector<CorePoint>().swap(core_);
    AIRTREE_FAIL_IF(filtered_.empty(), StatusCode::kNoAirway,
                    "no core point survived the filter: no streak of at least " +
                        std::to_string(fp.streak_min_count + 1) + " aligned core points");
    if (!p_.seed_points_ijk.empty())
      r_->seeds_ijk = p_.seed_points_ijk;
    else
      carve_seed_points(filtered_, size_t(p_.seed_count), &r_->seeds_ijk);
    if (p_.seed_points_ijk.empty() && p_.retry_seed_area_mm2 > 0 && p_.retry_seed_count > 0)
      carve_top_seed_points(filtered_, g_, p_.retry_seed_area_mm2, size_t(p_.retry_seed_count),
                            &retry_seeds_);
    if (p_.carve.lumen_seed_factor > 0) carve_lumen_points(filtered_, g_, &lumen_);
    if (done(Stage::kFilter)) r_->filtered_points = std::move(filtered_);
    return Status::Ok();
  }

  // [III-C] wall points: the last read of voxels.
  Status wall_points() {
    AIRTREE_TRY(check_limit(
        exec_, uint64_t(filtered_.size()) * uint64_t(std::max(0, p_.wall.rays)) * kWallBytes,
        "wall points"));
    const auto t0 = Clock::now();
    AIRTREE_TRY(compute_wall_points(volume_, filtered_, p_.wall, exec_, &wall_));
    // The image classes of the self-check and of the carving's wall-face rule, over the box the
    // surface can reach (its vertices are wall points), while the voxels are still mapped.
    if (classes_wanted()) {
      AIRTREE_TRY(check_limit(exec_, classes_bytes(), "self-check"));
      AIRTREE_TRY(classify_intensities(volume_, wall_, 2, p_.check, exec_, &classes_));
    }
    // From here on only point sets, so the host may drop the volume's pages before the Delaunay
    // stage, which holds the memory peak.
    // The tree stage measures calibres in the image: then the volume is held until it is done.
    // With several runs every run casts rays in it: it is released after the last (finish()).
    if (run_count() == 1 && !(tree_wanted() && p_.tree.measure_in_image)) release_volume();
    record(Stage::kWallPoints, t0, filtered_.size(), wall_.size());
    if (keep(Stage::kFilter)) r_->filtered_points = std::move(filtered_);
    std::vector<CorePoint>().swap(filtered_);
    AIRTREE_FAIL_IF(wall_.empty(), StatusCode::kNoAirway, "no wall points were found");
    if (done(Stage::kWallPoints)) r_->wall_points = std::move(wall_);
    return Status::Ok();
  }

  Status decimate() {
    const auto t0 = Clock::now();
    AIRTREE_TRY(decimate_points(wall_, g_, p_.decimate, exec_, &decimated_));
    record(Stage::kDecimate, t0, wall_.size(), decimated_.size());
    if (keep(Stage::kWallPoints)) r_->wall_points = std::move(wall_);
    std::vector<WallPoint>().swap(wall_);
    AIRTREE_FAIL_IF(decimated_.size() < 4, StatusCode::kNoAirway,
                    "fewer than 4 wall points remain after decimation");
    if (done(Stage::kDecimate)) r_->decimated_points = std::move(decimated_);
    return Status::Ok();
  }

  // [III-D] Delaunay of the decimated wall points and the frame.
  Status delaunay() {
    // Blocks in parallel (issue 12): a margin of max_tet_radius_mm keeps every tetrahedron the
    // carving does not put in B as oversized, so the carved surface is the one of a single call.
    DelaunayParams dp;
    dp.block_margin_mm = p_.carve.max_tet_radius_mm;
    const size_t points = decimated_.size() + kFramePointCount;
    // What stays alive through the stage (the points twice, the self-check's classes) is held
    // back from the limit the stage plans its blocks in; the carving after it is checked too.
    const uint64_t held = uint64_t(points) * (sizeof(WallPoint) + 3 * sizeof(float)) +
                          classes_.bits.size() + lumen_bytes();
    AIRTREE_TRY(check_limit(exec_, held + delaunay_memory_floor(points, dp), "delaunay"));
    AIRTREE_TRY(
        check_limit(exec_, held + uint64_t(points) * kTetsPerPoint * kCarveBytesPerTet, "carve"));
    const auto t0 = Clock::now();
    AIRTREE_TRY(delaunay_input_points(decimated_, g_, &xyz_));
    Execution de = exec_;
    if (de.memory_limit_bytes != 0) de.memory_limit_bytes -= held;
    AIRTREE_TRY(
        delaunay_tetrahedralize(xyz_.data(), xyz_.size() / 3, g_.spacing, dp, de, &tets_, nullptr));
    r_->tet_count = tets_.tet_count();
    record(Stage::kDelaunay, t0, decimated_.size(), tets_.tet_count());
    if (keep(Stage::kDecimate)) r_->decimated_points = std::move(decimated_);
    std::vector<WallPoint>().swap(decimated_);
    if (done(Stage::kDelaunay)) {
      r_->delaunay_points = std::move(xyz_);
      r_->tets = std::move(tets_);
    }
    return Status::Ok();
  }

  // [III-D] carving.
  Status carve() {
    AIRTREE_TRY(check_limit(exec_, carve_bytes(tets_.tet_count(), xyz_.size(), false), "carve"));
    const auto t0 = Clock::now();
    AIRTREE_TRY(carve_surface(xyz_.data(), xyz_.size() / 3, tets_, r_->seeds_ijk, &lumen_,
                              &classes_, g_, p_.carve, exec_, &r_->mesh, &r_->carve_stats));
    if (retry_seeds_.empty()) free_lumen();  // else the second carving (check()) needs them
    if (!check_runs()) IntensityClasses().bits.swap(classes_.bits);
    AIRTREE_TRY(finish_surface(&r_->mesh, &r_->manifold_stats, &r_->smooth_stats,
                               &r_->unsmoothed_volume_ml));
    record(Stage::kCarve, t0, tets_.tet_count(), r_->mesh.triangle_count());
    r_->mesh_stats = mesh_stats(r_->mesh, g_);
    if (p_.keep_intermediates) {
      r_->delaunay_points = std::move(xyz_);
      r_->tets = std::move(tets_);
    }
    AIRTREE_FAIL_IF(r_->mesh.triangle_count() == 0, StatusCode::kNoAirway,
                    "the carved surface is empty");
    return Status::Ok();
  }

  // The carved surface as the host gets it: the manifold repair, the offset to the lumen edge
  // (thin-slice scans), then the optional smoothing, which smooths what is written; the
  // statistics and the self-check measure the result.
  Status finish_surface(TriMesh* mesh, ManifoldStats* manifold, SmoothStats* smooth,
                        double* unsmoothed_volume_ml) {
    if (p_.carve.manifold) AIRTREE_TRY(make_manifold(mesh, manifold));
    if (detail::offset_applies(p_.carve, g_)) offset_surface(mesh, g_, p_.carve.surface_offset_mm);
    if (p_.smooth.smooth_iterations > 0) {
      *unsmoothed_volume_ml = mesh_stats(*mesh, g_).volume_ml;
      AIRTREE_TRY(smooth_mesh(mesh, p_.smooth, exec_.progress, smooth));
    }
    return Status::Ok();
  }
  void free_lumen() {
    std::vector<float>().swap(lumen_.ijk);
    std::vector<float>().swap(lumen_.radius_mm);
  }

  bool tree_wanted() const { return p_.analyze_tree && p_.last_stage >= Stage::kCheck; }
  void release_volume() {
    if (volume_released_) return;
    volume_released_ = true;
    volume_ = VolumeView{};
    if (p_.volume_done) p_.volume_done(p_.volume_done_user);
  }

  // The airway tree of the carved mesh (airtree/tree.h), its calibres measured in the equalized
  // volume when TreeParams::measure_in_image.
  Status tree() {
    if (!exec_.progress.report(Stage::kTree, 0, 1))
      return Status::Error(StatusCode::kCancelled, "tree: cancelled");
    const auto t0 = Clock::now();
    AIRTREE_TRY(analyze_tree(r_->mesh, g_, p_.tree, &r_->tree,
                             p_.tree.measure_in_image ? &volume_ : nullptr));
    record(Stage::kTree, t0, r_->mesh.triangle_count(), r_->tree.branches.size());
    if (!exec_.progress.report(Stage::kTree, 1, 1))
      return Status::Error(StatusCode::kCancelled, "tree: cancelled");
    return Status::Ok();
  }

  // Self-check (ours, beyond the paper): refuse a surface that is not an airway tree.
  Status check() {
    if (!p_.check.enabled) return Status::Ok();
    const auto t0 = Clock::now();
    AIRTREE_TRY(self_check(r_->mesh, classes_, g_, p_.check, &r_->check));
    if (!r_->check.passed && !retry_seeds_.empty()) AIRTREE_TRY(retry_carve());
    free_lumen();
    record(Stage::kCheck, t0, r_->mesh.triangle_count(), r_->check.voxels);
    IntensityClasses().bits.swap(classes_.bits);
    return Status::Ok();
  }
  // The self-check's verdict on the result kept.
  Status enforce_check() const {
    AIRTREE_FAIL_IF(p_.check.enabled && !r_->check.passed && p_.check.enforce,
                    StatusCode::kNoAirway, "self-check: " + r_->check.reason);
    return Status::Ok();
  }

  // The carving once more from the retry seeds (ReconstructParams::retry_seed_area_mm2); its
  // surface replaces the refused one only when it passes the self-check.
  Status retry_carve() {
    const std::vector<float>& xyz = p_.keep_intermediates ? r_->delaunay_points : xyz_;
    const Tetrahedralization& tets = p_.keep_intermediates ? r_->tets : tets_;
    TriMesh mesh;
    CarveStats stats;
    ManifoldStats manifold;
    SmoothStats smooth;
    double unsmoothed_ml = 0;
    CarveParams cp = p_.carve;
    cp.cavity_split = cp.cavity_split || p_.retry_cavity_split;
    AIRTREE_TRY(check_limit(exec_,
                            carve_bytes(tets.tet_count(), xyz.size(), cp.cavity_split) +
                                r_->mesh.vertices.size() * sizeof(float) +
                                r_->mesh.triangles.size() * sizeof(uint32_t),
                            "carve (second)"));
    Status s = carve_surface(xyz.data(), xyz.size() / 3, tets, retry_seeds_, &lumen_, &classes_, g_,
                             cp, exec_, &mesh, &stats);
    free_lumen();
    if (s.code == StatusCode::kNoAirway) return Status::Ok();  // keep the first surface
    AIRTREE_TRY(s);
    AIRTREE_TRY(finish_surface(&mesh, &manifold, &smooth, &unsmoothed_ml));
    if (mesh.triangle_count() == 0) return Status::Ok();
    SelfCheck check;
    AIRTREE_TRY(self_check(mesh, classes_, g_, p_.check, &check));
    if (!check.passed) return Status::Ok();
    r_->mesh = std::move(mesh);
    r_->carve_stats = stats;
    r_->manifold_stats = manifold;
    r_->smooth_stats = smooth;
    r_->unsmoothed_volume_ml = unsmoothed_ml;
    r_->mesh_stats = mesh_stats(r_->mesh, g_);
    r_->check = check;
    r_->seeds_ijk = retry_seeds_;
    r_->seeds_retried = true;
    return Status::Ok();
  }

  // An upper bound of classify_intensities' allocation (the whole grid at 2 bits per voxel).
  uint64_t classes_bytes() const { return g_.voxel_count() / 4 + 1; }
  bool check_runs() const { return p_.check.enabled && p_.last_stage >= Stage::kCheck; }
  bool classes_wanted() const {
    return check_runs() ||
           (p_.last_stage >= Stage::kCarve && detail::wall_face_applies(p_.carve, g_));
  }
  uint64_t lumen_bytes() const {
    return (lumen_.ijk.capacity() + lumen_.radius_mm.capacity()) * sizeof(float);
  }
  // What a carving of `tets` tetrahedra over `xyz_floats` coordinates holds: its own arrays (and
  // the cavity split's history), the points, the self-check's classes and the lumen points.
  uint64_t carve_bytes(size_t tets, size_t xyz_floats, bool split) const {
    return uint64_t(tets) * (kCarveBytesPerTet + (split ? kSplitBytesPerTet : 0)) +
           xyz_floats * sizeof(float) + classes_.bits.size() + lumen_bytes();
  }

  const ReconstructParams& p_;
  Execution exec_;
  ReconstructResult* r_;
  VolumeGeometry g_;
  bool volume_released_ = false;
  VolumeView volume_;  // the input with the slice gains; cleared after the last voxel read
  std::vector<CorePoint> core_, filtered_;
  std::vector<WallPoint> wall_, decimated_;
  std::vector<float> xyz_;
  std::vector<float> retry_seeds_;
  LumenPoints lumen_;  // the filtered core points as lumen seeds (CarveParams::lumen_seed_factor)
  Tetrahedralization tets_;
  IntensityClasses classes_;
};

}  // namespace

Status reconstruct(const VolumeView& volume, const ReconstructParams& params, const Execution& exec,
                   ReconstructResult* result) {
  if (result == nullptr)
    return Status::Error(StatusCode::kInvalidArgument, "reconstruct: result is null");
  *result = ReconstructResult{};
  try {
    Pipeline pipeline(params, exec, result);
    return pipeline.run(volume);
  } catch (const std::bad_alloc&) {
    return Status::Error(StatusCode::kLimitExceeded, "out of memory");
  } catch (...) {
    return Status::Error(StatusCode::kInternal, "unexpected exception in the engine");
  }
}

uint64_t estimate_reconstruct_memory(const VolumeGeometry& g, const ReconstructParams& p,
                                     const Execution& exec) {
  const uint64_t voxels = g.voxel_count();
  const int64_t k =
      p.filter.selected_count > 0 ? p.filter.selected_count : default_selected_count(voxels);
  // Core points are bounded by K (at most 2K per thread before each trim), unless all are kept.
  const uint64_t threads = uint64_t(exec.thread_count());
  const bool all_core = p.keep_intermediates || band_share(g, p.filter) > 0;
  const uint64_t core = all_core ? voxels / kCoreFractionOfVoxels * kCoreBytes
                                 : (2 * threads + 1) * uint64_t(k) * sizeof(CorePoint);
  const uint64_t wall = uint64_t(k) * uint64_t(std::max(0, p.wall.rays)) * kWallBytes;
  // Decimation kept 15 % of K x rays on the phantoms (25-105 M voxels) and on LIDC-IDRI-0001;
  // a sixth errs high. The Delaunay runs as many blocks at once as the threads (at most
  // kDelaunayBlockTarget points each), or under a memory limit as few as its floor.
  const uint64_t points = uint64_t(k) * uint64_t(std::max(0, p.wall.rays)) / 6;
  DelaunayParams dp;
  dp.block_margin_mm = p.carve.max_tet_radius_mm;
  const uint64_t in_flight =
      std::min<uint64_t>(points, threads * uint64_t(kDelaunayBlockTarget) * 5 / 4);
  const uint64_t delaunay =
      std::max(exec.memory_limit_bytes != 0
                   ? delaunay_memory_floor(size_t(points), dp)
                   : kDelaunayBytesPerPoint * points + kDelaunayBytesPerBlockPoint * in_flight,
               points * kTetsPerPoint * kCarveBytesPerTet);
  const uint64_t check = p.check.enabled ? voxels / 4 : 0;  // self-check classes (2 bits per voxel)
  return p.core.memory_budget_bytes + core + std::max(wall, delaunay) + check;
}

}  // namespace airtree
