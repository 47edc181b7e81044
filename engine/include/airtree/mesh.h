// airtree — triangle meshes, Delaunay tetrahedralization (Qhull) and carving (paper III-D).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "airtree/points.h"
#include "airtree/progress.h"
#include "airtree/status.h"
#include "airtree/volume.h"

namespace airtree {

constexpr uint32_t kNoIndex = 0xffffffffu;

// Indexed triangle mesh; vertices in ijk, shared between triangles; triangles counter-clockwise
// seen from outside in ijk space (right-handed normal (b-a)x(c-a) points outward in ijk). A
// direction matrix with negative determinant mirrors ijk into world space: writers and
// mesh_stats account for that (io::write_mesh flips the winding so normals stay outward in
// world coordinates).
struct TriMesh {
  std::vector<float> vertices;      // 3 per vertex
  std::vector<uint32_t> triangles;  // 3 per triangle
  size_t vertex_count() const noexcept { return vertices.size() / 3; }
  size_t triangle_count() const noexcept { return triangles.size() / 3; }
};

// Delaunay tetrahedralization, geogram style: tet t has vertices tet_v[4t..4t+3] and neighbours
// tet_n[4t+i] across the face opposite vertex i (kNoIndex on the convex hull). Every tet is
// positively oriented: det(v1-v0, v2-v0, v3-v0) > 0 in physical ijk, except zero-volume tets
// (cospherical input), which carry the combinatorial orientation consistent with their
// neighbours. Adjacency is symmetric.
struct Tetrahedralization {
  std::vector<uint32_t> tet_v;
  std::vector<uint32_t> tet_n;
  size_t tet_count() const noexcept { return tet_v.size() / 4; }
};

// Delaunay of points (3*count floats, caller-owned, only read) scaled per axis by scale[3] (pass
// spacing for physical ijk). Qhull's reentrant API ("d Qbb Qt Qz", points pre-sorted along a Morton curve), inside its error window;
// its messages are captured in memory and the first line goes into the detail (nothing is
// printed, the host never exits). Vertex indices refer to the input points. Exact duplicates keep the lowest index; duplicates, and
// points Qhull finds within its precision of another vertex, are not vertices of any tet: such
// an index simply appears in no tet_v (the tetrahedralization of the remaining points covers the
// same hull). On failure *out is empty.
// Returns kOk; kInvalidArgument (fewer than 4 points, a non-finite coordinate or scale, all points
// coplanar / degenerate input: the detail carries Qhull's message); kLimitExceeded (out of memory,
// more points than Qhull's int index allows); kInternal (any other Qhull error, with its text).
// Safe on untrusted point values.
Status delaunay_tetrahedralize(const float* xyz, size_t count, const double scale[3],
                               Tetrahedralization* out);

struct CarveParams {
  uint32_t max_unclassified_merge = 100;  // an unclassified set larger than this never joins B
  bool keep_largest_component = true;
  // Ours, beyond the paper: a non-degenerate tetrahedron whose circumsphere is wider than any
  // airway (radius in mm, physical ijk) starts in B, like a hull tetrahedron. Outlier wall points
  // far from the tree (the air under the back, the shoulders) span huge, sparse tetrahedra
  // that otherwise form unclassified sets too large to join B, which then leak into O through
  // the first gap in an airway wall. An adult trachea is at most ~14 mm in radius. 0 = off.
  double max_airway_tet_radius_mm = 20.0;
  // Ours, beyond the paper: an unclassified set of more than max_unclassified_merge tetrahedra
  // joins O only through a triangle at least 1/max_cavity_ratio as wide (circumradius) as the
  // widest triangle across which the set's own tetrahedra merged; through a narrower triangle it
  // joins B instead. Such a set is a cavity of its own, walled off from the airway but for a gap
  // in the wall-point sampling: typically a pocket of lung parenchyma walled in by vessels and
  // bronchial walls, whose dark, hole-free cross-sections give core points that pass the filter.
  // Without the rule its surface is fused to the tree through the thin wall between them. A
  // branch's lumen meets its parent's through an opening about as wide as itself: the ratio of
  // every large lumen set joining O was at most 2.7 on phantom seeds 1-5 and 2.8 on
  // LIDC-IDRI-0001, the parenchyma pockets 4.1 to 9.0 (phantom) and 6.9, 8.5 (the two blobs
  // beside LIDC-IDRI-0001's left main bronchus). 0 = off (the paper).
  double max_cavity_ratio = 3.5;
  // Ours, beyond the paper: the size limit follows the local feature size. Scanning a triangle
  // of circumradius r < limit_radius_mm (physical), the limit is max(limit_floor,
  // max_unclassified_merge * r / limit_radius_mm): a thin bronchus holds few tetrahedra across
  // its lumen, which B otherwise eats from its open distal end and from every gap in its wall
  // sampling before they add up to max_unclassified_merge. 0 = the paper's fixed limit.
  double limit_radius_mm = 6.0;
  uint32_t limit_floor = 10;
  // The feature-size limit applies only to thin-slice scans, whose largest spacing is at most
  // this (mm): on coarse scans every triangle is "thin" and the lower limit let parenchyma join
  // (COPDGene at 4 mm: 23 -> 89 mL).
  double limit_max_spacing_mm = 1.25;
};

struct CarveStats {
  size_t seed_tets = 0;
  size_t boundary_tets = 0;
  size_t initial_triangles = 0;
  size_t components = 0;           // edge-connected components of the initial reconstruction
  size_t kept_triangles = 0;
  size_t seeds_inside_hull = 0;    // seeds located in some non-degenerate tet
  size_t seeds_on_hull = 0;        // of those, seeds whose tet is in B (they do not join O)
  size_t oversized_tets = 0;       // tets put in B for exceeding max_airway_tet_radius_mm
  size_t cavities = 0;             // unclassified sets put in B by the max_cavity_ratio rule
  size_t cavity_tets = 0;          // their tetrahedra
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
// Beyond the paper, the guards of CarveParams (max_airway_tet_radius_mm, max_cavity_ratio) also
// put sets in B.
Status carve_surface(const float* xyz, size_t count, const Tetrahedralization& tets,
                     const std::vector<float>& seeds_ijk, const VolumeGeometry& geometry,
                     const CarveParams& params, TriMesh* mesh, CarveStats* stats);

struct MeshStats {
  size_t triangle_count = 0, vertex_count = 0;
  double volume_ml = 0;   // enclosed volume (world), mL
  double area_mm2 = 0;    // surface area (world)
  bool closed = false;    // watertight: every directed edge matched by its reverse
  bool manifold = false;  // closed, and every edge shared by exactly two triangles
};
// Statistics in world space (ijk -> world through geometry). volume_ml is the signed divergence-
// theorem volume / 1000, positive for an outward-oriented closed mesh whatever the sign of the
// direction determinant; meaningful only when closed. Never fails; indices out of range are
// ignored (the triangle is skipped).
MeshStats mesh_stats(const TriMesh& mesh, const VolumeGeometry& geometry);

// Inside of a closed mesh, scan-converted on the volume grid: mask[i + dims0*(j + dims1*k)] = 1
// for voxel centres inside (parity of the crossings of a ray along +i; the ray is offset from the
// voxel centre by ~1e-5 voxel in j and k so that vertices and edges at voxel centres are never hit
// exactly). Orientation is irrelevant; an open mesh gives parity-defined results. mask is resized
// to voxel_count and owned by the caller. Returns kOk, kInvalidArgument (bad dims, triangle index
// out of range), kLimitExceeded (voxel count too large, out of memory).
Status rasterize_mesh(const TriMesh& mesh, const VolumeGeometry& geometry,
                      std::vector<uint8_t>* mask);

}  // namespace airtree
