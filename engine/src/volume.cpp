// Volume model: voxel decoding (type, byte order, rescale, slice gain) and trilinear sampling.
#include "airtree/volume.h"

#include "voxel_decode.h"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace airtree {

size_t voxel_type_size(VoxelType type) noexcept {
  switch (type) {
    case VoxelType::kU8:
    case VoxelType::kI8:
      return 1;
    case VoxelType::kU16:
    case VoxelType::kI16:
      return 2;
    case VoxelType::kU32:
    case VoxelType::kI32:
    case VoxelType::kF32:
      return 4;
    case VoxelType::kF64:
      return 8;
  }
  return 1;
}

const char* voxel_type_name(VoxelType type) noexcept {
  switch (type) {
    case VoxelType::kU8:
      return "uint8";
    case VoxelType::kI8:
      return "int8";
    case VoxelType::kU16:
      return "uint16";
    case VoxelType::kI16:
      return "int16";
    case VoxelType::kU32:
      return "uint32";
    case VoxelType::kI32:
      return "int32";
    case VoxelType::kF32:
      return "float32";
    case VoxelType::kF64:
      return "float64";
  }
  return "unknown";
}

void VolumeGeometry::index_to_world(const double ijk[3], double world[3]) const noexcept {
  for (int r = 0; r < 3; ++r) {
    double s = origin[r];
    for (int c = 0; c < 3; ++c) s += direction[3 * r + c] * spacing[c] * ijk[c];
    world[r] = s;
  }
}

bool VolumeGeometry::world_to_index(const double world[3], double ijk[3]) const noexcept {
  // M = direction * diag(spacing); solve M * ijk = world - origin by the adjugate.
  double m[9];
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m[3 * r + c] = direction[3 * r + c] * spacing[c];
  const double det = m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6]) +
                     m[2] * (m[3] * m[7] - m[4] * m[6]);
  if (!(std::fabs(det) > 1e-300)) return false;
  const double inv[9] = {(m[4] * m[8] - m[5] * m[7]) / det, (m[2] * m[7] - m[1] * m[8]) / det,
                         (m[1] * m[5] - m[2] * m[4]) / det, (m[5] * m[6] - m[3] * m[8]) / det,
                         (m[0] * m[8] - m[2] * m[6]) / det, (m[2] * m[3] - m[0] * m[5]) / det,
                         (m[3] * m[7] - m[4] * m[6]) / det, (m[1] * m[6] - m[0] * m[7]) / det,
                         (m[0] * m[4] - m[1] * m[3]) / det};
  const double d[3] = {world[0] - origin[0], world[1] - origin[1], world[2] - origin[2]};
  for (int r = 0; r < 3; ++r)
    ijk[r] = inv[3 * r] * d[0] + inv[3 * r + 1] * d[1] + inv[3 * r + 2] * d[2];
  return true;
}

namespace {

using detail::host_big_endian;

template <typename T>
inline T load(const unsigned char* p, bool swap) noexcept {
  return detail::load_voxel<T>(p, swap);
}

inline double stored(const unsigned char* p, VoxelType t, bool swap) noexcept {
  switch (t) {
    case VoxelType::kU8:
      return *p;
    case VoxelType::kI8:
      return static_cast<int8_t>(*p);
    case VoxelType::kU16:
      return load<uint16_t>(p, swap);
    case VoxelType::kI16:
      return load<int16_t>(p, swap);
    case VoxelType::kU32:
      return load<uint32_t>(p, swap);
    case VoxelType::kI32:
      return load<int32_t>(p, swap);
    case VoxelType::kF32:
      return load<float>(p, swap);
    case VoxelType::kF64:
      return load<double>(p, swap);
  }
  return 0;
}

// Row decoder specialised per type: the hot loop of every slice-reading stage.
template <typename T>
void decode_row(const unsigned char* p, int64_t n, bool swap, float a, float b,
                float* out) noexcept {
  if (!swap) {
    for (int64_t i = 0; i < n; ++i) {
      T v;
      std::memcpy(&v, p + size_t(i) * sizeof(T), sizeof(T));
      out[i] = float(v) * a + b;
    }
  } else {
    for (int64_t i = 0; i < n; ++i)
      out[i] = float(load<T>(p + size_t(i) * sizeof(T), true)) * a + b;
  }
}

}  // namespace

float VolumeView::hu(int64_t i, int64_t j, int64_t k) const noexcept {
  const size_t es = voxel_type_size(type);
  const unsigned char* p = slices[k] + (size_t(j) * size_t(geometry.dims[0]) + size_t(i)) * es;
  return float(stored(p, type, big_endian != host_big_endian()) * slope + intercept);
}

float VolumeView::value(int64_t i, int64_t j, int64_t k) const noexcept {
  const float h = hu(i, j, k);
  return slice_gain ? (h + 1024.0f) * slice_gain[k] - 1024.0f : h;
}

void VolumeView::read_row(int64_t j, int64_t k, float* out) const noexcept {
  const int64_t n = geometry.dims[0];
  const size_t es = voxel_type_size(type);
  const unsigned char* p = slices[k] + size_t(j) * size_t(n) * es;
  const bool swap = big_endian != host_big_endian();
  // value = (stored*slope + intercept + 1024) * g - 1024 = stored*(slope*g) + ((intercept+1024)*g - 1024)
  const double g = slice_gain ? double(slice_gain[k]) : 1.0;
  const float a = float(slope * g);
  const float b = slice_gain ? float((intercept + 1024.0) * g - 1024.0) : float(intercept);
  switch (type) {
    case VoxelType::kU8:
      decode_row<uint8_t>(p, n, swap, a, b, out);
      break;
    case VoxelType::kI8:
      decode_row<int8_t>(p, n, swap, a, b, out);
      break;
    case VoxelType::kU16:
      decode_row<uint16_t>(p, n, swap, a, b, out);
      break;
    case VoxelType::kI16:
      decode_row<int16_t>(p, n, swap, a, b, out);
      break;
    case VoxelType::kU32:
      decode_row<uint32_t>(p, n, swap, a, b, out);
      break;
    case VoxelType::kI32:
      decode_row<int32_t>(p, n, swap, a, b, out);
      break;
    case VoxelType::kF32:
      decode_row<float>(p, n, swap, a, b, out);
      break;
    case VoxelType::kF64:
      decode_row<double>(p, n, swap, a, b, out);
      break;
  }
}

void VolumeView::read_slice(int64_t k, float* out) const noexcept {
  for (int64_t j = 0; j < geometry.dims[1]; ++j)
    read_row(j, k, out + size_t(j) * size_t(geometry.dims[0]));
}

bool VolumeView::contains(double x, double y, double z) const noexcept {
  return x >= 0 && y >= 0 && z >= 0 && x <= double(geometry.dims[0] - 1) &&
         y <= double(geometry.dims[1] - 1) && z <= double(geometry.dims[2] - 1);
}

float VolumeView::sample(double x, double y, double z) const noexcept {
  const double p[3] = {x, y, z};
  int64_t i0[3];
  double f[3];
  for (int a = 0; a < 3; ++a) {
    const double hi = double(geometry.dims[a] - 1);
    double c = std::isnan(p[a]) ? 0.0 : std::min(std::max(p[a], 0.0), hi);
    int64_t i = int64_t(std::floor(c));
    if (i >= geometry.dims[a] - 1) i = std::max<int64_t>(geometry.dims[a] - 2, 0);
    i0[a] = i;
    f[a] = geometry.dims[a] > 1 ? c - double(i) : 0.0;
  }
  const int64_t i1[3] = {std::min(i0[0] + 1, geometry.dims[0] - 1),
                         std::min(i0[1] + 1, geometry.dims[1] - 1),
                         std::min(i0[2] + 1, geometry.dims[2] - 1)};
  const double c000 = value(i0[0], i0[1], i0[2]), c100 = value(i1[0], i0[1], i0[2]);
  const double c010 = value(i0[0], i1[1], i0[2]), c110 = value(i1[0], i1[1], i0[2]);
  const double c001 = value(i0[0], i0[1], i1[2]), c101 = value(i1[0], i0[1], i1[2]);
  const double c011 = value(i0[0], i1[1], i1[2]), c111 = value(i1[0], i1[1], i1[2]);
  const double c00 = c000 + (c100 - c000) * f[0], c10 = c010 + (c110 - c010) * f[0];
  const double c01 = c001 + (c101 - c001) * f[0], c11 = c011 + (c111 - c011) * f[0];
  const double c0 = c00 + (c10 - c00) * f[1], c1 = c01 + (c11 - c01) * f[1];
  return float(c0 + (c1 - c0) * f[2]);
}

}  // namespace airtree
