// airtree — point types shared by the stages. Positions are in ijk (voxel index) coordinates.
//
// Stages that measure distances (filter, decimation, Delaunay, carving) work in "physical ijk":
// ijk * spacing (mm along the index axes, without origin or direction), so that anisotropic
// voxels are handled; lengths given "in units of the mean voxel spacing" are multiplied by
// VolumeGeometry::mean_spacing().
#pragma once

#include <cstdint>

namespace airtree {

// Slice orientation of a core point: the axis the slice is perpendicular to.
enum : uint8_t { kSlicePerpI = 0, kSlicePerpJ = 1, kSlicePerpK = 2 };

struct CorePoint {
  float x = 0, y = 0, z = 0;  // ijk
  float uncertainty = 0;      // the expansion measure R at its minimum (paper III-A.2)
  float threshold = 0;        // separating threshold T (HU, equalized when equalization is on)
  uint32_t size = 0;          // component size in pixels at the moment of the minimum
  uint8_t orientation = 0;    // kSlicePerpI / J / K
};

struct WallPoint {
  float x = 0, y = 0, z = 0;  // ijk
  float uncertainty = 0;      // inherited from its core point
  // Local feature size estimate (mm): the radius of the disk with the area of the core point's
  // component (the lumen cross-section its ray started in); 0 = unknown. Used by decimation.
  float feature_mm = 0;
};

}  // namespace airtree
