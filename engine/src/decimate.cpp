// Decimation of wall points (paper III-C, last paragraphs): scan in increasing uncertainty, keep
// a point unless an already kept point lies closer than the radius. A voxel hash with cells of
// the radius finds the candidates: any point closer than the radius is in one of the 27 cells
// around the query's cell.
#include <algorithm>
#include <cmath>
#include <new>
#include <numeric>
#include <string>

#include "airtree/wall_points.h"
#include "voxel_hash.h"

namespace airtree {

namespace {

// The 27 cell offsets ordered by distance class: own cell, 6 faces, 12 edges, 8 corners.
constexpr int kNeighbours[27][3] = {
    {0, 0, 0},    {0, 0, -1},  {0, -1, 0},  {-1, 0, 0},  {1, 0, 0},   {0, 1, 0},   {0, 0, 1},
    {0, -1, -1},  {-1, 0, -1}, {1, 0, -1},  {0, 1, -1},  {-1, -1, 0}, {1, -1, 0},  {-1, 1, 0},
    {1, 1, 0},    {0, -1, 1},  {-1, 0, 1},  {1, 0, 1},   {0, 1, 1},   {-1, -1, -1}, {1, -1, -1},
    {-1, 1, -1},  {1, 1, -1},  {-1, -1, 1}, {1, -1, 1},  {-1, 1, 1},  {1, 1, 1}};

Status decimate_impl(const std::vector<WallPoint>& in, const VolumeGeometry& g, const DecimateParams& p,
                     std::vector<WallPoint>* out) {
  for (int a = 0; a < 3; ++a)
    AIRTREE_FAIL_IF(!(std::isfinite(g.spacing[a]) && g.spacing[a] > 0), StatusCode::kInvalidArgument,
                    "decimate: spacing[" + std::to_string(a) + "] = " + std::to_string(g.spacing[a]));
  const double r = p.radius * g.mean_spacing();
  AIRTREE_FAIL_IF(!(std::isfinite(r) && r > 0), StatusCode::kInvalidArgument,
                  "decimate: radius = " + std::to_string(p.radius));
  AIRTREE_FAIL_IF(in.size() >= size_t(UINT32_MAX) / 2, StatusCode::kLimitExceeded,
                  "decimate: " + std::to_string(in.size()) + " points");
  const double r2 = r * r;
  // The cell is a hair larger than r so that rounding in x / cell can never put two points
  // closer than r more than one cell apart.
  const double inv_cell = 1.0 / (r * (1.0 + 1e-9));
  std::vector<int32_t> cell(3 * in.size());
  for (size_t i = 0; i < in.size(); ++i) {
    const float c[3] = {in[i].x, in[i].y, in[i].z};
    AIRTREE_FAIL_IF(!std::isfinite(in[i].uncertainty), StatusCode::kInvalidArgument,
                    "decimate: point " + std::to_string(i) + " has a non-finite uncertainty");
    for (int a = 0; a < 3; ++a) {
      const double f = std::floor(double(c[a]) * g.spacing[a] * inv_cell);
      AIRTREE_FAIL_IF(!(std::fabs(f) < double(detail::VoxelHash::kMaxCell)), StatusCode::kInvalidArgument,
                      "decimate: point " + std::to_string(i) + " is non-finite or more than 2^20 radii out");
      cell[3 * i + a] = int32_t(f);
    }
  }
  std::vector<uint32_t> order(in.size());
  std::iota(order.begin(), order.end(), 0u);
  std::stable_sort(order.begin(), order.end(),
                   [&in](uint32_t a, uint32_t b) { return in[a].uncertainty < in[b].uncertainty; });

  // Kept points: physical coordinates and a per-cell singly linked list (head in the hash).
  detail::VoxelHash hash;
  std::vector<double> kept_xyz;
  std::vector<uint32_t> next;
  out->clear();
  for (uint32_t i : order) {
    const double px[3] = {double(in[i].x) * g.spacing[0], double(in[i].y) * g.spacing[1],
                          double(in[i].z) * g.spacing[2]};
    const int32_t* c = &cell[3 * size_t(i)];
    // Neighbour cells nearest first (own cell, faces, edges, corners): most points are dropped,
    // usually by a point in their own cell, so the scan stops early. A cell whose nearest face
    // is already at least r away cannot hold a point closer than r and is skipped.
    double gap_lo[3], gap_hi[3];
    for (int a = 0; a < 3; ++a) {
      const double cs = 1.0 / inv_cell;
      const double fr = px[a] - double(c[a]) * cs;
      gap_lo[a] = fr * fr;
      gap_hi[a] = (cs - fr) * (cs - fr);
    }
    bool near = false;
    for (int n = 0; n < 27 && !near; ++n) {
      const int* d = kNeighbours[n];
      double g2 = 0;
      for (int a = 0; a < 3; ++a) g2 += d[a] < 0 ? gap_lo[a] : d[a] > 0 ? gap_hi[a] : 0.0;
      if (g2 >= r2 * (1.0 + 1e-9)) continue;
      for (uint32_t k = hash.find(c[0] + d[0], c[1] + d[1], c[2] + d[2]); k != detail::VoxelHash::kEmpty;
           k = next[k]) {
        const double* q = &kept_xyz[3 * size_t(k)];
        const double ex = px[0] - q[0], ey = px[1] - q[1], ez = px[2] - q[2];
        if (ex * ex + ey * ey + ez * ez < r2) {
          near = true;
          break;
        }
      }
    }
    if (near) continue;
    const uint32_t k = uint32_t(out->size());
    uint32_t* head = hash.insert(c[0], c[1], c[2]);
    next.push_back(*head);
    *head = k;
    kept_xyz.insert(kept_xyz.end(), px, px + 3);
    out->push_back(in[i]);
  }
  return Status::Ok();
}

}  // namespace

Status decimate_points(const std::vector<WallPoint>& in, const VolumeGeometry& geometry,
                       const DecimateParams& params, std::vector<WallPoint>* out) {
  if (out == nullptr) return Status::Error(StatusCode::kInvalidArgument, "decimate: out is null");
  try {
    Status s = decimate_impl(in, geometry, params, out);
    if (!s.ok()) out->clear();
    return s;
  } catch (const std::bad_alloc&) {
    out->clear();
    return Status::Error(StatusCode::kLimitExceeded, "decimate: out of memory");
  }
}

}  // namespace airtree
