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
#include "airtree/phantom.h"
#include "airtree/pipeline.h"
#include "airtree/score.h"
#include "airtree/tree.h"
#include "e2e_util.h"
#include "test_util.h"

using namespace airtree;

namespace {

using V3 = std::array<double, 3>;
double dist(const V3& a, const V3& b) { return std::sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) + (a[2] - b[2]) * (a[2] - b[2])); }
double seg_dist(const V3& p, const V3& a, const V3& b) {
  V3 ab{b[0] - a[0], b[1] - a[1], b[2] - a[2]}, ap{p[0] - a[0], p[1] - a[1], p[2] - a[2]};
  const double l2 = ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2];
  double t = l2 > 0 ? (ab[0] * ap[0] + ab[1] * ap[1] + ab[2] * ap[2]) / l2 : 0;
  t = std::clamp(t, 0.0, 1.0);
  return dist(p, V3{a[0] + t * ab[0], a[1] + t * ab[1], a[2] + t * ab[2]});
}
double polyline_dist(const V3& p, const std::vector<V3>& c) {
  double d = 1e300;
  for (size_t i = 1; i < c.size(); ++i) d = std::min(d, seg_dist(p, c[i - 1], c[i]));
  return c.size() == 1 ? dist(p, c[0]) : d;
}
double polyline_length(const std::vector<V3>& c) {
  double l = 0;
  for (size_t i = 1; i < c.size(); ++i) l += dist(c[i - 1], c[i]);
  return l;
}
V3 point_at_share(const std::vector<V3>& c, double share) {
  const double target = share * polyline_length(c);
  double at = 0;
  for (size_t i = 1; i < c.size(); ++i) {
    const double l = dist(c[i - 1], c[i]);
    if (at + l >= target && l > 0) {
      const double w = (target - at) / l;
      return {c[i - 1][0] + w * (c[i][0] - c[i - 1][0]), c[i - 1][1] + w * (c[i][1] - c[i - 1][1]), c[i - 1][2] + w * (c[i][2] - c[i - 1][2])};
    }
    at += l;
  }
  return c.back();
}

// The true branch a point belongs to: the one whose lumen surface is nearest (distance to the
// centreline minus radius), as score.h assigns mask voxels.
int true_branch_of(const PhantomTruth& t, const V3& p) {
  int best = -1;
  double bd = 1e300;
  for (const PhantomBranch& b : t.branches) {
    const double d = polyline_dist(p, b.centreline_mm) - b.radius_mm;
    if (d < bd) bd = d, best = b.id;
  }
  return best;
}

struct TreeScore {
  int bifurcations = 0, bifurcations_found = 0;  // true ones of generation 0-5 whose children the mesh holds
  double worst_bp_error = 0, bp_tolerance = 0;
  int branches = 0, generation_right = 0;
  std::vector<double> diameter_errors;  // detected - true, generations 0-5
  int length_checked = 0, length_ok = 0;
  int spurs = 0, false_branches = 0;
};

TreeScore score_tree(const AirwayTree& tree, const PhantomTruth& truth, const VolumeGeometry& g,
                     const AirwayScore& mask_score) {
  TreeScore s;
  s.bp_tolerance = std::max({1.5, g.spacing[0], g.spacing[1], g.spacing[2]});
  std::vector<V3> detected_bps;
  for (const TreeBranch& b : tree.branches)
    if (!b.children.empty()) detected_bps.push_back(b.points_mm.back());
  // Branch points: true bifurcations with a parent of generation 0-5 whose children are all
  // reconstructed by the mesh (a branch point cannot be found where the mesh lacks a child).
  std::vector<std::vector<int>> kids(truth.branches.size());
  for (const PhantomBranch& b : truth.branches)
    if (b.parent >= 0) kids[size_t(b.parent)].push_back(b.id);
  for (const PhantomBranch& b : truth.branches) {
    if (b.generation > 5 || kids[size_t(b.id)].size() < 2) continue;
    bool all = true;
    for (int k : kids[size_t(b.id)]) all &= mask_score.branch_inside_share[size_t(k)] >= 0.8;
    if (!all) continue;
    ++s.bifurcations;
    double best = 1e300;
    for (const V3& d : detected_bps) best = std::min(best, dist(d, b.centreline_mm.back()));
    if (best <= s.bp_tolerance) ++s.bifurcations_found;
    else MESSAGE("branch point of true branch " << b.id << " (generation " << b.generation << ") missed by " << best << " mm");
    s.worst_bp_error = std::max(s.worst_bp_error, best);
  }
  // Generations, diameters, lengths: each detected branch is matched to the true branch holding
  // its midpoint.
  std::map<int, int> matched_count;
  std::vector<int> match(tree.branches.size());
  for (const TreeBranch& b : tree.branches) {
    const V3 mid = point_at_share(b.points_mm, 0.5);
    const int t = true_branch_of(truth, mid);
    match[size_t(b.id)] = t;
    const PhantomBranch& tb = truth.branches[size_t(t)];
    ++matched_count[t];
    if (polyline_dist(mid, tb.centreline_mm) > tb.radius_mm) ++s.false_branches;
    ++s.branches;
    if (b.generation == tb.generation) ++s.generation_right;
    else MESSAGE("branch " << b.id << " (" << b.label << ") generation " << b.generation << ", true " << tb.generation << " (true id " << t << ")");
    if (tb.generation <= 5 && std::isfinite(b.mean_diameter_mm)) s.diameter_errors.push_back(b.mean_diameter_mm - 2 * tb.radius_mm);
    // Spur: a terminal branch shorter than its parent's lumen radius.
    if (b.terminal && b.parent >= 0 && b.length_mm < 0.5 * tree.branches[size_t(b.parent)].mean_diameter_mm) ++s.spurs;
  }
  for (const TreeBranch& b : tree.branches) {
    const PhantomBranch& tb = truth.branches[size_t(match[size_t(b.id)])];
    const double tl = polyline_length(tb.centreline_mm);
    // Lengths of branches matched one to one, longer than three diameters, ending where the true
    // one ends (a terminal branch whose children the mesh lacks runs on into them).
    if (matched_count[tb.id] != 1 || tl <= 6 * tb.radius_mm) continue;
    if (b.terminal != kids[size_t(tb.id)].empty()) continue;
    ++s.length_checked;
    const double err = (b.length_mm - tl) / tl;
    if (std::fabs(err) <= 0.10) ++s.length_ok;
    MESSAGE("length of " << b.label << ": " << b.length_mm << " mm, true " << tl << " mm (" << 100 * err << " %)");
  }
  return s;
}

double median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

}  // namespace

TEST_CASE("the phantom's tree is recovered: branch points, generations, diameters, lengths, no spurs") {
  PhantomParams pp;
  airtree_test::MemoryVolume v;
  VolumeGeometry g;
  PhantomTruth truth;
  REQUIRE(make_phantom(pp, &v.voxels, &g, &truth).ok());
  v.attach(g);
  ReconstructResult r;
  Status s = reconstruct(v.view, ReconstructParams{}, Progress{}, &r);
  REQUIRE_MESSAGE(s.ok(), s.detail);
  std::vector<uint8_t> mask;
  REQUIRE(rasterize_mesh(r.mesh, g, &mask).ok());
  AirwayScore ms;
  REQUIRE(score_airway_mask(mask.data(), g, truth, ScoreParams{}, &ms).ok());

  AirwayTree tree;
  TreeParams tp; if (getenv("BIN")) tp.bin_mm = atof(getenv("BIN"));
  s = analyze_tree(r.mesh, g, tp, &tree);
  REQUIRE_MESSAGE(s.ok(), s.detail);
#include "/tmp/tt/dbg.inc"
  const TreeScore ts = score_tree(tree, truth, g, ms);
  std::vector<double> abs_err;
  for (double e : ts.diameter_errors) abs_err.push_back(std::fabs(e));
  MESSAGE("branches " << tree.branches.size() << " (truth " << truth.branches.size() << "), spurs pruned "
          << tree.spurs_pruned << ", merged " << tree.segments_merged << "; branch points " << ts.bifurcations_found
          << "/" << ts.bifurcations << " within " << ts.bp_tolerance << " mm (worst " << ts.worst_bp_error
          << "); generation right " << ts.generation_right << "/" << ts.branches << "; diameter error median "
          << median(ts.diameter_errors) << " mm, median |error| " << median(abs_err) << " mm over "
          << ts.diameter_errors.size() << "; lengths " << ts.length_ok << "/" << ts.length_checked
          << "; spurs " << ts.spurs << ", false branches " << ts.false_branches);
  CHECK(ts.bifurcations > 0);
  CHECK(ts.bifurcations_found == ts.bifurcations);
  CHECK(double(ts.generation_right) >= 0.95 * double(ts.branches));
  CHECK(median(abs_err) <= 0.3);
  CHECK(ts.length_ok == ts.length_checked);
  CHECK(ts.spurs == 0);
  CHECK(ts.false_branches == 0);
}
