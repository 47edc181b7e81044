// End to end on the real LIDC-IDRI-0001 series (../shared/data): the reconstruction must cover the
// labelled trachea, stay inside the lungs and trachea, and reach the lobar bronchi. Labels: an
// automatic multi-organ segmentation on the same grid (16 = trachea, 10..14 = lung lobes).
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "airtree/io/volume_file.h"
#include "airtree/pipeline.h"
#include "airtree/rasterize.h"
#include "e2e_util.h"
#include "test_util.h"

using namespace airtree;

namespace {

constexpr int kTrachea = 16;
bool is_lung(int label) { return label >= 10 && label <= 14; }

// Label at the world position of ijk voxel (i, j, k) of the CT grid; 0 outside the label grid.
int label_at(const VolumeView& labels, const VolumeGeometry& ct, int64_t i, int64_t j, int64_t k) {
  const double ijk[3] = {double(i), double(j), double(k)};
  double w[3], l[3];
  ct.index_to_world(ijk, w);
  if (!labels.geometry.world_to_index(w, l)) return 0;
  int64_t li[3];
  for (int a = 0; a < 3; ++a) {
    li[a] = int64_t(std::llround(l[a]));
    if (li[a] < 0 || li[a] >= labels.geometry.dims[a]) return 0;
  }
  return int(labels.hu(li[0], li[1], li[2]));
}

}  // namespace

TEST_CASE(
    "LIDC-IDRI-0001: the mesh covers the trachea, stays in the airways and reaches lobar bronchi") {
  AIRTREE_REQUIRE_SHARED(dicom, "lidc-idri-0001/dicom");
  AIRTREE_REQUIRE_SHARED(labels_path, "lidc-idri-0001/labels.nii.gz");
  io::VolumeFile ct, labels;
  REQUIRE(io::open_volume(dicom, io::ReadOptions{}, &ct).ok());
  REQUIRE(io::open_volume(labels_path, io::ReadOptions{}, &labels).ok());
  const VolumeGeometry& g = ct.view().geometry;

  ReconstructResult r;
  Status s = reconstruct(ct.view(), ReconstructParams{}, Execution{}, &r);
  REQUIRE_MESSAGE(s.ok(), s.detail);
  std::vector<uint8_t> mask;
  REQUIRE(rasterize_mesh(r.mesh, g, &mask).ok());

  const int64_t nx = g.dims[0], ny = g.dims[1], nz = g.dims[2];
  auto at = [&](int64_t i, int64_t j, int64_t k) { return size_t(i + nx * (j + ny * k)); };
  std::vector<uint8_t> lab(mask.size());
  for (int64_t k = 0; k < nz; ++k)
    for (int64_t j = 0; j < ny; ++j)
      for (int64_t i = 0; i < nx; ++i)
        lab[at(i, j, k)] = uint8_t(label_at(labels.view(), g, i, j, k));

  // Allowed region: lungs and trachea labels dilated by 6 voxels in-plane (4.2 mm) and 2 slices
  // (5 mm): the lobe labels leave the intrapulmonary bronchi out as holes, and the main bronchi
  // run between the trachea label and the lungs. Above the top of the trachea label the trachea
  // is unlabelled (it goes on to the last slice), so only slices up to it are checked.
  std::vector<uint8_t> allowed(mask.size());
  int64_t k_top = -1;
  for (size_t v = 0; v < mask.size(); ++v) {
    allowed[v] = lab[v] == kTrachea || is_lung(lab[v]);
    if (lab[v] == kTrachea) k_top = std::max<int64_t>(k_top, int64_t(v / size_t(nx * ny)));
  }
  const int64_t dims[3] = {nx, ny, nz};
  auto dilate = [&](int axis, int64_t r) { airtree_test::dilate_axis(&allowed, dims, axis, r); };
  dilate(0, 6);
  dilate(1, 6);
  dilate(2, 2);

  // Trachea: share of its voxels inside the mask dilated by one voxel (26-neighbourhood).
  int64_t trachea = 0, trachea_covered = 0;
  int64_t checked = 0, outside = 0;
  int64_t lobe_voxels[5] = {0, 0, 0, 0, 0};
  for (int64_t k = 0; k < nz; ++k)
    for (int64_t j = 0; j < ny; ++j)
      for (int64_t i = 0; i < nx; ++i) {
        const size_t v = at(i, j, k);
        if (lab[v] == kTrachea) {
          ++trachea;
          bool hit = false;
          for (int64_t dk = -1; dk <= 1 && !hit; ++dk)
            for (int64_t dj = -1; dj <= 1 && !hit; ++dj)
              for (int64_t di = -1; di <= 1 && !hit; ++di) {
                const int64_t a = i + di, b = j + dj, c = k + dk;
                if (a >= 0 && b >= 0 && c >= 0 && a < nx && b < ny && c < nz && mask[at(a, b, c)])
                  hit = true;
              }
          trachea_covered += hit;
        }
        if (!mask[v]) continue;
        if (is_lung(lab[v])) ++lobe_voxels[lab[v] - 10];
        if (k > k_top) continue;
        ++checked;
        outside += !allowed[v];
      }
  const int64_t mask_count = checked;
  const double coverage = trachea ? double(trachea_covered) / double(trachea) : 0;
  const double outside_share = mask_count ? double(outside) / double(mask_count) : 1;
  int lobes_reached = 0;
  for (int64_t n : lobe_voxels) lobes_reached += n >= 20;
  MESSAGE("trachea voxels " << trachea << ", covered " << coverage << "; mask voxels " << mask_count
                            << ", outside lungs and trachea " << outside << " (" << outside_share
                            << "); lobes reached " << lobes_reached << "; volume "
                            << r.mesh_stats.volume_ml << " mL");
  REQUIRE(trachea > 1000);
  CHECK(coverage >= 0.90);
  CHECK(outside_share <= 0.02);
  CHECK(lobes_reached >= 4);
  CHECK(r.mesh_stats.closed);
  CHECK(r.mesh_stats.manifold);
  // A leak into a lung shows as volume: the tree is about 33 mL, the paper's rules alone give
  // 6580 mL, and the two parenchyma blobs the cavity rule of the carving removes add 3.6 mL.
  CHECK(r.mesh_stats.volume_ml < 45);
}
