// Wall points (paper III-C) on phantoms whose isosurface is known analytically.
#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "airtree/wall_points.h"
#include "test_util.h"

using namespace airtree;

namespace {
// The paper's unbounded rays (these tests use core points without a component size) ending at
// the threshold crossing.
WallPointParams paper_params() {
  WallPointParams p;
  p.ray_length_factor = 0;
  p.edge_window = 0;
  return p;
}
}  // namespace

namespace {

// An in-memory float32 volume; value = f(physical distance to centre).
struct Phantom {
  std::vector<float> voxels;
  std::vector<const unsigned char*> slices;
  VolumeView view;
  double centre[3];  // ijk

  template <typename F>
  Phantom(int64_t n0, int64_t n1, int64_t n2, const double spacing[3], const double c[3], F f) {
    voxels.resize(size_t(n0 * n1 * n2));
    for (int64_t k = 0; k < n2; ++k)
      for (int64_t j = 0; j < n1; ++j)
        for (int64_t i = 0; i < n0; ++i) {
          const double dx = (i - c[0]) * spacing[0], dy = (j - c[1]) * spacing[1],
                       dz = (k - c[2]) * spacing[2];
          voxels[size_t((k * n1 + j) * n0 + i)] = float(f(std::sqrt(dx * dx + dy * dy + dz * dz)));
        }
    for (int64_t k = 0; k < n2; ++k)
      slices.push_back(reinterpret_cast<const unsigned char*>(&voxels[size_t(k * n1 * n0)]));
    view.geometry.dims[0] = n0, view.geometry.dims[1] = n1, view.geometry.dims[2] = n2;
    for (int a = 0; a < 3; ++a) view.geometry.spacing[a] = spacing[a], centre[a] = c[a];
    view.type = VoxelType::kF32;
    view.slices = slices.data();
  }
  double radius(const WallPoint& w) const {
    const double dx = (w.x - centre[0]) * view.geometry.spacing[0],
                 dy = (w.y - centre[1]) * view.geometry.spacing[1],
                 dz = (w.z - centre[2]) * view.geometry.spacing[2];
    return std::sqrt(dx * dx + dy * dy + dz * dz);
  }
};

// Dark ball, bright outside, smooth (logistic) radial profile: the -500 isosurface is r = R.
double ball_profile(double r, double R) {
  return -1000.0 + 1000.0 / (1.0 + std::exp(-(r - R) / 1.5));
}

CorePoint core_at(const double c[3], float threshold, float uncertainty) {
  CorePoint p;
  p.x = float(c[0]), p.y = float(c[1]), p.z = float(c[2]);
  p.threshold = threshold;
  p.uncertainty = uncertainty;
  return p;
}

}  // namespace

TEST_CASE("wall points from the centre of a ball lie on the threshold isosurface") {
  const double sp[3] = {0.8, 0.8, 1.5};  // anisotropic: the ball is round in physical space
  const double c[3] = {31.3, 30.8, 17.4};
  const double R = 14.0;  // mm
  Phantom ph(64, 64, 36, sp, c, [R](double r) { return ball_profile(r, R); });
  std::vector<CorePoint> cores = {core_at(c, -500.0f, 0.25f)};
  WallPointParams p = paper_params();
  p.rays = 2000;
  std::vector<WallPoint> out;
  REQUIRE(compute_wall_points(ph.view, cores, p, Execution{}, &out).ok());
  REQUIRE(out.size() == 2000);
  double worst_v = 0, worst_r = 0, mean[3] = {0, 0, 0};
  size_t equatorial = 0;
  for (const WallPoint& w : out) {
    CHECK(w.uncertainty == 0.25f);
    worst_v = std::max(worst_v, std::fabs(double(ph.view.sample(w.x, w.y, w.z)) + 500.0));
    const double r = ph.radius(w);
    worst_r = std::max(worst_r, std::fabs(r - R));
    const double u[3] = {(w.x - c[0]) * sp[0] / r, (w.y - c[1]) * sp[1] / r,
                         (w.z - c[2]) * sp[2] / r};
    for (int a = 0; a < 3; ++a) mean[a] += u[a] / double(out.size());
    equatorial += std::fabs(u[2]) < 0.5;
  }
  MESSAGE("max |sample - T| = " << worst_v << " HU, max |r - R| = " << worst_r << " mm");
  // Bisection to 1e-3 mean spacing; the profile's slope at R is ~170 HU/mm, so |sample - T|
  // stays well below 1 HU. Trilinear interpolation of the sampled profile moves the isosurface by
  // much less than a tenth of a voxel.
  CHECK(worst_v < 1.0);
  CHECK(worst_r < 0.1);
  // Directions are uniform in physical space: the mean direction is ~0 (sd 0.013 per axis) and,
  // by Archimedes' theorem, |u_z| < 0.5 for half of them (sd 0.011).
  for (int a = 0; a < 3; ++a) CHECK(std::fabs(mean[a]) < 0.06);
  CHECK(std::fabs(double(equatorial) / double(out.size()) - 0.5) < 0.05);
}

TEST_CASE("stratified rays cover the sphere evenly, with a different rotation per core point") {
  const double sp[3] = {0.8, 0.8, 1.5};
  const double c[3] = {31.3, 30.8, 17.4}, c2[3] = {32.1, 31.2, 17.9};
  const double R = 14.0;
  Phantom ph(64, 64, 36, sp, c, [R](double r) { return ball_profile(r, R); });
  std::vector<CorePoint> cores = {core_at(c, -500.0f, 0.25f), core_at(c2, -500.0f, 0.25f)};
  WallPointParams p = paper_params();
  p.rays = 500;
  p.ray_pattern = 1;
  std::vector<WallPoint> out;
  REQUIRE(compute_wall_points(ph.view, cores, p, Execution{}, &out).ok());
  REQUIRE(out.size() == 1000);
  // Directions of the first core point (the ball is centred on it).
  std::vector<std::array<double, 3>> u(500);
  double mean[3] = {0, 0, 0}, nearest_max = 0;
  for (size_t i = 0; i < 500; ++i) {
    const double r = ph.radius(out[i]);
    CHECK(std::fabs(r - R) < 0.1);
    u[i] = {(out[i].x - c[0]) * sp[0] / r, (out[i].y - c[1]) * sp[1] / r,
            (out[i].z - c[2]) * sp[2] / r};
    for (int a = 0; a < 3; ++a) mean[a] += u[i][a] / 500.0;
  }
  // Stratified: the mean direction is far nearer 0 than the random sd 1/sqrt(3*500) = 0.026,
  // and no direction is far from its nearest neighbour (uniform random: the largest
  // nearest-neighbour gap of 500 directions is about twice the lattice's 0.16 rad).
  for (size_t i = 0; i < 500; ++i) {
    double best = 4;
    for (size_t j = 0; j < 500; ++j)
      if (j != i) {
        const double dx = u[i][0] - u[j][0], dy = u[i][1] - u[j][1], dz = u[i][2] - u[j][2];
        best = std::min(best, dx * dx + dy * dy + dz * dz);
      }
    nearest_max = std::max(nearest_max, std::sqrt(best));
  }
  MESSAGE("stratified: |mean| " << std::fabs(mean[0]) << " " << std::fabs(mean[1]) << " "
                                << std::fabs(mean[2]) << ", largest nearest-neighbour gap "
                                << nearest_max);
  for (int a = 0; a < 3; ++a) CHECK(std::fabs(mean[a]) < 0.005);
  CHECK(nearest_max < 0.2);
  // The second core point's lattice is rotated differently: its directions are not the first's.
  size_t same_dir = 0;
  for (size_t i = 0; i < 500; ++i) {
    const double r = ph.radius(out[500 + i]);
    const double v[3] = {(out[500 + i].x - c2[0]) * sp[0], (out[500 + i].y - c2[1]) * sp[1],
                         (out[500 + i].z - c2[2]) * sp[2]};
    const double len = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    (void)r;
    same_dir += std::fabs(v[0] / len - u[i][0]) + std::fabs(v[1] / len - u[i][1]) +
                    std::fabs(v[2] / len - u[i][2]) <
                0.05;
  }
  CHECK(same_dir < 25);
  p.ray_pattern = 2;
  CHECK(compute_wall_points(ph.view, cores, p, Execution{}, &out).code ==
        StatusCode::kInvalidArgument);
}

TEST_CASE("wall points stop at the first crossing of a thin bright shell") {
  const double sp[3] = {1, 1, 1};
  const double c[3] = {25, 25, 25};
  // Dark inside r < 8, a bright shell 8..10, dark again outside: rays must stop near r = 8.
  Phantom ph(51, 51, 51, sp, c, [](double r) { return (r > 8.0 && r < 10.0) ? 0.0 : -1000.0; });
  std::vector<CorePoint> cores = {core_at(c, -500.0f, 1.0f)};
  std::vector<WallPoint> out;
  REQUIRE(compute_wall_points(ph.view, cores, paper_params(), Execution{}, &out).ok());
  REQUIRE(out.size() == 200);
  for (const WallPoint& w : out) {
    CHECK(ph.radius(w) > 7.0);
    CHECK(ph.radius(w) < 9.5);
    CHECK(std::fabs(ph.view.sample(w.x, w.y, w.z) + 500.0f) < 1.0f);
  }
}

TEST_CASE("rays that never reach the threshold end exactly on the volume box") {
  const double sp[3] = {0.6, 0.9, 2.0};
  const double c[3] = {10.2, 7.7, 5.1};
  Phantom ph(30, 20, 12, sp, c, [](double) { return -1000.0; });
  std::vector<CorePoint> cores = {core_at(c, -500.0f, 1.0f)};
  std::vector<WallPoint> out;
  REQUIRE(compute_wall_points(ph.view, cores, paper_params(), Execution{}, &out).ok());
  REQUIRE(out.size() == 200);
  const double hi[3] = {29, 19, 11};
  for (const WallPoint& w : out) {
    const double p[3] = {w.x, w.y, w.z};
    int on_face = 0;
    for (int a = 0; a < 3; ++a) {
      CHECK(p[a] >= 0.0);
      CHECK(p[a] <= hi[a]);
      on_face += std::fabs(p[a]) < 1e-4 || std::fabs(p[a] - hi[a]) < 1e-4;
    }
    CHECK(on_face >= 1);
  }
}

TEST_CASE("core points that are bright or outside emit nothing; order follows the input") {
  const double sp[3] = {1, 1, 1};
  const double c[3] = {20, 20, 20};
  Phantom ph(41, 41, 41, sp, c, [](double r) { return ball_profile(r, 10.0); });
  const double c2[3] = {21, 19, 20}, far[3] = {1, 1, 1}, outside[3] = {-3, 5, 5};
  std::vector<CorePoint> cores = {core_at(c, -500.0f, 3.0f), core_at(far, -500.0f, 4.0f),
                                  core_at(outside, -500.0f, 5.0f), core_at(c2, -500.0f, 6.0f)};
  WallPointParams p = paper_params();
  p.rays = 50;
  std::vector<WallPoint> one, two;
  REQUIRE(compute_wall_points(ph.view, cores, p, Execution{}, &one).ok());
  REQUIRE(one.size() == 100);  // (1,1,1) is bright, (-3,5,5) is outside the box
  for (size_t i = 0; i < 100; ++i) CHECK(one[i].uncertainty == (i < 50 ? 3.0f : 6.0f));
  REQUIRE(compute_wall_points(ph.view, cores, p, airtree_test::exec_with(2), &two).ok());
  REQUIRE(two.size() == one.size());
  for (size_t i = 0; i < one.size(); ++i)
    CHECK((one[i].x == two[i].x && one[i].y == two[i].y && one[i].z == two[i].z));
  // A different seed gives different rays.
  REQUIRE(compute_wall_points(ph.view, cores, p, airtree_test::exec_with(1, 2), &two).ok());
  CHECK(two[0].x != one[0].x);
}

TEST_CASE("many core points give identical wall points for one and two threads") {
  const double sp[3] = {1, 1, 1};
  const double c[3] = {20, 20, 20};
  Phantom ph(41, 41, 41, sp, c, [](double r) { return ball_profile(r, 12.0); });
  std::vector<CorePoint> cores;
  for (int i = 0; i < 300; ++i) {
    const double q[3] = {14.0 + (i % 13), 15.0 + (i % 7), 13.0 + (i % 11)};
    cores.push_back(core_at(q, -500.0f, float(i)));
  }
  WallPointParams p = paper_params();
  p.rays = 20;
  std::vector<WallPoint> one, two;
  REQUIRE(compute_wall_points(ph.view, cores, p, Execution{}, &one).ok());
  REQUIRE(compute_wall_points(ph.view, cores, p, airtree_test::exec_with(2), &two).ok());
  REQUIRE(one.size() == two.size());
  REQUIRE(one.size() == 300u * 20u);
  for (size_t i = 0; i < one.size(); ++i)
    REQUIRE((one[i].x == two[i].x && one[i].y == two[i].y && one[i].z == two[i].z &&
             one[i].uncertainty == two[i].uncertainty));
}

TEST_CASE("wall points reject bad parameters") {
  const double sp[3] = {1, 1, 1};
  const double c[3] = {5, 5, 5};
  Phantom ph(11, 11, 11, sp, c, [](double r) { return ball_profile(r, 3.0); });
  std::vector<CorePoint> cores = {core_at(c, -500.0f, 1.0f)};
  std::vector<WallPoint> out;
  WallPointParams p = paper_params();
  p.rays = 0;
  CHECK(compute_wall_points(ph.view, cores, p, Execution{}, &out).code ==
        StatusCode::kInvalidArgument);
  p = paper_params();
  p.ray_step = 0;
  CHECK(compute_wall_points(ph.view, cores, p, Execution{}, &out).code ==
        StatusCode::kInvalidArgument);
  p = paper_params();
  p.edge_window = -1;
  CHECK(compute_wall_points(ph.view, cores, p, Execution{}, &out).code ==
        StatusCode::kInvalidArgument);
  p = paper_params();
  p.ray_fine_anisotropy = -1;
  CHECK(compute_wall_points(ph.view, cores, p, Execution{}, &out).code ==
        StatusCode::kInvalidArgument);
  p.edge_window = NAN;
  CHECK(compute_wall_points(ph.view, cores, p, Execution{}, &out).code ==
        StatusCode::kInvalidArgument);
  p = paper_params();
  VolumeView empty = ph.view;
  empty.slices = nullptr;
  CHECK(compute_wall_points(empty, cores, p, Execution{}, &out).code ==
        StatusCode::kInvalidArgument);
}

// White-box: the ray marcher's type-specialised sampler must equal VolumeView::sample() bit for
// bit, so that the wall points are defined by the public sampling semantics.
#include <cstring>

#include "../engine/src/random.h"
#include "../engine/src/trilinear.h"

namespace {

template <typename T>
void check_sampler(VoxelType type, uint64_t seed) {
  const int64_t n0 = 7, n1 = 5, n2 = 4;
  Rng rng(seed);
  std::vector<T> buf(size_t(n0 * n1 * n2));
  for (T& v : buf) v = T(double(rng.next_u64() % 200) - (T(-1) < T(0) ? 100.0 : 0.0));
  std::vector<const unsigned char*> sl;
  for (int64_t k = 0; k < n2; ++k)
    sl.push_back(reinterpret_cast<const unsigned char*>(&buf[size_t(k * n0 * n1)]));
  const float gain[4] = {1.0f, 0.9f, 1.13f, 1.01f};
  for (int variant = 0; variant < 4; ++variant) {
    VolumeView v;
    v.geometry.dims[0] = n0, v.geometry.dims[1] = n1, v.geometry.dims[2] = n2;
    v.type = type;
    v.slices = sl.data();
    v.slope = variant & 1 ? 1.5 : 1.0;
    v.intercept = variant & 1 ? -1024.0 : 0.0;
    v.slice_gain = variant & 2 ? gain : nullptr;
    v.big_endian = variant == 3 && sizeof(T) == 2;  // swapped integers stay finite
    detail::TrilinearSampler<T> s(v);
    for (int it = 0; it < 2000; ++it) {
      double p[3];
      for (int a = 0; a < 3; ++a) p[a] = -1.0 + (double(v.geometry.dims[a]) + 1.0) * rng.uniform();
      if (it % 7 == 0) p[it % 3] = std::floor(p[it % 3]);  // integer positions and upper faces
      const float a = v.sample(p[0], p[1], p[2]), b = s.sample(p[0], p[1], p[2]);
      uint32_t ua, ub;
      std::memcpy(&ua, &a, 4);
      std::memcpy(&ub, &b, 4);
      REQUIRE(ua == ub);
    }
  }
}

}  // namespace

TEST_CASE("the specialised sampler equals VolumeView::sample for every voxel type") {
  check_sampler<uint8_t>(VoxelType::kU8, 1);
  check_sampler<int8_t>(VoxelType::kI8, 2);
  check_sampler<uint16_t>(VoxelType::kU16, 3);
  check_sampler<int16_t>(VoxelType::kI16, 4);
  check_sampler<uint32_t>(VoxelType::kU32, 5);
  check_sampler<int32_t>(VoxelType::kI32, 6);
  check_sampler<float>(VoxelType::kF32, 7);
  check_sampler<double>(VoxelType::kF64, 8);
}

TEST_CASE("empty-space skipping leaves the wall points bit-identical") {
  // int16 volume, anisotropic, with slice gain: noisy dark "lung" (-900 +- 40), dark tubes with
  // bright walls, a few bright specks. Core points in the tubes and scattered in the lung, whose
  // rays cross many dark blocks (skipped) before meeting a wall or leaving the box.
  const int64_t n0 = 70, n1 = 61, n2 = 45;
  std::vector<int16_t> vox(size_t(n0 * n1 * n2));
  Rng rng(31);
  for (int64_t k = 0; k < n2; ++k)
    for (int64_t j = 0; j < n1; ++j)
      for (int64_t i = 0; i < n0; ++i) {
        double v = -900 + 80 * (rng.uniform() - 0.5);
        const double dx = i - 20.0, dy = j - 30.0;  // tube along k, radius 5, wall to 7
        const double r = std::sqrt(dx * dx + dy * dy);
        if (r < 5)
          v = -1000;
        else if (r < 7)
          v = 20;
        const double ex = i - 50.0, ez = k - 20.0;  // tube along j, radius 3, wall to 4.5
        const double s = std::sqrt(ex * ex + ez * ez);
        if (s < 3)
          v = -1000;
        else if (s < 4.5)
          v = 30;
        if (rng.uniform() < 0.0005) v = 200;
        vox[size_t((k * n1 + j) * n0 + i)] = int16_t(v);
      }
  std::vector<const unsigned char*> sl;
  for (int64_t k = 0; k < n2; ++k)
    sl.push_back(reinterpret_cast<const unsigned char*>(&vox[size_t(k * n0 * n1)]));
  std::vector<float> gain(static_cast<size_t>(n2));
  for (size_t k = 0; k < gain.size(); ++k) gain[k] = float(1.0 + 0.02 * std::sin(double(k)));
  VolumeView v;
  v.geometry.dims[0] = n0, v.geometry.dims[1] = n1, v.geometry.dims[2] = n2;
  v.geometry.spacing[0] = 0.7, v.geometry.spacing[1] = 0.7, v.geometry.spacing[2] = 1.3;
  v.type = VoxelType::kI16;
  v.slices = sl.data();
  v.slice_gain = gain.data();
  std::vector<CorePoint> cores;
  for (int n = 0; n < 40; ++n) {
    const double q[3] = {20 + 2 * (rng.uniform() - 0.5), 30 + 2 * (rng.uniform() - 0.5),
                         44 * rng.uniform()};
    cores.push_back(core_at(q, -500.0f, float(n)));
  }
  for (int n = 0; n < 40; ++n) {
    const double q[3] = {69 * rng.uniform(), 60 * rng.uniform(), 44 * rng.uniform()};
    cores.push_back(core_at(q, float(-500 + 300 * rng.uniform()), float(100 + n)));
  }
  WallPointParams p = paper_params();
  p.rays = 100;
  std::vector<WallPoint> plain, skipped;
  p.space_skipping = 0;
  REQUIRE(compute_wall_points(v, cores, p, Execution{}, &plain).ok());
  p.space_skipping = 1;
  REQUIRE(compute_wall_points(v, cores, p, airtree_test::exec_with(2), &skipped).ok());
  REQUIRE(plain.size() == skipped.size());
  REQUIRE(plain.size() > 4000);
  size_t long_rays = 0;
  for (size_t i = 0; i < plain.size(); ++i) {
    REQUIRE(
        (plain[i].x == skipped[i].x && plain[i].y == skipped[i].y && plain[i].z == skipped[i].z));
    long_rays += std::fabs(plain[i].x - 35.0f) > 20.0f;  // far from the start: crossed dark blocks
  }
  CHECK(long_rays > 200);
}

TEST_CASE("rays longer than the bound from the core point's component size are dropped") {
  // A dark ball of radius 10 voxels: a core point whose component is a disk of radius 10 keeps
  // every ray (they end at 10 < 3*10 + 2); one from a 1-pixel component (bound 3*0.56 + 2 = 3.7)
  // keeps none; a 12-pixel component (radius 1.95, bound 7.9, one step of 0.5 past it is still
  // sampled) keeps none either.
  const double sp[3] = {1, 1, 1}, c[3] = {24, 24, 24};
  Phantom ph(48, 48, 48, sp, c, [](double r) { return ball_profile(r, 10.0); });
  std::vector<CorePoint> cores(3);
  const uint32_t sizes[3] = {314, 1, 12};
  for (int c = 0; c < 3; ++c) {
    cores[c].x = cores[c].y = cores[c].z = 24.0f;
    cores[c].threshold = -500.0f;
    cores[c].size = sizes[c];
    cores[c].orientation = kSlicePerpK;
  }
  WallPointParams p;
  p.rays = 50;
  std::vector<WallPoint> out;
  REQUIRE(compute_wall_points(ph.view, cores, p, Execution{}, &out).ok());
  CHECK(out.size() == 50);
  p.ray_length_factor = 0;  // the paper: every ray ends somewhere
  REQUIRE(compute_wall_points(ph.view, cores, p, Execution{}, &out).ok());
  CHECK(out.size() == 150);
  p.ray_length_factor = -1;
  CHECK(compute_wall_points(ph.view, cores, p, Execution{}, &out).code ==
        StatusCode::kInvalidArgument);
}

namespace {

// A thin blurred airway wall: lumen -1000 HU inside R, a Gaussian bump peaking at -400 HU at
// R + 0.8 mm, lung at -860 HU beyond (the values of a small bronchus at 1.25 mm voxels).
double thin_wall_profile(double r, double R) {
  const double lung =
      r < R ? -1000.0 : -1000.0 + 140.0 * (1.0 - std::exp(-(r - R) * (r - R) / 2.0));
  const double d = (r - R - 0.8) / 1.1;
  return lung + 600.0 * std::exp(-0.5 * d * d);
}

// From scratch, along the ray from the centre through w: dense samples (1e-3 mm) of
// VolumeView::sample give the threshold crossing, the first maximum after it, the darkest value
// before it, and the first crossing of their midpoint (or the threshold crossing when that
// midpoint is not above the threshold). The maximum is searched at most window_mm past the
// crossing.
double half_max_radius(const Phantom& ph, const WallPoint& w, float threshold, double window_mm) {
  const double* c = ph.centre;
  const double* sp = ph.view.geometry.spacing;
  // t in mm along the ray: d is the ijk step per mm.
  const double phys[3] = {(w.x - c[0]) * sp[0], (w.y - c[1]) * sp[1], (w.z - c[2]) * sp[2]};
  const double len = std::sqrt(phys[0] * phys[0] + phys[1] * phys[1] + phys[2] * phys[2]);
  const double d[3] = {phys[0] / len / sp[0], phys[1] / len / sp[1], phys[2] / len / sp[2]};
  auto value = [&](double t) {
    return double(ph.view.sample(c[0] + t * d[0], c[1] + t * d[1], c[2] + t * d[2]));
  };
  const double dt = 1e-3;  // mm
  double t = 0, low = value(0);
  while (value(t) < threshold) low = std::min(low, value(t)), t += dt;
  const double t_cross = t;
  while (value(t + dt) > value(t) && t + dt <= t_cross + window_mm) t += dt;
  const double half = 0.5 * (low + value(t));
  double t_edge = t_cross;
  if (half > threshold) {
    t_edge = t_cross;
    while (value(t_edge) < half) t_edge += dt;
  }
  return t_edge;  // the distance from the centre in mm
}

}  // namespace

TEST_CASE("the half-maximum refinement moves wall points out to the midpoint of each ray's rise") {
  const double sp[3] = {1.0, 1.0, 1.25};
  const double c[3] = {20.2, 19.7, 16.3};
  const double R = 6.0;
  Phantom ph(41, 41, 33, sp, c, [R](double r) { return thin_wall_profile(r, R); });
  // A core threshold low on the rise (as the expansion measure often picks in thin branches).
  const float T = -900.0f;
  std::vector<CorePoint> cores = {core_at(c, T, 1.0f)};
  WallPointParams paper = paper_params(), refined = paper_params();
  paper.rays = refined.rays = 300;
  refined.edge_window = 2.0;
  refined.ridge_shift = 0;  // the half maximum alone (the ridge shift is tested below)
  std::vector<WallPoint> at_t, at_half;
  REQUIRE(compute_wall_points(ph.view, cores, paper, Execution{}, &at_t).ok());
  REQUIRE(compute_wall_points(ph.view, cores, refined, Execution{}, &at_half).ok());
  REQUIRE(at_t.size() == 300);
  REQUIRE(at_half.size() == 300);
  double worst = 0, mean_t = 0, mean_half = 0;
  for (size_t i = 0; i < at_half.size(); ++i) {
    // The window: 2 mean spacings of (1 + 1 + 1.25) / 3 mm, along the ray in physical units.
    const double want = half_max_radius(ph, at_half[i], T, 2.0 * (1.0 + 1.0 + 1.25) / 3.0);
    worst = std::max(worst, std::fabs(ph.radius(at_half[i]) - want));
    mean_t += ph.radius(at_t[i]) / 300.0;
    mean_half += ph.radius(at_half[i]) / 300.0;
  }
  MESSAGE("mean radius at T " << mean_t << " mm, at the half maximum " << mean_half
                              << " mm (true lumen 6), worst |r - oracle| " << worst << " mm");
  // Peak found on a quarter-voxel grid and bisection to 1e-3: a few hundredths of a millimetre.
  CHECK(worst < 0.05);
  // Not vacuous: T sits well inside the lumen edge, the half maximum near it.
  CHECK(mean_half - mean_t > 0.4);
  CHECK(std::fabs(mean_half - R) < std::fabs(mean_t - R));
}

TEST_CASE("the half-maximum refinement never moves a point inward") {
  const double sp[3] = {1, 1, 1};
  const double c[3] = {20, 20, 20};
  Phantom ph(41, 41, 41, sp, c, [](double r) { return thin_wall_profile(r, 6.0); });
  // A threshold above the midpoint of the rise (-700): the crossing stays where it is.
  std::vector<CorePoint> cores = {core_at(c, -600.0f, 1.0f)};
  WallPointParams paper = paper_params(), refined = paper_params();
  refined.edge_window = 2.0;
  refined.ridge_shift = 0;
  std::vector<WallPoint> a, b;
  REQUIRE(compute_wall_points(ph.view, cores, paper, Execution{}, &a).ok());
  REQUIRE(compute_wall_points(ph.view, cores, refined, Execution{}, &b).ok());
  REQUIRE(a.size() == b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    CHECK(a[i].x == b[i].x);
    CHECK(a[i].y == b[i].y);
    CHECK(a[i].z == b[i].z);
  }
}

TEST_CASE("the ridge shift moves half-maximum points toward a thin wall's crest, never past it") {
  // Lumen radius 6 mm, a thin bright wall whose crest is at 6.5 mm, lung beyond: a ridge.
  const double sp[3] = {1, 1, 1};
  const double c[3] = {20, 20, 20};
  const double R = 6.0;
  // A wall thinner than a voxel: crest 0.5 mm outside the lumen edge, 0.5 mm wide (sigma).
  Phantom ph(41, 41, 41, sp, c, [R](double r) {
    const double d = (r - R - 0.5) / 0.5;
    return (r < R ? -1000.0 : -860.0) + 700.0 * std::exp(-0.5 * d * d);
  });
  std::vector<CorePoint> cores = {core_at(c, -900.0f, 1.0f)};
  WallPointParams half = paper_params(), ridge = paper_params();
  half.rays = ridge.rays = 300;
  half.edge_window = ridge.edge_window = 2.0;
  half.ridge_shift = 0;
  ridge.ridge_shift = 0.5;
  std::vector<WallPoint> a, b;
  REQUIRE(compute_wall_points(ph.view, cores, half, Execution{}, &a).ok());
  REQUIRE(compute_wall_points(ph.view, cores, ridge, Execution{}, &b).ok());
  REQUIRE(a.size() == b.size());
  double mean_a = 0, mean_b = 0;
  int moved = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    const double ra = ph.radius(a[i]), rb = ph.radius(b[i]);
    mean_a += ra / double(a.size()), mean_b += rb / double(a.size());
    CHECK(rb >= ra - 1e-6);      // never inward
    CHECK(rb <= R + 0.5 + 0.3);  // never past the crest (6.5 mm; quarter-voxel peak search)
    moved += rb > ra + 1e-3;
  }
  MESSAGE("mean radius at the half maximum " << mean_a << " mm, with the ridge shift " << mean_b);
  CHECK(moved > int(a.size()) / 2);
  CHECK(mean_b > mean_a + 0.1);
  // On a coarse grid (smallest spacing above ridge_max_spacing_mm) the shift is off.
  ridge.ridge_max_spacing_mm = 0.5;
  std::vector<WallPoint> d;
  REQUIRE(compute_wall_points(ph.view, cores, ridge, Execution{}, &d).ok());
  REQUIRE(d.size() == a.size());
  for (size_t i = 0; i < a.size(); ++i) CHECK(d[i].x == a[i].x);
}

// A tube along k on a thick-slice grid: 41 x 41 x 9 float32 voxels of pixel x pixel x 5 mm,
// value = profile(in-plane distance in mm from the axis through voxel column (20, 20)).
struct ThickTube {
  std::vector<float> voxels;
  std::vector<const unsigned char*> slices;
  VolumeView view;
  template <typename F>
  ThickTube(double pixel, F profile) {
    const int64_t n[3] = {41, 41, 9};
    voxels.resize(size_t(n[0] * n[1] * n[2]));
    for (int64_t k = 0; k < n[2]; ++k)
      for (int64_t j = 0; j < n[1]; ++j)
        for (int64_t i = 0; i < n[0]; ++i)
          voxels[size_t((k * n[1] + j) * n[0] + i)] =
              float(profile(pixel * std::hypot(double(i - 20), double(j - 20))));
    for (int64_t k = 0; k < n[2]; ++k)
      slices.push_back(reinterpret_cast<const unsigned char*>(&voxels[size_t(k * n[1] * n[0])]));
    for (int a = 0; a < 3; ++a) view.geometry.dims[a] = n[a];
    view.geometry.spacing[0] = view.geometry.spacing[1] = pixel;
    view.geometry.spacing[2] = 5.0;
    view.type = VoxelType::kF32;
    view.slices = slices.data();
  }
  ThickTube(const ThickTube&) = delete;
  ThickTube& operator=(const ThickTube&) = delete;
};

TEST_CASE("on thick slices rays march in the smallest spacing and stop at a one-pixel wall") {
  // 0.5 x 0.5 x 5 mm (anisotropy 10): a dark cylinder (in-plane radius 4 mm) in a bright wall
  // one in-plane pixel thick (4 to 4.5 mm), dark again outside. In mean spacings (2 mm) the
  // 1 mm step jumps the 0.5 mm wall; in the smallest spacing (0.25 mm steps) it cannot.
  const ThickTube tube(0.5, [](double r) { return (r >= 4.0 && r < 4.5) ? 1000.0 : -1000.0; });
  const VolumeView& v = tube.view;
  const double c[3] = {20, 20, 4};
  const std::vector<CorePoint> cores = {core_at(c, -500.0f, 1.0f)};
  // Rays that do not leave through the top or bottom face, and of those the ones whose point
  // lies beyond the wall (the ray jumped it).
  auto passed = [&](const WallPointParams& p, int* reached) {
    std::vector<WallPoint> out;
    REQUIRE(compute_wall_points(v, cores, p, Execution{}, &out).ok());
    REQUIRE(out.size() == 200);
    int beyond = 0;
    *reached = 0;
    for (const WallPoint& w : out) {
      const double r = 0.5 * std::hypot(double(w.x) - 20, double(w.y) - 20);
      if (w.z < 1e-3f || w.z > 8 - 1e-3f) continue;  // left through the top or bottom face
      ++*reached;
      beyond += r > 4.6;
    }
    return beyond;
  };
  WallPointParams fine = paper_params();  // ray_fine_anisotropy 4 (the default)
  WallPointParams mean = paper_params();
  mean.ray_fine_anisotropy = 0;  // the paper: mean spacings
  int reached_fine = 0, reached_mean = 0;
  const int beyond_fine = passed(fine, &reached_fine), beyond_mean = passed(mean, &reached_mean);
  MESSAGE("rays beyond the wall: smallest-spacing steps " << beyond_fine << " of " << reached_fine
                                                          << ", mean-spacing steps " << beyond_mean
                                                          << " of " << reached_mean);
  REQUIRE(reached_fine >= 50);
  CHECK(beyond_fine == 0);
  CHECK(beyond_mean * 20 >= reached_mean);  // measured 24 of 195 jump the wall
  // Below the anisotropy bound the unit is the mean spacing: the same as the paper's.
  fine.ray_fine_anisotropy = 11;
  int reached_off = 0;
  CHECK(passed(fine, &reached_off) == beyond_mean);
}

TEST_CASE("on thick slices the edge window spans a slab-wide rise (fine_edge_window)") {
  // 0.7 x 0.7 x 5 mm (anisotropy 7.1): a tube along k, -1000 HU inside an in-plane radius of
  // 3 mm, rising linearly to -200 HU at 7 mm and flat beyond, as a slab averages a wall cut
  // obliquely. The core point's threshold -900 HU is crossed at 3.5 mm; the half maximum of the
  // whole rise, (-1000 + -200) / 2 = -600 HU, lies at 5 mm. Two smallest spacings (1.4 mm of ray)
  // stop on the slope, six (4.2 mm) reach the plateau for the rays that stay near the plane.
  const ThickTube tube(0.7, [](double r) {
    return r <= 3.0 ? -1000.0 : r >= 7.0 ? -200.0 : -1000.0 + 800.0 * (r - 3.0) / 4.0;
  });
  const VolumeView& v = tube.view;
  const double c[3] = {20, 20, 4};
  const std::vector<CorePoint> cores = {core_at(c, -900.0f, 1.0f)};
  // Median in-plane radius (mm) of the points of rays within 20 degrees of the plane.
  auto median_radius = [&](const WallPointParams& p) {
    std::vector<WallPoint> out;
    REQUIRE(compute_wall_points(v, cores, p, Execution{}, &out).ok());
    std::vector<double> r;
    for (const WallPoint& w : out) {
      const double ri = 0.7 * std::hypot(double(w.x) - 20, double(w.y) - 20);
      const double dz = 5.0 * (double(w.z) - 4);
      if (ri > 0 && std::fabs(dz) < std::tan(20.0 * M_PI / 180.0) * ri) r.push_back(ri);
    }
    REQUIRE(r.size() >= 20);
    std::nth_element(r.begin(), r.begin() + long(r.size() / 2), r.end());
    return r[r.size() / 2];
  };
  WallPointParams wide;  // the defaults: edge_window 2, fine_edge_window 6
  wide.ray_length_factor = 0;
  WallPointParams narrow = wide;
  narrow.fine_edge_window = 0;  // edge_window's two smallest spacings, as before
  const double r_wide = median_radius(wide), r_narrow = median_radius(narrow);
  MESSAGE("median in-plane radius: fine_edge_window 6 " << r_wide << " mm, 0 " << r_narrow
                                                        << " mm (half maximum at 5 mm)");
  CHECK(r_wide == doctest::Approx(5.0).epsilon(0.06));
  CHECK(r_narrow < 4.4);
  // No edge rule (edge_window 0) stays the paper's crossing, whatever fine_edge_window says.
  WallPointParams off = wide;
  off.edge_window = 0;
  CHECK(median_radius(off) == doctest::Approx(3.5).epsilon(0.06));
  // Below the anisotropy bound fine_edge_window does nothing.
  WallPointParams thin = wide;
  thin.ray_fine_anisotropy = 11;
  WallPointParams thin_off = thin;
  thin_off.fine_edge_window = 0;
  std::vector<WallPoint> a, b;
  REQUIRE(compute_wall_points(v, cores, thin, Execution{}, &a).ok());
  REQUIRE(compute_wall_points(v, cores, thin_off, Execution{}, &b).ok());
  REQUIRE(a.size() == b.size());
  for (size_t i = 0; i < a.size(); ++i) CHECK(a[i].x == b[i].x);
}
