// Spacing-aware lengths (issue 17, thick slices): lengths given in voxels are measured against
// the coarsest axis where the mean spacing alone would make them too short for anisotropic
// scans (0.7 x 0.7 x 5 mm).
#pragma once

#include <algorithm>

#include "airtree/volume.h"

namespace airtree::detail {

// The largest of the three spacings (mm): the slice spacing of an axial scan.
inline double max_spacing(const VolumeGeometry& g) noexcept {
  return std::max(g.spacing[0], std::max(g.spacing[1], g.spacing[2]));
}

}  // namespace airtree::detail
