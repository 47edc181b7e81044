// End to end on the synthetic phantom: reconstruct, scan-convert, score against the ground truth
// (ATM'22-style), and check determinism across thread counts.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "airtree/pipeline.h"
#include "airtree/rasterize.h"
#include "e2e_util.h"
#include "phantom/diagnose.h"
#include "phantom/phantom.h"
#include "phantom/score.h"
#include "test_util.h"

using namespace airtree;

namespace {

struct PhantomRun {
  airtree_test::MemoryVolume volume;
  PhantomTruth truth;
  ReconstructResult result;
  Status status;
};

// The default phantom (issue 10's case: 0.65 x 0.65 x 0.8 mm, noise 40 HU, generations 0-10)
// or, with spacing_xy > 0, the same anatomy on a grid of that spacing (z: 1.25 x it).
void run_phantom(int threads, PhantomRun* run, uint64_t seed = 1, double spacing_xy = 0,
                 const ReconstructParams& params = ReconstructParams{}) {
  PhantomParams pp;
  pp.seed = seed;
  if (spacing_xy > 0) {
    pp.spacing[0] = pp.spacing[1] = spacing_xy;
    pp.spacing[2] = 1.25 * spacing_xy;
    for (int d = 0; d < 3; ++d)
      pp.dims[d] = int64_t(kPhantomFieldOfViewMm[d] / pp.spacing[d] + 0.5);
  }
  VolumeGeometry g;
  REQUIRE(make_phantom(pp, &run->volume.voxels, &g, &run->truth).ok());
  run->volume.attach(g);
  run->status =
      reconstruct(run->volume.view, params, airtree_test::exec_with(threads), &run->result);
}

Diagnosis diagnose_run(PhantomRun& run) {
  const VolumeGeometry& g = run.volume.view.geometry;
  std::vector<uint8_t> mask;
  REQUIRE(rasterize_mesh(run.result.mesh, g, &mask).ok());
  DiagnoseInputs in;
  in.mask = mask.data();
  Diagnosis d;
  REQUIRE(diagnose_reconstruction(run.truth, g, in, ScoreParams{}, &d).ok());
  for (const GenerationDiagnosis& x : d.per_generation)
    MESSAGE("generation " << x.generation << ": branches " << x.branches_detected_count << "/"
                          << x.branch_count << ", length " << x.carved << ", radius bias "
                          << x.radius_bias_mm << " mm");
  MESSAGE("tree length detected " << d.score.tree_length_detected << ", branches detected "
                                  << d.score.branches_detected << ", leakage " << d.score.leakage
                                  << ", Dice " << d.dice << ", mask " << d.mask_volume_ml << " of "
                                  << d.lumen_volume_ml << " mL, mesh "
                                  << run.result.mesh.triangle_count() << " triangles");
  return d;
}

}  // namespace

TEST_CASE("the realistic phantom's tree is recovered generation by generation on seeds 1 to 3") {
  // Issue 10's case. Floors: what the defaults reach on all three seeds, with a margin. Measured
  // (session 8: core points on slices resampled x1.3, the wall-face rule): generation 5 27/27,
  // 30/30, 29/29; generation 6 0.92, 0.93, 0.92 (issue 10's target 0.90 met); generation 7 0.39,
  // 0.42, 0.52; tree length 0.465, 0.476, 0.503; branches 0.211, 0.218, 0.243; leakage 0.0081,
  // 0.0073, 0.0098; Dice 0.935, 0.936, 0.934; mask 39.6 / 41.2, 40.8 / 42.5, 40.4 / 41.7 mL.
  // Before (the paper's slices): generation 6 0.76, 0.91, 0.85, generation 7 0.29, 0.31, 0.48.
  // The targets for generations 7-8 and the whole tree are not reached (docs/small_airways.md).
  for (uint64_t seed : {1u, 2u, 3u}) {
    CAPTURE(seed);
    PhantomRun run;
    run_phantom(2, &run, seed);
    REQUIRE_MESSAGE(run.status.ok(), run.status.detail);
    CHECK(run.result.mesh_stats.closed);
    const Diagnosis d = diagnose_run(run);
    const auto& gen = d.per_generation;
    REQUIRE(gen.size() == 11);
    for (int g = 0; g <= 4; ++g)
      CHECK(gen[size_t(g)].branches_detected_count == gen[size_t(g)].branch_count);
    CHECK(gen[5].branches_detected >= 0.95);
    CHECK(gen[6].branches_detected >= 0.88);
    CHECK(gen[7].branches_detected >= 0.36);
    CHECK(d.score.tree_length_detected >= 0.45);
    CHECK(d.score.branches_detected >= 0.20);
    CHECK(d.score.leakage <= 0.02);
    CHECK(d.dice >= 0.925);
    CHECK(d.mask_volume_ml >= 0.93 * d.lumen_volume_ml);
    CHECK(d.mask_volume_ml <= 1.07 * d.lumen_volume_ml);
    // The lumen sits on the edge: median radius bias within 0.15 mm for generations 0-6 (issue
    // 10's bound; measured -0.10..+0.11 mm).
    for (int g = 0; g <= 6; ++g) {
      CAPTURE(g);
      CHECK(std::fabs(gen[size_t(g)].radius_bias_mm) <= 0.15);
    }
  }
}

TEST_CASE("without resampled slices (upsample 1, the fast mode) the tree is shallower") {
  // The paper's slices on seed 1, with the wall-face rule. Measured: generation 6 37/49,
  // generation 7 27/94, leakage 0.0005, Dice 0.936, mask 38.6 of 41.2 mL.
  ReconstructParams rp;
  rp.core.upsample = 1;
  PhantomRun run;
  run_phantom(2, &run, 1, 0, rp);
  REQUIRE_MESSAGE(run.status.ok(), run.status.detail);
  const Diagnosis d = diagnose_run(run);
  const auto& gen = d.per_generation;
  for (int g = 0; g <= 4; ++g)
    CHECK(gen[size_t(g)].branches_detected_count == gen[size_t(g)].branch_count);
  CHECK(gen[5].branches_detected >= 0.95);
  CHECK(gen[6].branches_detected >= 0.72);
  CHECK(gen[7].branches_detected >= 0.25);
  CHECK(d.score.leakage <= 0.02);
  CHECK(d.dice >= 0.925);
}

TEST_CASE("at a routine 1 x 1 x 1.25 mm protocol generations 0 to 4 are recovered") {
  // Measured with the defaults on seeds 1-3 (session 8, slices resampled x1.3): generation 5
  // 0.63, 0.80, 0.69 (0.59, 0.67, 0.66 without), generation 6 0.22, 0.17, 0.15, leakage 0.004,
  // 0.011, 0.015, Dice 0.903, 0.891, 0.883. The target of 0.95 for generations 0-5 is not
  // reached at this resolution.
  PhantomRun run;
  run_phantom(2, &run, 1, 1.0);
  REQUIRE_MESSAGE(run.status.ok(), run.status.detail);
  const Diagnosis d = diagnose_run(run);
  const auto& gen = d.per_generation;
  for (int g = 0; g <= 3; ++g)
    CHECK(gen[size_t(g)].branches_detected_count == gen[size_t(g)].branch_count);
  CHECK(gen[4].branches_detected >= 0.90);
  CHECK(gen[5].branches_detected >= 0.55);
  CHECK(d.score.leakage <= 0.02);
  CHECK(d.dice >= 0.885);  // 0.894 with the surface offset (0.884 without)
}

TEST_CASE("one and two threads give the same mesh on the phantom") {
  PhantomRun one, two;
  run_phantom(1, &one, 1, 1.25);
  run_phantom(2, &two, 1, 1.25);
  REQUIRE(one.status.ok());
  REQUIRE(two.status.ok());
  CHECK(one.result.mesh.triangle_count() > 1000);
  CHECK(one.result.mesh.vertices == two.result.mesh.vertices);
  CHECK(one.result.mesh.triangles == two.result.mesh.triangles);
}

TEST_CASE("cancelling from the progress callback stops the pipeline with cancelled") {
  PhantomParams pp;
  pp.dims[0] = pp.dims[1] = pp.dims[2] = 48;
  pp.spacing[0] = pp.spacing[1] = pp.spacing[2] = 4.0;
  airtree_test::MemoryVolume v;
  VolumeGeometry g;
  PhantomTruth truth;
  REQUIRE(make_phantom(pp, &v.voxels, &g, &truth).ok());
  v.attach(g);
  int calls = 0;
  Progress p;
  p.user = &calls;
  p.fn = [](void* user, Stage stage, uint64_t, uint64_t) {
    ++*static_cast<int*>(user);
    return stage != Stage::kFilter;  // stop when filtering starts
  };
  ReconstructResult r;
  Status s = reconstruct(v.view, ReconstructParams{}, airtree_test::exec_with(0, 1, p), &r);
  CHECK(s.code == StatusCode::kCancelled);
  CHECK(calls > 0);
  CHECK(r.mesh.triangle_count() == 0);
}

TEST_CASE("a constant volume has no airway") {
  VolumeGeometry g;
  g.dims[0] = g.dims[1] = g.dims[2] = 24;
  airtree_test::MemoryVolume v;
  v.voxels.assign(size_t(g.voxel_count()), int16_t(40));
  v.attach(g);
  ReconstructResult r;
  Status s = reconstruct(v.view, ReconstructParams{}, Execution{}, &r);
  CHECK(s.code == StatusCode::kNoAirway);
  CHECK(s.detail.find("core points") != std::string::npos);
}

TEST_CASE("a memory limit below the estimate of a stage stops before the stage runs") {
  PhantomParams pp;
  airtree_test::MemoryVolume v;
  VolumeGeometry g;
  PhantomTruth truth;
  REQUIRE(make_phantom(pp, &v.voxels, &g, &truth).ok());
  v.attach(g);
  Execution ex;
  ex.memory_limit_bytes = uint64_t(8) << 20;  // below the wall points' estimate
  ReconstructResult r;
  Status s = reconstruct(v.view, ReconstructParams{}, ex, &r);
  CHECK(s.code == StatusCode::kLimitExceeded);
  CHECK(s.detail.find("memory limit of 8 MB") != std::string::npos);
}
