// Core filter (paper III-B): a brute-force re-implementation as oracle, and a synthetic tube
// phantom where the true streaks are known (precision and recall).
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <iterator>
#include <numeric>
#include <vector>

#include "../engine/src/random.h"
#include "airtree/core_filter.h"
#include "test_util.h"

using namespace airtree;

namespace {

bool same(const CorePoint& a, const CorePoint& b) {
  return a.x == b.x && a.y == b.y && a.z == b.z && a.uncertainty == b.uncertainty &&
         a.threshold == b.threshold && a.size == b.size && a.orientation == b.orientation;
}

double seg_dist2(const double p[3], const double a[3], const double b[3]) {
  double ab[3], ap[3], l2 = 0, t = 0;
  for (int k = 0; k < 3; ++k) {
    ab[k] = b[k] - a[k], ap[k] = p[k] - a[k];
    l2 += ab[k] * ab[k], t += ap[k] * ab[k];
  }
  t = l2 > 0 ? std::min(1.0, std::max(0.0, t / l2)) : 0.0;
  double d = 0;
  for (int k = 0; k < 3; ++k) d += (ap[k] - t * ab[k]) * (ap[k] - t * ab[k]);
  return d;
}

// The paper's procedure with O(K^2 D) brute force counting in double precision. Ranks seed
// the generators as documented (Rng(seed, rank in uncertainty order)). Input uncertainties are
// distinct here, so the order is simply by uncertainty.
std::vector<CorePoint> brute_filter(uint64_t seed, const std::vector<CorePoint>& in,
                                    const VolumeGeometry& g, const CoreFilterParams& p) {
  REQUIRE(p.streak_refine == 0);  // the oracle has the paper's random search only
  std::vector<size_t> order(in.size());
  std::iota(order.begin(), order.end(), size_t(0));
  std::sort(order.begin(), order.end(),
            [&](size_t a, size_t b) { return in[a].uncertainty < in[b].uncertainty; });
  order.resize(std::min<size_t>(order.size(), size_t(p.selected_count)));
  const size_t k = order.size();
  std::vector<double> xyz(3 * k);
  for (size_t s = 0; s < k; ++s) {
    xyz[3 * s] = double(float(double(in[order[s]].x) * g.spacing[0]));
    xyz[3 * s + 1] = double(float(double(in[order[s]].y) * g.spacing[1]));
    xyz[3 * s + 2] = double(float(double(in[order[s]].z) * g.spacing[2]));
  }
  const double lambda = p.streak_length * g.mean_spacing(),
               eps = p.streak_epsilon * g.mean_spacing();
  std::vector<uint8_t> marked(k, 0);
  std::vector<size_t> best_count(k, 0);
  std::vector<double> best_end(3 * k, 0.0);
  for (size_t s = 0; s < k; ++s) {
    Rng rng(derive_stage_seed(seed, 1), s);  // the filter is stage 1 (execution.h)
    size_t best = 0;
    double best_b[3] = {0, 0, 0};
    for (int t = 0; t < p.directions; ++t) {
      double d[3];
      rng.unit_vector(d);
      // At least streak_slices x (largest - smallest spacing) (issue 17).
      const double excess = std::max({g.spacing[0], g.spacing[1], g.spacing[2]}) -
                            std::min({g.spacing[0], g.spacing[1], g.spacing[2]});
      const double len = std::max(lambda, p.streak_slices * excess);
      double b[3];
      for (int a = 0; a < 3; ++a) b[a] = xyz[3 * s + a] + len * d[a];
      size_t c = 0;
      for (size_t j = 0; j < k; ++j) c += seg_dist2(&xyz[3 * j], &xyz[3 * s], b) <= eps * eps;
      if (c > best) best = c, std::copy(b, b + 3, best_b);
    }
    best_count[s] = best;
    std::copy(best_b, best_b + 3, &best_end[3 * s]);
    if (best > size_t(p.streak_min_count))
      for (size_t j = 0; j < k; ++j)
        if (seg_dist2(&xyz[3 * j], &xyz[3 * s], best_b) <= eps * eps) marked[j] = 1;
  }
  // Continuation (CoreFilterParams::continue_min_count), by passes until nothing changes: a
  // point whose best count exceeds M, within lambda of a marked point, marks its best streak.
  const size_t m_cont = size_t(std::max(0, p.continue_min_count));
  const double max_spacing = std::max({g.spacing[0], g.spacing[1], g.spacing[2]});
  if (m_cont > 0 && m_cont < size_t(p.streak_min_count) &&
      max_spacing <= p.continue_max_spacing_mm) {
    std::vector<uint8_t> done(k, 0);
    // CoreFilterParams::continue_wide_ratio: a candidate within lambda and within 1.5 r + 2 mean
    // spacings of a point the paper's rule marked whose radius r is at least the ratio x its own
    // is never continued.
    if (p.continue_wide_ratio > 0) {
      auto radius = [&](size_t t) {
        const CorePoint& c = in[order[t]];
        const int o = c.orientation < 3 ? c.orientation : 2;
        return std::sqrt(double(c.size) * g.spacing[0] * g.spacing[1] * g.spacing[2] /
                         g.spacing[o] / 3.14159265358979323846);
      };
      const double ms = (g.spacing[0] + g.spacing[1] + g.spacing[2]) / 3;
      for (size_t s = 0; s < k; ++s)
        for (size_t j = 0; j < k; ++j) {
          double d2 = 0;
          for (int a = 0; a < 3; ++a)
            d2 += (xyz[3 * j + a] - xyz[3 * s + a]) * (xyz[3 * j + a] - xyz[3 * s + a]);
          const double reach = 1.5 * radius(j) + 2 * ms;
          if (marked[j] && radius(j) >= p.continue_wide_ratio * radius(s) &&
              d2 <= lambda * lambda && d2 <= reach * reach)
            done[s] = 1;
        }
    }
    for (bool changed = true; changed;) {
      changed = false;
      for (size_t s = 0; s < k; ++s) {
        if (done[s] || best_count[s] <= m_cont || best_count[s] > size_t(p.streak_min_count))
          continue;
        bool near = false;
        for (size_t j = 0; j < k && !near; ++j) {
          double d2 = 0;
          for (int a = 0; a < 3; ++a)
            d2 += (xyz[3 * j + a] - xyz[3 * s + a]) * (xyz[3 * j + a] - xyz[3 * s + a]);
          near = marked[j] && d2 <= lambda * lambda;
        }
        if (!near) continue;
        done[s] = 1;
        changed = true;
        for (size_t j = 0; j < k; ++j)
          if (seg_dist2(&xyz[3 * j], &xyz[3 * s], &best_end[3 * s]) <= eps * eps) marked[j] = 1;
      }
    }
  }
  std::vector<CorePoint> out;
  for (size_t s = 0; s < k; ++s)
    if (marked[s]) out.push_back(in[order[s]]);
  return out;
}

struct Tube {
  std::vector<CorePoint> points;
  std::vector<uint8_t> truth;  // 1 = on an airway axis
};

// Three streaks (straight along k, straight oblique, an arc), one core point per voxel of
// length with 0.2-voxel jitter, plus uniformly scattered outliers. Uncertainties are random and
// distinct; outliers are not systematically worse (the filter must find them by geometry).
Tube make_tube(uint64_t seed, int outliers, const VolumeGeometry& g) {
  Rng rng(seed);
  Tube t;
  auto add = [&](double x, double y, double z, bool axis) {
    CorePoint c;
    c.x = float(x), c.y = float(y), c.z = float(z);
    c.uncertainty = float(rng.uniform());
    c.threshold = -600;
    c.size = 10;
    t.points.push_back(c);
    t.truth.push_back(axis ? 1 : 0);
  };
  auto jitter = [&] { return 0.4 * rng.uniform() - 0.2; };
  for (int k = 5; k < 95; ++k) add(30 + jitter(), 30 + jitter(), k + jitter(), true);
  // Oblique in physical space: step of one mean spacing along (1, 1, 0.5)/1.5.
  const double m = g.mean_spacing();
  for (int s = 0; s < 70; ++s) {
    const double px = 60 * g.spacing[0] + s * m / 1.5, py = 10 * g.spacing[1] + s * m / 1.5,
                 pz = 10 * g.spacing[2] + s * m * 0.5 / 1.5;
    add(px / g.spacing[0] + jitter(), py / g.spacing[1] + jitter(), pz / g.spacing[2] + jitter(),
        true);
  }
  for (int s = 0; s < 80; ++s) {  // arc of radius 35 voxels in a plane of constant i
    const double a = s / 35.0;
    add(80 + jitter(), 50 + 35 * std::cos(a) + jitter(), 50 + 35 * std::sin(a) + jitter(), true);
  }
  for (int i = 0; i < outliers; ++i)
    add(100 * rng.uniform(), 100 * rng.uniform(), 100 * rng.uniform(), false);
  return t;
}

}  // namespace

TEST_CASE("default selected count is 15000 at 80 M voxels and scales with the cube root") {
  CHECK(default_selected_count(80000000) == 15000);
  CHECK(default_selected_count(640000000) == 30000);
  CHECK(default_selected_count(10000000) == 7500);
  CHECK(default_selected_count(8) == 100);  // floor for tiny volumes (formula gives 70)
}

TEST_CASE("the filter marks the same points as a brute-force implementation") {
  VolumeGeometry g;
  g.dims[0] = g.dims[1] = g.dims[2] = 100;
  g.spacing[0] = g.spacing[1] = 1.0, g.spacing[2] = 1.0;
  Tube t = make_tube(1, 600, g);
  CoreFilterParams p;
  p.selected_count = int64_t(t.points.size());
  p.directions = 40;
  p.streak_refine = 0;  // the oracle is the paper's procedure
  const Execution ex = airtree_test::exec_with(0, 77);
  std::vector<CorePoint> out;
  REQUIRE(filter_core_points(t.points, g, p, ex, &out).ok());
  const std::vector<CorePoint> want = brute_filter(77, t.points, g, p);
  REQUIRE(out.size() == want.size());
  for (size_t i = 0; i < out.size(); ++i) CHECK(same(out[i], want[i]));
  // The selection: with K smaller than the set, only the K lowest-uncertainty points compete.
  p.selected_count = 300;
  REQUIRE(filter_core_points(t.points, g, p, ex, &out).ok());
  const std::vector<CorePoint> want_k = brute_filter(77, t.points, g, p);
  REQUIRE(out.size() == want_k.size());
  for (size_t i = 0; i < out.size(); ++i) CHECK(same(out[i], want_k[i]));
  // Few directions, a low N and a wide eps: many tied best counts with different point sets,
  // so the tie rule (first best direction wins) is exercised.
  p.selected_count = int64_t(t.points.size());
  p.directions = 6;
  p.streak_min_count = 2;
  p.streak_epsilon = 4.0;
  REQUIRE(filter_core_points(t.points, g, p, ex, &out).ok());
  const std::vector<CorePoint> want_t = brute_filter(77, t.points, g, p);
  REQUIRE(out.size() == want_t.size());
  for (size_t i = 0; i < out.size(); ++i) CHECK(same(out[i], want_t[i]));
}

// The size-band quota (CoreFilterParams::band_share), by an independent greedy: bands by log2.
static std::vector<CorePoint> brute_quota(const std::vector<CorePoint>& in, size_t k,
                                          double share) {
  std::vector<CorePoint> sorted = in;
  std::sort(sorted.begin(), sorted.end(),
            [](const CorePoint& a, const CorePoint& b) { return a.uncertainty < b.uncertainty; });
  const double quota = std::ceil(share * double(k));
  std::vector<double> used(64, 0);
  std::vector<uint8_t> taken(sorted.size(), 0);
  size_t n = 0;
  for (size_t i = 0; i < sorted.size() && n < k; ++i) {
    const uint32_t size = sorted[i].size;
    const int band = size <= 1 ? 0 : int(std::floor(std::log2(double(size))));
    if (used[size_t(band)] >= quota) continue;
    used[size_t(band)] += 1;
    taken[i] = 1, ++n;
  }
  for (size_t i = 0; i < sorted.size() && n < k; ++i)
    if (!taken[i]) taken[i] = 1, ++n;  // every band full: the rest by uncertainty
  std::vector<CorePoint> out;
  for (size_t i = 0; i < sorted.size(); ++i)
    if (taken[i]) out.push_back(sorted[i]);
  return out;
}

TEST_CASE("band_share: no component-size band takes more than its share of K") {
  VolumeGeometry g;
  g.dims[0] = g.dims[1] = g.dims[2] = 100;
  Tube t = make_tube(3, 600, g);
  // Sizes skewed to one pixel (like the lung's noise minima), a few large; distinct uncertainties.
  Rng rng(5, 0);
  for (CorePoint& c : t.points) {
    const double u = rng.uniform();
    c.size = u < 0.6   ? 1
             : u < 0.8 ? 2 + uint32_t(rng.uniform() * 2)
                       : 4 + uint32_t(rng.uniform() * 400);
  }
  CoreFilterParams p;
  p.selected_count = 300;
  p.directions = 40;
  p.streak_refine = 0;
  const Execution ex = airtree_test::exec_with(0, 77);
  for (double share : {0.0, 0.1, 0.25, 0.5, 1.0}) {
    CAPTURE(share);
    p.band_share = share;
    std::vector<uint32_t> order;
    REQUIRE(select_core_points(t.points, g, p, &order).ok());
    const std::vector<CorePoint> want =
        brute_quota(t.points, size_t(p.selected_count), share == 0 ? 1.0 : share);
    REQUIRE(order.size() == want.size());
    for (size_t i = 0; i < order.size(); ++i) CHECK(same(t.points[order[i]], want[i]));
    // The filter runs the paper's procedure on exactly that selection.
    std::vector<CorePoint> out;
    REQUIRE(filter_core_points(t.points, g, p, ex, &out).ok());
    CoreFilterParams q = p;
    q.selected_count = int64_t(want.size());
    const std::vector<CorePoint> want_f = brute_filter(77, want, g, q);
    REQUIRE(out.size() == want_f.size());
    for (size_t i = 0; i < out.size(); ++i) CHECK(same(out[i], want_f[i]));
  }
  // The one-pixel band holds 60 % of the points, so the quota changed the selection.
  std::vector<uint32_t> lowest, banded;
  p.band_share = 0;
  REQUIRE(select_core_points(t.points, g, p, &lowest).ok());
  p.band_share = 0.25;
  REQUIRE(select_core_points(t.points, g, p, &banded).ok());
  size_t ones = 0;
  for (uint32_t i : banded) ones += t.points[i].size == 1;
  CHECK(ones == 75);  // ceil(0.25 x 300)
  CHECK(lowest != banded);
  // Coarse scans (largest spacing above band_max_spacing_mm) keep the K lowest.
  VolumeGeometry coarse = g;
  coarse.spacing[2] = 2.5;
  CHECK(band_share(coarse, p) == 0);
  CHECK(band_share(g, p) == 0.25);
  std::vector<uint32_t> order;
  p.band_share = 1.5;
  CHECK(select_core_points(t.points, g, p, &order).code == StatusCode::kInvalidArgument);
}

TEST_CASE("on 5 mm slices a streak along the slice normal needs streak_slices slices") {
  // One core point per 5 mm slice along a trachea-like line, as thick axial slices give it, and
  // scattered outliers: with 10 mean spacings (21 mm) a segment holds at most 5 of the line's
  // points, never more than N = 8; 10 x 4.3 mm (43 mm) hold 9.
  VolumeGeometry g;
  g.dims[0] = g.dims[1] = 200, g.dims[2] = 40;
  g.spacing[0] = g.spacing[1] = 0.7, g.spacing[2] = 5.0;
  Rng rng(3);
  std::vector<CorePoint> pts;
  for (int k = 4; k < 36; ++k) {
    CorePoint c;
    c.x = float(100 + 0.3 * rng.uniform()), c.y = float(100 + 0.02 * k), c.z = float(k);
    c.uncertainty = float(rng.uniform());
    pts.push_back(c);
  }
  const size_t line = pts.size();
  for (int i = 0; i < 300; ++i) {
    CorePoint c;
    c.x = float(200 * rng.uniform()), c.y = float(200 * rng.uniform()),
    c.z = float(40 * rng.uniform());
    c.uncertainty = float(rng.uniform());
    pts.push_back(c);
  }
  CoreFilterParams p;
  p.selected_count = int64_t(pts.size());
  p.directions = 200;
  p.streak_refine = 0;  // the oracle is the paper's search (with streak_slices)
  const Execution ex = airtree_test::exec_with(0, 5);
  auto kept_on_line = [&](const std::vector<CorePoint>& out) {
    size_t n = 0;
    for (const CorePoint& c : out)
      for (size_t i = 0; i < line; ++i) n += same(c, pts[i]);
    return n;
  };
  std::vector<CorePoint> out;
  REQUIRE(filter_core_points(pts, g, p, ex, &out).ok());
  const std::vector<CorePoint> want = brute_filter(5, pts, g, p);
  REQUIRE(out.size() == want.size());
  for (size_t i = 0; i < out.size(); ++i) CHECK(same(out[i], want[i]));
  CHECK(kept_on_line(out) >= line * 3 / 4);
  p.streak_slices = 0;  // the paper: lambda only
  REQUIRE(filter_core_points(pts, g, p, ex, &out).ok());
  CHECK(kept_on_line(out) == 0);
  // On thin slices the rule changes nothing.
  g.spacing[0] = g.spacing[1] = 0.65, g.spacing[2] = 0.8;
  std::vector<CorePoint> with, without;
  p.streak_slices = 10;
  REQUIRE(filter_core_points(pts, g, p, ex, &with).ok());
  p.streak_slices = 0;
  REQUIRE(filter_core_points(pts, g, p, ex, &without).ok());
  REQUIRE(with.size() == without.size());
  for (size_t i = 0; i < with.size(); ++i) CHECK(same(with[i], without[i]));
}

TEST_CASE("on a synthetic tube the filter keeps the axis streaks and drops scattered outliers") {
  VolumeGeometry g;
  g.dims[0] = g.dims[1] = g.dims[2] = 100;
  g.spacing[0] = g.spacing[1] = 0.7, g.spacing[2] = 1.0;  // anisotropic: distances are physical
  for (uint64_t seed : {2u, 3u}) {
    Tube t = make_tube(seed, 5000, g);
    CoreFilterParams p;
    p.selected_count = int64_t(t.points.size());
    std::vector<CorePoint> out;
    REQUIRE(filter_core_points(t.points, g, p, airtree_test::exec_with(0, seed), &out).ok());
    size_t true_total = 0, tp = 0;
    for (uint8_t v : t.truth) true_total += v;
    for (const CorePoint& c : out) {
      for (size_t i = 0; i < t.points.size(); ++i)
        if (same(c, t.points[i])) {
          tp += t.truth[i];
          break;
        }
    }
    const double recall = double(tp) / double(true_total);
    const double precision = out.empty() ? 0.0 : double(tp) / double(out.size());
    MESSAGE("seed " << seed << ": recall " << recall << ", precision " << precision << ", kept "
                    << out.size() << " of " << t.points.size());
    CHECK(recall >= 0.9);
    CHECK(precision >= 0.9);
  }
}

TEST_CASE("the principal-axis refinement finds a streak that a few random directions miss") {
  VolumeGeometry g;
  g.dims[0] = g.dims[1] = g.dims[2] = 100;
  g.spacing[0] = g.spacing[1] = 0.7, g.spacing[2] = 1.0;
  // One straight streak of 60 points, 0.5 mm apart, along an oblique direction (physical).
  const double dir[3] = {0.48, -0.36, 0.8};
  std::vector<CorePoint> line;
  for (int s = 0; s < 60; ++s) {
    CorePoint c;
    c.x = float((20.0 + 0.5 * s * dir[0]) / g.spacing[0]);
    c.y = float((50.0 + 0.5 * s * dir[1]) / g.spacing[1]);
    c.z = float((20.0 + 0.5 * s * dir[2]) / g.spacing[2]);
    c.uncertainty = float(s) * 1e-3f;
    c.threshold = -600;
    c.size = 4;
    line.push_back(c);
  }
  CoreFilterParams p;
  p.selected_count = int64_t(line.size());
  p.directions = 1;  // one random try rarely comes within eps along a 30 mm streak
  size_t paper_kept = 0, refined_min = line.size();
  for (uint64_t seed = 1; seed <= 10; ++seed) {
    std::vector<CorePoint> out;
    p.streak_refine = 0;
    REQUIRE(filter_core_points(line, g, p, airtree_test::exec_with(1, seed), &out).ok());
    paper_kept += out.size();
    p.streak_refine = 1;
    REQUIRE(filter_core_points(line, g, p, airtree_test::exec_with(1, seed), &out).ok());
    refined_min = std::min(refined_min, out.size());
  }
  MESSAGE("paper: " << paper_kept << " of " << 10 * line.size() << " kept over 10 seeds; refined:"
                    << " at least " << refined_min << " of " << line.size() << " per seed");
  // The axis of the points near any point of the line is the line itself: every point passes,
  // whatever the seed. One random direction alone keeps well under half of them.
  CHECK(refined_min == line.size());
  CHECK(paper_kept < 10 * line.size() / 2);
}

TEST_CASE("with the refinement the kept set depends much less on the seed") {
  VolumeGeometry g;
  g.dims[0] = g.dims[1] = g.dims[2] = 100;
  g.spacing[0] = g.spacing[1] = 0.7, g.spacing[2] = 1.0;
  Tube t = make_tube(5, 5000, g);
  CoreFilterParams p;
  p.selected_count = int64_t(t.points.size());
  p.directions = 20;
  auto kept = [&](int refine, uint64_t seed) {
    p.streak_refine = refine;
    std::vector<CorePoint> out;
    REQUIRE(filter_core_points(t.points, g, p, airtree_test::exec_with(0, seed), &out).ok());
    std::vector<float> key;
    for (const CorePoint& c : out) key.push_back(c.uncertainty);  // distinct per point
    std::sort(key.begin(), key.end());
    return key;
  };
  auto differ = [](const std::vector<float>& a, const std::vector<float>& b) {
    std::vector<float> d;
    std::set_symmetric_difference(a.begin(), a.end(), b.begin(), b.end(), std::back_inserter(d));
    return d.size();
  };
  size_t paper = 0, refined = 0;
  for (int refine : {0, 1}) {
    const std::vector<float> first = kept(refine, 1);
    for (uint64_t seed = 2; seed <= 5; ++seed)
      (refine ? refined : paper) += differ(first, kept(refine, seed));
  }
  MESSAGE("points kept by one seed and not another (4 pairs): paper " << paper << ", refined "
                                                                      << refined);
  CHECK(refined * 3 < paper);
}

TEST_CASE("continuation: short streaks next to the accepted tree are kept, isolated ones not") {
  VolumeGeometry g;
  g.dims[0] = g.dims[1] = g.dims[2] = 100;
  std::vector<CorePoint> pts;
  float u = 0;
  auto add = [&](double x, double y, double z) {
    CorePoint c;
    c.x = float(x), c.y = float(y), c.z = float(z);
    c.uncertainty = (u += 1);
    c.threshold = -600;
    c.size = 10;
    pts.push_back(c);
  };
  // A dense streak (one point per voxel: 11 within lambda, > N = 8), continued by a sparse one
  // (every 2 voxels: 6 within lambda, <= N but > M = 4), and an isolated sparse streak.
  for (int z = 10; z <= 40; ++z) add(20, 20, z);
  for (int z = 42; z <= 80; z += 2) add(20, 20, z);
  for (int z = 20; z <= 60; z += 2) add(70, 70, z);
  CoreFilterParams p;
  p.selected_count = int64_t(pts.size());
  p.directions = 4000;
  p.streak_refine = 0;  // the oracle is the paper's search (with the continuation)
  p.continue_min_count = 0;
  const Execution ex = airtree_test::exec_with(0, 5);
  auto kept = [&](const std::vector<CorePoint>& out, double x, double z_lo, double z_hi) {
    size_t n = 0;
    for (const CorePoint& c : out) n += c.x == float(x) && c.z >= z_lo && c.z <= z_hi;
    return n;
  };
  std::vector<CorePoint> off, on;
  REQUIRE(filter_core_points(pts, g, p, ex, &off).ok());
  p.continue_min_count = 4;
  REQUIRE(filter_core_points(pts, g, p, ex, &on).ok());
  CHECK(kept(off, 20, 10, 40) == 31);
  CHECK(kept(on, 20, 10, 40) == 31);
  CHECK(kept(off, 20, 60, 80) == 0);  // the paper: the sparse continuation is dropped
  CHECK(kept(on, 20, 42, 80) == 20);  // continuation: all of it, step by step
  CHECK(kept(off, 70, 0, 100) == 0);  // isolated: dropped either way
  CHECK(kept(on, 70, 0, 100) == 0);
  // Same sets as the brute-force closure.
  for (const auto* out : {&off, &on}) {
    CoreFilterParams q = p;
    q.continue_min_count = out == &off ? 0 : 4;
    const std::vector<CorePoint> want = brute_filter(5, pts, g, q);
    REQUIRE(out->size() == want.size());
    for (size_t i = 0; i < want.size(); ++i) CHECK(same((*out)[i], want[i]));
  }
  // And on the noisy tubes, whose outliers sit near the streaks too.
  Tube t = make_tube(4, 800, g);
  CoreFilterParams r;
  r.selected_count = int64_t(t.points.size());
  r.directions = 30;
  r.streak_refine = 0;
  r.continue_min_count = 3;
  std::vector<CorePoint> out;
  REQUIRE(filter_core_points(t.points, g, r, ex, &out).ok());
  const std::vector<CorePoint> want = brute_filter(5, t.points, g, r);
  REQUIRE(out.size() == want.size());
  for (size_t i = 0; i < out.size(); ++i) CHECK(same(out[i], want[i]));
}

TEST_CASE("continuation: no thin streak in the wall band of a much wider accepted streak") {
  // A wide airway's dense streak (component radius 5.6 voxels), continued along its axis by a
  // sparse streak of a somewhat thinner one (radius 3.6: a child of about its calibre), and a
  // sparse thin streak (radius 1.1) running beside it 8 voxels off the axis, the dark crevice
  // along a bronchus's wall that the continuation accepted (issue 10, fifth round).
  VolumeGeometry g;
  g.dims[0] = g.dims[1] = g.dims[2] = 100;
  std::vector<CorePoint> pts;
  float u = 0;
  auto add = [&](double x, double z, uint32_t size) {
    CorePoint c;
    c.x = float(x), c.y = 20.0f, c.z = float(z);
    c.uncertainty = (u += 1);
    c.threshold = -600;
    c.size = size;
    c.orientation = kSlicePerpK;
    pts.push_back(c);
  };
  for (int z = 10; z <= 40; ++z) add(20, z, 100);
  for (int z = 42; z <= 80; z += 2) add(20, z, 40);
  for (int z = 12; z <= 40; z += 2) add(28, z, 4);
  CoreFilterParams p;
  p.selected_count = int64_t(pts.size());
  p.directions = 4000;
  p.streak_refine = 0;
  p.continue_min_count = 4;
  p.continue_max_spacing_mm = 1.25;
  const Execution ex = airtree_test::exec_with(0, 5);
  auto kept = [&](const std::vector<CorePoint>& out, double x, double z_lo, double z_hi) {
    size_t n = 0;
    for (const CorePoint& c : out) n += c.x == float(x) && c.z >= z_lo && c.z <= z_hi;
    return n;
  };
  std::vector<CorePoint> any, wide;
  p.continue_wide_ratio = 0;  // the rule as first written: the crevice is continued too
  REQUIRE(filter_core_points(pts, g, p, ex, &any).ok());
  p.continue_wide_ratio = 2;
  REQUIRE(filter_core_points(pts, g, p, ex, &wide).ok());
  CHECK(kept(any, 20, 10, 40) == 31);
  CHECK(kept(wide, 20, 10, 40) == 31);
  CHECK(kept(any, 20, 42, 80) == 20);
  CHECK(kept(wide, 20, 42, 80) == 20);  // the child of about the wide streak's calibre: kept
  CHECK(kept(any, 28, 0, 100) == 15);
  CHECK(kept(wide, 28, 0, 100) == 0);  // the crevice beside it: not continued
  for (const auto* out : {&any, &wide}) {
    CoreFilterParams q = p;
    q.continue_wide_ratio = out == &any ? 0 : 2;
    const std::vector<CorePoint> want = brute_filter(5, pts, g, q);
    REQUIRE(out->size() == want.size());
    for (size_t i = 0; i < want.size(); ++i) CHECK(same((*out)[i], want[i]));
  }
}

TEST_CASE("filter output is ordered by uncertainty and identical for one and two threads") {
  VolumeGeometry g;
  g.dims[0] = g.dims[1] = g.dims[2] = 100;
  Tube t = make_tube(4, 3000, g);
  CoreFilterParams p;
  p.selected_count = 2000;
  std::vector<CorePoint> one, two;
  REQUIRE(filter_core_points(t.points, g, p, airtree_test::exec_with(1), &one).ok());
  REQUIRE(filter_core_points(t.points, g, p, airtree_test::exec_with(2), &two).ok());
  REQUIRE(one.size() == two.size());
  REQUIRE(!one.empty());
  for (size_t i = 0; i < one.size(); ++i) CHECK(same(one[i], two[i]));
  for (size_t i = 1; i < one.size(); ++i) CHECK(one[i - 1].uncertainty <= one[i].uncertainty);
  // The input permutation does not matter either.
  std::vector<CorePoint> rev(t.points.rbegin(), t.points.rend()), r;
  REQUIRE(filter_core_points(rev, g, p, Execution{}, &r).ok());
  REQUIRE(r.size() == one.size());
  for (size_t i = 0; i < one.size(); ++i) CHECK(same(one[i], r[i]));
}

namespace {
bool cancel_now(void*, Stage, uint64_t, uint64_t) { return false; }
}  // namespace

TEST_CASE("the filter rejects bad parameters and honours cancellation") {
  VolumeGeometry g;
  Tube t = make_tube(5, 100, g);
  std::vector<CorePoint> out;
  CoreFilterParams p;
  p.directions = 0;
  CHECK(filter_core_points(t.points, g, p, Execution{}, &out).code == StatusCode::kInvalidArgument);
  p = CoreFilterParams{};
  p.streak_epsilon = -1;
  CHECK(filter_core_points(t.points, g, p, Execution{}, &out).code == StatusCode::kInvalidArgument);
  p = CoreFilterParams{};
  t.points[3].z = NAN;
  CHECK(filter_core_points(t.points, g, p, Execution{}, &out).code == StatusCode::kInvalidArgument);
  t.points[3].z = 1;
  const Execution cancel = airtree_test::exec_with(0, 1, Progress{cancel_now, nullptr});
  CHECK(filter_core_points(t.points, g, p, cancel, &out).code == StatusCode::kCancelled);
  std::vector<CorePoint> empty;
  CHECK(filter_core_points(empty, g, p, Execution{}, &out).ok());
  CHECK(out.empty());
}
