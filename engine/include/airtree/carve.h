// airtree — carving the airway surface out of the tetrahedralization with a disjoint set (paper III-D).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "airtree/execution.h"
#include "airtree/intensity_classes.h"
#include "airtree/mesh.h"
#include "airtree/points.h"
#include "airtree/status.h"
#include "airtree/volume.h"

namespace airtree {

struct CarveParams {
  uint32_t size_limit = 100;  // an unclassified set larger than this never joins B
  bool keep_largest_component = true;
  // Ours, beyond the paper: a non-degenerate tetrahedron whose circumsphere is wider than any
  // airway (radius in mm, physical ijk) starts in B, like a hull tetrahedron. Outlier wall points
  // far from the tree (the air under the back, the shoulders) span huge, sparse tetrahedra
  // that otherwise form unclassified sets too large to join B, which then leak into O through
  // the first gap in an airway wall. An adult trachea is at most ~14 mm in radius. 0 = off.
  double max_tet_radius_mm = 20.0;
  // Ours, beyond the paper: an unclassified set of more than size_limit tetrahedra
  // joins O only through a triangle at least 1/cavity_ratio as wide (circumradius) as the
  // widest triangle across which the set's own tetrahedra merged; through a narrower triangle it
  // joins B instead. Such a set is a cavity of its own, walled off from the airway but for a gap
  // in the wall-point sampling: typically a pocket of lung parenchyma walled in by vessels and
  // bronchial walls, whose dark, hole-free cross-sections give core points that pass the filter.
  // Without the rule its surface is fused to the tree through the thin wall between them. A
  // branch's lumen meets its parent's through an opening about as wide as itself: the ratio of
  // every large lumen set joining O was at most 2.7 on phantom seeds 1-5 and 2.8 on
  // LIDC-IDRI-0001, the parenchyma pockets 4.1 to 9.0 (phantom) and 6.9, 8.5 (the two blobs
  // beside LIDC-IDRI-0001's left main bronchus). 0 = off (the paper).
  double cavity_ratio = 3.5;
  // Ours, beyond the paper: the cavity rule splits a set at its necks. When a set meets O through
  // a triangle too narrow for it (cavity_ratio), its merges are replayed from its tetrahedron on
  // that triangle as if that one were O: a set larger than size_limit that had merged into that
  // side through a triangle cavity_ratio x narrower than its own widest is split off (with what
  // merged later through a triangle on it), and what is left joins O when it meets O within the
  // ratio (else the whole set joins B, as without the split); each part split off is replayed
  // the same way from its tetrahedron on the triangle it merged through, or joins B whole. On
  // thick slices the lower trachea and a parenchyma pocket merge through a neck before they meet
  // the upper trachea through a sliver, and the pocket's width sent both to B. It trusts O to be
  // airway: reconstruct() uses it for the carving from the trachea's seeds
  // (ReconstructParams::retry_cavity_split). false = cavity sets join B whole.
  bool cavity_split = false;
  // With the image's classes (carve_surface's IntensityClasses), what is left of a part after
  // its split joins O only when at least this share of its volume (tetrahedron centroids) lies in
  // voxels darker than the lumen threshold (-900 HU): a guard against parenchyma (about -850 HU).
  // On LIDC-IDRI-0001 at 5 and 7.5 mm, in a replay that kept too much (docs/thick_slices.md), the
  // parts of the lower trachea and a main bronchus held 0.23-0.66, the rims of the parenchyma
  // pockets 0.00-0.15 (two 0.24, 0.27). 0 = no test.
  double split_min_lumen_share = 0.2;
  // Ours, beyond the paper: with the image's classes, an unclassified set of at least this many
  // tetrahedra that meets O through a triangle whose centroid lies in a voxel not darker than the
  // self-check's dark_hu (-500 HU) joins B instead. A branch's lumen meets its parent's through
  // air, the triangles spanning the opening; a triangle centred in a wall or in tissue joins
  // what lies behind that wall: on the phantom the crevices between a bronchus and its artery,
  // 1.3-2.6 mm outside the wall, most of the leakage once the core points are resampled
  // (CorePointParams::upsample). Sets smaller than this (slivers at the lumen's edge) join O as
  // in the paper. 0 = off (the paper).
  uint32_t wall_face_min_tets = 10;
  // The wall-face rule applies only to thin-slice scans, whose largest spacing is at most this
  // (mm): across 2.5 mm slices the opening of LIDC-IDRI-0001's right middle lobe bronchus lies
  // in voxels that partial volume makes brighter than -500 HU, and the rule lost that lobe.
  double wall_face_max_spacing_mm = 1.25;
  // Ours, beyond the paper: split the edges and vertices where two airway pieces touch, so the
  // output is a manifold (manifold.h). false = the carving's surface as it is.
  bool manifold = true;
  // Ours, beyond the paper: the size limit follows the local feature size. Scanning a triangle
  // of circumradius r < limit_radius_mm (physical), the limit is max(limit_floor,
  // size_limit * r / limit_radius_mm): a thin bronchus holds few tetrahedra across its lumen,
  // which B otherwise eats from its open distal end and from every gap in its wall sampling
  // before they add up to size_limit. 0 = the paper's fixed limit.
  double limit_radius_mm = 6.0;
  uint32_t limit_floor = 10;
  // The feature-size limit applies only to thin-slice scans, whose largest spacing is at most
  // this (mm): on coarse scans every triangle is "thin" and the lower limit let parenchyma join
  // (COPDGene at 4 mm: 23 -> 89 mL).
  double limit_max_spacing_mm = 1.25;
  // Ours, beyond the paper: lumen seeds. Every filtered core point (LumenPoints) whose
  // tetrahedron has a circumradius of at most lumen_seed_factor x its lumen radius (the disk of
  // its slice component) seeds O like a seed point: its tetrahedron is walled in by wall points
  // about as close as its own airway's wall, so it lies in a lumen. A thin branch's lumen is then
  // O along its whole sampled length, and B can no longer eat it from its open distal end and
  // its wall gaps before it reaches the size limit. 0 = off (the paper: only the seed points).
  double lumen_seed_factor = 0.0;
  // Only points of a lumen radius of at most this (mm) seed O: the thin branches the rule is for.
  // Wider dark components that pass the filter are also the parenchyma pockets of cavity_ratio.
  double lumen_seed_max_radius_mm = 1.0;
  // Lumen seeds apply only to thin-slice scans, whose largest spacing is at most this (mm).
  double lumen_seed_max_spacing_mm = 1.25;
  // Ours, beyond the paper: the carved surface moves out along its vertex normals by this (mm,
  // physical), since its vertices, the wall points, sit inside the lumen edge (the half maximum
  // of a blurred thin wall lies inside the lumen). Applied after the manifold split, on
  // thin-slice scans only (largest spacing <= offset_max_spacing_mm). 0 = off (the paper).
  double surface_offset_mm = 0.1;
  double offset_max_spacing_mm = 1.25;
};

// Candidate lumen points for CarveParams::lumen_seed_factor: ijk positions (3 floats each) and
// the lumen radius (mm) of each.
struct LumenPoints {
  std::vector<float> ijk;
  std::vector<float> radius_mm;
};

struct CarveStats {
  size_t seed_tets = 0;
  size_t boundary_tets = 0;
  size_t initial_triangles = 0;
  size_t components = 0;  // edge-connected components of the initial reconstruction
  size_t kept_triangles = 0;
  size_t seeds_inside_hull = 0;  // seeds located in some non-degenerate tet
  size_t seeds_on_hull = 0;      // of those, seeds whose tet is in B (they do not join O)
  size_t oversized_tets = 0;     // tets put in B for exceeding max_tet_radius_mm
  size_t cavities = 0;           // unclassified sets put in B by the cavity_ratio rule
  size_t cavity_tets = 0;        // their tetrahedra
  size_t cavity_splits = 0;      // sets split at a neck by CarveParams::cavity_split
  size_t split_kept_tets = 0;    // tetrahedra of those sets that joined O
  size_t wall_face_sets = 0;     // sets put in B by CarveParams::wall_face_min_tets
  size_t wall_face_tets = 0;     // their tetrahedra
  size_t lumen_seed_tets = 0;    // tetrahedra put in O by CarveParams::lumen_seed_factor
};

// Carves the surface between the boundary set and the rest (paper III-D). Points are in ijk (the
// ones given to delaunay_tetrahedralize), circumradii measured in physical ijk (ijk *
// geometry.spacing; only spacing is used). seeds_ijk holds 3 floats per seed; a seed tet is one
// containing a seed (found by a walk, then brute force); non-finite or outside-hull seeds are
// ignored. A seed tet that also has a hull face stays in B (O and B must be disjoint, and only
// that keeps the output closed). Triangles scanned by decreasing circumradius, degenerate
// (collinear) ones first (infinite radius), ties by face index. Output: the faces between B and
// the rest, each oriented out of its non-B tet (outward from the airway), vertices compacted in
// first-use order; with keep_largest_component, only the largest edge-connected component
// (by triangle count; ties: the component of the lowest-indexed triangle). stats may be null.
// On failure *mesh is empty. Returns kOk; kNoAirway ("no seed point lies inside the wall-point
// hull", "every seed point lies in a tetrahedron on the wall-point hull", or an empty carved
// surface); kInvalidArgument (inconsistent tets, seeds size not a multiple of 3, bad spacing);
// kLimitExceeded (out of memory). Validates every index, so safe on an untrusted Tetrahedralization.
// Beyond the paper, the guards of CarveParams (max_tet_radius_mm, cavity_ratio) also
// put sets in B.
Status carve_surface(const float* xyz, size_t count, const Tetrahedralization& tets,
                     const std::vector<float>& seeds_ijk, const VolumeGeometry& geometry,
                     const CarveParams& params, const Execution& exec, TriMesh* mesh,
                     CarveStats* stats);
// The same, with candidate lumen points for CarveParams::lumen_seed_factor (null or empty: none;
// kInvalidArgument when the two arrays disagree in size).
Status carve_surface(const float* xyz, size_t count, const Tetrahedralization& tets,
                     const std::vector<float>& seeds_ijk, const LumenPoints* lumen,
                     const VolumeGeometry& geometry, const CarveParams& params,
                     const Execution& exec, TriMesh* mesh, CarveStats* stats);

// The same, with the image's intensity classes for CarveParams::split_min_lumen_share (null: no
// lumen test). The classes are indexed like the points (ijk).
Status carve_surface(const float* xyz, size_t count, const Tetrahedralization& tets,
                     const std::vector<float>& seeds_ijk, const LumenPoints* lumen,
                     const IntensityClasses* classes, const VolumeGeometry& geometry,
                     const CarveParams& params, const Execution& exec, TriMesh* mesh,
                     CarveStats* stats);

// Moves every vertex of *mesh (ijk, outward-oriented triangles) by offset_mm (physical; negative
// = inward) along its area-weighted vertex normal in physical ijk. A vertex without area stays.
void offset_surface(TriMesh* mesh, const VolumeGeometry& geometry, double offset_mm);

// The lumen points of filtered core points (their ijk and the radius of the disk of their slice
// component's area) for carve_surface. *out is replaced.
void carve_lumen_points(const std::vector<CorePoint>& filtered, const VolumeGeometry& geometry,
                        LumenPoints* out);

// The automatic seeds of reconstruct() (paper III-D): the ijk positions of the first `count`
// points of `filtered` (filter_core_points' output, ordered by increasing uncertainty), 3 floats
// each; fewer when there are fewer points. *seeds_ijk is replaced.
void carve_seed_points(const std::vector<CorePoint>& filtered, size_t count,
                       std::vector<float>* seeds_ijk);

// The retry seeds of reconstruct() (ours, issue 17): the ijk positions of the `count` points of
// `filtered` whose slice component (size pixels x the pixel area of its slice orientation) is at
// least min_area_mm2, highest first by world LPS z (superior; ties by input order); fewer when
// fewer qualify. *seeds_ijk is replaced.
void carve_top_seed_points(const std::vector<CorePoint>& filtered, const VolumeGeometry& geometry,
                           double min_area_mm2, size_t count, std::vector<float>* seeds_ijk);

}  // namespace airtree
