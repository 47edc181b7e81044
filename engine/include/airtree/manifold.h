// airtree — making the carved surface a manifold (ours, beyond the paper).
//
// The carving outputs a closed, consistently oriented surface, but where two airway pieces touch
// along an edge or at a vertex (about 0.1 % of the edges on the real scans) four triangles share
// one edge, or two cones share one vertex: the mesh is then not a manifold, and CFD meshers,
// 3D-printing slicers and trimesh-style checks (is_watertight) reject it. make_manifold pairs the
// triangles around such an edge geometrically (each with its neighbour across the solid wedge they
// bound) and gives every fan of triangles around a vertex its own copy of the vertex: the surface,
// its volume and its area are unchanged, only pinched vertices are duplicated.
#pragma once

#include <cstddef>

#include "airtree/mesh.h"
#include "airtree/status.h"

namespace airtree {

struct ManifoldStats {
  size_t nonmanifold_edges = 0;  // edges with more than two triangles before the repair
  size_t split_vertices = 0;     // vertex copies added
};

// Repairs *mesh in place (vertices in any space; only their positions around a shared edge are
// used). Triangles keep their order and orientation; added vertices are appended. A mesh that is
// already a manifold is unchanged. Edges whose triangles cannot be paired (an open or wrongly
// oriented surface) are left as they are. Returns kOk, kInvalidArgument (a triangle index out of
// range), kLimitExceeded (out of memory).
Status make_manifold(TriMesh* mesh, ManifoldStats* stats);

}  // namespace airtree
