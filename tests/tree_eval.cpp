// tree_eval: scores analyze_tree() on a saved reconstruction of the phantom against its truth, per
// generation (tests/tree_score.h). A development tool for the tree stage (docs/tree.md), not a
// test: reconstruct once, then rerun the analysis in seconds.
//   airtree phantom P.nii.gz --truth T.json --seed S
//   airtree reconstruct P.nii.gz -o M.ply --space ijk
//   tree_eval M.ply P.nii.gz S [--ct] [--notes] [--branches] [--bp] [--spur-factor F]
//             [--merge-factor F] [--stub-fold-factor F] [--child-axis-min-span F]
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <string>
#include <vector>

#include "airtree/equalize.h"
#include "airtree/io/mesh_io.h"
#include "airtree/io/volume_file.h"
#include "airtree/rasterize.h"
#include "airtree/tree.h"
#include "tree_score.h"

using namespace airtree;

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(
        stderr,
        "usage: tree_eval MESH_IJK.ply CT SEED [--ct] [--notes] [--branches] [--bp] "
        "[--spur-factor F] [--merge-factor F] [--stub-fold-factor F] [--child-axis-min-span F]\n");
    return 2;
  }
  bool in_ct = false, notes = false, list = false, bps = false;
  double spur_factor = -1, merge_factor = -1, stub_fold_factor = -1, child_axis_min_span = -1;
  for (int a = 4; a < argc; ++a) {
    const std::string s = argv[a];
    if (s == "--ct") in_ct = true;
    if (s == "--notes") notes = true;
    if (s == "--branches") list = true;
    if (s == "--bp") bps = true;
    if (s == "--spur-factor" && a + 1 < argc) spur_factor = std::atof(argv[++a]);
    if (s == "--merge-factor" && a + 1 < argc) merge_factor = std::atof(argv[++a]);
    if (s == "--stub-fold-factor" && a + 1 < argc) stub_fold_factor = std::atof(argv[++a]);
    if (s == "--child-axis-min-span" && a + 1 < argc) child_axis_min_span = std::atof(argv[++a]);
  }
  TriMesh mesh;
  Status st = io::read_mesh_ply(argv[1], &mesh);
  if (!st.ok()) return std::fprintf(stderr, "tree_eval: %s\n", st.detail.c_str()), 3;
  io::VolumeFile ct;
  st = io::open_volume(argv[2], io::ReadOptions{}, &ct);
  if (!st.ok()) return std::fprintf(stderr, "tree_eval: %s\n", st.detail.c_str()), 3;
  const int64_t* dims = ct.view().geometry.dims;
  PhantomParams pp = phantom_params_for_dims(dims[0], dims[1], dims[2]);
  pp.seed = std::strtoull(argv[3], nullptr, 10);
  PhantomTruth truth;
  VolumeGeometry g;
  st = make_phantom_truth(pp, &truth, &g);
  if (!st.ok()) return std::fprintf(stderr, "tree_eval: %s\n", st.detail.c_str()), 3;
  VolumeView view = ct.view();
  std::vector<float> gains;
  st = compute_slice_gains(view, EqualizeParams{}, Execution{}, &gains);
  if (!st.ok()) return 3;
  view.slice_gain = gains.data();
  TreeParams tp;
  tp.measure_in_image = in_ct;
  if (spur_factor >= 0) tp.spur_factor = spur_factor;
  if (merge_factor >= 0) tp.merge_factor = merge_factor;
  if (stub_fold_factor >= 0) tp.stub_fold_factor = stub_fold_factor;
  if (child_axis_min_span >= 0) tp.child_axis_min_span = child_axis_min_span;
  AirwayTree tree;
  const auto t0 = std::chrono::steady_clock::now();
  const std::clock_t c0 = std::clock();
  st = analyze_tree(mesh, view.geometry, tp, &tree, &view);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double cpu = double(std::clock() - c0) / CLOCKS_PER_SEC;
  if (!st.ok()) return std::fprintf(stderr, "tree_eval: %s\n", st.detail.c_str()), 4;
  std::vector<uint8_t> mask;
  st = rasterize_mesh(mesh, g, &mask);
  if (!st.ok()) return 3;
  AirwayScore ms;
  st = score_airway_mask(mask.data(), g, truth, ScoreParams{}, &ms);
  if (!st.ok()) return 3;
  const airtree_test::TreeScore s = airtree_test::score_tree(tree, truth, g, mask.data(), ms);
  std::vector<double> abs_err;
  for (double e : s.diameter_errors) abs_err.push_back(std::fabs(e));
  std::printf("%s", airtree_test::per_generation_table(s).c_str());
  std::printf(
      "analysis %.2f s (CPU %.2f s); branches %zu, spurs pruned %zu, merged %zu; branch points "
      "%d/%d (worst "
      "%.2f); generation right %d/%d; diameter median %.3f, median |err| %.3f (gen 0-5); lengths "
      "%d/%d; spurs %d, false %d\n",
      secs, cpu, tree.branches.size(), tree.spurs_pruned, tree.segments_merged,
      s.bifurcations_found, s.bifurcations, s.worst_bp_error, s.generation_right, s.branches,
      airtree_test::median(s.diameter_errors), airtree_test::median(abs_err), s.length_ok,
      s.length_checked, s.spurs, s.false_branches);
  if (notes)
    for (const std::string& n : s.notes) std::printf("  %s\n", n.c_str());
  if (list) {
    // Every detected branch with the true branch holding its midpoint and the midpoint's distance
    // from that branch's centreline in its radii.
    std::printf("id label gen terminal length_mm mean_d_mm true_id true_d_mm mid_off_radii\n");
    for (const TreeBranch& b : tree.branches) {
      const airtree_test::V3 mid = airtree_test::point_at_share(b.points_mm, 0.5);
      const int t = airtree_test::true_branch_of(truth, mid);
      const PhantomBranch& tb = truth.branches[size_t(t)];
      std::printf("%d %s %d %d %.2f %.2f %d %.2f %.2f (%.1f %.1f %.1f)-(%.1f %.1f %.1f)\n", b.id,
                  b.label.c_str(), b.generation, int(b.terminal), b.length_mm, b.mean_diameter_mm,
                  t, 2 * tb.radius_mm,
                  airtree_test::polyline_dist(mid, tb.centreline_mm) / tb.radius_mm,
                  b.points_mm.front()[0], b.points_mm.front()[1], b.points_mm.front()[2],
                  b.points_mm.back()[0], b.points_mm.back()[1], b.points_mm.back()[2]);
    }
  }
  if (bps) {
    // Every true bifurcation of generation 0-5 with the nearest detected branch point: its offset
    // along the true parent's axis (+ = distal) and across it, in mm and parent radii.
    std::vector<std::vector<int>> kids(truth.branches.size());
    for (const PhantomBranch& b : truth.branches)
      if (b.parent >= 0) kids[size_t(b.parent)].push_back(b.id);
    std::printf("true_id gen parent_r_mm err_mm along_mm across_mm along_r children_in_mesh\n");
    for (const PhantomBranch& b : truth.branches) {
      if (kids[size_t(b.id)].size() < 2 || b.generation > 6) continue;
      const airtree_test::V3 tp = b.centreline_mm.back();
      const airtree_test::V3 tq = b.centreline_mm[b.centreline_mm.size() - 2];
      airtree_test::V3 u{tp[0] - tq[0], tp[1] - tq[1], tp[2] - tq[2]};
      const double un = std::sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
      for (double& x : u) x /= un;
      double best = 1e300;
      airtree_test::V3 bd{0, 0, 0};
      for (const TreeBranch& d : tree.branches)
        if (!d.children.empty()) {
          const double e = airtree_test::dist(d.points_mm.back(), tp);
          if (e < best) best = e, bd = d.points_mm.back();
        }
      const double along = (bd[0] - tp[0]) * u[0] + (bd[1] - tp[1]) * u[1] + (bd[2] - tp[2]) * u[2];
      const double across = std::sqrt(std::max(0.0, best * best - along * along));
      bool all = true;
      for (int k : kids[size_t(b.id)]) all &= ms.branch_inside_share[size_t(k)] >= 0.8;
      std::printf("%d %d %.2f %.2f %+.2f %.2f %+.2f %d\n", b.id, b.generation, b.radius_mm, best,
                  along, across, along / b.radius_mm, int(all));
    }
  }
  return 0;
}
