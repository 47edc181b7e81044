// airtree — the volume model: geometry plus a read-only view over mapped voxel bytes.
//
// The engine never owns or copies voxels: a VolumeView points at bytes owned by someone else
// (normally an io::VolumeFile, which memory-maps the file). Slices are addressed through one
// pointer per k so that a DICOM series (one file per slice) and a single mapped file share
// the same model without a copy.
#pragma once

#include <cstddef>
#include <cstdint>

namespace airtree {

enum class VoxelType : uint8_t { kU8, kI8, kU16, kI16, kU32, kI32, kF32, kF64 };

// Size of one voxel in bytes (1, 2, 4 or 8).
size_t voxel_type_size(VoxelType type) noexcept;
// "uint8", "int8", "uint16", "int16", "uint32", "int32", "float32", "float64".
const char* voxel_type_name(VoxelType type) noexcept;

// Geometry in LPS world space (as DICOM and ITK):
//   world = origin + direction * diag(spacing) * ijk
// direction is row-major 3x3; its column c is the world unit vector of index axis c.
// Index space: i varies fastest in memory, voxel centres at integer coordinates.
struct VolumeGeometry {
  int64_t dims[3] = {0, 0, 0};
  double spacing[3] = {1, 1, 1};  // mm, > 0
  double origin[3] = {0, 0, 0};   // mm, LPS
  double direction[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};

  uint64_t voxel_count() const noexcept {
    return uint64_t(dims[0]) * uint64_t(dims[1]) * uint64_t(dims[2]);
  }
  double mean_spacing() const noexcept { return (spacing[0] + spacing[1] + spacing[2]) / 3.0; }
  void index_to_world(const double ijk[3], double world[3]) const noexcept;
  // Inverse of index_to_world (direction is assumed orthonormal up to rounding; the inverse is
  // computed in general). Returns false if the direction matrix is singular.
  bool world_to_index(const double world[3], double ijk[3]) const noexcept;
};

struct VolumeView {
  VolumeGeometry geometry;
  VoxelType type = VoxelType::kI16;
  bool big_endian = false;  // byte order of the stored voxels
  double slope = 1.0;       // HU = slope * stored + intercept
  double intercept = 0.0;
  // dims[2] pointers; slice k holds dims[0]*dims[1] voxels, i fastest. Not owned.
  const unsigned char* const* slices = nullptr;
  // Optional per-slice gain (dims[2] entries, not owned), set by slice equalization:
  //   value = (HU + 1024) * slice_gain[k] - 1024
  const float* slice_gain = nullptr;

  // HU (equalized when slice_gain is set) of one voxel. No bounds check.
  float value(int64_t i, int64_t j, int64_t k) const noexcept;
  // Raw HU, ignoring slice_gain. No bounds check.
  float hu(int64_t i, int64_t j, int64_t k) const noexcept;
  // dims[0] values of row (j, k) into out (value() semantics). No bounds check.
  void read_row(int64_t j, int64_t k, float* out) const noexcept;
  // dims[0]*dims[1] values of slice k into out (value() semantics). No bounds check.
  void read_slice(int64_t k, float* out) const noexcept;
  // Trilinear interpolation of value() at a continuous ijk position; the position is clamped
  // to [0, dims-1] on each axis.
  float sample(double x, double y, double z) const noexcept;
  // True when (x, y, z) lies inside [0, dims-1] on every axis.
  bool contains(double x, double y, double z) const noexcept;
};

}  // namespace airtree
