// Core points (paper III-A) on images and volumes with known geometry: a dark disk in a bright
// ring, tubes with known axes (all three orientations), constant images; thread-count and slab
// size invariance; limits and cancellation.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <tuple>
#include <vector>

#include "airtree/core_points.h"
#include "test_util.h"

using namespace airtree;

namespace {

// Radial profile: lumen -1000 up to r0, ramp to the wall +100 over [r0, r0 + 2], wall to
// r0 + 4, ramp down to the background -600 at r0 + 6.
float profile(double r, double r0) {
  if (r <= r0) return -1000.0f;
  if (r <= r0 + 2) return float(-1000.0 + (r - r0) / 2.0 * 1100.0);
  if (r <= r0 + 4) return 100.0f;
  if (r <= r0 + 6) return float(100.0 - (r - r0 - 4) / 2.0 * 700.0);
  return -600.0f;
}

struct TestVolume {
  std::vector<int16_t> vox;
  std::vector<const unsigned char*> slices;
  VolumeView view;
};

void make_view(TestVolume* v, int64_t nx, int64_t ny, int64_t nz) {
  v->slices.resize(static_cast<size_t>(nz));
  for (int64_t k = 0; k < nz; ++k)
    v->slices[size_t(k)] =
        reinterpret_cast<const unsigned char*>(v->vox.data() + size_t(k * nx * ny));
  v->view.geometry.dims[0] = nx;
  v->view.geometry.dims[1] = ny;
  v->view.geometry.dims[2] = nz;
  v->view.type = VoxelType::kI16;
  v->view.slices = v->slices.data();
}

// A tube through point c along unit direction d (radius r0), plus optional uniform noise.
void make_tube(TestVolume* v, int64_t nx, int64_t ny, int64_t nz, const double c[3],
               const double d[3], double r0, int noise, uint32_t seed) {
  v->vox.assign(size_t(nx * ny * nz), 0);
  std::mt19937 rng(seed);
  for (int64_t k = 0; k < nz; ++k)
    for (int64_t j = 0; j < ny; ++j)
      for (int64_t i = 0; i < nx; ++i) {
        const double q[3] = {i - c[0], j - c[1], k - c[2]};
        const double a = q[0] * d[0] + q[1] * d[1] + q[2] * d[2];
        const double e[3] = {q[0] - a * d[0], q[1] - a * d[1], q[2] - a * d[2]};
        double val = profile(std::sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]), r0);
        if (noise > 0) val += int(rng() % unsigned(2 * noise + 1)) - noise;
        v->vox[size_t((k * ny + j) * nx + i)] = int16_t(std::lround(val));
      }
  make_view(v, nx, ny, nz);
}

void normalize(double d[3]) {
  const double n = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
  for (int a = 0; a < 3; ++a) d[a] /= n;
}

double distance_to_axis(const CorePoint& p, const double c[3], const double d[3]) {
  const double q[3] = {p.x - c[0], p.y - c[1], p.z - c[2]};
  const double a = q[0] * d[0] + q[1] * d[1] + q[2] * d[2];
  const double e[3] = {q[0] - a * d[0], q[1] - a * d[1], q[2] - a * d[2]};
  return std::sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
}

}  // namespace

TEST_CASE("a dark disk in a brighter ring yields a core point at the disk centre") {
  const int w = 41, h = 37;
  const double cu = 20.3, cv = 17.6, r0 = 5.0;
  std::vector<float> img(size_t(w * h));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) img[size_t(y * w + x)] = profile(std::hypot(x - cu, y - cv), r0);
  SliceScratch* scratch = slice_scratch_create();
  REQUIRE(scratch != nullptr);
  std::vector<SliceCorePoint> pts;
  slice_core_points(img.data(), w, h, -500.0f, scratch, &pts);
  slice_scratch_destroy(scratch);
  REQUIRE(!pts.empty());
  // The disk's point: the largest component (the disk grows until it meets the wall).
  const SliceCorePoint* best = &pts[0];
  for (const auto& p : pts)
    if (p.size > best->size) best = &p;
  MESSAGE("points " << pts.size() << ", best at (" << best->u << ", " << best->v << ") R "
                    << best->uncertainty << " T " << best->threshold << " size " << best->size);
  CHECK(std::hypot(best->u - cu, best->v - cv) < 0.25);
  CHECK(best->threshold > -1000.0f);
  CHECK(best->threshold < 100.0f);
  CHECK(best->size > 50);  // about the disk (pi 5^2 = 78 pixels) at its slowest expansion
}

TEST_CASE("a constant image and a constant volume yield no core points") {
  std::vector<float> img(30 * 20, -900.0f);
  SliceScratch* scratch = slice_scratch_create();
  std::vector<SliceCorePoint> pts;
  slice_core_points(img.data(), 30, 20, -500.0f, scratch, &pts);
  slice_scratch_destroy(scratch);
  CHECK(pts.empty());
  TestVolume v;
  v.vox.assign(16 * 12 * 10, int16_t(-950));
  make_view(&v, 16, 12, 10);
  std::vector<CorePoint> out(3);
  REQUIRE(compute_core_points(v.view, CorePointParams{}, Execution{}, &out).ok());
  CHECK(out.empty());
}

TEST_CASE("a component brighter than the airway bound yields no core point") {
  const int w = 41, h = 37;
  std::vector<float> img(size_t(w * h));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      img[size_t(y * w + x)] = profile(std::hypot(x - 20.0, y - 18.0), 5.0) + 700.0f;
  SliceScratch* scratch = slice_scratch_create();
  std::vector<SliceCorePoint> pts;
  slice_core_points(img.data(), w, h, -500.0f, scratch, &pts);  // lumen at -300 > -500
  CHECK(pts.empty());
  slice_core_points(img.data(), w, h, -250.0f, scratch, &pts);
  CHECK(!pts.empty());
  slice_scratch_destroy(scratch);
}

TEST_CASE("axis-aligned tubes give core points on their axis in the perpendicular slices, in ijk") {
  const int64_t n[3] = {30, 26, 22};
  for (int axis = 0; axis < 3; ++axis) {
    const double c[3] = {14.3, 12.6, 10.4};
    double d[3] = {0, 0, 0};
    d[axis] = 1;
    TestVolume v;
    make_tube(&v, n[0], n[1], n[2], c, d, 3.0, 0, 1);
    std::vector<CorePoint> out;
    REQUIRE(compute_core_points(v.view, CorePointParams{}, Execution{}, &out).ok());
    int on_axis = 0;
    for (const auto& p : out)
      if (p.orientation == axis && distance_to_axis(p, c, d) < 0.5) ++on_axis;
    // Every slice perpendicular to the axis, but the two outermost ones (border pixels), holds
    // the tube's disk.
    CHECK(on_axis >= int(n[axis]) - 2);
  }
}

TEST_CASE("an oblique noisy tube yields a streak of core points within half a voxel of its axis") {
  const double c[3] = {24.2, 22.7, 20.5};
  double d[3] = {0.55, 0.35, 0.76};
  normalize(d);
  TestVolume v;
  make_tube(&v, 48, 46, 42, c, d, 3.5, 20, 5);
  std::vector<CorePoint> out;
  REQUIRE(compute_core_points(v.view, CorePointParams{}, Execution{}, &out).ok());
  // The streak: points of lumen-sized components whose threshold lies in the lumen-to-wall ramp;
  // the others are noise minima of the lumen (threshold within the noise of -1000) or of the
  // background (threshold within the noise of -600).
  int streak = 0, close = 0;
  for (const auto& p : out) {
    if (p.size < 15 || p.threshold < -960 || p.threshold > 90 || std::fabs(p.threshold + 600) < 40)
      continue;
    ++streak;
    close += distance_to_axis(p, c, d) < 0.5;
  }
  MESSAGE("core points " << out.size() << ", streak " << streak << ", within 0.5 voxel " << close);
  REQUIRE(streak > 40);  // about 3 x 40 slices cross the tube; noise breaks some
  CHECK(double(close) >= 0.8 * streak);
}

TEST_CASE("output is identical for 1 and 3 threads and for slab sizes 1 and unbounded") {
  const double c[3] = {20.2, 17.7, 15.5};
  double d[3] = {0.3, 0.8, 0.5};
  normalize(d);
  TestVolume v;
  make_tube(&v, 40, 36, 32, c, d, 3.0, 60, 9);
  std::vector<float> gains(32);
  for (size_t k = 0; k < gains.size(); ++k) gains[k] = 1.0f + 0.01f * float(k % 7);
  v.view.slice_gain = gains.data();  // non-integral values: the radix path
  CorePointParams p1;
  std::vector<CorePoint> a, b, s;
  REQUIRE(compute_core_points(v.view, p1, Execution{}, &a).ok());
  REQUIRE(compute_core_points(v.view, p1, airtree_test::exec_with(3), &b).ok());
  CorePointParams ps = p1;
  ps.max_slab_slices = 1;
  REQUIRE(compute_core_points(v.view, ps, Execution{}, &s).ok());
  CHECK(a.size() > 100);
  CHECK(airtree_test::same_core_points(a, b));
  CHECK(airtree_test::same_core_points(a, s));
  // A budget just large enough for one slice per thread also gives a slab of one slice.
  CorePointParams tiny = p1;
  tiny.memory_budget_bytes = 0;
  std::vector<CorePoint> t;
  const Status st = compute_core_points(v.view, tiny, Execution{}, &t);
  CHECK(st.code == StatusCode::kLimitExceeded);
  CHECK(!st.detail.empty());
  for (size_t budget = size_t(1) << 16; budget < (size_t(1) << 24); budget += budget / 8) {
    tiny.memory_budget_bytes = budget;
    if (compute_core_points(v.view, tiny, Execution{}, &t).ok()) break;
  }
  CHECK(airtree_test::same_core_points(a, t));
  // Canonical order.
  for (size_t i = 1; i < a.size(); ++i) {
    CHECK(a[i - 1].orientation <= a[i].orientation);
    if (a[i - 1].orientation == a[i].orientation) CHECK(a[i - 1].z <= a[i].z);
  }
}

TEST_CASE("bounded output is the max_points lowest of the full output for any threads and slab") {
  const double c[3] = {20.2, 17.7, 15.5};
  double d[3] = {0.3, 0.8, 0.5};
  normalize(d);
  TestVolume v;
  make_tube(&v, 40, 36, 32, c, d, 3.0, 60, 9);
  std::vector<CorePoint> full;
  REQUIRE(compute_core_points(v.view, CorePointParams{}, Execution{}, &full).ok());
  REQUIRE(full.size() > 200);
  // Oracle: sort the full output by (uncertainty, canonical order), take the first M, sort
  // canonically.
  std::vector<CorePoint> by_r = full;
  std::sort(by_r.begin(), by_r.end(), [](const CorePoint& a, const CorePoint& b) {
    return std::tie(a.uncertainty, a.orientation, a.z, a.y, a.x, a.threshold, a.size) <
           std::tie(b.uncertainty, b.orientation, b.z, b.y, b.x, b.threshold, b.size);
  });
  for (uint64_t m : {uint64_t(1), uint64_t(7), uint64_t(60), uint64_t(full.size() - 1),
                     uint64_t(full.size()), uint64_t(full.size() + 5)}) {
    std::vector<CorePoint> expect(
        by_r.begin(), by_r.begin() + std::ptrdiff_t(std::min<uint64_t>(m, by_r.size())));
    sort_core_points_canonical(&expect);
    for (int threads : {1, 2}) {
      for (int slab : {0, 1}) {
        CorePointParams p;
        p.max_points = m;
        p.max_slab_slices = slab;
        if (slab == 1) p.memory_budget_bytes = size_t(1) << 20;
        std::vector<CorePoint> got;
        REQUIRE(compute_core_points(v.view, p, airtree_test::exec_with(threads), &got).ok());
        INFO("max_points " << m << " threads " << threads << " slab " << slab);
        CHECK(airtree_test::same_core_points(got, expect));
      }
    }
  }
}

TEST_CASE("only the enabled orientations are computed") {
  const double c[3] = {12.2, 11.7, 10.5};
  const double d[3] = {0.0, 0.6, 0.8};
  TestVolume v;
  make_tube(&v, 26, 24, 22, c, d, 3.0, 0, 2);
  CorePointParams p;
  p.orientations[0] = p.orientations[2] = false;
  std::vector<CorePoint> out;
  REQUIRE(compute_core_points(v.view, p, Execution{}, &out).ok());
  REQUIRE(!out.empty());
  for (const auto& q : out) CHECK(q.orientation == kSlicePerpJ);
}

namespace {
struct CancelAfter {
  int calls = 0, limit = 0;
};
bool cancel_after(void* user, Stage stage, uint64_t done, uint64_t total) {
  auto* c = static_cast<CancelAfter*>(user);
  CHECK(stage == Stage::kCorePoints);
  CHECK(done <= total);
  return ++c->calls <= c->limit;
}
}  // namespace

TEST_CASE("the progress callback can cancel and is called with growing counts") {
  const double c[3] = {12.2, 11.7, 10.5};
  const double d[3] = {0.0, 0.6, 0.8};
  TestVolume v;
  make_tube(&v, 26, 24, 22, c, d, 3.0, 0, 2);
  CancelAfter ca;
  ca.limit = 2;
  const Execution pr = airtree_test::exec_with(1, 1, Progress{cancel_after, &ca});
  std::vector<CorePoint> out;
  const Status st = compute_core_points(v.view, CorePointParams{}, pr, &out);
  CHECK(st.code == StatusCode::kCancelled);
  CHECK(ca.calls == 3);
  ca.calls = 0;
  ca.limit = 1 << 30;
  REQUIRE(compute_core_points(v.view, CorePointParams{}, pr, &out).ok());
  CHECK(ca.calls >= 3);
}

TEST_CASE("invalid arguments are rejected with a status") {
  TestVolume v;
  v.vox.assign(8, 0);
  make_view(&v, 2, 2, 2);
  std::vector<CorePoint> out;
  CHECK(compute_core_points(v.view, CorePointParams{}, Execution{}, nullptr).code ==
        StatusCode::kInvalidArgument);
  v.view.geometry.dims[2] = 0;
  CHECK(compute_core_points(v.view, CorePointParams{}, Execution{}, &out).code ==
        StatusCode::kInvalidArgument);
}

TEST_CASE("the area cap keeps exactly the uncapped points within the cap (same bits, any sweep)") {
  // A noisy dark "lung" (-850 HU) inside bright tissue with a dark tube through it: components
  // grow far beyond the cap, which lets the sweep stop tracking them (slice_topology.h). Oracle:
  // the run without a cap, filtered by size afterwards.
  const int64_t nx = 48, ny = 44, nz = 40;
  TestVolume v;
  v.vox.assign(size_t(nx * ny * nz), 0);
  std::mt19937 rng(31);
  for (int64_t k = 0; k < nz; ++k)
    for (int64_t j = 0; j < ny; ++j)
      for (int64_t i = 0; i < nx; ++i) {
        const double x = (i - 23.5) / 20.0, y = (j - 21.5) / 18.0, z = (k - 19.5) / 17.0;
        double val = 40.0 + int(rng() % 41) - 20;
        if (x * x + y * y + z * z < 1) val = -850.0 + int(rng() % 81) - 40;
        const double r = std::hypot(i - 20.0 - 0.2 * k, j - 22.0);
        if (r < 2.5) val = -1000.0 + int(rng() % 21) - 10;
        v.vox[size_t((k * ny + j) * nx + i)] = int16_t(std::lround(val));
      }
  make_view(&v, nx, ny, nz);
  std::vector<float> gains(static_cast<size_t>(nz));
  for (size_t k = 0; k < gains.size(); ++k) gains[k] = 1.0f + 0.013f * float(k % 5);
  v.view.slice_gain = gains.data();
  for (float stop : {-400.0f, std::numeric_limits<float>::infinity()}) {
    CorePointParams open;
    open.upsample = 1;  // the oracle compares sizes on the volume's own pixels
    open.max_component_area_mm2 = 0;
    open.stop_above_hu = stop;
    std::vector<CorePoint> all;
    REQUIRE(compute_core_points(v.view, open, Execution{}, &all).ok());
    for (double cap : {3.0, 20.0, 150.0}) {
      CorePointParams capped = open;
      capped.max_component_area_mm2 = cap;
      std::vector<CorePoint> got, expect;
      REQUIRE(compute_core_points(v.view, capped, airtree_test::exec_with(2), &got).ok());
      for (const CorePoint& q : all)
        if (q.size <= uint32_t(cap)) expect.push_back(q);  // 1 mm pixels: the cap in pixels
      CHECK(expect.size() > 20);
      CHECK(expect.size() < all.size());  // the cap removes points
      CHECK(airtree_test::same_core_points(got, expect));
    }
  }
}

TEST_CASE("resampled slices equal the core points of the volume resampled beforehand") {
  // Oracle: the volume resampled to the finer grid explicitly (trilinear, in double) and run
  // without resampling, its points mapped back to the coarse grid (ijk / F, size / F^2). With
  // F = 2 every interpolated value of an integer volume is a multiple of 1/8, exact in float, so
  // the two must agree bit for bit.
  const double c[3] = {11.3, 10.6, 9.4};
  double d[3] = {0.4, 0.3, 0.85};
  normalize(d);
  TestVolume v;
  const int64_t n[3] = {24, 22, 20};
  make_tube(&v, n[0], n[1], n[2], c, d, 2.0, 60, 4);
  v.view.geometry.spacing[0] = v.view.geometry.spacing[1] = 0.8;
  v.view.geometry.spacing[2] = 1.0;
  const int64_t m[3] = {2 * n[0] - 1, 2 * n[1] - 1, 2 * n[2] - 1};
  std::vector<float> fine(size_t(m[0] * m[1] * m[2]));
  auto at = [&](int64_t i, int64_t j, int64_t k) {
    return double(v.vox[size_t((k * n[1] + j) * n[0] + i)]);
  };
  for (int64_t k = 0; k < m[2]; ++k)
    for (int64_t j = 0; j < m[1]; ++j)
      for (int64_t i = 0; i < m[0]; ++i) {
        const int64_t q[3] = {i, j, k};
        int64_t lo[3], hi[3];
        double w[3];
        for (int a = 0; a < 3; ++a) {
          lo[a] = q[a] / 2;
          hi[a] = std::min(lo[a] + 1, n[a] - 1);
          w[a] = (q[a] % 2) * 0.5;
        }
        double s = 0;
        for (int corner = 0; corner < 8; ++corner) {
          double wt = 1;
          int64_t p[3];
          for (int a = 0; a < 3; ++a) {
            const bool up = (corner >> a) & 1;
            p[a] = up ? hi[a] : lo[a];
            wt *= up ? w[a] : 1 - w[a];
          }
          s += wt * at(p[0], p[1], p[2]);
        }
        fine[size_t((k * m[1] + j) * m[0] + i)] = float(s);
      }
  std::vector<const unsigned char*> fine_slices(static_cast<size_t>(m[2]));
  for (int64_t k = 0; k < m[2]; ++k)
    fine_slices[size_t(k)] =
        reinterpret_cast<const unsigned char*>(fine.data() + size_t(k * m[0] * m[1]));
  VolumeView fv;
  fv.type = VoxelType::kF32;
  fv.slices = fine_slices.data();
  for (int a = 0; a < 3; ++a) {
    fv.geometry.dims[a] = m[a];
    fv.geometry.spacing[a] = v.view.geometry.spacing[a] / 2;
  }
  CorePointParams plain;
  plain.upsample = 1;
  std::vector<CorePoint> expect;
  REQUIRE(compute_core_points(fv, plain, Execution{}, &expect).ok());
  for (CorePoint& q : expect) {
    q.x /= 2, q.y /= 2, q.z /= 2;
    q.size = uint32_t(std::max(1.0, std::round(q.size / 4.0)));
  }
  sort_core_points_canonical(&expect);
  REQUIRE(expect.size() > 50);

  CorePointParams up;
  up.upsample = 2;
  up.upsample_min_pixel_mm = 0.1;
  CHECK(core_upsample_factor(up, v.view.geometry) == 2);
  for (int threads : {1, 3})
    for (int slab : {0, 1}) {
      CorePointParams p = up;
      p.max_slab_slices = slab;
      std::vector<CorePoint> got;
      REQUIRE(compute_core_points(v.view, p, airtree_test::exec_with(threads), &got).ok());
      INFO("threads " << threads << " slab " << slab);
      CHECK(airtree_test::same_core_points(got, expect));
    }
  // The smallest budget that holds the resampled slices gives the same points.
  CorePointParams tiny = up;
  std::vector<CorePoint> t;
  size_t budget = size_t(1) << 16;
  for (; budget < (size_t(1) << 24); budget += budget / 8) {
    tiny.memory_budget_bytes = budget;
    if (compute_core_points(v.view, tiny, Execution{}, &t).ok()) break;
  }
  CHECK(airtree_test::same_core_points(t, expect));
  // More threads than that budget holds workers: it runs on fewer, with the same points.
  for (int threads : {2, 8}) {
    CAPTURE(threads);
    REQUIRE(compute_core_points(v.view, tiny, airtree_test::exec_with(threads), &t).ok());
    CHECK(airtree_test::same_core_points(t, expect));
  }
  // ... and it is more than the least budget of the slices without resampling.
  CorePointParams tiny1 = plain;
  size_t budget1 = size_t(1) << 16;
  for (; budget1 < budget; budget1 += budget1 / 8) {
    tiny1.memory_budget_bytes = budget1;
    if (compute_core_points(v.view, tiny1, Execution{}, &t).ok()) break;
  }
  MESSAGE("least budget " << budget1 << " bytes, resampled x2 " << budget);
  CHECK(budget1 < budget);
}

TEST_CASE("a resampled tube's core points lie on its axis, and the factor follows the spacing") {
  const double c[3] = {20.2, 17.7, 15.5};
  double d[3] = {0.3, 0.8, 0.5};
  normalize(d);
  TestVolume v;
  make_tube(&v, 40, 36, 32, c, d, 3.0, 0, 9);
  CorePointParams p;
  p.upsample = 1.3;  // not a dyadic factor: positions interpolated between slices
  p.upsample_min_pixel_mm = 0.5;
  REQUIRE(core_upsample_factor(p, v.view.geometry) == doctest::Approx(1.3));
  std::vector<CorePoint> out;
  REQUIRE(compute_core_points(v.view, p, Execution{}, &out).ok());
  int streak = 0, close = 0;
  float max_coord[3] = {0, 0, 0};
  for (const auto& q : out) {
    max_coord[0] = std::max(max_coord[0], q.x);
    max_coord[1] = std::max(max_coord[1], q.y);
    max_coord[2] = std::max(max_coord[2], q.z);
    if (q.size < 15 || q.threshold < -960 || q.threshold > 90) continue;
    ++streak;
    close += distance_to_axis(q, c, d) < 0.5;
  }
  // Fine slices: floor(39 x 1.3) + 1 = 51 across i, 46 across j, 41 across k.
  MESSAGE("core points " << out.size() << ", streak " << streak << ", within 0.5 voxel " << close);
  REQUIRE(streak > 60);  // 74: about one per fine slice the tube crosses (no noise)
  CHECK(double(close) >= 0.9 * streak);
  CHECK(max_coord[0] <= 39.0f);
  CHECK(max_coord[1] <= 35.0f);
  CHECK(max_coord[2] <= 31.0f);

  VolumeGeometry g;
  for (double& s : g.spacing) s = 1.0;
  CHECK(core_upsample_factor(p, g) == doctest::Approx(1.3));
  g.spacing[0] = g.spacing[1] = 0.6;  // lowered so no fine pixel is below 0.5 mm
  CHECK(core_upsample_factor(p, g) == doctest::Approx(1.2));
  g.spacing[0] = g.spacing[1] = 0.52;  // below a factor of 1.05: not resampled
  CHECK(core_upsample_factor(p, g) == 1);
  g.spacing[0] = g.spacing[1] = 0.7;
  g.spacing[2] = 2.5;  // not a thin-slice scan
  CHECK(core_upsample_factor(p, g) == 1);
  g.spacing[2] = 0.8;
  g.dims[0] = 30000;  // no fine axis beyond 32768 samples
  CHECK(core_upsample_factor(p, g) == doctest::Approx(32767.0 / 29999.0));
  p.upsample = 1;  // the paper
  CHECK(core_upsample_factor(p, g) == 1);
}
