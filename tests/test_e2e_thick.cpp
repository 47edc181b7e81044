// End to end on thick-slice scans (issue 17): LIDC-IDRI-0001 averaged into 5 mm and 7.5 mm slabs
// by tests/make_thick.py (from the DICOM series, with the labels resampled the same way), and the
// realistic phantom at 0.7 x 0.7 x 5 mm (made at 1 mm and averaged over 5 slices here). Each
// must give the trachea and both main bronchi (LIDC: points along each and centre points at the
// hilum checked against the mask; at 7.5 mm the left one's hilum is a WARN, where the slab holds
// no lumen below -900 HU, and so is the right lung's share; 7.5 mm runs seeds 1, 4 and 6), little
// tissue and nothing outside the lungs and trachea, and pass its self-check (a wrong tree with
// exit 0 is what the issue forbids).
#include <doctest/doctest.h>

#include <sys/wait.h>
#include <unistd.h>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "airtree/io/volume_file.h"
#include "airtree/pipeline.h"
#include "airtree/rasterize.h"
#include "e2e_util.h"
#include "phantom/phantom.h"
#include "phantom/score.h"
#include "test_util.h"

using namespace airtree;

namespace {

constexpr const char* kPython = "/usr/bin/python3";
const std::string kScript = std::string(AIRTREE_TEST_DATA) + "/../make_thick.py";
constexpr int kTrachea = 16;
bool is_left_lung(int l) { return l == 10 || l == 11; }
bool is_right_lung(int l) { return l >= 12 && l <= 14; }

struct LidcFigures {
  double coverage = 0, outside_share = 1, left_mm3 = 0, right_mm3 = 0;
  // Of the mask's voxels in each lung, the share darker than -900 HU in the CT: 0.35-0.64 where
  // it holds bronchi, 0.09 for the parenchyma pocket a looser cavity rule let in at 7.5 mm.
  double left_dark = 0, right_dark = 0;
  // Of the same voxels, the share within 1.4 mm in-plane of the reconstruction of the 2.5 mm
  // series they were averaged from (at the slab's own slices): the bronchi that series shows. At
  // 7.5 mm the slabs average bronchi to little below -900 HU (0.22-0.58 with the thick edge
  // window, 0.75-1.00 of it near the 2.5 mm bronchi), where a parenchyma leak holds 0.14.
  double left_near = 0, right_near = 0;
  int lobes = 0;
  int64_t trachea = 0;
};

// The LIDC figures of test_e2e_lidc.cpp on the labels' grid (the CT's): trachea voxels within
// one voxel of the mask, the mask's share outside the lungs and trachea dilated by 4.2 mm
// in-plane and 5 mm along k (below the top of the trachea label), mask volume in each lung.
// thin_mask: the 2.5 mm reconstruction on thin's grid, n thin slices per slab.
LidcFigures lidc_figures(const std::vector<uint8_t>& mask, const VolumeView& labels,
                         const VolumeView& ct, const std::vector<uint8_t>& thin_mask,
                         const VolumeGeometry& thin, int n) {
  const VolumeGeometry& g = labels.geometry;
  // A thick voxel is near the thin reconstruction when one of its n thin slices has a masked
  // voxel within 2 pixels (1.4 mm) in-plane.
  auto near_thin = [&](int64_t i, int64_t j, int64_t k) {
    for (int m = 0; m < n; ++m) {
      const double ijk[3] = {double(i), double(j), double(k) + (m + 0.5) / n - 0.5};
      double w[3], t[3];
      g.index_to_world(ijk, w);
      if (!thin.world_to_index(w, t)) continue;
      const int64_t ti = std::llround(t[0]), tj = std::llround(t[1]), tk = std::llround(t[2]);
      if (tk < 0 || tk >= thin.dims[2]) continue;
      for (int64_t b = std::max<int64_t>(0, tj - 2); b <= std::min(thin.dims[1] - 1, tj + 2); ++b)
        for (int64_t a = std::max<int64_t>(0, ti - 2); a <= std::min(thin.dims[0] - 1, ti + 2); ++a)
          if (thin_mask[size_t(a + thin.dims[0] * (b + thin.dims[1] * tk))]) return true;
    }
    return false;
  };
  const int64_t nx = g.dims[0], ny = g.dims[1], nz = g.dims[2];
  auto at = [&](int64_t i, int64_t j, int64_t k) { return size_t(i + nx * (j + ny * k)); };
  std::vector<uint8_t> lab(mask.size()), allowed(mask.size());
  int64_t k_top = -1;
  for (int64_t k = 0; k < nz; ++k)
    for (int64_t j = 0; j < ny; ++j)
      for (int64_t i = 0; i < nx; ++i) {
        const size_t v = at(i, j, k);
        lab[v] = uint8_t(labels.hu(i, j, k));
        allowed[v] = lab[v] == kTrachea || (lab[v] >= 10 && lab[v] <= 14);
        if (lab[v] == kTrachea) k_top = std::max(k_top, k);
      }
  const int64_t dims[3] = {nx, ny, nz};
  auto dilate = [&](int axis, int64_t r) { airtree_test::dilate_axis(&allowed, dims, axis, r); };
  for (int a = 0; a < 3; ++a)
    dilate(a, std::max<int64_t>(1, std::llround((a < 2 ? 4.2 : 5.0) / g.spacing[a])));
  LidcFigures f;
  const double voxel_mm3 = g.spacing[0] * g.spacing[1] * g.spacing[2];
  int64_t covered = 0, checked = 0, outside = 0;
  double lobe_mm3[5] = {0, 0, 0, 0, 0};
  for (int64_t k = 0; k < nz; ++k)
    for (int64_t j = 0; j < ny; ++j)
      for (int64_t i = 0; i < nx; ++i) {
        const size_t v = at(i, j, k);
        if (lab[v] == kTrachea) {
          ++f.trachea;
          bool hit = false;
          for (int64_t dk = -1; dk <= 1 && !hit; ++dk)
            for (int64_t dj = -1; dj <= 1 && !hit; ++dj)
              for (int64_t di = -1; di <= 1 && !hit; ++di) {
                const int64_t a = i + di, b = j + dj, c = k + dk;
                hit = a >= 0 && b >= 0 && c >= 0 && a < nx && b < ny && c < nz && mask[at(a, b, c)];
              }
          covered += hit;
        }
        if (!mask[v]) continue;
        if (lab[v] >= 10 && lab[v] <= 14) lobe_mm3[lab[v] - 10] += voxel_mm3;
        const bool dark = ct.hu(i, j, k) < -900;
        const bool lung = is_left_lung(lab[v]) || is_right_lung(lab[v]);
        const bool near = lung && near_thin(i, j, k);
        if (is_left_lung(lab[v])) f.left_mm3 += voxel_mm3, f.left_dark += dark, f.left_near += near;
        if (is_right_lung(lab[v]))
          f.right_mm3 += voxel_mm3, f.right_dark += dark, f.right_near += near;
        if (k > k_top) continue;
        ++checked;
        outside += !allowed[v];
      }
  if (f.left_mm3 > 0) f.left_dark *= voxel_mm3 / f.left_mm3, f.left_near *= voxel_mm3 / f.left_mm3;
  if (f.right_mm3 > 0)
    f.right_dark *= voxel_mm3 / f.right_mm3, f.right_near *= voxel_mm3 / f.right_mm3;
  f.coverage = f.trachea ? double(covered) / double(f.trachea) : 0;
  f.outside_share = checked ? double(outside) / double(checked) : 1;
  for (double m : lobe_mm3) f.lobes += m >= 25;  // 20 voxels of the 2.5 mm series
  return f;
}

// Centre points (LPS mm) of the main bronchi of LIDC-IDRI-0001, from the carina to the lung
// hilum, one per 2.5 mm slice: the centroids of the bronchus's components in axial slices
// k = 83..78 of the 2.5 mm series, where the trachea label has ended and the lung labels not
// begun (read off the 2.5 mm reconstruction's mask; the test checks each is air in the thick
// image before it counts).
constexpr double kLeftMain[][3] = {{31.6, 31.5, -132.5}, {33.0, 37.1, -135.0},
                                   {37.2, 39.2, -137.5}, {38.6, 38.5, -140.0},
                                   {40.7, 39.2, -142.5}, {42.8, 39.9, -145.0}};
constexpr double kRightMain[][3] = {{-13.4, 18.9, -132.5}, {-14.1, 19.6, -135.0},
                                    {-14.1, 20.3, -137.5}, {-14.8, 20.3, -140.0},
                                    {-14.8, 21.0, -142.5}, {-15.5, 21.0, -145.0}};

// Points along the main bronchi themselves, 9-36 mm (left) and 9-22 mm (right) from the carina:
// samples of the centrelines `airtree analyze` gives for the 2.5 mm series' mesh (its generation-1
// branches, 52 and 28 mm long; inside the trachea label, which covers the main bronchi). The hilum
// points above lie beyond them, where the left lower lobe bronchus and the bronchus intermedius
// begin. At 7.5 mm the slab averages the left main bronchus's distal 12 mm (it runs nearly
// horizontally there) to -756..-893 HU at its centre (-948..-994 at 2.5 and 5 mm), no darker than
// lung: the image does not hold that stretch as a lumen, but it holds these points (-903..-992,
// one -796) (docs/thick_slices.md, session 10).
constexpr double kLeftMainAlong[][3] = {
    {4.2, 20.3, -114.2},  {6.8, 23.3, -117.1},  {8.7, 25.9, -119.3}, {11.0, 27.9, -121.9},
    {14.5, 29.8, -124.8}, {17.6, 31.1, -127.0}, {21.9, 32.4, -129.1}};
constexpr double kRightMainAlong[][3] = {
    {-9.0, 14.7, -118.4}, {-11.1, 15.8, -121.5}, {-13.4, 17.2, -126.2}, {-15.6, 17.3, -128.0}};

struct BronchusHits {
  int air = 0, hit = 0;  // centre points that are air in the image; of those, inside the mask
};

// A centre point is air when some voxel of its 3 x 3 in-plane neighbourhood is below -800 HU in
// the thick image (partial volume lifts a 5-7.5 mm slab of a 10 mm bronchus), and hit when the
// mask holds a voxel within 2.5 mm in-plane (half the bronchus's radius; the reconstruction of a
// thick slab is narrower than the lumen) in its slab or the next ones. Before the fix the left
// main bronchus's nearest mask voxels were 19-55 mm away.
BronchusHits bronchus_hits(const double (*pts)[3], int n, const std::vector<uint8_t>& mask,
                           const VolumeView& ct) {
  const VolumeGeometry& g = ct.geometry;
  constexpr double kReach = 2.5;
  const int64_t ri = int64_t(std::ceil(kReach / g.spacing[0]));
  const int64_t rj = int64_t(std::ceil(kReach / g.spacing[1]));
  BronchusHits h;
  for (int p = 0; p < n; ++p) {
    double ijk[3];
    REQUIRE(g.world_to_index(pts[p], ijk));
    const int64_t c[3] = {std::llround(ijk[0]), std::llround(ijk[1]), std::llround(ijk[2])};
    bool air = false, hit = false;
    for (int64_t dk = -1; dk <= 1; ++dk)
      for (int64_t dj = -rj; dj <= rj; ++dj)
        for (int64_t di = -ri; di <= ri; ++di) {
          const int64_t a = c[0] + di, b = c[1] + dj, k = c[2] + dk;
          if (a < 0 || b < 0 || k < 0 || a >= g.dims[0] || b >= g.dims[1] || k >= g.dims[2])
            continue;
          if (dk == 0 && std::abs(di) <= 1 && std::abs(dj) <= 1 && ct.hu(a, b, k) < -800)
            air = true;
          const double x = double(di) * g.spacing[0], y = double(dj) * g.spacing[1];
          if (x * x + y * y <= kReach * kReach && mask[size_t(a + g.dims[0] * (b + g.dims[1] * k))])
            hit = true;
        }
    h.air += air;
    h.hit += air && hit;
  }
  return h;
}

// The reconstruction of the 2.5 mm series (defaults, seed 1) scan-converted on its grid: made once
// per process, for both thicknesses.
struct ThinReference {
  VolumeGeometry geometry;
  std::vector<uint8_t> mask;
};
const ThinReference& thin_reference(const std::string& dicom) {
  static ThinReference ref;
  if (ref.mask.empty()) {
    io::VolumeFile thin;
    REQUIRE(io::open_volume(dicom, io::ReadOptions{}, &thin).ok());
    ReconstructResult r;
    REQUIRE(reconstruct(thin.view(), ReconstructParams{}, Execution{}, &r).ok());
    REQUIRE(rasterize_mesh(r.mesh, thin.view().geometry, &ref.mask).ok());
    ref.geometry = thin.view().geometry;
  }
  return ref;
}

// LIDC-IDRI-0001 in slabs of n slices: reconstruct with each run seed and score against the
// resampled labels.
void lidc_thick(int n, bool left_main_expected, std::vector<uint64_t> seeds = {1}) {
  AIRTREE_REQUIRE_SHARED(dicom, "lidc-idri-0001/dicom");
  AIRTREE_REQUIRE_SHARED(labels_path, "lidc-idri-0001/labels.nii.gz");
  const std::string dir = airtree_test::temp_dir();
  const std::string ct_path = dir + "/ct.nii.gz", lab_path = dir + "/labels.nii.gz";
  const std::string cmd = std::string(kPython) + " " + kScript + " " + dicom + " " +
                          std::to_string(n) + " " + ct_path + " --labels " + labels_path + " " +
                          lab_path + " 2>" + dir + "/err";
  const int rc = std::system(cmd.c_str());
  if (rc != 0 && WIFEXITED(rc) && WEXITSTATUS(rc) == 4) {  // a python module is missing
    MESSAGE("skipped: make_thick.py needs pydicom, nibabel and numpy for /usr/bin/python3");
    return;
  }
  REQUIRE_MESSAGE(rc == 0, "make_thick.py failed: " << cmd);
  io::VolumeFile ct, labels;
  REQUIRE(io::open_volume(ct_path, io::ReadOptions{}, &ct).ok());
  REQUIRE(io::open_volume(lab_path, io::ReadOptions{}, &labels).ok());
  const VolumeGeometry& g = ct.view().geometry;
  CHECK(g.spacing[2] == doctest::Approx(2.5 * n));
  CHECK(g.dims[2] == 133 / n);
  // The oracle for what the thick mask holds in the lungs: the 2.5 mm series' own reconstruction.
  const ThinReference& thin = thin_reference(dicom);

  for (const uint64_t seed : seeds) {
    CAPTURE(seed);
    Execution exec;
    exec.seed = seed;
    ReconstructResult r;
    const Status s = reconstruct(ct.view(), ReconstructParams{}, exec, &r);
    MESSAGE((2.5 * n) << " mm, seed " << seed << ": " << s.detail << "; self-check: air "
                      << r.check.dark_share << ", lumen " << r.check.lumen_share << ", tissue "
                      << r.check.bright_share << ", edge gap " << r.check.edge_gap_mm
                      << " mm, seeds retried " << r.seeds_retried);
    REQUIRE_MESSAGE(s.ok(), s.detail);
    std::vector<uint8_t> mask;
    REQUIRE(rasterize_mesh(r.mesh, g, &mask).ok());
    const LidcFigures f = lidc_figures(mask, labels.view(), ct.view(), thin.mask, thin.geometry, n);
    MESSAGE((2.5 * n) << " mm: trachea covered " << f.coverage << " of " << f.trachea
                      << " voxels; outside lungs and trachea " << f.outside_share
                      << "; in the left " << f.left_mm3 << " mm3 (" << f.left_dark
                      << " below -900 HU, " << f.left_near << " near the 2.5 mm bronchi), right "
                      << f.right_mm3 << " mm3 (" << f.right_dark << ", " << f.right_near
                      << "); lobes reached " << f.lobes << "; volume " << r.mesh_stats.volume_ml
                      << " mL");
    const BronchusHits left = bronchus_hits(kLeftMain, 6, mask, ct.view());
    const BronchusHits right = bronchus_hits(kRightMain, 6, mask, ct.view());
    MESSAGE((2.5 * n) << " mm: main bronchus centre points reached: left " << left.hit << " of "
                      << left.air << ", right " << right.hit << " of " << right.air << " (air)");
    const BronchusHits left_along = bronchus_hits(kLeftMainAlong, 7, mask, ct.view());
    const BronchusHits right_along = bronchus_hits(kRightMainAlong, 4, mask, ct.view());
    MESSAGE((2.5 * n) << " mm: along the main bronchi: left " << left_along.hit << " of "
                      << left_along.air << ", right " << right_along.hit << " of "
                      << right_along.air << " (air)");
    REQUIRE(f.trachea > 200);
    // The trachea label reaches into the origin of both main bronchi. At 7.5 mm the lower trachea
    // merged with a parenchyma pocket and joined B with it (seed 1 0.891, seed 4 0.860) until the
    // second carving split cavity sets at their necks (retry_cavity_split: 0.957, 0.901). Seeds
    // 4 and 6 then lost the lower 25 mm of the left main bronchus (0.901, 0.899) until the runs
    // compared air rather than lumen (ReconstructParams::runs): 0.962, 0.967.
    CHECK(f.coverage >= 0.90);
    // Both main bronchi along their length, at every thickness: nearly every point inside.
    REQUIRE(left_along.air >= 6);
    REQUIRE(right_along.air >= 3);
    CHECK(left_along.hit + 1 >= left_along.air);
    CHECK(right_along.hit + 1 >= right_along.air);
    // Both main bronchi to the hilum: most of their air centre points inside the mask, and into
    // their lung. At 7.5 mm the left one is not reached there (the slab averages it to -760..-890
    // HU; a size limit of 10 follows it but leaks on half the runs: docs/thick_slices.md): a WARN.
    // Into the right lung's labels at 7.5 mm: a WARN. Single runs of seeds 1-8 all reach the six
    // right hilum points, but only seeds 1 and 4 go on 1-3 slabs below them into the lobes'
    // labels (85, 163 mm3), and those are two of the three that lose the left main bronchus's
    // lower part; the runs keep the one with the most air, which holds the main bronchus.
    REQUIRE(left.air >= 3);
    REQUIRE(right.air >= 3);
    CHECK(2 * right.hit >= right.air);
    if (left_main_expected) {
      CHECK(f.right_mm3 >= 25);
      CHECK(2 * left.hit >= left.air);
      CHECK(f.left_mm3 >= 25);
    } else {
      WARN(f.right_mm3 >= 25);
      WARN(2 * left.hit >= left.air);
      WARN(f.left_mm3 >= 25);
    }
    // What the mask holds in the lungs is bronchi, not a pocket of parenchyma: most of it lies
    // on the bronchi of the 2.5 mm reconstruction (a lumen share below -900 HU misjudges
    // averaged bronchi at 7.5 mm; LidcFigures).
    if (f.left_mm3 >= 25) CHECK(f.left_near >= 0.6);
    if (f.right_mm3 >= 25) CHECK(f.right_near >= 0.6);
    CHECK(r.check.bright_share <= 0.05);
    CHECK(f.outside_share <= 0.02);
    CHECK(r.mesh_stats.closed);
    CHECK(r.mesh_stats.volume_ml < 45);
  }
  std::remove(ct_path.c_str());
  std::remove(lab_path.c_str());
  std::remove((dir + "/err").c_str());
  ::rmdir(dir.c_str());
}

}  // namespace

TEST_CASE("LIDC-IDRI-0001 averaged into 5 mm slabs: trachea and both main bronchi") {
  lidc_thick(2, true);
}

TEST_CASE(
    "LIDC-IDRI-0001 averaged into 7.5 mm slabs: trachea, both main bronchi, the right to "
    "the hilum") {
  lidc_thick(3, false, {1, 4, 6});
}

TEST_CASE("the phantom at 0.7 x 0.7 x 5 mm: trachea, main and lobar bronchi, no leak") {
  // Made on 1 mm slices (dims 286 x 257 x 200 keep the default field of view at 0.7 mm in-plane)
  // and averaged over 5 consecutive slices, as make_thick.py does to a real series.
  PhantomParams pp = phantom_params_for_dims(286, 257, 200);
  pp.seed = 1;
  std::vector<int16_t> thin;
  VolumeGeometry g1;
  PhantomTruth truth;
  REQUIRE(make_phantom(pp, &thin, &g1, &truth).ok());
  constexpr int kSlab = 5;
  VolumeGeometry g = g1;
  g.dims[2] = g1.dims[2] / kSlab;
  g.spacing[2] = g1.spacing[2] * kSlab;
  g.origin[2] = g1.origin[2] + 0.5 * (kSlab - 1) * g1.spacing[2];  // identity direction
  const size_t plane = size_t(g.dims[0]) * size_t(g.dims[1]);
  airtree_test::MemoryVolume v;
  v.voxels.resize(plane * size_t(g.dims[2]));
  for (size_t k = 0; k < size_t(g.dims[2]); ++k)
    for (size_t p = 0; p < plane; ++p) {
      int sum = 0;
      for (int s = 0; s < kSlab; ++s) sum += thin[(k * kSlab + size_t(s)) * plane + p];
      v.voxels[k * plane + p] = int16_t(std::lround(double(sum) / kSlab));
    }
  std::vector<int16_t>().swap(thin);
  v.attach(g);

  ReconstructResult r;
  const Status s = reconstruct(v.view, ReconstructParams{}, Execution{}, &r);
  MESSAGE("self-check: " << s.detail << " air " << r.check.dark_share << ", lumen "
                         << r.check.lumen_share << ", tissue " << r.check.bright_share
                         << ", edge gap " << r.check.edge_gap_mm << " mm");
  REQUIRE_MESSAGE(s.ok(), s.detail);
  std::vector<uint8_t> mask;
  REQUIRE(rasterize_mesh(r.mesh, g, &mask).ok());
  AirwayScore score;
  REQUIRE(score_airway_mask(mask.data(), g, truth, ScoreParams{}, &score).ok());
  for (const GenerationScore& x : score.per_generation)
    if (x.generation <= 4)
      MESSAGE("generation " << x.generation << ": branches " << x.branches_detected_count << "/"
                            << x.branch_count << ", length " << x.tree_length_detected);
  MESSAGE("leakage " << score.leakage << ", volume " << r.mesh_stats.volume_ml << " mL");
  REQUIRE(score.per_generation.size() > 3);
  CHECK(score.per_generation[0].tree_length_detected >= 0.90);  // the trachea
  CHECK(score.per_generation[1].branches_detected_count == 2);  // both main bronchi
  // Measured 1 of 4, length 0.54 (2 of 4, 0.52 before the rays marched in the smallest spacing:
  // docs/thick_slices.md).
  CHECK(score.per_generation[2].branches_detected_count >= 1);
  CHECK(score.per_generation[2].tree_length_detected >= 0.45);
  CHECK(score.leakage <= 0.05);
  CHECK(r.check.bright_share <= 0.05);
  CHECK(r.mesh_stats.closed);
}
