// End to end on the synthetic phantom: reconstruct, scan-convert, score against the ground truth
// (ATM'22-style), and check determinism across thread counts.
#include <doctest/doctest.h>

#include <cstdio>
#include <vector>

#include "test_util.h"
#include "airtree/phantom.h"
#include "airtree/pipeline.h"
#include "airtree/rasterize.h"
#include "airtree/score.h"
#include "e2e_util.h"

using namespace airtree;

namespace {

struct PhantomRun {
  airtree_test::MemoryVolume volume;
  PhantomTruth truth;
  ReconstructResult result;
  Status status;
};

void run_default_phantom(int threads, PhantomRun* run, uint64_t seed = 1) {
  PhantomParams pp;
  pp.seed = seed;
  VolumeGeometry g;
  REQUIRE(make_phantom(pp, &run->volume.voxels, &g, &run->truth).ok());
  run->volume.attach(g);
  run->status = reconstruct(run->volume.view, ReconstructParams{}, airtree_test::exec_with(threads),
                            &run->result);
}

AirwayScore score_run(PhantomRun& run) {
  const VolumeGeometry& g = run.volume.view.geometry;
  std::vector<uint8_t> mask;
  REQUIRE(rasterize_mesh(run.result.mesh, g, &mask).ok());
  AirwayScore score;
  REQUIRE(score_airway_mask(mask.data(), g, run.truth, ScoreParams{}, &score).ok());
  for (const GenerationScore& gs : score.per_generation)
    MESSAGE("generation " << gs.generation << ": length " << gs.tree_length_detected << ", branches "
                          << gs.branches_detected_count << "/" << gs.branch_count);
  MESSAGE("tree length detected " << score.tree_length_detected << ", branches detected "
                                  << score.branches_detected << ", leakage " << score.leakage
                                  << ", mesh " << run.result.mesh.triangle_count() << " triangles");
  return score;
}

}  // namespace

TEST_CASE("the default phantom's airway tree is recovered with little leakage") {
  PhantomRun run;
  run_default_phantom(2, &run);
  REQUIRE_MESSAGE(run.status.ok(), run.status.detail);
  const AirwayScore score = score_run(run);
  CHECK(run.result.mesh_stats.closed);
  // Issue targets: tree length >= 0.80, branches >= 0.70, leakage <= 0.03. Measured with the
  // defaults: 0.936, 0.825, 0; generations 0-5 are complete, the misses are generation 6
  // (lumen radius 1.5-2.7 mm, 4-8 mm long). Without the half-maximum edge of the wall points
  // (WallPointParams::edge_window = 0) branches fall to 0.64; without the cavity rule of the
  // carving (CarveParams::cavity_ratio = 0) leakage is 0.012 (a pocket of parenchyma).
  CHECK(score.tree_length_detected >= 0.80);
  CHECK(score.branches_detected >= 0.70);
  CHECK(score.leakage <= 0.03);
  for (const GenerationScore& gs : score.per_generation)
    if (gs.generation <= 4) CHECK(gs.branches_detected_count == gs.branch_count);
}

TEST_CASE("the quality targets hold on phantoms of other seeds") {
  // Measured: seed 2 tree length 0.93, branches 0.80, leakage 0.003; seed 3 0.93, 0.80, 0.001.
  // Without the cavity rule of the carving (CarveParams::cavity_ratio = 0) seed 2 leaks one
  // 1.7 mL pocket of lung parenchyma walled in by vessels next to a generation-5 bronchus (ijk
  // 51,93,44; leakage 0.052): its core points pass every test of an airway, and the carving
  // joined it through a gap in the thin wall between them.
  for (uint64_t seed : {2u, 3u}) {
    CAPTURE(seed);
    PhantomRun run;
    run_default_phantom(2, &run, seed);
    REQUIRE_MESSAGE(run.status.ok(), run.status.detail);
    const AirwayScore score = score_run(run);
    CHECK(score.tree_length_detected >= 0.80);
    CHECK(score.branches_detected >= 0.70);
    CHECK(score.leakage <= 0.03);
  }
}

TEST_CASE("one and two threads give the same mesh on the phantom") {
  PhantomRun one, two;
  run_default_phantom(1, &one);
  run_default_phantom(2, &two);
  REQUIRE(one.status.ok());
  REQUIRE(two.status.ok());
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
