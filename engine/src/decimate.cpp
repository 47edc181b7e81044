// Decimation of wall points (paper III-C, last paragraphs): scan in increasing uncertainty, keep
// a point p unless an already kept point u lies closer than min(r_u, r_p), r the paper's third of
// a voxel or a fraction of the local feature size where that is larger (see DecimateParams).
// Voxel hashes find the candidates: one per class of radii, with cells of the class's largest
// radius, so any kept point close enough is in one of the 27 cells around the query's cell.
#include <algorithm>
#include <cmath>
#include <new>
#include <numeric>
#include <string>

#include "airtree/decimate.h"
#include "stage_ticker.h"
#include "voxel_hash.h"

namespace airtree {

namespace {

// The 27 cell offsets ordered by distance class: own cell, 6 faces, 12 edges, 8 corners.
constexpr int kNeighbours[27][3] = {
    {0, 0, 0},   {0, 0, -1},  {0, -1, 0},  {-1, 0, 0}, {1, 0, 0},   {0, 1, 0},    {0, 0, 1},
    {0, -1, -1}, {-1, 0, -1}, {1, 0, -1},  {0, 1, -1}, {-1, -1, 0}, {1, -1, 0},   {-1, 1, 0},
    {1, 1, 0},   {0, -1, 1},  {-1, 0, 1},  {1, 0, 1},  {0, 1, 1},   {-1, -1, -1}, {1, -1, -1},
    {-1, 1, -1}, {1, 1, -1},  {-1, -1, 1}, {1, -1, 1}, {-1, 1, 1},  {1, 1, 1}};

// Radii come in classes: class c holds kept points with r_u in [r0 2^c, r0 2^(c+1)), r0 the grid
// radius, and has its own hash with cells of r0 2^(c+1) (a hair more), so a point closer than
// r_u to a kept u of class c is in one of the 27 cells around it in that hash.
constexpr int kClasses = 24;

struct RadiusClass {
  detail::VoxelHash hash;
  double inv_cell = 0, cell = 0, max_r2 = 0;
  bool used = false;
};

Status decimate_impl(const std::vector<WallPoint>& in, const VolumeGeometry& g,
                     const DecimateParams& p, const Progress& progress,
                     std::vector<WallPoint>* out) {
  detail::StageTicker ticker(progress, Stage::kDecimate);
  const uint64_t total = 2 * uint64_t(in.size()) + 1;
  AIRTREE_TRY(ticker.report(0, total));
  for (int a = 0; a < 3; ++a)
    AIRTREE_FAIL_IF(
        !(std::isfinite(g.spacing[a]) && g.spacing[a] > 0), StatusCode::kInvalidArgument,
        "decimate: spacing[" + std::to_string(a) + "] = " + std::to_string(g.spacing[a]));
  const double grid_r = p.decimate_radius * g.mean_spacing();
  AIRTREE_FAIL_IF(!(std::isfinite(grid_r) && grid_r > 0), StatusCode::kInvalidArgument,
                  "decimate: decimate_radius = " + std::to_string(p.decimate_radius));
  AIRTREE_FAIL_IF(!(std::isfinite(p.min_radius_mm) && p.min_radius_mm >= 0),
                  StatusCode::kInvalidArgument,
                  "decimate: min_radius_mm = " + std::to_string(p.min_radius_mm));
  const double r0 = std::fmax(grid_r, p.min_radius_mm);
  AIRTREE_FAIL_IF(!(std::isfinite(p.feature_fraction) && p.feature_fraction >= 0),
                  StatusCode::kInvalidArgument,
                  "decimate: feature_fraction = " + std::to_string(p.feature_fraction));
  AIRTREE_FAIL_IF(in.size() >= size_t(UINT32_MAX) / 2, StatusCode::kLimitExceeded,
                  "decimate: " + std::to_string(in.size()) + " points");
  double max_feature = 0;
  for (size_t i = 0; i < in.size(); ++i) {
    AIRTREE_FAIL_IF(!std::isfinite(in[i].uncertainty), StatusCode::kInvalidArgument,
                    "decimate: point " + std::to_string(i) + " has a non-finite uncertainty");
    AIRTREE_FAIL_IF(!(std::isfinite(in[i].feature_mm) && in[i].feature_mm >= 0),
                    StatusCode::kInvalidArgument,
                    "decimate: point " + std::to_string(i) + " has feature size " +
                        std::to_string(in[i].feature_mm));
    const float c[3] = {in[i].x, in[i].y, in[i].z};
    // Within 2^20 grid radii of the origin: every class's cell coordinates then fit the hash.
    for (int a = 0; a < 3; ++a)
      AIRTREE_FAIL_IF(
          !(std::fabs(double(c[a]) * g.spacing[a] / r0) < double(detail::VoxelHash::kMaxCell) - 1),
          StatusCode::kInvalidArgument,
          "decimate: point " + std::to_string(i) + " is non-finite or more than 2^20 radii out");
    max_feature = std::max(max_feature, double(in[i].feature_mm));
  }
  int class_count = 1;
  while (class_count < kClasses && std::ldexp(r0, class_count) <= p.feature_fraction * max_feature)
    ++class_count;
  std::vector<RadiusClass> classes(static_cast<size_t>(class_count));
  for (int c = 0; c < class_count; ++c) {
    classes[c].cell = std::ldexp(r0, c + 1) * (1.0 + 1e-9);
    classes[c].inv_cell = 1.0 / classes[c].cell;
    classes[c].max_r2 = classes[c].cell * classes[c].cell;
  }
  std::vector<uint32_t> order(in.size());
  std::iota(order.begin(), order.end(), 0u);
  AIRTREE_TRY(detail::sort_with_ticks(
      &order, [&in](uint32_t a, uint32_t b) { return in[a].uncertainty < in[b].uncertainty; },
      &ticker, in.size(), total));

  // Kept points: physical coordinates, squared radius, and a per-cell singly linked list (head in
  // the hash of the point's class).
  std::vector<double> kept_xyz;
  std::vector<double> kept_r2;
  std::vector<uint32_t> next;
  out->clear();
  for (size_t oi = 0; oi < order.size(); ++oi) {
    AIRTREE_TRY(ticker.tick(in.size() + oi, total));
    const uint32_t i = order[oi];
    const double px[3] = {double(in[i].x) * g.spacing[0], double(in[i].y) * g.spacing[1],
                          double(in[i].z) * g.spacing[2]};
    const double r = std::fmax(r0, p.feature_fraction * double(in[i].feature_mm));
    const double r2 = r * r;
    bool near = false;
    for (int cl = 0; cl < class_count && !near; ++cl) {
      const RadiusClass& rc = classes[size_t(cl)];
      if (!rc.used) continue;
      int32_t c[3];
      double gap_lo[3], gap_hi[3];
      for (int a = 0; a < 3; ++a) {
        const double f = std::floor(px[a] * rc.inv_cell);
        c[a] = int32_t(f);
        const double fr = px[a] - f * rc.cell;
        gap_lo[a] = fr * fr;
        gap_hi[a] = (rc.cell - fr) * (rc.cell - fr);
      }
      // Neighbour cells nearest first (own cell, faces, edges, corners): most points are
      // dropped, usually by a point in their own cell, so the scan stops early. A cell whose
      // nearest face is already farther than the class's largest radius is skipped.
      for (int n = 0; n < 27 && !near; ++n) {
        const int* d = kNeighbours[n];
        double g2 = 0;
        for (int a = 0; a < 3; ++a) g2 += d[a] < 0 ? gap_lo[a] : d[a] > 0 ? gap_hi[a] : 0.0;
        if (g2 >= std::fmin(rc.max_r2, r2)) continue;
        for (uint32_t k = rc.hash.find(c[0] + d[0], c[1] + d[1], c[2] + d[2]);
             k != detail::VoxelHash::kEmpty; k = next[k]) {
          const double* q = &kept_xyz[3 * size_t(k)];
          const double ex = px[0] - q[0], ey = px[1] - q[1], ez = px[2] - q[2];
          if (ex * ex + ey * ey + ez * ez < std::fmin(kept_r2[k], r2)) {
            near = true;
            break;
          }
        }
      }
    }
    if (near) continue;
    // Class: the largest c with r0 2^c <= r (capped; a radius beyond the last class is clamped
    // to its cell so that the 27-cell search stays exact).
    int cl = 0;
    while (cl + 1 < class_count && std::ldexp(r0, cl + 1) <= r) ++cl;
    RadiusClass& rc = classes[size_t(cl)];
    const double rr = std::fmin(r, rc.cell / (1.0 + 1e-9));
    int32_t c[3];
    for (int a = 0; a < 3; ++a) c[a] = int32_t(std::floor(px[a] * rc.inv_cell));
    const uint32_t k = uint32_t(out->size());
    uint32_t* head = rc.hash.insert(c[0], c[1], c[2]);
    next.push_back(*head);
    *head = k;
    rc.used = true;
    kept_xyz.insert(kept_xyz.end(), px, px + 3);
    kept_r2.push_back(rr * rr);
    out->push_back(in[i]);
  }
  return ticker.report(total, total);
}

}  // namespace

Status decimate_points(const std::vector<WallPoint>& in, const VolumeGeometry& geometry,
                       const DecimateParams& params, const Execution& exec,
                       std::vector<WallPoint>* out) {
  if (out == nullptr) return Status::Error(StatusCode::kInvalidArgument, "decimate: out is null");
  try {
    Status s = decimate_impl(in, geometry, params, exec.progress, out);
    if (!s.ok()) out->clear();
    return s;
  } catch (const std::bad_alloc&) {
    out->clear();
    return Status::Error(StatusCode::kLimitExceeded, "decimate: out of memory");
  }
}

}  // namespace airtree
