// The pipeline as the only composer: the stages run one by one with the same Execution give
// reconstruct()'s sets and mesh; last_stage stops after any stage and keeps its output; the
// Delaunay and carving stages report progress and honour a cancel; the applied record names the
// resampling factor, N and the thin-slice rules of the scan's spacing.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "airtree/carve.h"
#include "airtree/core_filter.h"
#include "airtree/core_points.h"
#include "airtree/decimate.h"
#include "airtree/delaunay.h"
#include "airtree/equalize.h"
#include "airtree/io/volume_file.h"
#include "airtree/manifold.h"
#include "airtree/mesh_stats.h"
#include "airtree/pipeline.h"
#include "airtree/self_check.h"
#include "airtree/wall_points.h"
#include "e2e_util.h"
#include "test_util.h"

using namespace airtree;

namespace {

bool same_walls(const std::vector<WallPoint>& a, const std::vector<WallPoint>& b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i)
    if (a[i].x != b[i].x || a[i].y != b[i].y || a[i].z != b[i].z ||
        a[i].uncertainty != b[i].uncertainty || a[i].feature_mm != b[i].feature_mm)
      return false;
  return true;
}

// The bundled crop of LIDC-IDRI-0001 (real CT, 121x91x78): small enough to run many times.
void open_crop(io::VolumeFile* file) {
  REQUIRE(io::open_volume(airtree_test::test_data("lidc0001_crop.nii.gz"), io::ReadOptions{}, file)
              .ok());
}

// Fewer core points and rays than the defaults: the same pipeline, a few times faster (these
// tests compare runs with each other, not with the anatomy).
ReconstructParams quick_params() {
  ReconstructParams p;
  p.filter.selected_count = 2500;
  p.wall.rays = 60;
  return p;
}

struct StopAt {
  Stage stage;
  int calls_in_stage = 0;
  int allowed = 0;  // calls of `stage` answered "keep going" before the cancel
};

bool stop_at(void* user, Stage stage, uint64_t, uint64_t) {
  StopAt* s = static_cast<StopAt*>(user);
  if (stage != s->stage) return true;
  return s->calls_in_stage++ < s->allowed;
}

}  // namespace

TEST_CASE("the stages called one by one with the same Execution give reconstruct()'s result") {
  io::VolumeFile file;
  open_crop(&file);
  const VolumeView& input = file.view();
  const VolumeGeometry& g = input.geometry;
  ReconstructParams params = quick_params();
  params.keep_intermediates = true;
  Execution exec;
  exec.seed = 7;
  exec.threads = 2;
  ReconstructResult r;
  REQUIRE(reconstruct(input, params, exec, &r).ok());

  // The same chain by hand, as a host would write it from the stage headers.
  std::vector<float> gains;
  REQUIRE(compute_slice_gains(input, params.equalize, exec, &gains).ok());
  CHECK(gains == r.slice_gains);
  VolumeView view = input;
  view.slice_gain = gains.data();
  std::vector<CorePoint> core, filtered;
  REQUIRE(compute_core_points(view, params.core, exec, &core).ok());
  CHECK(airtree_test::same_core_points(core, r.core_points));
  REQUIRE(filter_core_points(core, g, params.filter, exec, &filtered).ok());
  CHECK(airtree_test::same_core_points(filtered, r.filtered_points));
  std::vector<WallPoint> wall, decimated;
  REQUIRE(compute_wall_points(view, filtered, params.wall, exec, &wall).ok());
  CHECK(same_walls(wall, r.wall_points));
  REQUIRE(decimate_points(wall, g, params.decimate, exec, &decimated).ok());
  CHECK(same_walls(decimated, r.decimated_points));
  std::vector<float> xyz, seeds;
  REQUIRE(delaunay_input_points(decimated, g, &xyz).ok());
  CHECK(xyz.size() == 3 * (decimated.size() + kFramePointCount));
  CHECK(xyz == r.delaunay_points);
  Tetrahedralization tets;
  DelaunayParams dp;  // the pipeline's blocks: a margin of the carving's oversize bound
  dp.block_margin_mm = params.carve.max_tet_radius_mm;
  REQUIRE(delaunay_tetrahedralize(xyz.data(), xyz.size() / 3, g.spacing, dp, exec, &tets, nullptr)
              .ok());
  CHECK(tets.tet_v == r.tets.tet_v);
  CHECK(tets.tet_n == r.tets.tet_n);
  carve_seed_points(filtered, size_t(params.seed_count), &seeds);
  CHECK(seeds == r.seeds_ijk);
  TriMesh mesh;
  LumenPoints lumen;  // carve.lumen_seed_factor, as the pipeline does
  carve_lumen_points(filtered, g, &lumen);
  IntensityClasses classes;  // carve.wall_face_min_tets (and the self-check), as the pipeline does
  REQUIRE(classify_intensities(view, wall, 2, params.check, exec, &classes).ok());
  REQUIRE(carve_surface(xyz.data(), xyz.size() / 3, tets, seeds, &lumen, &classes, g, params.carve,
                        exec, &mesh, nullptr)
              .ok());
  REQUIRE(make_manifold(&mesh, nullptr).ok());  // carve.manifold, as the pipeline does
  if (std::max({g.spacing[0], g.spacing[1], g.spacing[2]}) <=
      params.carve.offset_max_spacing_mm)  // carve.surface_offset_mm (thin-slice scans)
    offset_surface(&mesh, g, params.carve.surface_offset_mm);
  CHECK(mesh.vertices == r.mesh.vertices);
  CHECK(mesh.triangles == r.mesh.triangles);
  CHECK(mesh.triangle_count() > 1000);
}

TEST_CASE("last_stage stops after each stage and keeps that stage's output") {
  io::VolumeFile file;
  open_crop(&file);
  ReconstructParams full = quick_params();
  full.keep_intermediates = true;
  ReconstructResult all;
  REQUIRE(reconstruct(file.view(), full, Execution{}, &all).ok());
  for (Stage last : {Stage::kEqualize, Stage::kCorePoints, Stage::kFilter, Stage::kWallPoints,
                     Stage::kDecimate, Stage::kDelaunay, Stage::kCarve}) {
    INFO("last stage " << stage_name(last));
    ReconstructParams p = quick_params();
    p.last_stage = last;
    ReconstructResult r;
    REQUIRE(reconstruct(file.view(), p, Execution{}, &r).ok());
    CHECK(r.mesh.triangles ==
          (last == Stage::kCarve ? all.mesh.triangles : std::vector<uint32_t>{}));
    CHECK_FALSE(r.check.ran);  // the self-check is the stage after carving
    CHECK(r.slice_gains == all.slice_gains);
    // Only the last stage's set is kept, and it equals the full run's.
    CHECK(r.filtered_points.empty() == (last != Stage::kFilter));
    CHECK(r.wall_points.empty() == (last != Stage::kWallPoints));
    CHECK(r.decimated_points.empty() == (last != Stage::kDecimate));
    CHECK(r.tets.tet_count() == (last == Stage::kDelaunay ? all.tets.tet_count() : 0));
    if (last == Stage::kCorePoints) {
      // Without keep_intermediates the core points are all kept too when they are the output.
      CHECK(airtree_test::same_core_points(r.core_points, all.core_points));
    }
    if (last == Stage::kFilter)
      CHECK(airtree_test::same_core_points(r.filtered_points, all.filtered_points));
    if (last == Stage::kWallPoints) CHECK(same_walls(r.wall_points, all.wall_points));
    if (last == Stage::kDecimate) CHECK(same_walls(r.decimated_points, all.decimated_points));
    if (last == Stage::kDelaunay) CHECK(r.tets.tet_v == all.tets.tet_v);
    for (int s = int(last) + 1; s < int(Stage::kCount_); ++s) CHECK(r.stages[s].seconds == 0);
  }
  ReconstructParams bad = quick_params();
  bad.last_stage = Stage::kOutput;
  ReconstructResult r;
  CHECK(reconstruct(file.view(), bad, Execution{}, &r).code == StatusCode::kInvalidArgument);
}

TEST_CASE("the Delaunay and carving stages report progress and honour a cancel") {
  io::VolumeFile file;
  open_crop(&file);
  for (Stage stage : {Stage::kDelaunay, Stage::kCarve}) {
    for (int allowed : {0, 1}) {
      INFO(stage_name(stage) << " cancelled after " << allowed << " calls");
      StopAt stop{stage, 0, allowed};
      Execution exec;
      exec.progress = {stop_at, &stop};
      ReconstructResult r;
      const Status s = reconstruct(file.view(), quick_params(), exec, &r);
      CHECK(s.code == StatusCode::kCancelled);
      CHECK(s.detail.find(stage_name(stage)) != std::string::npos);
      CHECK(stop.calls_in_stage == allowed + 1);
      CHECK(r.mesh.triangle_count() == 0);
    }
  }
}

TEST_CASE("carving reports its progress as increasing counts up to its total") {
  io::VolumeFile file;
  open_crop(&file);
  ReconstructParams p = quick_params();
  p.last_stage = Stage::kDelaunay;
  ReconstructResult r;
  REQUIRE(reconstruct(file.view(), p, Execution{}, &r).ok());
  struct Log {
    std::vector<uint64_t> done, total;
  } log;
  Execution exec;
  exec.progress.user = &log;
  exec.progress.fn = [](void* u, Stage s, uint64_t done, uint64_t total) {
    if (s == Stage::kCarve) {
      static_cast<Log*>(u)->done.push_back(done);
      static_cast<Log*>(u)->total.push_back(total);
    }
    return true;
  };
  std::vector<float> seeds;
  ReconstructParams full = quick_params();
  full.keep_intermediates = true;
  ReconstructResult all;
  REQUIRE(reconstruct(file.view(), full, Execution{}, &all).ok());
  TriMesh mesh;
  REQUIRE(carve_surface(r.delaunay_points.data(), r.delaunay_points.size() / 3, r.tets,
                        all.seeds_ijk, file.view().geometry, CarveParams{}, exec, &mesh, nullptr)
              .ok());
  REQUIRE(log.done.size() >= 2);
  CHECK(log.done.front() == 0);
  CHECK(log.done.back() == log.total.back());
  for (size_t i = 1; i < log.done.size(); ++i) {
    CHECK(log.done[i - 1] <= log.done[i]);
    CHECK(log.total[i] == log.total[0]);
  }
  REQUIRE(make_manifold(&mesh, nullptr).ok());
  CHECK(mesh.triangles == all.mesh.triangles);
}

TEST_CASE("a float volume with NaN or infinite voxels is refused as invalid input") {
  VolumeGeometry g;
  g.dims[0] = g.dims[1] = g.dims[2] = 12;
  std::vector<float> vox(12 * 12 * 12, -1000.0f);
  std::vector<const unsigned char*> slices(12);
  for (size_t k = 0; k < 12; ++k)
    slices[k] = reinterpret_cast<const unsigned char*>(vox.data() + k * 144);
  VolumeView v;
  v.geometry = g;
  v.type = VoxelType::kF32;
  v.slices = slices.data();
  vox[777] = std::nanf("");
  vox[5] = INFINITY;
  ReconstructResult r;
  const Status s = reconstruct(v, ReconstructParams{}, Execution{}, &r);
  CHECK(s.code == StatusCode::kInvalidInput);
  CHECK(s.detail ==
        "volume: 2 NaN or infinite voxels (the reconstruction needs finite intensities)");
}

TEST_CASE("runs: the result kept is the single run of its seed with the most air") {
  io::VolumeFile file;
  open_crop(&file);  // 0.7 x 0.7 x 2.5 mm: runs applies once runs_min_spacing_mm is below 2.5
  ReconstructParams p = quick_params();
  p.runs = 3;
  p.runs_min_spacing_mm = 2.0;
  p.runs_min_gain = 0;  // the most air wins (the default's 3 % margin: below)
  Execution exec;
  exec.seed = 7;
  ReconstructResult best;
  REQUIRE(reconstruct(file.view(), p, exec, &best).ok());
  REQUIRE(best.runs == 3);
  REQUIRE(best.run_air_ml.size() == 3);
  REQUIRE(best.run_lumen_ml.size() == 3);
  // The oracle: each run alone, from scratch, with its seed.
  ReconstructParams one = p;
  one.runs = 1;
  std::vector<ReconstructResult> single(3);
  // The rule, from the single runs' air: a later run replaces the one kept with more than
  // `gain` more air; a refused run (-1) never replaces.
  std::vector<double> air(3);
  auto pick = [&air](double gain) {
    int kept = 0;
    for (int i = 1; i < 3; ++i)
      if (air[size_t(i)] >= 0 &&
          (air[size_t(kept)] < 0 || air[size_t(i)] > air[size_t(kept)] * (1 + gain)))
        kept = i;
    return kept;
  };
  for (int i = 0; i < 3; ++i) {
    Execution e = exec;
    e.seed = exec.seed + uint64_t(i);
    const Status s = reconstruct(file.view(), one, e, &single[size_t(i)]);
    const SelfCheck& c = single[size_t(i)].check;
    const bool passed = s.ok() && c.passed;
    CHECK(best.run_air_ml[size_t(i)] == (passed ? c.volume_ml * c.dark_share : -1.0));
    CHECK(best.run_lumen_ml[size_t(i)] == (passed ? c.volume_ml * c.lumen_share : -1.0));
    air[size_t(i)] = best.run_air_ml[size_t(i)];
    CHECK(single[size_t(i)].runs == 1);
    CHECK(single[size_t(i)].run_air_ml.empty());
    CHECK(single[size_t(i)].run_lumen_ml.empty());
  }
  MESSAGE("air per run (mL): " << best.run_air_ml[0] << " " << best.run_air_ml[1] << " "
                               << best.run_air_ml[2] << ", kept " << best.kept_run);
  const int argmax = pick(0);
  CHECK(best.kept_run == argmax);
  CHECK(best.mesh.triangles == single[size_t(argmax)].mesh.triangles);
  CHECK(best.mesh.vertices == single[size_t(argmax)].mesh.vertices);
  CHECK(best.seeds_ijk == single[size_t(argmax)].seeds_ijk);
  // The seeds differ in what they carve (else this test would not tell the runs apart).
  CHECK((single[0].mesh.triangles != single[1].mesh.triangles ||
         single[1].mesh.triangles != single[2].mesh.triangles));

  // The default margin: runs within 3 % of each other's air keep the earlier one.
  ReconstructParams margin = p;
  margin.runs_min_gain = ReconstructParams{}.runs_min_gain;
  ReconstructResult m;
  REQUIRE(reconstruct(file.view(), margin, exec, &m).ok());
  CHECK(m.run_air_ml == best.run_air_ml);
  CHECK(m.kept_run == pick(margin.runs_min_gain));
  CHECK(m.mesh.triangles == single[size_t(m.kept_run)].mesh.triangles);

  // volume_done comes once, after the last run: a host that unmaps the voxels there changes
  // nothing (a read after it would fault).
  io::VolumeFile unmapped;
  open_crop(&unmapped);
  struct Host {
    io::VolumeFile* file;
    int calls = 0;
  } host{&unmapped};
  ReconstructParams released = margin;
  released.volume_done = [](void* u) {
    Host* h = static_cast<Host*>(u);
    ++h->calls;
    h->file->release_voxels();
  };
  released.volume_done_user = &host;
  ReconstructResult v;
  REQUIRE(reconstruct(unmapped.view(), released, exec, &v).ok());
  CHECK(host.calls == 1);
  CHECK_FALSE(unmapped.has_voxels());
  CHECK(v.run_air_ml == m.run_air_ml);
  CHECK(v.mesh.triangles == m.mesh.triangles);

  // Thin slices (the gate) and a run without the self-check make one run.
  ReconstructParams thin = p;
  thin.runs_min_spacing_mm = 3.0;
  ReconstructResult r;
  REQUIRE(reconstruct(file.view(), thin, exec, &r).ok());
  CHECK(r.runs == 1);
  CHECK(r.mesh.triangles == single[0].mesh.triangles);
  ReconstructParams unchecked = p;
  unchecked.check.enabled = false;
  REQUIRE(reconstruct(file.view(), unchecked, exec, &r).ok());
  CHECK(r.runs == 1);
  ReconstructParams bad = p;
  bad.runs = 0;
  CHECK(reconstruct(file.view(), bad, exec, &r).code == StatusCode::kInvalidArgument);
  bad = p;
  bad.runs_min_gain = -0.1;
  CHECK(reconstruct(file.view(), bad, exec, &r).code == StatusCode::kInvalidArgument);
}

namespace {

// reconstruct()'s applied record for a uniform volume of these dims and spacing (mm), stopped
// after equalization: the record is decided from the geometry and the parameters alone.
AppliedRules applied_on(const ReconstructParams& base, std::initializer_list<double> spacing,
                        std::initializer_list<int64_t> dims = {8, 8, 8}) {
  VolumeGeometry g;
  for (int a = 0; a < 3; ++a) {
    g.spacing[a] = spacing.begin()[a];
    g.dims[a] = dims.begin()[a];
  }
  airtree_test::MemoryVolume v;
  v.voxels.assign(size_t(g.voxel_count()), int16_t(-1000));
  v.attach(g);
  ReconstructParams p = base;
  p.last_stage = Stage::kEqualize;
  ReconstructResult r;
  REQUIRE(reconstruct(v.view, p, Execution{}, &r).ok());
  return r.applied;
}

// The rules on by default on thin slices (the others, band, continuation and lumen seeds, are
// off by default).
void check_thin_defaults(const AppliedRules& a, bool thin) {
  CHECK(a.min_area == thin);
  CHECK(a.ridge_shift == thin);
  CHECK(a.limit_radius == thin);
  CHECK(a.wall_face == thin);
  CHECK(a.surface_offset == thin);
  CHECK_FALSE(a.band);
  CHECK_FALSE(a.continuation);
  CHECK_FALSE(a.lumen_seeds);
}

}  // namespace

TEST_CASE("the applied record gives the resampling factor, N and the thin-slice rules of a scan") {
  const ReconstructParams d;  // the defaults: upsample 1.3, pixels >= 0.5 mm, gates at 1.25 mm
  REQUIRE(d.core.upsample == 1.3);
  REQUIRE(d.filter.streak_min_count == 8);
  struct Case {
    std::initializer_list<double> spacing;
    double factor;  // upsample, or smallest spacing / 0.5 mm, or 1 below 1.05 or above 1.25 mm
    int n;          // round(8 x factor)
    bool thin;      // largest spacing <= 1.25 mm
    bool refine;    // largest spacing <= 3 mm
  };
  const Case cases[] = {
      {{0.65, 0.65, 0.65}, 1.3, 10, true, true},  // the realistic phantom's grid
      {{0.55, 0.55, 0.55}, 1.1, 9, true, true},   // 0.55 / 0.5: the pixel floor lowers F
      {{0.52, 0.52, 0.52}, 1.0, 8, true, true},   // 1.04 < 1.05: not resampled, still thin
      {{0.7, 0.7, 1.25}, 1.3, 10, true, true},    // the gate includes its bound
      {{0.5, 0.5, 1.0}, 1.0, 8, true, true},      // 0.5 mm pixels: F = 1
      {{0.7, 0.7, 1.26}, 1.0, 8, false, true},    // just above every thin-slice gate
      {{0.7, 0.7, 2.5}, 1.0, 8, false, true},     // LIDC-IDRI-0001
      {{0.7, 0.7, 5.0}, 1.0, 8, false, false},    // thick slices: no refinement either
      {{1.2, 1.25, 0.9}, 1.3, 10, true, true},    // the largest axis may be any of the three
  };
  for (const Case& c : cases) {
    INFO("spacing " << c.spacing.begin()[0] << " x " << c.spacing.begin()[1] << " x "
                    << c.spacing.begin()[2]);
    const AppliedRules a = applied_on(d, c.spacing);
    CHECK(a.upsample_factor == doctest::Approx(c.factor).epsilon(1e-12));
    CHECK(a.streak_min_count == c.n);
    CHECK(a.continue_min_count == 0);
    CHECK(a.refine == c.refine);
    check_thin_defaults(a, c.thin);
  }

  // A fine axis is at most 32768 samples: 30001 voxels at 0.65 mm allow 32767 / 30000.
  const AppliedRules wide = applied_on(d, {0.65, 0.65, 0.65}, {30001, 2, 2});
  CHECK(wide.upsample_factor == doctest::Approx(32767.0 / 30000.0).epsilon(1e-12));
  CHECK(wide.streak_min_count == 9);  // round(8 x 1.092)

  // The rules off by default, turned on: thin slices only; the continuation's count scales with
  // F and acts only below the scaled N.
  ReconstructParams on = d;
  on.filter.band_share = 0.5;
  on.filter.continue_min_count = 3;
  on.carve.lumen_seed_factor = 1.5;
  const AppliedRules a = applied_on(on, {0.65, 0.65, 0.65});
  CHECK(a.band);
  CHECK(a.continuation);
  CHECK(a.lumen_seeds);
  CHECK(a.continue_min_count == 4);  // round(3 x 1.3)
  const AppliedRules coarse = applied_on(on, {0.7, 0.7, 2.5});
  CHECK_FALSE(coarse.band);
  CHECK_FALSE(coarse.continuation);
  CHECK_FALSE(coarse.lumen_seeds);
  CHECK(coarse.continue_min_count == 3);
  on.filter.continue_min_count = 8;  // scaled to 10, not below N = 10
  CHECK_FALSE(applied_on(on, {0.65, 0.65, 0.65}).continuation);
  on.filter.continue_min_count = 7;  // 9 < 10
  CHECK(applied_on(on, {0.65, 0.65, 0.65}).continuation);

  // Each rule's own switch turns it off on thin slices too ...
  ReconstructParams off = d;
  off.core.upsample = 1;
  off.core.min_component_area_mm2 = 0;
  off.filter.streak_refine = 0;
  off.wall.ridge_shift = 0;
  off.carve.limit_radius_mm = 0;
  off.carve.wall_face_min_tets = 0;
  off.carve.surface_offset_mm = 0;
  const AppliedRules o = applied_on(off, {0.65, 0.65, 0.65});
  CHECK(o.upsample_factor == 1);
  CHECK(o.streak_min_count == 8);
  CHECK_FALSE(o.refine);
  check_thin_defaults(o, false);
  off.carve.surface_offset_mm = -0.1;  // an inward offset is an offset
  CHECK(applied_on(off, {0.65, 0.65, 0.65}).surface_offset);

  // ... and each gate raised past the largest spacing turns it on for 2.5 mm slices.
  ReconstructParams raised = d;
  raised.core.upsample_max_spacing_mm = raised.core.min_area_max_spacing_mm = 2.5;
  raised.filter.refine_max_spacing_mm = 2.5;
  raised.wall.ridge_max_spacing_mm = 2.5;
  raised.carve.limit_max_spacing_mm = raised.carve.wall_face_max_spacing_mm = 2.5;
  raised.carve.offset_max_spacing_mm = 2.5;
  const AppliedRules up = applied_on(raised, {0.7, 0.7, 2.5});
  CHECK(up.upsample_factor == doctest::Approx(1.3).epsilon(1e-12));
  CHECK(up.refine);
  check_thin_defaults(up, true);

  // The bundled crop (1.41 x 1.41 x 2.5 mm) through its file: coarse, refined.
  io::VolumeFile file;
  open_crop(&file);
  REQUIRE(std::max({file.view().geometry.spacing[0], file.view().geometry.spacing[1],
                    file.view().geometry.spacing[2]}) > 1.25);
  ReconstructParams p = d;
  p.last_stage = Stage::kEqualize;
  ReconstructResult r;
  REQUIRE(reconstruct(file.view(), p, Execution{}, &r).ok());
  CHECK(r.applied.upsample_factor == 1);
  CHECK(r.applied.streak_min_count == 8);
  CHECK(r.applied.refine);
  check_thin_defaults(r.applied, false);
}
