// airtree — the airway tree as data: centrelines, branches, generations and measurements.
//
//   closed TriMesh (ijk of a grid) ─▶ scan conversion on the grid, cropped to the mesh
//     ─▶ root: the widest 26-connected piece of the top slab (the trachea where it enters)
//     ─▶ geodesic distance from the root inside the lumen (Dijkstra, 26 neighbours, mm)
//     ─▶ level sets of that distance (bins of TreeParams::bin_mm), split into connected pieces:
//        a tree of cross-sectional slabs whose splits are the bifurcations
//     ─▶ chains of slabs = branches; channels (children far narrower than their parent), spurs
//        and short middle segments removed
//     ─▶ branch points = least-squares meeting point of the parent's and children's axes
//     ─▶ per centreline sample: lumen cross-section of the mesh in the plane normal to the
//        centreline (area, equivalent-circle radius)
//
// Why the lumen mask and not the carved tetrahedra's circumcentres: the mask is what every
// entry point has (a reconstruction, any closed mesh file, a segmentation), while tetrahedra exist
// only inside reconstruct(); the circumcentres of tetrahedra spanned by scattered wall points are
// a noisy medial approximation (slivers near the wall put them anywhere in the lumen) that needs
// the same filtering a skeleton of the mask avoids; and the geodesic level sets give the tree's
// topology and the order of branches from the root directly, without thinning. The measurements
// come from the mesh itself (plane sections), not from voxel counts, so they are not quantised by
// the grid. See docs/tree.md.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "airtree/mesh.h"
#include "airtree/status.h"
#include "airtree/tree_types.h"
#include "airtree/volume.h"

namespace airtree {

struct TreeParams {
  // Spacing (mm) of the isotropic, world-aligned grid the mesh is scan-converted on; 0 = the
  // smallest spacing of the given geometry, but not below 0.4 mm.
  double grid_mm = 0;
  // Width of a level set of the geodesic distance (mm); 0 = 1.5 x the grid's mean spacing (on the
  // phantom one spacing split single lumens into parallel pieces, two lost the thin late splits).
  double bin_mm = 0;
  // A terminal branch shorter (geodesic distance from its branch point to its tip) than
  // spur_factor x the parent's lumen radius at the branch point is a spur: a bump of the wall,
  // not a branch. It is removed and the parent continues through. A middle branch whose final
  // centreline (branch point to branch point) is shorter than spur_factor x its parent's radius
  // is no bifurcation level: it folds into its parent's split (a multifurcation).
  double spur_factor = 1.0;
  // A middle branch next to a stub (a terminal sibling whose centreline is shorter than twice the
  // parent's radius) folds into its parent's split when its centreline is shorter than
  // stub_fold_factor x the parent's radius (instead of spur_factor x): the stub is a pocket or a
  // bump at the true split, the middle branch the piece between two splits the level sets
  // resolved apart, and the children of both are siblings (a trifurcation). On the realistic
  // phantom's seed 3 a 4.8 mm wide pocket of the mesh beside a 5.2 mm segment otherwise put 18
  // branches one generation too deep (docs/tree.md). <= spur_factor (0, say): off.
  double stub_fold_factor = 1.5;
  // An internal branch shorter than merge_factor x its own lumen radius (the median slab radius,
  // inflated near splits: 1.0 merged the 9 mm right upper lobe bronchus of LIDC-IDRI-0001) joins its two branch
  // points into one (its children become siblings of it: a trifurcation).
  double merge_factor = 0.5;
  // A child's axis, for its branch point, is fitted to its slabs from 1 to 4 of its radii after
  // the split (and up to 2 radii before its own split, 1 before a tip); when those span less than
  // child_axis_min_span x its radius (a short child, or a late split: the level sets separate the
  // main bronchi near the carina's apex, 1-1.5 tracheal radii past the branch point), the window
  // widens to 0.5 radii after the split and 1 radius before the child's own split. 0 = off.
  double child_axis_min_span = 2.0;
  // The root is the widest connected piece of the mask within root_slab_mm of the top of the
  // airway (the most superior index plane holding lumen).
  double root_slab_mm = 6.0;
  // Centreline samples every sample_mm (0 = half the grid's spacing, at least 0.5 mm).
  double sample_mm = 0;
  // Rays per cross-section (the section is measured as a star-shaped polygon around the sample).
  int section_rays = 64;
  // With an image (analyze_tree's `image`) and measure_in_image: each ray is also cast in the CT,
  // and the lumen edge is the half-maximum point between the darkest sample before the wall and
  // the wall's first maximum (at least wall_rise_hu above that minimum); reconstruct() then holds
  // its volume until the tree is done. Off by default: on the realistic phantom (thin walls, blur)
  // the half-maximum edge lies inside the true lumen (median diameter error -0.35 to -0.52 mm at
  // generations 2-5) while the mesh's own sections are within 0.1 mm of its lumen and its lumen
  // within 0.05 mm of the truth at generations 0-4 (docs/tree.md).
  bool measure_in_image = false;
  double wall_rise_hu = 250;
  // Hard limit on the cropped analysis grid (voxels); larger gives kLimitExceeded.
  uint64_t max_grid_voxels = uint64_t(1) << 30;
};

// Analyses the airway inside a closed mesh. mesh vertices are in ijk of geometry (as
// reconstruct() gives them), which maps them to world LPS mm; the mesh is scan-converted on an
// isotropic world-aligned grid covering it (TreeParams::grid_mm), and the top of the airway is its
// most superior (+z) end. Never prints; deterministic.
// Returns kOk; kInvalidArgument (no triangles, index out of range, bad params or geometry);
// kInvalidInput ("the mesh is not closed ..." — inside and outside are undefined); kNoAirway (the
// mesh encloses no voxel of the grid, or no branch point: a blob or a single tube is not a tree —
// the detail says which); kLimitExceeded (grid over max_grid_voxels, out of memory).
// On failure *tree is empty. Safe on untrusted meshes.
// image (optional, not owned, only read): the CT the mesh came from; when given and
// params.measure_in_image, calibres are measured in it (see TreeParams::measure_in_image); a
// section where fewer than half the rays find a wall falls back to the mesh.
Status analyze_tree(const TriMesh& mesh, const VolumeGeometry& geometry, const TreeParams& params,
                    AirwayTree* tree, const VolumeView* image = nullptr);

// For a mesh that comes without a grid (a file in world LPS mm): an identity-direction grid of
// isotropic spacing_mm covering the mesh's bounding box with a margin of two voxels (spacing_mm
// <= 0: automatic, the coarsest of 0.4 mm and the spacing that keeps the grid under 32 M voxels),
// and the mesh's vertices mapped into its ijk. Returns kOk, kInvalidArgument (empty mesh,
// non-finite vertex), kLimitExceeded (the grid would exceed 2^31 voxels).
Status tree_grid_for_mesh(const TriMesh& world_mesh, double spacing_mm, VolumeGeometry* geometry,
                          TriMesh* ijk_mesh);

}  // namespace airtree
