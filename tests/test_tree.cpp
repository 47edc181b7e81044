// analyze_tree on synthetic shapes with a known answer (a Y-shaped tube, closed by construction),
// and on bad input (an open mesh, a fragment, a blob).
#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <initializer_list>
#include <map>
#include <string>
#include <vector>

#include "airtree/mesh.h"
#include "airtree/mesh_stats.h"
#include "airtree/tree.h"
#include "mesh_test_shapes.h"

using namespace airtree;

namespace {

// The boundary faces of a voxel mask as a closed, outward mesh (two triangles per face, shared
// corner vertices): "cuberille". Voxel (i, j, k) is the unit cube centred at (i, j, k).
TriMesh cuberille(const std::vector<uint8_t>& m, const int64_t d[3]) {
  TriMesh out;
  std::map<std::array<int64_t, 3>, uint32_t> corner;
  auto vid = [&](int64_t x, int64_t y, int64_t z) {  // corner at (x - 0.5, y - 0.5, z - 0.5)
    auto it = corner.find({x, y, z});
    if (it != corner.end()) return it->second;
    const uint32_t id = uint32_t(out.vertex_count());
    out.vertices.insert(out.vertices.end(), {float(x) - 0.5f, float(y) - 0.5f, float(z) - 0.5f});
    corner[{x, y, z}] = id;
    return id;
  };
  auto at = [&](int64_t i, int64_t j, int64_t k) {
    if (i < 0 || j < 0 || k < 0 || i >= d[0] || j >= d[1] || k >= d[2]) return false;
    return m[size_t(i + d[0] * (j + d[1] * k))] != 0;
  };
  for (int64_t k = 0; k < d[2]; ++k)
    for (int64_t j = 0; j < d[1]; ++j)
      for (int64_t i = 0; i < d[0]; ++i) {
        if (!at(i, j, k)) continue;
        for (int axis = 0; axis < 3; ++axis)
          for (int sgn = -1; sgn <= 1; sgn += 2) {
            int64_t n[3] = {i, j, k};
            n[axis] += sgn;
            if (at(n[0], n[1], n[2])) continue;
            // The face's 4 corners, counter-clockwise seen from outside (along +sgn*axis).
            const int u = (axis + 1) % 3, v = (axis + 2) % 3;
            int64_t c[4][3];
            const int64_t du[4] = {0, 1, 1, 0}, dv[4] = {0, 0, 1, 1};
            for (int q = 0; q < 4; ++q) {
              c[q][0] = i, c[q][1] = j, c[q][2] = k;
              c[q][axis] += sgn > 0 ? 1 : 0;
              c[q][u] += du[q];
              c[q][v] += dv[q];
            }
            uint32_t id[4];
            for (int q = 0; q < 4; ++q) id[q] = vid(c[q][0], c[q][1], c[q][2]);
            if (sgn > 0)
              out.triangles.insert(out.triangles.end(), {id[0], id[1], id[2], id[0], id[2], id[3]});
            else
              out.triangles.insert(out.triangles.end(), {id[0], id[2], id[1], id[0], id[3], id[2]});
          }
      }
  return out;
}

double seg_dist(const double p[3], const double a[3], const double b[3]) {
  double ab[3], ap[3], l2 = 0, t = 0;
  for (int c = 0; c < 3; ++c)
    ab[c] = b[c] - a[c], ap[c] = p[c] - a[c], l2 += ab[c] * ab[c], t += ab[c] * ap[c];
  t = l2 > 0 ? std::fmax(0.0, std::fmin(1.0, t / l2)) : 0;
  double d = 0;
  for (int c = 0; c < 3; ++c) d += (ap[c] - t * ab[c]) * (ap[c] - t * ab[c]);
  return std::sqrt(d);
}

// A tube of radius r (mm) around the segment a-b (points of the caller, used at once).
struct Tube {
  const double* a;
  const double* b;
  double r;
};

// The voxels of a 1 mm grid of dims d within some tube.
std::vector<uint8_t> tube_mask(const int64_t d[3], std::initializer_list<Tube> tubes) {
  std::vector<uint8_t> m(size_t(d[0] * d[1] * d[2]), 0);
  for (int64_t k = 0; k < d[2]; ++k)
    for (int64_t j = 0; j < d[1]; ++j)
      for (int64_t i = 0; i < d[0]; ++i) {
        const double p[3] = {double(i), double(j), double(k)};
        for (const Tube& t : tubes)
          if (seg_dist(p, t.a, t.b) <= t.r) {
            m[size_t(i + d[0] * (j + d[1] * k))] = 1;
            break;
          }
      }
  return m;
}

// The tree of the voxels m of a 1 mm grid of dims d (identity geometry: ijk = world mm; +x is the
// patient's left, +z superior), scan-converted by cuberille into a closed mesh.
AirwayTree tree_of(const std::vector<uint8_t>& m, const int64_t d[3],
                   const TreeParams& params = TreeParams{}) {
  const TriMesh mesh = cuberille(m, d);
  VolumeGeometry g;
  for (int a = 0; a < 3; ++a) g.dims[a] = d[a];
  REQUIRE(mesh_stats(mesh, g).closed);
  AirwayTree tree;
  const Status st = analyze_tree(mesh, g, params, &tree);
  REQUIRE_MESSAGE(st.ok(), st.detail);
  return tree;
}

}  // namespace

TEST_CASE(
    "a Y-shaped tube gives a trachea and two main bronchi with the right sides, lengths and "
    "calibres") {
  // Grid of 1 mm voxels; trachea along -z from the top (z = 79) to the branch point (40, 30, 45);
  // children 35 degrees either side in the x-z plane, 30 mm long; radii 6 (trachea) and 4.5 mm.
  const int64_t d[3] = {80, 60, 80};
  const double bp[3] = {40, 30, 45}, top[3] = {40, 30, 79.4};
  const double s = std::sin(35 * 3.14159265358979 / 180), c = std::cos(35 * 3.14159265358979 / 180);
  const double left[3] = {bp[0] + 30 * s, 30, bp[2] - 30 * c},
               right[3] = {bp[0] - 30 * s, 30, bp[2] - 30 * c};
  const std::vector<uint8_t> m = tube_mask(d, {{top, bp, 6}, {bp, left, 4.5}, {bp, right, 4.5}});
  const AirwayTree tree = tree_of(m, d);
  REQUIRE(tree.branches.size() == 3);
  const TreeBranch& t = tree.branches[0];
  CHECK(t.label == "T");
  CHECK(t.generation == 0);
  CHECK(t.parent == -1);
  REQUIRE(t.children.size() == 2);
  CHECK(tree.generation_counts == std::vector<int32_t>{1, 2});
  for (int32_t id : t.children) {
    const TreeBranch& b = tree.branches[size_t(id)];
    CAPTURE(b.label);
    CHECK(b.generation == 1);
    CHECK(b.parent == 0);
    CHECK(b.terminal);
    const bool is_left = b.direction[0] > 0;
    CHECK(b.side == (is_left ? TreeSide::kLeft : TreeSide::kRight));
    CHECK(b.label == (is_left ? "L" : "R"));
    // Direction within 5 degrees of the truth.
    const double* end = is_left ? left : right;
    double u[3], n = 0, dotp = 0;
    for (int a = 0; a < 3; ++a) u[a] = end[a] - bp[a], n += u[a] * u[a];
    for (int a = 0; a < 3; ++a) dotp += b.direction[size_t(a)] * u[a] / std::sqrt(n);
    CHECK(dotp >= std::cos(5 * 3.14159265358979 / 180));
    // Length from the branch point to the end of the straight part, 30 mm: a terminal centreline
    // ends where its slabs fall below 0.85 of the full section, i.e. up to half a radius into the
    // tip's cap (measured: +1.7 and +2.1 mm). Calibre: 9 mm within half a voxel.
    CHECK(b.length_mm >= 29.0);
    CHECK(b.length_mm <= 30 + 0.5 * 4.5);
    CHECK(std::fabs(b.mean_diameter_mm - 9.0) <= 0.5);
    CHECK(b.min_diameter_mm <= b.mean_diameter_mm);
    CHECK(b.tortuosity == doctest::Approx(1.0).epsilon(0.02));
  }
  // The branch point within 1.5 voxels of the true one; the trachea 12 mm wide and 34 mm long.
  double e = 0;
  for (int a = 0; a < 3; ++a)
    e += (t.points_mm.back()[size_t(a)] - bp[a]) * (t.points_mm.back()[size_t(a)] - bp[a]);
  MESSAGE("branch point error " << std::sqrt(e) << " mm; trachea " << t.length_mm
                                << " mm, diameter " << t.mean_diameter_mm << " mm; children "
                                << tree.branches[1].length_mm << ", " << tree.branches[2].length_mm
                                << " mm, " << tree.branches[1].mean_diameter_mm << ", "
                                << tree.branches[2].mean_diameter_mm << " mm");
  CHECK(std::sqrt(e) <= 1.5);
  CHECK(std::fabs(t.mean_diameter_mm - 12.0) <= 0.5);
  CHECK(std::fabs(t.length_mm - 34.4) <= 2.0);
  CHECK(tree.total_length_mm ==
        doctest::Approx(t.length_mm + tree.branches[1].length_mm + tree.branches[2].length_mm));
  // Points: world coordinates along the branch, radii known away from the ends.
  CHECK(t.points_mm.size() == t.radius_mm.size());
  CHECK(t.points_mm.size() == t.area_mm2.size());
}

TEST_CASE(
    "a branch point is fitted to the local axes: a child that bends further on does not move it") {
  // As the Y tube, but the left child turns 45 degrees after 30 mm (its straight length) and runs on
  // 25 mm: one chain, as when a bronchus bends or runs on through a single-child continuation.
  // Axes fitted to whole chains put the branch point 10.1 mm off (the bend's pull); the local
  // axes 0.9 mm. (With the knee 18 mm from the branch point, inside the child's window, both fail:
  // 8.0 and 10.2 mm.)
  const int64_t d[3] = {104, 60, 80};
  const double bp[3] = {40, 30, 45}, top[3] = {40, 30, 79.4};
  const double s = std::sin(35 * 3.14159265358979 / 180), c = std::cos(35 * 3.14159265358979 / 180);
  const double knee[3] = {bp[0] + 30 * s, 30, bp[2] - 30 * c};
  const double s2 = std::sin(80 * 3.14159265358979 / 180),
               c2 = std::cos(80 * 3.14159265358979 / 180);
  const double left[3] = {knee[0] + 25 * s2, 30, knee[2] - 25 * c2},
               right[3] = {bp[0] - 30 * s, 30, bp[2] - 30 * c};
  const std::vector<uint8_t> m =
      tube_mask(d, {{top, bp, 6}, {bp, knee, 4.5}, {knee, left, 4.5}, {bp, right, 4.5}});
  const AirwayTree tree = tree_of(m, d);
  REQUIRE(tree.branches.size() == 3);
  const TreeBranch& t = tree.branches[0];
  double e = 0;
  for (int a = 0; a < 3; ++a)
    e += (t.points_mm.back()[size_t(a)] - bp[a]) * (t.points_mm.back()[size_t(a)] - bp[a]);
  MESSAGE("branch point error " << std::sqrt(e) << " mm");
  CHECK(std::sqrt(e) <= 1.5);
}

namespace {

double dist3(const std::array<double, 3>& a, const double b[3]) {
  return std::sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) +
                   (a[2] - b[2]) * (a[2] - b[2]));
}

}  // namespace

TEST_CASE(
    "the carina of a trachea whose main bronchi split again is found with the short child windows "
    "widened (child_axis_min_span)") {
  // The realistic phantom's carina in miniature: a trachea (radius 7.5) along -z to the branch
  // point; main bronchi of radius 6 and 5 leaving 25 and 42 degrees to either side, Lc mm long,
  // each splitting into two of radius 4 / 3.5 (30 degrees out of the plane, 18 mm). The level sets
  // separate the main bronchi near the crotch's apex, about 10 mm past the branch point, and the
  // left one's window (1-4 radii after that, 2 radii short of its own split) spans only a few mm.
  // Over Lc = 24-28 mm the worst carina error is 2.04 mm (Lc 26) without the widening, 1.17 mm
  // with it (measured; on the realistic phantom, 0.65 x 0.65 x 0.8 mm, seeds 1-3:
  // 2.23 / 3.77 / 0.88 mm -> 0.12 / 0.46 / 0.31 mm).
  const double kDeg = 3.14159265358979 / 180;
  for (const double span : {0.0, 2.0}) {
    double worst = 0;
    for (const double Lc : {24.0, 25.0, 26.0, 27.0, 28.0}) {
      const int64_t d[3] = {120, 80, 110};
      const double top[3] = {60, 40, 109.4}, bp[3] = {60, 40, 65};
      const double aR = 25 * kDeg, aL = 42 * kDeg;
      const double r[3] = {bp[0] - Lc * std::sin(aR), bp[1], bp[2] - Lc * std::cos(aR)};
      const double l[3] = {bp[0] + Lc * std::sin(aL), bp[1], bp[2] - Lc * std::cos(aL)};
      const double G = 18, g = 30 * kDeg;
      auto kid = [&](const double* o, double ax, double sy, double* out) {
        out[0] = o[0] + G * std::cos(g) * std::sin(ax);
        out[1] = o[1] + sy * G * std::sin(g);
        out[2] = o[2] - G * std::cos(g) * std::cos(ax);
      };
      double r1[3], r2[3], l1[3], l2[3];
      kid(r, -aR, 1, r1), kid(r, -aR, -1, r2), kid(l, aL, 1, l1), kid(l, aL, -1, l2);
      const std::vector<uint8_t> m = tube_mask(d, {{top, bp, 7.5},
                                                   {bp, r, 6},
                                                   {bp, l, 5},
                                                   {r, r1, 4},
                                                   {r, r2, 4},
                                                   {l, l1, 3.5},
                                                   {l, l2, 3.5}});
      TreeParams tp;
      tp.child_axis_min_span = span;
      const AirwayTree tree = tree_of(m, d, tp);
      REQUIRE(tree.branches.size() == 7);
      worst = std::fmax(worst, dist3(tree.branches[0].points_mm.back(), bp));
    }
    MESSAGE("child_axis_min_span " << span << ": worst carina error " << worst << " mm");
    if (span > 0)
      CHECK(worst <= 1.5);
    else
      CHECK(worst > 1.5);  // the case the rule is for (if this fails, the test no longer tests it)
  }
}

TEST_CASE(
    "a segment shorter than its parent's radius between two splits is no generation: the "
    "children of both splits are siblings") {
  // Trunk of radius 6 along -z to A = (40, 30, 48); one child (radius 4) leaves A 40 degrees
  // towards +x; the trunk runs on 3.5 mm (radius 5) to B, where two children (radius 4) leave 40
  // degrees towards +y and -y. A-B is shorter than the trunk's radius: the three children share
  // generation 1 and hang from the trachea (without the rule on the final centrelines the two
  // children at B came out at generation 2 below a 1-2 mm middle branch).
  const int64_t d[3] = {90, 90, 84};
  const double kDeg = 3.14159265358979 / 180;
  const double top[3] = {40, 45, 83.4}, A[3] = {40, 45, 48}, B[3] = {40, 45, 42};
  const double L = 28, s = std::sin(40 * kDeg), c = std::cos(40 * kDeg);
  const double e1[3] = {A[0] + L * s, A[1], A[2] - L * c},
               e2[3] = {B[0], B[1] + L * s, B[2] - L * c},
               e3[3] = {B[0], B[1] - L * s, B[2] - L * c};
  const std::vector<uint8_t> m =
      tube_mask(d, {{top, A, 7}, {A, B, 6}, {A, e1, 4}, {B, e2, 4}, {B, e3, 4}});
  // merge_short() (the geodesic length against the segment's own radius) is off, so that the
  // rule on the fitted centrelines is tested alone.
  TreeParams tp;
  tp.merge_factor = 0;
  const AirwayTree tree = tree_of(m, d, tp);
  std::string got;
  for (const TreeBranch& b : tree.branches)
    got += b.label + " gen " + std::to_string(b.generation) + " " + std::to_string(b.length_mm) +
           " mm; ";
  MESSAGE(got << "merged " << tree.segments_merged);
  REQUIRE(tree.branches.size() == 4);
  CHECK(tree.generation_counts == std::vector<int32_t>{1, 3});
  const double* ends[3] = {e1, e2, e3};
  for (int32_t id : tree.branches[0].children) {
    const TreeBranch& b = tree.branches[size_t(id)];
    CHECK(b.parent == 0);
    CHECK(b.terminal);
    // Each child is one of the three true ones: its last point within 3 mm of a true end (the
    // centreline ends where the cap's slabs narrow).
    double best = 1e300;
    for (const double* e : ends) best = std::fmin(best, dist3(b.points_mm.back(), e));
    CHECK(best <= 3.0);
  }
}

TEST_CASE(
    "next to a stub, a middle segment up to stub_fold_factor x its parent's radius is no "
    "generation; next to a long branch it is") {
  // Trunk of radius 6 along -z to A = (40, 45, 48); a side tube of radius 3 leaves A 60 degrees
  // towards +x; the trunk runs on 12 mm (radius 5.5) to B, where two children (radius 4) leave
  // 40 degrees towards +y and -y. With a short side tube (11 mm: its centreline, 9.3 mm, under
  // twice the trunk's radius, a stub like the pocket of the realistic phantom's seed 3) the level
  // sets resolve its split late and the segment to B comes out 5.1 mm, between spur_factor and
  // stub_fold_factor trunk radii: with the rule the two splits are one (three children of
  // generation 1), with stub_fold_factor 0 they are two (the children at B of generation 2). With
  // a long side tube (34 mm, no stub) the segment (11.4 mm) stays a generation either way.
  // spur_factor 0.5 and merge_factor 0 separate the rule from the spur rule and from
  // merge_short() (whose limits the clean tubes' late split would otherwise reach first).
  const int64_t d[3] = {90, 90, 84};
  const double kDeg = 3.14159265358979 / 180;
  const double top[3] = {40, 45, 83.4}, A[3] = {40, 45, 48}, B[3] = {40, 45, 36};
  const double L = 28, s = std::sin(40 * kDeg), c = std::cos(40 * kDeg);
  const double e2[3] = {B[0], B[1] + L * s, B[2] - L * c},
               e3[3] = {B[0], B[1] - L * s, B[2] - L * c};
  struct Case {
    double side_len, stub_fold_factor;
    std::vector<int32_t> counts;
  };
  for (const Case& k : {Case{11, 1.5, {1, 3}}, Case{11, 0, {1, 2, 2}}, Case{34, 1.5, {1, 2, 2}}}) {
    CAPTURE(k.side_len);
    CAPTURE(k.stub_fold_factor);
    const double e1[3] = {A[0] + k.side_len * std::sin(60 * kDeg), A[1],
                          A[2] - k.side_len * std::cos(60 * kDeg)};
    const std::vector<uint8_t> m =
        tube_mask(d, {{top, A, 6}, {A, B, 5.5}, {A, e1, 3}, {B, e2, 4}, {B, e3, 4}});
    TreeParams tp;
    tp.stub_fold_factor = k.stub_fold_factor;
    tp.spur_factor = 0.5;
    tp.merge_factor = 0;
    const AirwayTree tree = tree_of(m, d, tp);
    std::string got;
    for (const TreeBranch& b : tree.branches)
      got += b.label + " gen " + std::to_string(b.generation) + " " + std::to_string(b.length_mm) +
             " mm; ";
    MESSAGE(got << "merged " << tree.segments_merged);
    CHECK(tree.generation_counts == k.counts);
  }
}

TEST_CASE("a channel far narrower than its parent is no branch; a narrow real side branch stays") {
  // The Y tube (trachea radius 6, children 4.5 mm) with a side tube leaving the trachea 12 mm
  // above the branch point at right angles (+y, 16 mm long): of radius 1 (a leak through the wall,
  // below 0.25 x the trachea) it is removed with the rule, of radius 2.2 (0.37 x, an airway
  // child as narrow as the narrowest on LIDC-IDRI-0001) it stays a branch of generation 1.
  for (const double side_r : {1.0, 2.2}) {
    CAPTURE(side_r);
    const int64_t d[3] = {80, 60, 80};
    const double bp[3] = {40, 30, 45}, top[3] = {40, 30, 79.4};
    const double s = std::sin(35 * 3.14159265358979 / 180),
                 c = std::cos(35 * 3.14159265358979 / 180);
    const double left[3] = {bp[0] + 30 * s, 30, bp[2] - 30 * c},
                 right[3] = {bp[0] - 30 * s, 30, bp[2] - 30 * c};
    const double s0[3] = {40, 30, 57}, s1[3] = {40, 52, 57};
    const std::vector<uint8_t> m =
        tube_mask(d, {{top, bp, 6}, {bp, left, 4.5}, {bp, right, 4.5}, {s0, s1, side_r}});
    const AirwayTree tree = tree_of(m, d);
    std::string got;
    for (const TreeBranch& b : tree.branches)
      got += b.label + " gen " + std::to_string(b.generation) + " d " +
             std::to_string(b.mean_diameter_mm) + "; ";
    MESSAGE(got);
    if (side_r < 1.5) {
      // The trachea runs on to the true branch point; its children are the two bronchi.
      REQUIRE(tree.branches.size() == 3);
      CHECK(dist3(tree.branches[0].points_mm.back(), bp) <= 1.5);
    } else {
      REQUIRE(tree.branches.size() == 5);  // T, the side branch, the trachea's continuation, L, R
      int side = 0;
      for (const TreeBranch& b : tree.branches)
        if (b.terminal && b.points_mm.back()[1] > 45) {
          ++side;
          CHECK(b.generation == 1);
        }
      CHECK(side == 1);
    }
  }
}

TEST_CASE("bad input to the tree analysis gives one clear status, never a crash") {
  VolumeGeometry g;
  g.dims[0] = g.dims[1] = g.dims[2] = 64;
  AirwayTree tree;
  SUBCASE("an empty mesh") {
    CHECK(analyze_tree(TriMesh{}, g, TreeParams{}, &tree).code == StatusCode::kInvalidArgument);
  }
  SUBCASE("an open mesh (a box with a face missing)") {
    const float lo[3] = {10, 10, 10}, hi[3] = {40, 40, 40};
    TriMesh m = airtree_test::box_mesh(lo, hi);
    m.triangles.resize(m.triangles.size() - 6);
    const Status s = analyze_tree(m, g, TreeParams{}, &tree);
    CHECK(s.code == StatusCode::kInvalidInput);
    CHECK(s.detail.find("not closed") != std::string::npos);
  }
  SUBCASE("a fragment smaller than the grid resolves") {
    const float lo[3] = {10, 10, 10}, hi[3] = {10.5f, 10.5f, 10.5f};
    const Status s = analyze_tree(airtree_test::box_mesh(lo, hi), g, TreeParams{}, &tree);
    CHECK(s.code == StatusCode::kNoAirway);
    CHECK(s.detail.find("fragment") != std::string::npos);
  }
  SUBCASE("a blob with no branch point") {
    const double c[3] = {32, 32, 32};
    const Status s = analyze_tree(airtree_test::sphere_mesh(c, 12, 24, 48), g, TreeParams{}, &tree);
    CHECK(s.code == StatusCode::kNoAirway);
    CHECK(s.detail.find("no branch point") != std::string::npos);
  }
  SUBCASE("a triangle index out of range") {
    const float lo[3] = {10, 10, 10}, hi[3] = {40, 40, 40};
    TriMesh m = airtree_test::box_mesh(lo, hi);
    m.triangles[4] = 99;
    CHECK(analyze_tree(m, g, TreeParams{}, &tree).code == StatusCode::kInvalidArgument);
  }
  CHECK(tree.branches.empty());
}
