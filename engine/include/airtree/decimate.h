// airtree — decimation of the wall points with voxel hashes (paper III-C), sized by the local feature.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "airtree/execution.h"
#include "airtree/points.h"
#include "airtree/status.h"
#include "airtree/volume.h"

namespace airtree {

struct DecimateParams {
  double decimate_radius = 1.0 / 3.0;  // in units of the mean voxel spacing (the paper's rule)
  // Ours, beyond the paper: sampling follows the local feature size where that is coarser than
  // the grid rule. Each point p gets r_p = max(decimate_radius * mean spacing, feature_fraction *
  // p.feature_mm) (and at least min_radius_mm), and a kept point u removes p when |p - u| < min(r_u, r_p): a point shot from a
  // wide lumen (trachea) thins out the wall near it, but never the denser samples that a thin
  // branch's own core points put on its wall. A fixed third of a voxel puts thousands of points
  // around a trachea 20 voxels wide, which only feed the Delaunay (~2 KB and ~40 us each): on the
  // 513x513x400 phantom 0.1 cuts 429k points to 181k with every branch still found; on the
  // default 1.25 mm phantom it keeps the same branches (seeds 1-3), where 0.15 and 0.2 lose one or
  // two. 0 = the paper's fixed radius.
  double feature_fraction = 0.1;
  // Ours, beyond the paper: the grid rule's radius is at least this (mm), so the sampling of the
  // wall stops growing with the resolution once voxels are finer than about 0.75 mm: on the
  // 513x514x400 phantom (0.39 x 0.35 x 0.5 mm) the third of a voxel (0.14 mm) kept 579k points
  // for the Delaunay, 0.25 mm keeps 272k and finds as many branches or more in every generation
  // (docs/performance.md). 0 = the paper's radius.
  double min_radius_mm = 0.25;
};

// Scans points by increasing uncertainty (ties by input index); keeps a point p unless it lies
// closer than min(r_u, r_p) (physical ijk, see DecimateParams; r_p at least min_radius_mm) to an already kept point u. Voxel hashes,
// not a tree: one per power-of-two class of radii, with cells of the class's largest radius.
// Output: kept points in scan order. Returns kOk, kLimitExceeded (out of memory, 2^31 points) or
// kInvalidArgument (radius or spacing not positive, feature_fraction negative or not finite, a
// non-finite point or feature size, or a coordinate more than 2^20 radii from the origin),
// kCancelled. Progress: Stage::kDecimate, a cancel honoured within about 50 ms.
Status decimate_points(const std::vector<WallPoint>& in, const VolumeGeometry& geometry,
                       const DecimateParams& params, const Execution& exec,
                       std::vector<WallPoint>* out);

}  // namespace airtree
