// Spacing-aware lengths (issue 17, thick slices): lengths given in mean spacings are too short
// for anisotropic scans (0.7 x 0.7 x 5 mm), where the slices' points come one per thick slab
// along the slice normal; these measure the anisotropy.
#pragma once

#include <algorithm>

#include "airtree/volume.h"

namespace airtree::detail {

// The largest of the three spacings (mm): the slice spacing of an axial scan.
inline double max_spacing(const VolumeGeometry& g) noexcept {
  return std::max(g.spacing[0], std::max(g.spacing[1], g.spacing[2]));
}

// The smallest of the three spacings (mm): the in-plane pixel of an axial scan.
inline double min_spacing(const VolumeGeometry& g) noexcept {
  return std::min(g.spacing[0], std::min(g.spacing[1], g.spacing[2]));
}

// How much the coarsest axis exceeds the finest (mm): 0 on an isotropic grid, 4.3 mm for
// 0.7 x 0.7 x 5 mm slices.
inline double spacing_excess(const VolumeGeometry& g) noexcept {
  return max_spacing(g) - min_spacing(g);
}

}  // namespace airtree::detail
