// Slice equalization (paper IV) on volumes with a known per-slice gain drift.
#include <doctest/doctest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include "airtree/equalize.h"
#include "test_util.h"

using namespace airtree;

namespace {

// Float voxels: slice k holds HU = u(i, j) * drift[k] - 1024 for one fixed random field u.
struct DriftVolume {
  std::vector<float> vox;
  std::vector<const unsigned char*> slices;
  VolumeView view;
  std::vector<double> drift;
};

void make_drift(DriftVolume* v, int64_t nx, int64_t ny, int64_t nz, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 2000.0), g(0.7, 1.4);
  std::vector<double> field(size_t(nx * ny));
  for (double& f : field) f = u(rng);
  v->drift.resize(size_t(nz));
  for (double& d : v->drift) d = g(rng);
  v->vox.resize(size_t(nx * ny * nz));
  v->slices.resize(size_t(nz));
  for (int64_t k = 0; k < nz; ++k) {
    for (size_t p = 0; p < field.size(); ++p)
      v->vox[size_t(k) * field.size() + p] = float(field[p] * v->drift[size_t(k)] - 1024.0);
    v->slices[size_t(k)] =
        reinterpret_cast<const unsigned char*>(v->vox.data() + size_t(k) * field.size());
  }
  v->view.geometry.dims[0] = nx;
  v->view.geometry.dims[1] = ny;
  v->view.geometry.dims[2] = nz;
  v->view.type = VoxelType::kF32;
  v->view.slices = v->slices.data();
}

}  // namespace

TEST_CASE("slice gains undo a known per-slice gain drift of HU + 1024") {
  DriftVolume v;
  make_drift(&v, 17, 13, 9, 4);
  std::vector<float> gains;
  REQUIRE(compute_slice_gains(v.view, EqualizeParams{}, Execution{}, &gains).ok());
  REQUIRE(gains.size() == 9);
  // Expected: gain[k] = mean(drift) / drift[k] (slice means are drift[k] * mean(u)).
  double mean_drift = 0;
  for (double d : v.drift) mean_drift += d / double(v.drift.size());
  for (size_t k = 0; k < gains.size(); ++k)
    CHECK(gains[k] == doctest::Approx(mean_drift / v.drift[k]).epsilon(1e-5));
  // After equalization every slice holds the same image.
  v.view.slice_gain = gains.data();
  for (int64_t k = 1; k < 9; ++k)
    for (int64_t j = 0; j < 13; j += 3)
      for (int64_t i = 0; i < 17; i += 2)
        CHECK(v.view.value(i, j, k) == doctest::Approx(v.view.value(i, j, 0)).epsilon(1e-4));
}

TEST_CASE("equalization off gives gains of 1, and gains ignore an attached slice_gain") {
  DriftVolume v;
  make_drift(&v, 8, 6, 5, 7);
  std::vector<float> gains, again;
  EqualizeParams off;
  off.enabled = false;
  REQUIRE(compute_slice_gains(v.view, off, Execution{}, &gains).ok());
  REQUIRE(gains.size() == 5);
  for (float g : gains) CHECK(g == 1.0f);
  REQUIRE(compute_slice_gains(v.view, EqualizeParams{}, Execution{}, &gains).ok());
  v.view.slice_gain = gains.data();
  REQUIRE(compute_slice_gains(v.view, EqualizeParams{}, Execution{}, &again).ok());
  for (size_t k = 0; k < gains.size(); ++k) CHECK(again[k] == gains[k]);
}

TEST_CASE("values below -1024 HU count as 0 and an all-padding slice keeps gain 1") {
  // Slice 0: half -2048 padding, half 0 HU -> mean(u) = 512. Slice 1: all 1024 HU -> 2048.
  // Slice 2: all -2048 -> mean 0 -> gain 1. Volume mean = (512 + 2048 + 0) / 3.
  std::vector<int16_t> vox(3 * 4 * 2);
  for (int p = 0; p < 8; ++p) vox[size_t(p)] = p < 4 ? -2048 : 0;
  for (int p = 8; p < 16; ++p) vox[size_t(p)] = 1024;
  for (int p = 16; p < 24; ++p) vox[size_t(p)] = -2048;
  const unsigned char* sl[3];
  for (int k = 0; k < 3; ++k) sl[k] = reinterpret_cast<const unsigned char*>(vox.data() + 8 * k);
  VolumeView view;
  view.geometry.dims[0] = 4;
  view.geometry.dims[1] = 2;
  view.geometry.dims[2] = 3;
  view.type = VoxelType::kI16;
  view.slices = sl;
  std::vector<float> gains;
  REQUIRE(compute_slice_gains(view, EqualizeParams{}, Execution{}, &gains).ok());
  const double mean_all = (512.0 + 2048.0) / 3.0;
  CHECK(gains[0] == doctest::Approx(mean_all / 512.0));
  CHECK(gains[1] == doctest::Approx(mean_all / 2048.0));
  CHECK(gains[2] == 1.0f);
}

namespace {
bool stop_now(void*, Stage stage, uint64_t, uint64_t) { return stage != Stage::kEqualize; }
}  // namespace

TEST_CASE("equalization can be cancelled") {
  DriftVolume v;
  make_drift(&v, 8, 6, 5, 7);
  std::vector<float> gains;
  const Execution pr = airtree_test::exec_with(1, 1, Progress{stop_now, nullptr});
  CHECK(compute_slice_gains(v.view, EqualizeParams{}, pr, &gains).code == StatusCode::kCancelled);
  CHECK(compute_slice_gains(v.view, EqualizeParams{}, Execution{}, nullptr).code ==
        StatusCode::kInvalidArgument);
}
