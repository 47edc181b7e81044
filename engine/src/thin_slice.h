// The thin-slice gates: one predicate per rule that applies only when the scan's largest spacing
// is at most the rule's *_max_spacing_mm (and the rule is on). Each stage asks its predicate
// before applying the rule, and reconstruct() asks the same ones for ReconstructResult::applied,
// so the report cannot disagree with what the stages did.
#pragma once

#include <algorithm>

#include "airtree/carve.h"
#include "airtree/core_filter.h"
#include "airtree/core_points.h"
#include "airtree/volume.h"
#include "airtree/wall_points.h"
#include "spacing.h"

namespace airtree::detail {

// CorePointParams::min_component_area_mm2 (compute_core_points).
inline bool min_area_applies(const CorePointParams& p, const VolumeGeometry& g) noexcept {
  return p.min_component_area_mm2 > 0 && max_spacing(g) <= p.min_area_max_spacing_mm;
}

// CoreFilterParams::streak_refine (filter_core_points).
inline bool refine_applies(const CoreFilterParams& p, const VolumeGeometry& g) noexcept {
  return p.streak_refine != 0 && max_spacing(g) <= p.refine_max_spacing_mm;
}

// CoreFilterParams::band_share (select_core_points): a quota in effect (band_share()).
inline bool band_applies(const CoreFilterParams& p, const VolumeGeometry& g) noexcept {
  return band_share(g, p) > 0;
}

// CoreFilterParams::continue_min_count (filter_core_points), with p's counts as the filter gets
// them (reconstruct() scales them by the upsample factor): on only when below N.
inline bool continuation_applies(const CoreFilterParams& p, const VolumeGeometry& g) noexcept {
  const int m = std::max(0, p.continue_min_count);
  return m > 0 && m < p.streak_min_count && max_spacing(g) <= p.continue_max_spacing_mm;
}

// WallPointParams::ridge_shift (compute_wall_points).
inline bool ridge_applies(const WallPointParams& p, const VolumeGeometry& g) noexcept {
  return p.ridge_shift > 0 && max_spacing(g) <= p.ridge_max_spacing_mm;
}

// CarveParams::lumen_seed_factor (carve_surface, given lumen points). A NaN bound does not gate
// (as the rule was first written).
inline bool lumen_seeds_apply(const CarveParams& p, const VolumeGeometry& g) noexcept {
  return p.lumen_seed_factor > 0 && !(max_spacing(g) > p.lumen_seed_max_spacing_mm);
}

// CarveParams::limit_radius_mm (carve_surface).
inline bool limit_applies(const CarveParams& p, const VolumeGeometry& g) noexcept {
  return p.limit_radius_mm > 0 && max_spacing(g) <= p.limit_max_spacing_mm;
}

// CarveParams::wall_face_min_tets (carve_surface, given the image's classes; reconstruct()
// classifies the image for it).
inline bool wall_face_applies(const CarveParams& p, const VolumeGeometry& g) noexcept {
  return p.wall_face_min_tets > 0 && max_spacing(g) <= p.wall_face_max_spacing_mm;
}

// CarveParams::surface_offset_mm (reconstruct(), offset_surface after the manifold repair).
inline bool offset_applies(const CarveParams& p, const VolumeGeometry& g) noexcept {
  return p.surface_offset_mm != 0 && max_spacing(g) <= p.offset_max_spacing_mm;
}

}  // namespace airtree::detail
