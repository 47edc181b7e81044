// airtree — scan conversion of a closed mesh into a mask on the volume grid.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "airtree/mesh.h"
#include "airtree/status.h"
#include "airtree/volume.h"

namespace airtree {

// Inside of a closed mesh, scan-converted on the volume grid: mask[i + dims0*(j + dims1*k)] = 1
// for voxel centres inside (parity of the crossings of a ray along +i; the ray is offset from the
// voxel centre by ~1e-5 voxel in j and k so that vertices and edges at voxel centres are never hit
// exactly). Orientation is irrelevant; an open mesh gives parity-defined results. mask is resized
// to voxel_count and owned by the caller. Returns kOk, kInvalidArgument (bad dims, triangle index
// out of range), kLimitExceeded (voxel count too large, out of memory).
Status rasterize_mesh(const TriMesh& mesh, const VolumeGeometry& geometry,
                      std::vector<uint8_t>* mask);

}  // namespace airtree
