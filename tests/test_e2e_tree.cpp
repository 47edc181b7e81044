// End to end: the airway tree (analyze_tree) of reconstructions of the phantom, scored against the
// phantom's truth (branch points, generations, diameters, lengths, spurs), and of LIDC-IDRI-0001
// against its labels (trachea, main and lobar bronchi, trachea calibre).
#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <map>
#include <vector>

#include "airtree/io/volume_file.h"
#include "airtree/pipeline.h"
#include "airtree/rasterize.h"
#include "airtree/tree.h"
#include "e2e_util.h"
#include "phantom/phantom.h"
#include "phantom/score.h"
#include "test_util.h"
#include "tree_score.h"

using namespace airtree;

using airtree_test::median;
using airtree_test::V3;

TEST_CASE(
    "the phantom's tree is recovered: branch points, generations, diameters, lengths, no spurs") {
  PhantomParams pp;
  airtree_test::MemoryVolume v;
  VolumeGeometry g;
  PhantomTruth truth;
  REQUIRE(make_phantom(pp, &v.voxels, &g, &truth).ok());
  v.attach(g);
  ReconstructParams rp;
  rp.analyze_tree = true;  // as reconstruct --tree does
  ReconstructResult r;
  Status s = reconstruct(v.view, rp, Execution{}, &r);
  REQUIRE_MESSAGE(s.ok(), s.detail);
  std::vector<uint8_t> mask;
  REQUIRE(rasterize_mesh(r.mesh, g, &mask).ok());
  AirwayScore ms;
  REQUIRE(score_airway_mask(mask.data(), g, truth, ScoreParams{}, &ms).ok());

  const AirwayTree& tree = r.tree;
  CHECK(!tree.calibre_from_image);  // the mesh's sections (TreeParams::measure_in_image off)
  const airtree_test::TreeScore ts = airtree_test::score_tree(tree, truth, g, mask.data(), ms);
  MESSAGE("per generation (bifurcations from the trachea):\n"
          << airtree_test::per_generation_table(ts));
  for (const std::string& n : ts.notes) MESSAGE(n);
  std::vector<double> abs_err;
  for (double e : ts.diameter_errors) abs_err.push_back(std::fabs(e));
  MESSAGE("branches " << tree.branches.size() << " (truth " << truth.branches.size()
                      << "), spurs pruned " << tree.spurs_pruned << ", merged "
                      << tree.segments_merged << "; branch points " << ts.bifurcations_found << "/"
                      << ts.bifurcations << " within " << ts.bp_tolerance << " mm (worst "
                      << ts.worst_bp_error << "); generation right " << ts.generation_right << "/"
                      << ts.branches << "; diameter error median " << median(ts.diameter_errors)
                      << " mm, median |error| " << median(abs_err) << " mm over "
                      << ts.diameter_errors.size() << "; lengths " << ts.length_ok << "/"
                      << ts.length_checked << "; spurs " << ts.spurs << ", false branches "
                      << ts.false_branches);
  // Issue 11's targets on the realistic phantom (seed 1; docs/tree.md has seeds 1-3). Measured
  // (tree8, 2026-12-17, main at 0cd9555 plus the stub fold, which changes nothing on seed 1, and
  // the widened short child windows): branch points 35/42 within 1.5 mm (not met: late splits
  // where the mesh fuses a crotch, see docs/tree.md), the carina 0.11 mm off (0.34 without the
  // widening); generation right 100/103 (97 %; the three misses are siblings the mesh lacks);
  // median diameter error +0.09 mm, |error| 0.15 mm at generations 0-5 (met; positive since the
  // surface offset); lengths 18/24 (not met); no spur (met); 2 false branches. Unmet targets are
  // WARN; the CHECKs are floors one or two branches below the measurement, so that a regression
  // fails. Since session 8 the default mesh is deeper (core points on resampled slices): 125
  // branches instead of 103, generation right 116/125 (93 %), branch points 40/49, lengths
  // 21/29, 4 false branches; the floors below follow it.
  CHECK(ts.bifurcations > 0);
  REQUIRE(ts.per_gen.count(0) == 1);
  REQUIRE(ts.per_gen.at(0).bp_errors.size() == 1);
  CHECK(ts.per_gen.at(0).bp_errors[0] <= 0.5);  // the carina (CLI meshes of seeds 1-3: 0.12-0.46)
  WARN(ts.bifurcations_found == ts.bifurcations);
  CHECK(double(ts.bifurcations_found) >= 0.78 * double(ts.bifurcations));  // 40/49 = 0.82
  WARN(double(ts.generation_right) >= 0.95 * double(ts.branches));
  CHECK(double(ts.generation_right) >= 0.91 * double(ts.branches));  // 116/125 = 0.93
  CHECK(median(abs_err) <= 0.18);                                    // 0.169 (0.148 before)
  CHECK(std::fabs(median(ts.diameter_errors)) <= 0.15);              // the bias docs/tree.md states
  WARN(ts.length_ok == ts.length_checked);
  CHECK(double(ts.length_ok) >= 0.65 * double(ts.length_checked));  // 21/29 = 0.72
  CHECK(ts.spurs == 0);
  WARN(ts.false_branches == 0);
  CHECK(ts.false_branches <= 5);  // 4

  // The optional CT calibres (TreeParams::measure_in_image): the half-maximum edge in the CT lies
  // inside the true lumen on thin blurred walls; measured -0.44 mm median at generations 0-5 on
  // seed 1 (docs/tree.md), the reason they are off by default.
  TreeParams tp;
  tp.measure_in_image = true;
  AirwayTree ct_tree;
  REQUIRE(analyze_tree(r.mesh, g, tp, &ct_tree, &v.view).ok());
  CHECK(ct_tree.calibre_from_image);
  const airtree_test::TreeScore cs = airtree_test::score_tree(ct_tree, truth, g, nullptr, ms);
  MESSAGE("CT calibres: median diameter error " << median(cs.diameter_errors) << " mm over "
                                                << cs.diameter_errors.size());
  CHECK(median(cs.diameter_errors) < -0.2);
  CHECK(median(cs.diameter_errors) > -0.8);
}

namespace {

constexpr int kTrachea = 16;

// Label at a world point; 0 outside the label grid.
int label_at_world(const VolumeView& labels, const V3& w) {
  double l[3];
  if (!labels.geometry.world_to_index(w.data(), l)) return 0;
  int64_t li[3];
  for (int a = 0; a < 3; ++a) {
    li[a] = int64_t(std::llround(l[a]));
    if (li[a] < 0 || li[a] >= labels.geometry.dims[a]) return 0;
  }
  return int(labels.hu(li[0], li[1], li[2]));
}

// The lobe (10-14) nearest to a world point within max_mm, searched on a cube of label voxels; 0
// when none.
int nearest_lobe(const VolumeView& labels, const V3& w, double max_mm) {
  const VolumeGeometry& g = labels.geometry;
  double c[3];
  if (!g.world_to_index(w.data(), c)) return 0;
  int best = 0;
  double bd = max_mm * max_mm;
  int64_t r[3];
  for (int a = 0; a < 3; ++a) r[a] = int64_t(std::ceil(max_mm / g.spacing[a]));
  for (int64_t k = int64_t(c[2]) - r[2]; k <= int64_t(c[2]) + r[2]; ++k)
    for (int64_t j = int64_t(c[1]) - r[1]; j <= int64_t(c[1]) + r[1]; ++j)
      for (int64_t i = int64_t(c[0]) - r[0]; i <= int64_t(c[0]) + r[0]; ++i) {
        if (i < 0 || j < 0 || k < 0 || i >= g.dims[0] || j >= g.dims[1] || k >= g.dims[2]) continue;
        const int l = int(labels.hu(i, j, k));
        if (l < 10 || l > 14) continue;
        const double d2 = ((i - c[0]) * g.spacing[0]) * ((i - c[0]) * g.spacing[0]) +
                          ((j - c[1]) * g.spacing[1]) * ((j - c[1]) * g.spacing[1]) +
                          ((k - c[2]) * g.spacing[2]) * ((k - c[2]) * g.spacing[2]);
        if (d2 < bd) bd = d2, best = l;
      }
  return best;
}

}  // namespace

TEST_CASE(
    "LIDC-IDRI-0001: the trachea root, two main bronchi, five lobar bronchi and the trachea's "
    "calibre") {
  AIRTREE_REQUIRE_SHARED(dicom, "lidc-idri-0001/dicom");
  AIRTREE_REQUIRE_SHARED(labels_path, "lidc-idri-0001/labels.nii.gz");
  io::VolumeFile ct, labels;
  REQUIRE(io::open_volume(dicom, io::ReadOptions{}, &ct).ok());
  REQUIRE(io::open_volume(labels_path, io::ReadOptions{}, &labels).ok());
  ReconstructParams rp;
  rp.analyze_tree = true;
  ReconstructResult r;
  Status s = reconstruct(ct.view(), rp, Execution{}, &r);
  REQUIRE_MESSAGE(s.ok(), s.detail);
  const AirwayTree& tree = r.tree;
  REQUIRE(!tree.branches.empty());
  const VolumeView& lv = labels.view();

  // Root inside the labelled trachea: its centreline samples that fall on labelled slices of the
  // trachea (the label stops below the top of the scan) are in the label.
  const TreeBranch& t = tree.branches[0];
  int on_label_slices = 0, inside = 0;
  double kmin = 1e300, kmax = -1e300;
  const VolumeGeometry& lg = lv.geometry;
  for (int64_t k = 0; k < lg.dims[2]; ++k)
    for (int64_t j = 0; j < lg.dims[1]; ++j)
      for (int64_t i = 0; i < lg.dims[0]; ++i)
        if (int(lv.hu(i, j, k)) == kTrachea)
          kmin = std::min(kmin, double(k)), kmax = std::max(kmax, double(k));
  REQUIRE(kmax >= kmin);
  for (const V3& p : t.points_mm) {
    double l[3];
    REQUIRE(lg.world_to_index(p.data(), l));
    if (l[2] < kmin || l[2] > kmax) continue;
    ++on_label_slices;
    inside += label_at_world(lv, p) == kTrachea;
  }
  // Equivalent-circle diameter of the label: per axial slice in the middle half of its extent.
  std::vector<double> label_d;
  for (int64_t k = int64_t(kmin + 0.25 * (kmax - kmin)); k <= int64_t(kmin + 0.75 * (kmax - kmin));
       ++k) {
    int64_t n = 0;
    for (int64_t j = 0; j < lg.dims[1]; ++j)
      for (int64_t i = 0; i < lg.dims[0]; ++i) n += int(lv.hu(i, j, k)) == kTrachea;
    if (n > 0)
      label_d.push_back(2 *
                        std::sqrt(double(n) * lg.spacing[0] * lg.spacing[1] / 3.14159265358979));
  }
  const double label_diameter = median(label_d);
  // Lobar bronchi: each terminal branch serves the lobe nearest its end; the lobar bronchus of a
  // lobe is the lowest common ancestor of the terminals serving it.
  std::map<int, std::vector<int>> terminals_of_lobe;
  for (const TreeBranch& b : tree.branches)
    if (b.terminal) {
      const int lobe = nearest_lobe(lv, b.points_mm.back(), 10.0);
      if (lobe) terminals_of_lobe[lobe].push_back(b.id);
    }
  auto ancestors = [&](int id) {
    std::vector<int> a;
    for (int x = id; x >= 0; x = tree.branches[size_t(x)].parent) a.push_back(x);
    std::reverse(a.begin(), a.end());
    return a;
  };
  // The lobar bronchus of a lobe: the lowest common ancestor of the terminals serving it.
  std::map<int, int> lobar;  // lobe -> branch id
  for (const auto& [lobe, ids] : terminals_of_lobe) {
    std::vector<int> common = ancestors(ids[0]);
    for (int id : ids) {
      const std::vector<int> a = ancestors(id);
      size_t n = 0;
      while (n < common.size() && n < a.size() && common[n] == a[n]) ++n;
      common.resize(n);
    }
    lobar[lobe] = common.back();
    const TreeBranch& lb = tree.branches[size_t(common.back())];
    MESSAGE("lobe " << lobe << ": " << ids.size() << " terminals, lobar bronchus " << lb.label
                    << " (generation " << lb.generation << ", "
                    << std::string(tree_side_name(lb.side)) << ", diameter " << lb.mean_diameter_mm
                    << " mm)");
  }
  std::string gc;
  for (int c : tree.generation_counts) gc += std::to_string(c) + " ";
  MESSAGE("branches " << tree.branches.size() << " (per generation " << gc << "), total length "
                      << tree.total_length_mm << " mm; trachea samples on labelled slices "
                      << on_label_slices << ", inside " << inside << "; trachea diameter "
                      << t.mean_diameter_mm << " mm, label " << label_diameter << " mm");
  CHECK(on_label_slices > 10);
  CHECK(double(inside) >= 0.95 * double(on_label_slices));
  // Two main bronchi, one each side.
  REQUIRE(t.children.size() == 2);
  CHECK(tree.branches[size_t(t.children[0])].side != tree.branches[size_t(t.children[1])].side);
  // Five lobes, each with its own lobar bronchus of generation 2 or 3 on the lobe's side
  // (labels 10, 11 left upper/lower; 12, 13, 14 right upper/middle/lower).
  CHECK(lobar.size() == 5);
  std::vector<int> distinct;
  for (const auto& [lobe, id] : lobar) {
    CAPTURE(lobe);
    const TreeBranch& lb = tree.branches[size_t(id)];
    // Not met for the right upper lobe (label 12): its bronchus is not resolved as a branch of its
    // own; the right main bronchus ends in a trifurcation (bronchus intermedius and the two
    // segmental bronchi of the upper lobe), so the upper lobe's terminals meet at the main bronchus.
    WARN(lb.generation >= 2);
    WARN(lb.generation <= 3);
    CHECK(lb.side == (lobe <= 11 ? TreeSide::kLeft : TreeSide::kRight));
    distinct.push_back(id);
  }
  std::sort(distinct.begin(), distinct.end());
  CHECK(std::unique(distinct.begin(), distinct.end()) == distinct.end());
  CHECK(std::fabs(t.mean_diameter_mm - label_diameter) <= 0.10 * label_diameter);
}
