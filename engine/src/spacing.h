// Spacing-aware lengths (issue 17, thick slices): a length given in voxels becomes millimetres
// along a direction, so that anisotropic scans (0.7 x 0.7 x 5 mm) are measured per axis, not by
// the mean spacing alone.
#pragma once

#include <algorithm>
#include <cmath>

#include "airtree/volume.h"

namespace airtree::detail {

// The extent of one voxel along the unit direction d (mm, in physical ijk: ijk * spacing):
// |spacing * d| = sqrt(sum_a (spacing[a] d[a])^2). spacing[a] along axis a; between the smallest
// and the largest spacing for any unit d.
inline double axis_extent_mm(const VolumeGeometry& g, const double d[3]) noexcept {
  const double x = g.spacing[0] * d[0], y = g.spacing[1] * d[1], z = g.spacing[2] * d[2];
  return std::sqrt(x * x + y * y + z * z);
}

inline double max_spacing(const VolumeGeometry& g) noexcept {
  return std::max(g.spacing[0], std::max(g.spacing[1], g.spacing[2]));
}

}  // namespace airtree::detail
