// Spacing-aware lengths (issue 17, thick slices): lengths given in mean spacings are too short
// for anisotropic scans (0.7 x 0.7 x 5 mm), where the slices' points come one per thick slab
// along the slice normal; these measure the anisotropy.
#pragma once

#include <algorithm>

#include <cmath>

#include "airtree/points.h"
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

// The radius (mm) of the disk with the area of core point c's slice component: its pixel count
// times the in-plane pixel area of its slice orientation.
inline double disk_radius_mm(const CorePoint& c, const VolumeGeometry& g) noexcept {
  constexpr double kPi = 3.14159265358979323846;
  const int o = c.orientation < 3 ? c.orientation : 2;
  const double pixel_area = g.spacing[0] * g.spacing[1] * g.spacing[2] / g.spacing[o];
  return std::sqrt(double(c.size) * pixel_area / kPi);
}

}  // namespace airtree::detail
