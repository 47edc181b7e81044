// airtree — Delaunay tetrahedralization of the wall points through Qhull (paper III-D).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "airtree/execution.h"
#include "airtree/mesh.h"
#include "airtree/points.h"
#include "airtree/status.h"
#include "airtree/volume.h"

namespace airtree {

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
// Progress: Stage::kDelaunay before and after the Qhull call and during the bookkeeping around
// it; a cancel there returns kCancelled. The Qhull call itself (about 90 % of the stage) cannot
// be interrupted.
Status delaunay_tetrahedralize(const float* xyz, size_t count, const double scale[3],
                               const Execution& exec, Tetrahedralization* out);

// The Delaunay input of reconstruct(): the wall points' ijk positions followed by 26 frame points
// on a box a margin outside the volume (its corners, edge midpoints and face centres; margin
// max(5, dims/10) voxels per axis). Ours, beyond the paper: rays that leave the volume put their
// wall points on its faces (paper III-C), so where the field of view cuts an airway (the trachea
// at the top slice) those exit points form a lid on the volume's face; without the frame that lid
// lies on the convex hull, every lumen tetrahedron touching it starts in B, and B eats the lumen
// from the cut end inwards (a fifth of the trachea on the phantom). With the frame the hull lies
// outside the volume and the lid separates the lumen from B like any other wall.
// *xyz is replaced (3 floats per point, wall points first, in order). Never fails except by
// std::bad_alloc, which it turns into kLimitExceeded.
constexpr size_t kFramePointCount = 26;
Status delaunay_input_points(const std::vector<WallPoint>& wall, const VolumeGeometry& geometry,
                             std::vector<float>* xyz);

}  // namespace airtree
