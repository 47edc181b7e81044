// The synthetic phantom: region intensities, tree structure, determinism, grid independence,
// the painted lumen against the truth, the gain model and the truth JSON.
#include <doctest/doctest.h>
#include <unistd.h>

#include <algorithm>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "airtree/io/volume_file.h"
#include "phantom/phantom.h"
#include "test_util.h"

using namespace airtree;

namespace {

using V3 = std::array<double, 3>;

double seg_dist(const double w[3], const V3& a, const V3& b) {
  double ab[3], ap[3], l2 = 0, dp = 0;
  for (int d = 0; d < 3; ++d)
    ab[d] = b[d] - a[d], ap[d] = w[d] - a[d], l2 += ab[d] * ab[d], dp += ab[d] * ap[d];
  const double t = std::fmin(1.0, std::fmax(0.0, l2 > 0 ? dp / l2 : 0.0));
  double d2 = 0;
  for (int d = 0; d < 3; ++d) d2 += (ap[d] - ab[d] * t) * (ap[d] - ab[d] * t);
  return std::sqrt(d2);
}

double branch_dist(const PhantomBranch& b, const double w[3]) {
  double best = 1e300;
  for (size_t s = 0; s + 1 < b.centreline_mm.size(); ++s)
    best = std::fmin(best, seg_dist(w, b.centreline_mm[s], b.centreline_mm[s + 1]));
  return best;
}

double tree_dist(const PhantomTruth& t, const double w[3]) {
  double best = 1e300;
  for (const PhantomBranch& b : t.branches) best = std::fmin(best, branch_dist(b, w));
  return best;
}

double vessel_dist(const PhantomVessel& v, const double w[3]) {
  return seg_dist(w, v.a_mm, v.b_mm);
}

// Distance from w to the nearest vessel surface (negative inside a vessel).
double vessel_clearance(const PhantomTruth& t, const double w[3]) {
  double best = 1e300;
  for (const PhantomVessel& v : t.vessels) best = std::fmin(best, vessel_dist(v, w) - v.radius_mm);
  return best;
}

// The lung ellipsoids documented in phantom.h: centres (+-46, 4, -2) mm, semi-axes (33, 60, 90) mm.
double lung_value(int side, double x, double y, double z, double margin = 0) {
  const double dx = (x - side * 46.0) / (33.0 - margin), dy = (y - 4.0) / (60.0 - margin),
               dz = (z + 2.0) / (90.0 - margin);
  return dx * dx + dy * dy + dz * dz;
}

struct Volume {
  std::vector<int16_t> hu;
  VolumeGeometry g;
  PhantomTruth truth;
  explicit Volume(const PhantomParams& p) {
    const Status s = make_phantom(p, &hu, &g, &truth);
    REQUIRE_MESSAGE(s.ok(), s.detail);
    REQUIRE(hu.size() == g.voxel_count());
  }
  uint64_t index(int64_t i, int64_t j, int64_t k) const {
    return (uint64_t(k) * uint64_t(g.dims[1]) + uint64_t(j)) * uint64_t(g.dims[0]) + uint64_t(i);
  }
  // Undoes the documented per-slice gain so that region means are comparable with nominal HU.
  double ungained(int64_t i, int64_t j, int64_t k) const {
    return (double(hu[index(i, j, k)]) + 1024.0) / double(truth.slice_gain[size_t(k)]) - 1024.0;
  }
  // Mean and standard deviation (ungained) over the voxels of a world box that satisfy keep(w).
  template <typename Keep>
  void box_stats(V3 lo, V3 hi, Keep keep, double* mean, double* sd, int64_t* count) const {
    double s = 0, s2 = 0;
    int64_t n = 0;
    for (int64_t k = 0; k < g.dims[2]; ++k)
      for (int64_t j = 0; j < g.dims[1]; ++j)
        for (int64_t i = 0; i < g.dims[0]; ++i) {
          const double ijk[3] = {double(i), double(j), double(k)};
          double w[3];
          g.index_to_world(ijk, w);
          if (w[0] < lo[0] || w[0] > hi[0] || w[1] < lo[1] || w[1] > hi[1] || w[2] < lo[2] ||
              w[2] > hi[2])
            continue;
          if (!keep(w)) continue;
          const double v = ungained(i, j, k);
          s += v, s2 += v * v, ++n;
        }
    *count = n;
    *mean = n ? s / double(n) : 0;
    *sd = n > 1 ? std::sqrt(std::fmax(0.0, s2 / double(n) - (*mean) * (*mean))) : 0;
  }
};

}  // namespace

TEST_CASE("region intensities of the default phantom match the anatomy") {
  const Volume v(PhantomParams{});
  const PhantomBranch& trachea = v.truth.branches[0];
  double mean, sd;
  int64_t n;
  // Trachea lumen, more than 3 voxels inside its wall (no partial volume), below the top slices.
  v.box_stats(
      {-20, -20, 40}, {20, 20, 95},
      [&](const double* w) { return branch_dist(trachea, w) < trachea.radius_mm - 3 * 1.25; },
      &mean, &sd, &n);
  REQUIRE(n > 1000);
  MESSAGE("trachea lumen mean " << mean << " sd " << sd << " n " << n);
  CHECK(mean ==
        doctest::Approx(-1000).epsilon(0.015));   // within 15 HU; -1024 clamping lifts it slightly
  CHECK(sd == doctest::Approx(40).epsilon(0.3));  // the noise
  // Right lower lung parenchyma, more than 2.5 mm from every vessel surface and 4 mm from every
  // bronchial centreline (the tree reaches the whole lung), so that no structure or its blur counts.
  const V3 lung_lo{-56, -6, -80}, lung_hi{-36, 14, -60};
  REQUIRE(v.truth.vessels.size() > 1000);
  v.box_stats(
      lung_lo, lung_hi,
      [&](const double* w) {
        return vessel_clearance(v.truth, w) > 2.5 && tree_dist(v.truth, w) > 4.0;
      },
      &mean, &sd, &n);
  REQUIRE(n > 500);
  MESSAGE("lung parenchyma mean " << mean << " sd " << sd << " n " << n);
  CHECK(mean == doctest::Approx(-850).epsilon(0.04));  // within ~35 HU (texture amplitude 30)
  // The same box with its vessels: brighter by about the vessel share times 900 HU.
  double mean_all, sd_all;
  v.box_stats(
      lung_lo, lung_hi, [](const double*) { return true; }, &mean_all, &sd_all, &n);
  MESSAGE("lung mean with vessels " << mean_all << " n " << n);
  CHECK(mean_all > mean + 10);
  CHECK(mean_all < -700);
  // Left lateral chest wall (soft tissue between the lung and the skin).
  v.box_stats(
      {84, -4, -40}, {88, 4, 40}, [](const double*) { return true; }, &mean, &sd, &n);
  REQUIRE(n > 500);
  MESSAGE("chest wall mean " << mean << " sd " << sd << " n " << n);
  CHECK(std::fabs(mean - 40) < 6);
  // Air outside the body, in the anterior corners.
  v.box_stats(
      {-100, -90, -100}, {-90, -84, 100}, [](const double*) { return true; }, &mean, &sd, &n);
  REQUIRE(n > 500);
  CHECK(std::fabs(mean - (-1000)) < 15);
}

TEST_CASE("the painted lumen is exactly the truth's lumen mask, walls surround it") {
  PhantomParams p;
  p.noise_hu = 0;
  p.blur_sigma_vox = 0;
  p.gain_drift = 0;
  const Volume v(p);
  std::vector<uint8_t> mask;
  REQUIRE(phantom_lumen_mask(v.truth, v.g, &mask).ok());
  int64_t lumen = 0, wrong = 0;
  for (size_t i = 0; i < mask.size(); ++i)
    if (mask[i]) ++lumen, wrong += v.hu[i] != -1000;
  CHECK(lumen > 10000);
  CHECK(wrong == 0);
  // Trachea wall: strictly between lumen and outer radius, along its upper half.
  const PhantomBranch& t = v.truth.branches[0];
  int64_t wall = 0, bad_wall = 0;
  for (int64_t k = 0; k < v.g.dims[2]; ++k)
    for (int64_t j = 0; j < v.g.dims[1]; ++j)
      for (int64_t i = 0; i < v.g.dims[0]; ++i) {
        const double ijk[3] = {double(i), double(j), double(k)};
        double w[3];
        v.g.index_to_world(ijk, w);
        if (w[2] < 50 || w[2] > 95) continue;
        const double d = branch_dist(t, w);
        if (d > t.radius_mm + 0.05 && d < t.radius_mm + t.wall_mm - 0.05) {
          ++wall;
          const int16_t h = v.hu[v.index(i, j, k)];
          bad_wall += h < -100 || h > 50;  // walls -100..+50 HU before blur (DESIGN.md)
        }
      }
  CHECK(wall > 500);
  CHECK(bad_wall == 0);
  // The esophageal air pocket is air, and more than 2 voxels away from every airway lumen.
  REQUIRE(v.truth.has_esophagus_air);
  int64_t pocket = 0, pocket_bad = 0;
  for (int64_t k = 0; k < v.g.dims[2]; ++k)
    for (int64_t j = 0; j < v.g.dims[1]; ++j)
      for (int64_t i = 0; i < v.g.dims[0]; ++i) {
        const double ijk[3] = {double(i), double(j), double(k)};
        double w[3];
        v.g.index_to_world(ijk, w);
        if (seg_dist(w, v.truth.esophagus_air_mm[0], v.truth.esophagus_air_mm[1]) >
            v.truth.esophagus_air_radius_mm)
          continue;
        ++pocket;
        pocket_bad += v.hu[v.index(i, j, k)] != -1000;
        for (const PhantomBranch& b : v.truth.branches)
          CHECK(branch_dist(b, w) - b.radius_mm > 2 * 1.25);
      }
  CHECK(pocket > 100);
  CHECK(pocket_bad == 0);
}

TEST_CASE("the tree has the documented structure: generations, radii, angles and lengths") {
  PhantomParams p;
  PhantomTruth t;
  VolumeGeometry g;
  REQUIRE(make_phantom_truth(p, &t, &g).ok());
  const auto& b = t.branches;
  // Generations 0-10; the lungs, collisions and the 0.45 mm radius floor prune the deep ones
  // (a full binary tree would have 2047 branches).
  CHECK(b.size() <= 2047);
  CHECK(b.size() >= 600);
  REQUIRE(b[0].parent == -1);
  CHECK(b[0].generation == 0);
  CHECK(b[0].radius_mm == p.trachea_radius_mm);
  // Trachea enters from the top face of the field of view.
  CHECK(b[0].centreline_mm.front()[2] == doctest::Approx(0.5 * double(g.dims[2]) * g.spacing[2]));
  int children_of_root = 0;
  for (size_t i = 1; i < b.size(); ++i) {
    CAPTURE(i);
    REQUIRE(b[i].id == int32_t(i));
    REQUIRE(b[i].parent >= 0);
    REQUIRE(b[i].parent < b[i].id);
    const PhantomBranch& par = b[size_t(b[i].parent)];
    children_of_root += b[i].parent == 0;
    CHECK(b[i].generation == par.generation + 1);
    CHECK(b[i].generation <= p.generations);
    CHECK(b[i].radius_mm < par.radius_mm);
    // Horsfield-style asymmetry: the major child 0.82 +- 0.03, the minor 0.68 +- 0.03.
    const double ratio = b[i].radius_mm / par.radius_mm;
    CHECK(((ratio >= 0.79 - 1e-12 && ratio <= 0.85 + 1e-12) ||
           (ratio >= 0.65 - 1e-12 && ratio <= 0.71 + 1e-12)));
    CHECK(b[i].radius_mm >= p.min_radius_mm);
    // Wall a fifth of the lumen diameter (growing at half that rate above a 2.5 mm radius).
    if (b[i].radius_mm <= 2.5)
      CHECK(b[i].wall_mm == doctest::Approx(std::max(0.15, 0.4 * b[i].radius_mm)));
    if (b[i].radius_mm > 2.5) CHECK(b[i].wall_mm < 0.4 * b[i].radius_mm);
    // Continuity: a child starts where its parent ends.
    for (int d = 0; d < 3; ++d) CHECK(b[i].centreline_mm.front()[d] == par.centreline_mm.back()[d]);
    if (b[i].generation >= 2) {
      const V3 &a0 = par.centreline_mm[par.centreline_mm.size() - 2],
               &a1 = par.centreline_mm.back();
      const V3 &c0 = b[i].centreline_mm.front(), &c1 = b[i].centreline_mm.back();
      double pd[3], cd[3], pl = 0, cl = 0, dp = 0;
      for (int d = 0; d < 3; ++d)
        pd[d] = a1[d] - a0[d], cd[d] = c1[d] - c0[d], pl += pd[d] * pd[d], cl += cd[d] * cd[d],
        dp += pd[d] * cd[d];
      const double angle = std::acos(dp / std::sqrt(pl * cl)) * 180 / 3.14159265358979323846;
      CHECK(angle >= 20 - 1e-9);
      CHECK(angle <= 60 + 1e-9);
      // Three lumen diameters +- 20 %, shortened to 0.7 or 0.5 where the lung or a bronchus is in the way.
      const double len_over_d = std::sqrt(cl) / (2 * b[i].radius_mm);
      CHECK(len_over_d >= 0.5 * 0.8 * 3 - 1e-9);
      CHECK(len_over_d <= 1.2 * 3 + 1e-9);
    }
    // Every centreline point lies inside the field of view.
    for (const V3& q : b[i].centreline_mm) {
      const V3 ijk = phantom_to_ijk(g, q);
      for (int d = 0; d < 3; ++d) {
        CHECK(ijk[d] >= 0);
        CHECK(ijk[d] <= double(g.dims[d] - 1));
      }
    }
  }
  CHECK(children_of_root == 2);
  // Calibres follow Weibel's model: the mean lumen diameter of generations 0-7 within 25 % of
  // 18, 12.2, 8.3, 5.6, 4.5, 3.5, 2.8, 2.3 mm (generation 0: the 15 mm trachea).
  const double weibel[8] = {15.0, 12.2, 8.3, 5.6, 4.5, 3.5, 2.8, 2.3};
  for (int gen = 0; gen <= 7; ++gen) {
    double sum = 0;
    int count = 0;
    for (const PhantomBranch& x : b)
      if (x.generation == gen) sum += 2 * x.radius_mm, ++count;
    CAPTURE(gen);
    REQUIRE(count > 0);
    CHECK(std::fabs(sum / count - weibel[gen]) <= 0.25 * weibel[gen]);
  }
  // Deeper generations exist down to generation 10, with the wide range of calibres of an
  // asymmetric tree.
  int deepest = 0;
  for (const PhantomBranch& x : b) deepest = std::max(deepest, int(x.generation));
  CHECK(deepest == 10);
  CHECK(t.slice_gain.size() == size_t(g.dims[2]));
  for (float gk : t.slice_gain) CHECK(std::fabs(gk - 1.0f) <= p.gain_drift + 1e-6);
}

TEST_CASE("a fixed seed gives identical volumes and another seed another tree") {
  const PhantomParams p = phantom_params_for_dims(80, 72, 80);
  const Volume a(p), b(p);
  CHECK(a.hu == b.hu);
  PhantomParams q = p;
  q.seed = 2;
  const Volume c(q);
  CHECK(a.hu != c.hu);
  bool same_tree = a.truth.branches.size() == c.truth.branches.size();
  for (size_t i = 0; same_tree && i < a.truth.branches.size(); ++i)
    same_tree = a.truth.branches[i].radius_mm == c.truth.branches[i].radius_mm;
  CHECK_FALSE(same_tree);
}

TEST_CASE("a twice finer grid holds the same anatomy in millimetres") {
  const PhantomParams coarse = phantom_params_for_dims(160, 144, 160);
  const PhantomParams fine = phantom_params_for_dims(320, 288, 320);
  CHECK(coarse.spacing[0] == 1.25);
  CHECK(fine.spacing[1] == 0.625);
  const Volume a(coarse), b(fine);
  REQUIRE(a.truth.branches.size() == b.truth.branches.size());
  for (size_t i = 0; i < a.truth.branches.size(); ++i) {
    const auto& x = a.truth.branches[i];
    const auto& y = b.truth.branches[i];
    CHECK(x.radius_mm == y.radius_mm);
    REQUIRE(x.centreline_mm.size() == y.centreline_mm.size());
    for (size_t k = 0; k < x.centreline_mm.size(); ++k)
      for (int d = 0; d < 3; ++d)
        CHECK(x.centreline_mm[k][d] == doctest::Approx(y.centreline_mm[k][d]).epsilon(1e-12));
  }
  // Both grids cover the same box.
  for (int d = 0; d < 3; ++d) {
    CHECK(a.g.origin[d] - 0.5 * a.g.spacing[d] ==
          doctest::Approx(b.g.origin[d] - 0.5 * b.g.spacing[d]));
  }
  // Lumen volume (mL) and its centroid (mm) agree between the grids.
  double vol[2], cen[2][3];
  const Volume* vs[2] = {&a, &b};
  for (int s = 0; s < 2; ++s) {
    std::vector<uint8_t> m;
    REQUIRE(phantom_lumen_mask(vs[s]->truth, vs[s]->g, &m).ok());
    double n = 0, c[3] = {0, 0, 0};
    for (int64_t k = 0; k < vs[s]->g.dims[2]; ++k)
      for (int64_t j = 0; j < vs[s]->g.dims[1]; ++j)
        for (int64_t i = 0; i < vs[s]->g.dims[0]; ++i)
          if (m[vs[s]->index(i, j, k)]) {
            const double ijk[3] = {double(i), double(j), double(k)};
            double w[3];
            vs[s]->g.index_to_world(ijk, w);
            n += 1, c[0] += w[0], c[1] += w[1], c[2] += w[2];
          }
    vol[s] = n * vs[s]->g.spacing[0] * vs[s]->g.spacing[1] * vs[s]->g.spacing[2] / 1000.0;
    for (int d = 0; d < 3; ++d) cen[s][d] = c[d] / n;
  }
  MESSAGE("lumen volume " << vol[0] << " / " << vol[1] << " mL, centroid dz "
                          << cen[0][2] - cen[1][2] << " mm");
  CHECK(vol[0] == doctest::Approx(vol[1]).epsilon(0.05));
  for (int d = 0; d < 3; ++d) CHECK(std::fabs(cen[0][d] - cen[1][d]) < 0.2);  // a sixth of a voxel
  // The mean HU over the whole box (a volume integral) agrees too.
  double mean[2];
  for (int s = 0; s < 2; ++s) {
    double sum = 0;
    for (int16_t h : vs[s]->hu) sum += h;
    mean[s] = sum / double(vs[s]->hu.size());
  }
  CHECK(std::fabs(mean[0] - mean[1]) < 3.0);
}

TEST_CASE("the slice gain is applied to HU + 1024 as documented") {
  PhantomParams p = phantom_params_for_dims(80, 72, 80);
  p.noise_hu = 0;
  PhantomParams flat = p;
  flat.gain_drift = 0;
  const Volume a(p), b(flat);
  int64_t bad = 0;
  for (int64_t k = 0; k < a.g.dims[2]; ++k) {
    const double gk = a.truth.slice_gain[size_t(k)];
    for (int64_t j = 0; j < a.g.dims[1]; ++j)
      for (int64_t i = 0; i < a.g.dims[0]; ++i) {
        const double expect =
            std::fmax(-1024.0, (double(b.hu[b.index(i, j, k)]) + 1024.0) * gk - 1024.0);
        bad += std::fabs(double(a.hu[a.index(i, j, k)]) - expect) > 0.5 + 1e-9;
      }
  }
  CHECK(bad == 0);
  bool varies = false;
  for (float g : a.truth.slice_gain) varies = varies || std::fabs(g - 1.0f) > 0.01f;
  CHECK(varies);
}

TEST_CASE("the truth JSON lists every branch with both centreline forms") {
  PhantomTruth t;
  VolumeGeometry g;
  REQUIRE(make_phantom_truth(PhantomParams{}, &t, &g).ok());
  const std::string dir = airtree_test::temp_dir();
  const std::string path = dir + "/truth.json";
  REQUIRE(write_truth_json(path, t, g).ok());
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string s = ss.str();
  auto count = [&s](const std::string& key) {
    size_t n = 0;
    for (size_t p = s.find(key); p != std::string::npos; p = s.find(key, p + 1)) ++n;
    return n;
  };
  CHECK(count("\"id\": ") == t.branches.size());
  CHECK(count("\"centreline_ijk\": ") == t.branches.size());
  CHECK(count("\"centreline_mm\": ") == t.branches.size());
  CHECK(s.find("\"dims\": [308,277,250]") != std::string::npos);
  CHECK(s.find("\"parent\": -1") != std::string::npos);
  // Braces and brackets balance (a cheap structural check; no JSON parser in the tests).
  int depth = 0, min_depth = 0;
  for (char c : s) {
    depth += (c == '{' || c == '[') - (c == '}' || c == ']');
    min_depth = std::min(min_depth, depth);
  }
  CHECK(depth == 0);
  CHECK(min_depth == 0);
  std::remove(path.c_str());
  const Status bad = write_truth_json(dir + "/missing/dir/truth.json", t, g);
  CHECK(bad.code == StatusCode::kIoError);
  ::rmdir(dir.c_str());
}

TEST_CASE("invalid phantom parameters are rejected with invalid_argument") {
  PhantomParams p;
  std::vector<int16_t> hu;
  VolumeGeometry g;
  PhantomTruth t;
  p.dims[1] = 0;
  CHECK(make_phantom(p, &hu, &g, &t).code == StatusCode::kInvalidArgument);
  p = PhantomParams{};
  p.spacing[2] = -1;
  CHECK(make_phantom_truth(p, &t, &g).code == StatusCode::kInvalidArgument);
  p = PhantomParams{};
  p.generations = -1;
  CHECK(make_phantom_truth(p, &t, &g).code == StatusCode::kInvalidArgument);
}

TEST_CASE("the bundled LIDC crop is an exact sub-block of the shared scan, geometry included") {
  AIRTREE_REQUIRE_SHARED(full_path, "lidc-idri-0001/ct_small.nii.gz");
  io::VolumeFile crop, full, labels;
  Status s =
      io::open_volume(airtree_test::test_data("lidc0001_crop.nii.gz"), io::ReadOptions{}, &crop);
  REQUIRE_MESSAGE(s.ok(), s.detail);
  s = io::open_volume(full_path, io::ReadOptions{}, &full);
  REQUIRE_MESSAGE(s.ok(), s.detail);
  s = io::open_volume(airtree_test::test_data("lidc0001_crop_labels.nii.gz"), io::ReadOptions{},
                      &labels);
  REQUIRE_MESSAGE(s.ok(), s.detail);
  const VolumeView& c = crop.view();
  const VolumeView& f = full.view();
  // The box written by tools/phantom/make_bundled_crop.py.
  const int64_t off[3] = {35, 25, 40};
  REQUIRE(c.geometry.dims[0] == 121);
  REQUIRE(c.geometry.dims[1] == 91);
  REQUIRE(c.geometry.dims[2] == 78);
  const double corner[3] = {double(off[0]), double(off[1]), double(off[2])};
  double expect[3];
  f.geometry.index_to_world(corner, expect);
  for (int d = 0; d < 3; ++d) {
    CHECK(c.geometry.spacing[d] == doctest::Approx(f.geometry.spacing[d]).epsilon(1e-6));
    CHECK(c.geometry.origin[d] == doctest::Approx(expect[d]).epsilon(1e-6));
  }
  for (int e = 0; e < 9; ++e)
    CHECK(c.geometry.direction[e] == doctest::Approx(f.geometry.direction[e]));
  int64_t differ = 0;
  for (int64_t k = 0; k < c.geometry.dims[2]; ++k)
    for (int64_t j = 0; j < c.geometry.dims[1]; ++j)
      for (int64_t i = 0; i < c.geometry.dims[0]; ++i)
        differ += c.hu(i, j, k) != f.hu(i + off[0], j + off[1], k + off[2]);
  CHECK(differ == 0);
  // All 4546 trachea voxels of the input (count by nibabel on labels_small.nii.gz) are in the crop.
  int64_t trachea = 0;
  const VolumeView& l = labels.view();
  for (int64_t k = 0; k < l.geometry.dims[2]; ++k)
    for (int64_t j = 0; j < l.geometry.dims[1]; ++j)
      for (int64_t i = 0; i < l.geometry.dims[0]; ++i) trachea += l.hu(i, j, k) == 16.0f;
  CHECK(trachea == 4546);
}

namespace {

// Bright 2D "holes" of one lung in a slice: 4-connected components of pixels above -500 HU none of
// whose 4-neighbours lies outside the lung ellipse (so they are enclosed by dark lung pixels, i.e.
// holes of the dark lung component in the sense of paper III-A). Flood fill from scratch.
// axis: the slice normal (0: sagittal x = c, 1: coronal y = c, 2: axial z = c).
int count_lung_holes(const Volume& v, int axis, double c_mm, int side) {
  const int ua = axis == 0 ? 1 : 0, va = axis == 2 ? 1 : 2;
  const VolumeGeometry& g = v.g;
  const int64_t nu = g.dims[ua], nv = g.dims[va];
  const int64_t w0 = int64_t(std::lround((c_mm - g.origin[axis]) / g.spacing[axis]));
  auto at = [&](int64_t u, int64_t q, int16_t* hu, double* w) {
    int64_t ijk[3];
    ijk[axis] = w0, ijk[ua] = u, ijk[va] = q;
    const double f[3] = {double(ijk[0]), double(ijk[1]), double(ijk[2])};
    g.index_to_world(f, w);
    *hu = v.hu[v.index(ijk[0], ijk[1], ijk[2])];
  };
  std::vector<uint8_t> bright(size_t(nu * nv)), inside(size_t(nu * nv));
  for (int64_t q = 0; q < nv; ++q)
    for (int64_t u = 0; u < nu; ++u) {
      int16_t h;
      double w[3];
      at(u, q, &h, w);
      bright[size_t(q * nu + u)] = h > -500;
      inside[size_t(q * nu + u)] = lung_value(side, w[0], w[1], w[2]) < 1.0;
    }
  std::vector<uint8_t> seen(bright.size(), 0);
  std::vector<int64_t> stack;
  int holes = 0;
  for (int64_t s = 0; s < nu * nv; ++s) {
    if (!bright[size_t(s)] || seen[size_t(s)] || !inside[size_t(s)]) continue;
    bool enclosed = true;
    stack.assign(1, s);
    seen[size_t(s)] = 1;
    while (!stack.empty()) {
      const int64_t p = stack.back();
      stack.pop_back();
      const int64_t u = p % nu, q = p / nu;
      const int64_t nb[4][2] = {{u - 1, q}, {u + 1, q}, {u, q - 1}, {u, q + 1}};
      for (const auto& n : nb) {
        if (n[0] < 0 || n[1] < 0 || n[0] >= nu || n[1] >= nv) {
          enclosed = false;
          continue;
        }
        const int64_t m = n[1] * nu + n[0];
        if (!inside[size_t(m)]) enclosed = false;
        if (bright[size_t(m)] && !seen[size_t(m)]) seen[size_t(m)] = 1, stack.push_back(m);
      }
    }
    holes += enclosed;
  }
  return holes;
}

}  // namespace

TEST_CASE("every lung slice of the default phantom is riddled with vessel sections (holes)") {
  // Real chest CT: a lung cross-section is never hole-free, so it yields no core point (III-A).
  const Volume v(PhantomParams{});
  for (int side = -1; side <= 1; side += 2) {
    CAPTURE(side);
    for (double z : {-30.0, -15.0, 0.0}) {
      CAPTURE(z);
      const int h = count_lung_holes(v, 2, z, side);
      MESSAGE("axial z " << z << " side " << side << ": " << h << " holes");
      CHECK(h > 15);
    }
    const int cor = count_lung_holes(v, 1, 4.0, side);
    MESSAGE("coronal y 4 side " << side << ": " << cor << " holes");
    CHECK(cor > 20);
    const int sag = count_lung_holes(v, 0, side * 50.0, side);
    MESSAGE("sagittal x " << side * 50 << ": " << sag << " holes");
    CHECK(sag > 30);
  }
  // Without vessels the lungs are homogeneous: the only holes are the bronchial walls cut by the
  // slice, at most one per branch whose wall reaches it (16 and 7 holes at z = -30 for seed 1).
  PhantomParams none;
  none.vessels = false;
  const Volume w(none);
  CHECK(w.truth.vessels.empty());
  for (int side = -1; side <= 1; side += 2) {
    int crossing = 0;
    for (const PhantomBranch& b : w.truth.branches) {
      const double z0 = b.centreline_mm.front()[2], z1 = b.centreline_mm.back()[2];
      const double x = 0.5 * (b.centreline_mm.front()[0] + b.centreline_mm.back()[0]);
      const double reach = b.radius_mm + b.wall_mm;  // the wall, not only the centreline, is cut
      crossing +=
          std::fmin(z0, z1) - reach <= -30.0 && std::fmax(z0, z1) + reach >= -30.0 && x * side > 0;
    }
    CAPTURE(crossing);
    CHECK(count_lung_holes(w, 2, -30.0, side) <= crossing);
  }
}

TEST_CASE("vessels fill a realistic share of the lungs and keep clear of the airways") {
  // The default anatomy on a 1.25 mm grid (the tree is grid-independent; a finer grid only costs
  // time in the per-voxel distance checks below).
  PhantomParams p = phantom_params_for_dims(160, 144, 160);
  p.noise_hu = 0;
  p.blur_sigma_vox = 0;
  p.gain_drift = 0;
  const Volume v(p);
  // Share of lung-ellipsoid voxels painted as vessel (exactly 40 HU: the parenchyma texture stays
  // within -860 +- 30), excluding voxels within an airway's outer radius (walls may be 40 HU).
  // Real lungs: vessels incl. partial volume are ~5-12 % of the lung volume in CT (blood ~0.45 L
  // in 5-6 L of lung, of which capillaries are parenchyma); we accept 6-12 %.
  int64_t lung = 0, vessel = 0;
  for (int64_t k = 0; k < v.g.dims[2]; ++k)
    for (int64_t j = 0; j < v.g.dims[1]; ++j)
      for (int64_t i = 0; i < v.g.dims[0]; ++i) {
        const double ijk[3] = {double(i), double(j), double(k)};
        double w[3];
        v.g.index_to_world(ijk, w);
        if (lung_value(-1, w[0], w[1], w[2]) >= 1 && lung_value(1, w[0], w[1], w[2]) >= 1) continue;
        bool in_airway = false;
        for (const PhantomBranch& b : v.truth.branches)
          if (branch_dist(b, w) < b.radius_mm + b.wall_mm + 0.01) {
            in_airway = true;
            break;
          }
        if (in_airway) continue;
        ++lung;
        vessel += v.hu[v.index(i, j, k)] == 40;
      }
  const double share = double(vessel) / double(lung);
  MESSAGE("vessel share of the lungs " << share << " (" << vessel << " / " << lung << " voxels)");
  CHECK(share > 0.06);
  CHECK(share < 0.12);
  // Clearance: every lung-tree vessel surface stays at least the airway wall + 1 mm outside every
  // airway lumen. Oracle: the vessel axis sampled every 0.2 mm against every airway segment.
  int64_t tree = 0, violations = 0, outside_lung = 0;
  double worst = 1e300;
  for (const PhantomVessel& s : v.truth.vessels) {
    if (s.beside_bronchus) continue;
    ++tree;
    const double len = seg_dist(s.a_mm.data(), s.b_mm, s.b_mm);
    const int steps = std::max(1, int(std::ceil(len / 0.2)));
    for (int q = 0; q <= steps; ++q) {
      double w[3];
      for (int d = 0; d < 3; ++d) w[d] = s.a_mm[d] + (s.b_mm[d] - s.a_mm[d]) * q / steps;
      for (const PhantomBranch& b : v.truth.branches) {
        const double margin = branch_dist(b, w) - s.radius_mm - b.radius_mm - b.wall_mm - 1.0;
        worst = std::fmin(worst, margin);
        violations += margin < -1e-9;
      }
    }
    // The distal end lies inside the lung, the vessel surface 1 mm inside its boundary (trunks
    // start in the mediastinum, so only the distal end is checked).
    const int side = s.b_mm[0] < 0 ? -1 : 1;
    outside_lung +=
        lung_value(side, s.b_mm[0], s.b_mm[1], s.b_mm[2], s.radius_mm + 1.0) > 1.0 + 1e-9;
  }
  MESSAGE(tree << " tree vessels, worst airway clearance margin " << worst << " mm");
  CHECK(tree > 2000);
  CHECK(violations == 0);
  CHECK(outside_lung == 0);
}

TEST_CASE("the vascular trees branch like pulmonary vessels") {
  PhantomTruth t;
  VolumeGeometry g;
  const PhantomParams p;
  REQUIRE(make_phantom_truth(p, &t, &g).ok());
  int64_t children = 0, ratio_ok = 0, roots[2] = {0, 0}, terminals = 0;
  std::vector<int> kids(t.vessels.size(), 0);
  for (size_t i = 0; i < t.vessels.size(); ++i) {
    const PhantomVessel& v = t.vessels[i];
    CAPTURE(i);
    // Tree vessels stop at the minimum radius; the artery beside a bronchus has its calibre.
    if (!v.beside_bronchus) CHECK(v.radius_mm >= p.vessel_min_radius_mm - 1e-12);
    const double len = seg_dist(v.a_mm.data(), v.b_mm, v.b_mm);
    if (v.parent < 0) {
      if (!v.beside_bronchus) ++roots[v.b_mm[0] < 0 ? 0 : 1];
      continue;
    }
    REQUIRE(size_t(v.parent) < i);
    const PhantomVessel& par = t.vessels[size_t(v.parent)];
    ++kids[size_t(v.parent)];
    CHECK(v.beside_bronchus == par.beside_bronchus);
    CHECK(v.generation == par.generation + 1);
    for (int d = 0; d < 3; ++d) CHECK(v.a_mm[d] == par.b_mm[d]);
    if (v.beside_bronchus) continue;
    ++children;
    const double ratio = v.radius_mm / par.radius_mm;
    CHECK(ratio < 0.95);
    ratio_ok += ratio >= 0.68 && ratio <= 0.9;
    double dp = 0, pl = 0, cl = 0;
    for (int d = 0; d < 3; ++d) {
      const double a = par.b_mm[d] - par.a_mm[d], b = v.b_mm[d] - v.a_mm[d];
      dp += a * b, pl += a * a, cl += b * b;
    }
    const double angle = std::acos(std::fmax(-1.0, std::fmin(1.0, dp / std::sqrt(pl * cl)))) * 180 /
                         3.14159265358979323846;
    CHECK(angle >= 20 - 1e-6);
    CHECK(angle <= 50 + 1e-6);
    CHECK(len >= 2 * v.radius_mm - 1e-9);  // 4-6 r, shortened to 0.7 or 0.5 when blocked
    CHECK(len <= 6 * v.radius_mm + 1e-9);
  }
  for (size_t i = 0; i < t.vessels.size(); ++i)
    terminals += !t.vessels[i].beside_bronchus && kids[i] == 0;
  MESSAGE(children << " child vessels, " << terminals << " terminals, trunks " << roots[0] << " / "
                   << roots[1]);
  CHECK(double(ratio_ok) > 0.9 * double(children));
  CHECK(roots[0] >= p.vessel_roots);
  CHECK(roots[1] >= p.vessel_roots);
  // Roughly vessel_density terminals per mL of lung (each lung: 4/3 pi 33 60 90 mm^3 = 746 mL);
  // a terminal serves 6..11 territory points, so about 0.55-1 terminals per density unit.
  CHECK(double(terminals) > 0.5 * p.vessel_density * 2 * 746);
  CHECK(double(terminals) < 1.0 * p.vessel_density * 2 * 746);
}
