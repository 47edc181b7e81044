// Scan conversion of a closed triangle mesh onto the volume grid (for the --mask output).
//
// For every row (j, k) a ray along +i is intersected with the triangles whose (j, k) bounding box
// covers it; voxel centres between the 1st and 2nd, 3rd and 4th, ... crossing are inside. The ray
// is offset from (j, k) by a tiny irrational amount so that it never passes exactly through a
// vertex or an edge placed at a voxel centre (a consistent tie rule without exact predicates).
#include <algorithm>
#include <cmath>
#include <limits>
#include <new>
#include <string>
#include <vector>

#include "airtree/rasterize.h"

namespace airtree {
namespace {

constexpr double kOffsetJ = 1.0e-5 * 0.7548776662466927;
constexpr double kOffsetK = 1.0e-5 * 0.5698402909980532;
constexpr uint64_t kMaxMaskVoxels = uint64_t(1) << 36;

Status run(const TriMesh& mesh, const VolumeGeometry& g, std::vector<uint8_t>* mask) {
  AIRTREE_FAIL_IF(mask == nullptr, StatusCode::kInvalidArgument, "rasterize: null mask");
  for (int a = 0; a < 3; ++a)
    AIRTREE_FAIL_IF(g.dims[a] <= 0, StatusCode::kInvalidArgument,
                    "rasterize: dims[" + std::to_string(a) + "] = " + std::to_string(g.dims[a]));
  AIRTREE_FAIL_IF(g.dims[0] > (int64_t(1) << 31) || g.dims[1] > (int64_t(1) << 31) ||
                      g.dims[2] > (int64_t(1) << 31),
                  StatusCode::kLimitExceeded, "rasterize: dims too large");
  const uint64_t voxels = g.voxel_count();
  AIRTREE_FAIL_IF(voxels > kMaxMaskVoxels, StatusCode::kLimitExceeded,
                  "rasterize: " + std::to_string(voxels) + " voxels exceed the mask limit");
  const size_t nv = mesh.vertex_count(), nt = mesh.triangle_count();
  for (size_t k = 0; k < 3 * nt; ++k)
    AIRTREE_FAIL_IF(
        mesh.triangles[k] >= nv, StatusCode::kInvalidArgument,
        "rasterize: triangle index " + std::to_string(mesh.triangles[k]) + " out of range");
  mask->assign(size_t(voxels), 0);
  const int64_t nx = g.dims[0], ny = g.dims[1], nz = g.dims[2];

  // Bin triangles by the integer k rows their k-extent covers.
  std::vector<std::vector<uint32_t>> by_k(static_cast<size_t>(nz));
  for (size_t t = 0; t < nt; ++t) {
    double kmin = std::numeric_limits<double>::infinity(), kmax = -kmin;
    bool finite = true;
    for (int c = 0; c < 3; ++c) {
      const float* v = &mesh.vertices[3 * size_t(mesh.triangles[3 * t + c])];
      finite &= std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]);
      kmin = std::min(kmin, double(v[2]));
      kmax = std::max(kmax, double(v[2]));
    }
    if (!finite) continue;
    const int64_t k0 = std::max<int64_t>(0, int64_t(std::ceil(kmin - kOffsetK)));
    const int64_t k1 = std::min<int64_t>(nz - 1, int64_t(std::floor(kmax - kOffsetK)));
    for (int64_t k = k0; k <= k1; ++k) by_k[size_t(k)].push_back(uint32_t(t));
  }

  std::vector<std::vector<double>> crossings(static_cast<size_t>(ny));
  for (int64_t k = 0; k < nz; ++k) {
    if (by_k[size_t(k)].empty()) continue;
    for (auto& c : crossings) c.clear();
    const double z = double(k) + kOffsetK;
    for (uint32_t t : by_k[size_t(k)]) {
      double p[3][3];
      for (int c = 0; c < 3; ++c)
        for (int a = 0; a < 3; ++a)
          p[c][a] = mesh.vertices[3 * size_t(mesh.triangles[3 * size_t(t) + c]) + a];
      const double jmin = std::min({p[0][1], p[1][1], p[2][1]});
      const double jmax = std::max({p[0][1], p[1][1], p[2][1]});
      const int64_t j0 = std::max<int64_t>(0, int64_t(std::ceil(jmin - kOffsetJ)));
      const int64_t j1 = std::min<int64_t>(ny - 1, int64_t(std::floor(jmax - kOffsetJ)));
      for (int64_t j = j0; j <= j1; ++j) {
        const double y = double(j) + kOffsetJ;
        // 2D barycentrics of (y, z) in the (j, k) projection of the triangle.
        double w[3];
        for (int c = 0; c < 3; ++c) {
          const double* a = p[(c + 1) % 3];
          const double* b = p[(c + 2) % 3];
          w[c] = (b[1] - a[1]) * (z - a[2]) - (b[2] - a[2]) * (y - a[1]);
        }
        const bool pos = w[0] >= 0 && w[1] >= 0 && w[2] >= 0;
        const bool neg = w[0] <= 0 && w[1] <= 0 && w[2] <= 0;
        const double sum = w[0] + w[1] + w[2];
        if (!(pos || neg) || sum == 0) continue;
        const double x = (w[0] * p[0][0] + w[1] * p[1][0] + w[2] * p[2][0]) / sum;
        crossings[size_t(j)].push_back(x);
      }
    }
    for (int64_t j = 0; j < ny; ++j) {
      std::vector<double>& c = crossings[size_t(j)];
      if (c.size() < 2) continue;
      std::sort(c.begin(), c.end());
      uint8_t* row = mask->data() + size_t(nx) * (size_t(j) + size_t(ny) * size_t(k));
      for (size_t e = 0; e + 1 < c.size(); e += 2) {
        // Voxel centre i is inside when c[e] < i <= c[e+1].
        const double lo = std::floor(c[e]) + 1, hi = std::floor(c[e + 1]);
        const int64_t i0 = std::max<int64_t>(0, int64_t(std::max(lo, -1.0)));
        const int64_t i1 = std::min<int64_t>(nx - 1, int64_t(std::min(hi, double(nx))));
        for (int64_t i = i0; i <= i1; ++i) row[i] = 1;
      }
    }
  }
  return Status::Ok();
}

}  // namespace

Status rasterize_mesh(const TriMesh& mesh, const VolumeGeometry& geometry,
                      std::vector<uint8_t>* mask) {
  try {
    return run(mesh, geometry, mask);
  } catch (const std::bad_alloc&) {
    if (mask) std::vector<uint8_t>().swap(*mask);
    return Status::Error(StatusCode::kLimitExceeded, "rasterize: out of memory");
  }
}

}  // namespace airtree
