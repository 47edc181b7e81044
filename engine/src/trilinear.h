// Private: trilinear sampling specialised on the voxel type, for the ray marching of the wall
// points (paper III-C), whose inner loop is dominated by sampling.
//
// Contract: sample() returns exactly (bit for bit) what VolumeView::sample() returns; the
// white-box test in tests/test_wall_points.cpp checks this for every voxel type, byte order,
// rescale and slice gain. It only removes the per-voxel type switch and byte-order probe.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "airtree/volume.h"
#include "voxel_decode.h"

namespace airtree {
namespace detail {

template <typename T>
class TrilinearSampler {
 public:
  explicit TrilinearSampler(const VolumeView& v) noexcept
      : slices_(v.slices), gain_(v.slice_gain), slope_(v.slope), intercept_(v.intercept) {
    for (int a = 0; a < 3; ++a) dims_[a] = v.geometry.dims[a];
    swap_ = v.big_endian != host_big_endian();
  }

  // VolumeView::value() semantics.
  float value(int64_t i, int64_t j, int64_t k) const noexcept {
    const unsigned char* p = slices_[k] + (size_t(j) * size_t(dims_[0]) + size_t(i)) * sizeof(T);
    const T s = load_voxel<T>(p, swap_);
    const float h = float(double(s) * slope_ + intercept_);
    return gain_ ? (h + 1024.0f) * gain_[k] - 1024.0f : h;
  }

  // VolumeView::sample() semantics (same clamping, same per-voxel decoding, same operation
  // order); the eight corners are addressed from two slice pointers and four in-slice offsets.
  float sample(double x, double y, double z) const noexcept {
    const double p[3] = {x, y, z};
    int64_t i0[3], i1[3];
    double f[3];
    for (int a = 0; a < 3; ++a) {
      const double hi = double(dims_[a] - 1);
      const double c = std::isnan(p[a]) ? 0.0 : std::min(std::max(p[a], 0.0), hi);
      int64_t i = int64_t(std::floor(c));
      if (i >= dims_[a] - 1) i = std::max<int64_t>(dims_[a] - 2, 0);
      i0[a] = i;
      f[a] = dims_[a] > 1 ? c - double(i) : 0.0;
      i1[a] = std::min(i + 1, dims_[a] - 1);
    }
    const unsigned char* s0 = slices_[i0[2]];
    const unsigned char* s1 = slices_[i1[2]];
    const size_t r0 = size_t(i0[1]) * size_t(dims_[0]), r1 = size_t(i1[1]) * size_t(dims_[0]);
    const size_t o00 = (r0 + size_t(i0[0])) * sizeof(T), o10 = (r0 + size_t(i1[0])) * sizeof(T);
    const size_t o01 = (r1 + size_t(i0[0])) * sizeof(T), o11 = (r1 + size_t(i1[0])) * sizeof(T);
    const float g0 = gain_ ? gain_[i0[2]] : 1.0f, g1 = gain_ ? gain_[i1[2]] : 1.0f;
    const double c000 = decode(s0 + o00, g0), c100 = decode(s0 + o10, g0);
    const double c010 = decode(s0 + o01, g0), c110 = decode(s0 + o11, g0);
    const double c001 = decode(s1 + o00, g1), c101 = decode(s1 + o10, g1);
    const double c011 = decode(s1 + o01, g1), c111 = decode(s1 + o11, g1);
    const double c00 = c000 + (c100 - c000) * f[0], c10 = c010 + (c110 - c010) * f[0];
    const double c01 = c001 + (c101 - c001) * f[0], c11 = c011 + (c111 - c011) * f[0];
    const double c0 = c00 + (c10 - c00) * f[1], c1 = c01 + (c11 - c01) * f[1];
    return float(c0 + (c1 - c0) * f[2]);
  }

 private:
  float decode(const unsigned char* p, float g) const noexcept {
    const T s = load_voxel<T>(p, swap_);
    const float h = float(double(s) * slope_ + intercept_);
    return gain_ ? (h + 1024.0f) * g - 1024.0f : h;
  }

  const unsigned char* const* slices_;
  const float* gain_;
  double slope_, intercept_;
  int64_t dims_[3];
  bool swap_;
};

}  // namespace detail
}  // namespace airtree
