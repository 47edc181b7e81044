// Scoring an analyze_tree() result against the phantom's truth tree, per true generation: branch
// point error, diameter error (measured calibre, mesh-section calibre, and the mesh's own lumen as
// counted in its rasterized mask — the oracle that separates the tree stage's error from the
// segmentation's), length error, generation error, spurs and false branches. Used by
// tests/test_e2e_tree.cpp and the tree_eval tool (tests/tree_eval.cpp).
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "airtree/tree.h"
#include "airtree/volume.h"
#include "phantom/phantom.h"
#include "phantom/score.h"

namespace airtree_test {

using V3 = std::array<double, 3>;
inline double dist(const V3& a, const V3& b) {
  return std::sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) +
                   (a[2] - b[2]) * (a[2] - b[2]));
}
// Distance from p to segment a-b; *t = the parameter of the nearest point in [0, 1].
inline double seg_dist(const V3& p, const V3& a, const V3& b, double* tout = nullptr) {
  V3 ab{b[0] - a[0], b[1] - a[1], b[2] - a[2]}, ap{p[0] - a[0], p[1] - a[1], p[2] - a[2]};
  const double l2 = ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2];
  double t = l2 > 0 ? (ab[0] * ap[0] + ab[1] * ap[1] + ab[2] * ap[2]) / l2 : 0;
  t = std::clamp(t, 0.0, 1.0);
  if (tout) *tout = t;
  return dist(p, V3{a[0] + t * ab[0], a[1] + t * ab[1], a[2] + t * ab[2]});
}
// Distance from p to a polyline; *arc = arc length of the nearest point.
inline double polyline_dist(const V3& p, const std::vector<V3>& c, double* arc = nullptr) {
  if (c.size() == 1) {
    if (arc) *arc = 0;
    return dist(p, c[0]);
  }
  double d = 1e300, at = 0;
  for (size_t i = 1; i < c.size(); ++i) {
    double t;
    const double di = seg_dist(p, c[i - 1], c[i], &t);
    const double l = dist(c[i - 1], c[i]);
    if (di < d) {
      d = di;
      if (arc) *arc = at + t * l;
    }
    at += l;
  }
  return d;
}
inline double polyline_length(const std::vector<V3>& c) {
  double l = 0;
  for (size_t i = 1; i < c.size(); ++i) l += dist(c[i - 1], c[i]);
  return l;
}
inline V3 point_at_share(const std::vector<V3>& c, double share) {
  const double target = share * polyline_length(c);
  double at = 0;
  for (size_t i = 1; i < c.size(); ++i) {
    const double l = dist(c[i - 1], c[i]);
    if (at + l >= target && l > 0) {
      const double w = (target - at) / l;
      return {c[i - 1][0] + w * (c[i][0] - c[i - 1][0]), c[i - 1][1] + w * (c[i][1] - c[i - 1][1]),
              c[i - 1][2] + w * (c[i][2] - c[i - 1][2])};
    }
    at += l;
  }
  return c.back();
}
inline double median(std::vector<double> v) {
  v.erase(std::remove_if(v.begin(), v.end(), [](double x) { return !std::isfinite(x); }), v.end());
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

// The true branch a point belongs to: the one whose lumen surface is nearest (distance to the
// centreline minus radius), as score.h assigns mask voxels.
inline int true_branch_of(const airtree::PhantomTruth& t, const V3& p) {
  int best = -1;
  double bd = 1e300;
  for (const airtree::PhantomBranch& b : t.branches) {
    const double d = polyline_dist(p, b.centreline_mm) - b.radius_mm;
    if (d < bd) bd = d, best = b.id;
  }
  return best;
}

// Equivalent-circle diameter of the mask's lumen around true branch b: mask voxels within 1.6 r of
// its centreline whose projection lies at least 1.5 r from both ends, volume / that length.
// NaN when the middle part is empty.
inline double mask_diameter(const uint8_t* mask, const airtree::VolumeGeometry& g,
                            const airtree::PhantomBranch& b) {
  const double L = polyline_length(b.centreline_mm), r = b.radius_mm, m = 1.5 * r;
  if (L - 2 * m < 0.5) return NAN;
  double lo[3] = {1e300, 1e300, 1e300}, hi[3] = {-1e300, -1e300, -1e300};
  for (const V3& p : b.centreline_mm) {
    double ijk[3];
    g.world_to_index(p.data(), ijk);
    for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], ijk[a]), hi[a] = std::max(hi[a], ijk[a]);
  }
  int64_t i0[3], i1[3];
  for (int a = 0; a < 3; ++a) {
    const double pad = 1.7 * r / g.spacing[a] + 1;
    i0[a] = std::max<int64_t>(0, int64_t(std::floor(lo[a] - pad)));
    i1[a] = std::min<int64_t>(g.dims[a] - 1, int64_t(std::ceil(hi[a] + pad)));
  }
  uint64_t n = 0;
  for (int64_t k = i0[2]; k <= i1[2]; ++k)
    for (int64_t j = i0[1]; j <= i1[1]; ++j)
      for (int64_t i = i0[0]; i <= i1[0]; ++i) {
        if (!mask[size_t(i + g.dims[0] * (j + g.dims[1] * k))]) continue;
        const double ijk[3] = {double(i), double(j), double(k)};
        V3 w;
        g.index_to_world(ijk, w.data());
        double arc = 0;
        const double d = polyline_dist(w, b.centreline_mm, &arc);
        if (d <= 1.6 * r && arc >= m && arc <= L - m) ++n;
      }
  const double area = double(n) * g.spacing[0] * g.spacing[1] * g.spacing[2] / (L - 2 * m);
  return 2 * std::sqrt(area / 3.14159265358979);
}

struct GenerationScore {
  int branches = 0, generation_right = 0;
  int bifurcations = 0, bifurcations_found = 0;
  std::vector<double> bp_errors;       // mm, per true bifurcation
  std::vector<double> d_err;           // measured mean diameter - true
  std::vector<double> d_err_mesh;      // mesh-section diameter - true
  std::vector<double> d_err_vs_lumen;  // measured - the mesh's own lumen (mask count)
  std::vector<double> lumen_err;       // the mesh's own lumen - true (segmentation error)
  std::vector<double> length_err;      // relative, branches > 3 diameters matched one to one
  int length_ok = 0;
};

struct TreeScore {
  int bifurcations = 0, bifurcations_found = 0;  // true ones of generation 0-5 whose children the
                                                 // mesh holds
  double worst_bp_error = 0, bp_tolerance = 0;
  int branches = 0, generation_right = 0;
  std::vector<double> diameter_errors;  // detected - true, generations 0-5
  int length_checked = 0, length_ok = 0;
  int spurs = 0, false_branches = 0;
  std::map<int, GenerationScore> per_gen;  // by true generation
  std::vector<std::string> notes;          // one line per miss
};

// mask: the mesh rasterized on g (the CT grid); mask_score: score_airway_mask of it.
inline TreeScore score_tree(const airtree::AirwayTree& tree, const airtree::PhantomTruth& truth,
                            const airtree::VolumeGeometry& g, const uint8_t* mask,
                            const airtree::AirwayScore& mask_score) {
  using namespace airtree;
  TreeScore s;
  s.bp_tolerance = std::max({1.5, g.spacing[0], g.spacing[1], g.spacing[2]});
  std::vector<V3> detected_bps;
  for (const TreeBranch& b : tree.branches)
    if (!b.children.empty()) detected_bps.push_back(b.points_mm.back());
  std::vector<std::vector<int>> kids(truth.branches.size());
  for (const PhantomBranch& b : truth.branches)
    if (b.parent >= 0) kids[size_t(b.parent)].push_back(b.id);
  // The phantom drops a child that would leave its lung or hit another bronchus, and still counts
  // the survivor one generation deeper: a true branch with a single child is no bifurcation. The
  // oracle counts bifurcations as the tree stage does (gen[t]), and scores lengths on anatomical
  // branches: a true branch together with its single-child continuations (group[t] = the first).
  std::vector<int> gen(truth.branches.size(), 0), group(truth.branches.size());
  std::vector<double> group_len(truth.branches.size(), 0);
  std::vector<int> group_last(truth.branches.size());
  for (const PhantomBranch& b : truth.branches) {  // parents come before children
    const size_t i = size_t(b.id);
    if (b.parent < 0) {
      group[i] = b.id;
    } else {
      const bool split = kids[size_t(b.parent)].size() >= 2;
      gen[i] = gen[size_t(b.parent)] + (split ? 1 : 0);
      group[i] = split ? b.id : group[size_t(b.parent)];
    }
    group_len[size_t(group[i])] += polyline_length(b.centreline_mm);
    group_last[size_t(group[i])] = b.id;
  }
  // Branch points: true bifurcations with a parent of generation 0-5 whose children are all
  // reconstructed by the mesh (a branch point cannot be found where the mesh lacks a child).
  for (const PhantomBranch& b : truth.branches) {
    if (gen[size_t(b.id)] > 5 || kids[size_t(b.id)].size() < 2) continue;
    bool all = true;
    for (int k : kids[size_t(b.id)]) all &= mask_score.branch_inside_share[size_t(k)] >= 0.8;
    if (!all) continue;
    GenerationScore& gs = s.per_gen[gen[size_t(b.id)]];
    ++s.bifurcations;
    ++gs.bifurcations;
    double best = 1e300;
    for (const V3& d : detected_bps) best = std::min(best, dist(d, b.centreline_mm.back()));
    gs.bp_errors.push_back(best);
    if (best <= s.bp_tolerance) {
      ++s.bifurcations_found;
      ++gs.bifurcations_found;
    } else {
      std::ostringstream o;
      o << "branch point of true branch " << b.id << " (generation " << gen[size_t(b.id)]
        << ") missed by " << best << " mm";
      s.notes.push_back(o.str());
    }
    s.worst_bp_error = std::max(s.worst_bp_error, best);
  }
  // Generations, diameters, lengths: each detected branch is matched to the true branch holding
  // its midpoint.
  std::map<int, int> matched_count;
  std::vector<int> match(tree.branches.size());
  std::map<int, double> lumen_d;  // true id -> the mask's equivalent diameter
  for (const TreeBranch& b : tree.branches) {
    const V3 mid = point_at_share(b.points_mm, 0.5);
    const int t = true_branch_of(truth, mid);
    match[size_t(b.id)] = t;
    const PhantomBranch& tb = truth.branches[size_t(t)];
    const int tg = gen[size_t(t)];
    GenerationScore& gs = s.per_gen[tg];
    ++matched_count[group[size_t(t)]];
    if (polyline_dist(mid, tb.centreline_mm) > tb.radius_mm) ++s.false_branches;
    ++s.branches;
    ++gs.branches;
    if (b.generation == tg) {
      ++s.generation_right;
      ++gs.generation_right;
    } else {
      std::ostringstream o;
      o << "branch " << b.id << " (" << b.label << ") generation " << b.generation << ", true "
        << tg << " (true id " << t << "); true ancestors' siblings (id: share in mesh):";
      for (int x = t; truth.branches[size_t(x)].parent >= 0; x = truth.branches[size_t(x)].parent)
        for (int sib : kids[size_t(truth.branches[size_t(x)].parent)])
          if (sib != x) o << " " << sib << ":" << mask_score.branch_inside_share[size_t(sib)];
      s.notes.push_back(o.str());
    }
    if (tg <= 5 && std::isfinite(b.mean_diameter_mm))
      s.diameter_errors.push_back(b.mean_diameter_mm - 2 * tb.radius_mm);
    gs.d_err.push_back(b.mean_diameter_mm - 2 * tb.radius_mm);
    gs.d_err_mesh.push_back(b.mesh_mean_diameter_mm - 2 * tb.radius_mm);
    if (mask) {
      if (!lumen_d.count(t)) lumen_d[t] = mask_diameter(mask, g, tb);
      gs.d_err_vs_lumen.push_back(b.mesh_mean_diameter_mm - lumen_d[t]);
      gs.lumen_err.push_back(lumen_d[t] - 2 * tb.radius_mm);
    }
    // Spur: a terminal branch shorter than its parent's lumen radius.
    if (b.terminal && b.parent >= 0 &&
        b.length_mm < 0.5 * tree.branches[size_t(b.parent)].mean_diameter_mm) {
      ++s.spurs;
      std::ostringstream o;
      o << "spur " << b.label << ": " << b.length_mm << " mm, parent diameter "
        << tree.branches[size_t(b.parent)].mean_diameter_mm << " mm";
      s.notes.push_back(o.str());
    }
  }
  for (const TreeBranch& b : tree.branches) {
    const int gi = group[size_t(match[size_t(b.id)])];
    const PhantomBranch& tb = truth.branches[size_t(gi)];
    const double tl = group_len[size_t(gi)];
    // Lengths of anatomical branches matched one to one, longer than three diameters, ending where
    // the true one ends (a terminal branch whose children the mesh lacks runs on into them).
    if (matched_count[gi] != 1 || tl <= 6 * tb.radius_mm) continue;
    if (b.terminal != kids[size_t(group_last[size_t(gi)])].empty()) continue;
    ++s.length_checked;
    const double err = (b.length_mm - tl) / tl;
    GenerationScore& gs = s.per_gen[gen[size_t(gi)]];
    gs.length_err.push_back(err);
    if (std::fabs(err) <= 0.10) {
      ++s.length_ok;
      ++gs.length_ok;
    } else {
      std::ostringstream o;
      o << "length of " << b.label << ": " << b.length_mm << " mm, true " << tl << " mm ("
        << 100 * err << " %)";
      s.notes.push_back(o.str());
    }
  }
  return s;
}

// A markdown table, one row per true generation.
inline std::string per_generation_table(const TreeScore& s) {
  std::ostringstream o;
  o.precision(2);
  o << std::fixed;
  o << "| gen | branches | generation right | branch points <= tol | median bp error mm | "
       "median d err (measured) | median d err (mesh) | mesh lumen - true | measured - mesh "
       "lumen | lengths within 10 % |\n|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& [gen, gs] : s.per_gen) {
    o << "| " << gen << " | " << gs.branches << " | " << gs.generation_right << "/" << gs.branches
      << " | " << gs.bifurcations_found << "/" << gs.bifurcations << " | " << median(gs.bp_errors)
      << " | " << median(gs.d_err) << " | " << median(gs.d_err_mesh) << " | "
      << median(gs.lumen_err) << " | " << median(gs.d_err_vs_lumen) << " | " << gs.length_ok << "/"
      << gs.length_err.size() << " |\n";
  }
  return o.str();
}

}  // namespace airtree_test
