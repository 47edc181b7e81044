// airtree — statistics of a carved mesh in world space (volume, area, closedness).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "airtree/mesh.h"
#include "airtree/volume.h"

namespace airtree {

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

}  // namespace airtree
