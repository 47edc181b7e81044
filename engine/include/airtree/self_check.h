// airtree — a self-check of every result (ours, beyond the paper): would a reviewer accept this
// surface as an airway tree?
//
// Measured after carving, on what the image says inside the carved surface and on its shape:
//   - the share of the enclosed voxels darker than dark_hu (air), darker than lumen_hu (the
//     airway lumen: air, not lung parenchyma, which inflated sits near -850 HU) and brighter than
//     bright_hu (tissue: a surface through walls and vessels);
//   - whether the surface reaches the edge of the field of view (the trachea enters at the top of
//     a chest scan; a partial field cuts the bronchi at its faces): a closed pocket inside the
//     lung is not a tree;
//   - its enclosed volume against the plausible range of an adult airway tree, and its
//     surface-to-volume ratio (tubes of radius r have 2/r; a lung-sized blob far less).
// A result that fails a rule is refused by reconstruct() (kNoAirway, with the reason) when
// enforce is set; the mesh and the measurements stay in the result either way.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "airtree/execution.h"
#include "airtree/intensity_classes.h"
#include "airtree/mesh.h"
#include "airtree/points.h"
#include "airtree/status.h"
#include "airtree/volume.h"

namespace airtree {

struct SelfCheckParams {
  bool enabled = true;        // measure (and, with enforce, refuse) every result
  bool enforce = true;        // false: measure and report only (the CLI's --force)
  float dark_hu = -500.0f;    // "air": the airway lumen
  float bright_hu = -300.0f;  // "tissue": airway wall, vessels, mediastinum
  float lumen_hu = -900.0f;   // "lumen": darker than inflated parenchyma (about -850 HU)
  // The rules (0 turns a rule off). Thresholds and their measurements: README, "Self-check".
  double min_dark_share = 0.6;     // share of enclosed voxels darker than dark_hu
  double min_lumen_share = 0.35;   // share of enclosed voxels darker than lumen_hu
  double max_bright_share = 0.10;  // share of enclosed voxels brighter than bright_hu
  double max_edge_gap_mm = 5.0;    // the surface must come this close to a face of the field, plus
                                   // one slice (the largest spacing)
  double min_volume_ml = 1.0;      // plausible adult airway lumen, from a trachea stub ...
  double max_volume_ml = 150.0;    // ... to the whole conducting tree (anatomic dead space)
  double min_surface_to_volume = 0.10;  // 1/mm: area / volume; a tube of radius 20 mm has 0.1
};

// Classifies the raw HU (VolumeView::hu) of the voxels of the bounding box of `points` (ijk),
// grown by `margin` voxels and clipped to the grid, into *out (intensity_classes.h) by the
// thresholds lumen_hu, dark_hu and bright_hu of params: the classes the check and the carving's
// wall-face rule read. Memory: a quarter byte per voxel
// of the box. It runs at the end of the wall points (the last read of voxels): progress is
// reported as Stage::kWallPoints and a cancel is honoured within about 50 ms.
// Returns kOk, kInvalidArgument (no slices), kLimitExceeded (out of memory), kCancelled.
Status classify_intensities(const VolumeView& volume, const std::vector<WallPoint>& points,
                            int64_t margin, const SelfCheckParams& params, const Execution& exec,
                            IntensityClasses* out);

struct SelfCheck {
  bool ran = false;
  bool passed = false;
  std::string reason;       // the first failed rule, one line ("" when passed)
  uint64_t voxels = 0;      // enclosed voxels (centres inside the surface)
  double dark_share = 0;    // of those, darker than dark_hu
  double lumen_share = 0;   // darker than lumen_hu
  double bright_share = 0;  // brighter than bright_hu
  double volume_ml = 0;     // enclosed volume (the mesh's, world)
  double area_mm2 = 0;
  double surface_to_volume = 0;  // area / volume, 1/mm
  double edge_gap_mm = 0;        // distance from the surface's bounding box to the nearest face
  double slice_spacing_mm = 0;   // the largest spacing of the grid (thick slices)
};

// Measures `mesh` (closed, ijk) against the classes and the geometry, and applies the rules.
// Never fails on a valid mesh: returns kOk with out->passed telling the verdict; kInvalidArgument
// for a triangle index out of range; kLimitExceeded when out of memory.
Status self_check(const TriMesh& mesh, const IntensityClasses& classes,
                  const VolumeGeometry& geometry, const SelfCheckParams& params, SelfCheck* out);

}  // namespace airtree
