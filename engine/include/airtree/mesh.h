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
// seen from outside (outward normals in world space — note a direction matrix with negative
// determinant mirrors ijk).
struct TriMesh {
  std::vector<float> vertices;      // 3 per vertex
  std::vector<uint32_t> triangles;  // 3 per triangle
  size_t vertex_count() const noexcept { return vertices.size() / 3; }
  size_t triangle_count() const noexcept { return triangles.size() / 3; }
};

// Delaunay tetrahedralization, geogram style: tet t has vertices tet_v[4t..4t+3] and neighbours
// tet_n[4t+i] across the face opposite vertex i (kNoIndex on the convex hull).
struct Tetrahedralization {
  std::vector<uint32_t> tet_v;
  std::vector<uint32_t> tet_n;
  size_t tet_count() const noexcept { return tet_v.size() / 4; }
};

// Delaunay of points (3*count floats) scaled per axis by scale[3] (pass spacing for physical
// ijk). Qhull's reentrant API, inside its error window; its messages go into the detail.
// Returns kOk, kInvalidArgument (fewer than 4 points, degenerate input), kLimitExceeded,
// kInternal (Qhull error, with its text).
Status delaunay_tetrahedralize(const float* xyz, size_t count, const double scale[3],
                               Tetrahedralization* out);

struct CarveParams {
  uint32_t max_unclassified_merge = 100;  // an unclassified set larger than this never joins B
  bool keep_largest_component = true;
};

struct CarveStats {
  size_t seed_tets = 0;
  size_t boundary_tets = 0;
  size_t initial_triangles = 0;
  size_t components = 0;           // edge-connected components of the initial reconstruction
  size_t kept_triangles = 0;
};

// Carves the surface between the boundary set and the rest (paper III-D). Points are in ijk,
// circumradii measured in physical ijk (ijk * geometry.spacing). seeds are ijk positions; a
// seed tet is one containing a seed. Output mesh is oriented outward, vertices compacted.
// Returns kOk, kNoAirway (no seed inside the hull, empty surface), kInvalidArgument.
Status carve_surface(const float* xyz, size_t count, const Tetrahedralization& tets,
                     const std::vector<float>& seeds_ijk, const VolumeGeometry& geometry,
                     const CarveParams& params, TriMesh* mesh, CarveStats* stats);

struct MeshStats {
  size_t triangle_count = 0, vertex_count = 0;
  double volume_ml = 0;   // enclosed volume (world), mL
  double area_mm2 = 0;    // surface area (world)
  bool closed = false;    // every edge shared by exactly two triangles
};
MeshStats mesh_stats(const TriMesh& mesh, const VolumeGeometry& geometry);

// Inside of a closed mesh, scan-converted on the volume grid: mask[i + dims0*(j + dims1*k)] = 1
// for voxel centres inside. mask is resized to voxel_count. Returns kOk or kLimitExceeded.
Status rasterize_mesh(const TriMesh& mesh, const VolumeGeometry& geometry,
                      std::vector<uint8_t>* mask);

}  // namespace airtree
