// End to end on the bundled crop of LIDC-IDRI-0001 (tests/data, committed): the README's main job.
#include <doctest/doctest.h>

#include <algorithm>
#include <string>
#include <vector>

#include "airtree/io/volume_file.h"
#include "airtree/pipeline.h"
#include "airtree/rasterize.h"
#include "test_util.h"

using namespace airtree;

TEST_CASE("the bundled CT crop reconstructs a closed airway mesh covering its trachea label") {
  io::VolumeFile ct, labels;
  REQUIRE(io::open_volume(airtree_test::test_data("lidc0001_crop.nii.gz"), io::ReadOptions{}, &ct)
              .ok());
  REQUIRE(io::open_volume(airtree_test::test_data("lidc0001_crop_labels.nii.gz"), io::ReadOptions{},
                          &labels)
              .ok());
  const VolumeGeometry& g = ct.view().geometry;
  REQUIRE(labels.view().geometry.voxel_count() == g.voxel_count());
  ReconstructResult r;
  Status s = reconstruct(ct.view(), ReconstructParams{}, Execution{}, &r);
  REQUIRE_MESSAGE(s.ok(), s.detail);
  CHECK(r.mesh_stats.closed);
  CHECK(r.mesh_stats.manifold);  // the touching pieces are split (manifold.h)
  std::vector<uint8_t> mask;
  REQUIRE(rasterize_mesh(r.mesh, g, &mask).ok());
  int64_t trachea = 0, covered = 0, in_other_organ = 0, mask_count = 0;
  const VolumeView& lv = labels.view();
  for (int64_t k = 0; k < g.dims[2]; ++k)
    for (int64_t j = 0; j < g.dims[1]; ++j)
      for (int64_t i = 0; i < g.dims[0]; ++i) {
        const size_t v = size_t(i + g.dims[0] * (j + g.dims[1] * k));
        const int l = int(lv.hu(i, j, k));
        // 0 is unlabelled: the lobe labels leave the intrapulmonary bronchi out as holes.
        const bool other_organ = l != 0 && l != 16 && !(l >= 10 && l <= 14);
        if (l == 16) ++trachea, covered += mask[v] != 0;
        if (mask[v]) ++mask_count, in_other_organ += other_organ;
      }
  MESSAGE("trachea label covered " << double(covered) / double(trachea) << ", mask in other organs "
                                   << double(in_other_organ) / double(mask_count) << ", "
                                   << r.mesh_stats.volume_ml << " mL");
  CHECK(double(covered) / double(trachea) >= 0.85);
  CHECK(double(in_other_organ) / double(mask_count) <= 0.01);
  // An adult trachea and main and lobar bronchi hold some 20 to 60 mL; a leak into a lung is
  // hundreds.
  CHECK(r.mesh_stats.volume_ml > 15);
  CHECK(r.mesh_stats.volume_ml < 60);
}

TEST_CASE(
    "unmapping the voxels in volume_done changes nothing: the pipeline never reads them again") {
  const std::string path = airtree_test::test_data("lidc0001_crop.nii.gz");
  io::VolumeFile a, b;
  REQUIRE(io::open_volume(path, io::ReadOptions{}, &a).ok());
  REQUIRE(io::open_volume(path, io::ReadOptions{}, &b).ok());
  ReconstructResult ra, rb;
  REQUIRE(reconstruct(a.view(), ReconstructParams{}, Execution{}, &ra).ok());
  struct Host {
    io::VolumeFile* file;
    int calls = 0;
  } host{&b};
  ReconstructParams p;
  p.volume_done = [](void* u) {
    Host* h = static_cast<Host*>(u);
    ++h->calls;
    h->file->release_voxels();  // a later voxel read would now fault
  };
  p.volume_done_user = &host;
  REQUIRE(reconstruct(b.view(), p, Execution{}, &rb).ok());
  CHECK(host.calls == 1);
  CHECK_FALSE(b.has_voxels());
  CHECK(b.view().geometry.voxel_count() == a.view().geometry.voxel_count());
  CHECK(ra.mesh.vertices == rb.mesh.vertices);
  CHECK(ra.mesh.triangles == rb.mesh.triangles);
}

TEST_CASE("the enclosed volume varies by under 3 % from seed to seed (issue 16)") {
  io::VolumeFile ct;
  REQUIRE(io::open_volume(airtree_test::test_data("lidc0001_crop.nii.gz"), io::ReadOptions{}, &ct)
              .ok());
  // Seeds 1-5 with the paper's filter gave 31.4-34.0 mL here (8 %); the principal-axis
  // refinement of the streak search (CoreFilterParams::streak_refine) brings it under 3 %.
  double lo = 1e9, hi = 0;
  for (uint64_t seed : {1u, 2u, 3u, 4u, 5u}) {
    ReconstructResult r;
    REQUIRE(reconstruct(ct.view(), ReconstructParams{}, airtree_test::exec_with(0, seed), &r).ok());
    lo = std::min(lo, r.mesh_stats.volume_ml);
    hi = std::max(hi, r.mesh_stats.volume_ml);
  }
  const double range = (hi - lo) / (0.5 * (hi + lo));
  MESSAGE("seeds 1-5: " << lo << " .. " << hi << " mL, range " << 100 * range << " %");
  CHECK(range < 0.03);
}
