// ATM'22-style scoring of an airway mask against the phantom truth (see score.h).
#include "phantom/score.h"

#include <algorithm>
#include <cmath>
#include <new>

namespace airtree {
namespace {

using V3 = std::array<double, 3>;

struct Segment {
  V3 a, b;
  double radius;
  int32_t generation;
};

inline double segment_distance(const double p[3], const Segment& s) {
  const double ab[3] = {s.b[0] - s.a[0], s.b[1] - s.a[1], s.b[2] - s.a[2]};
  const double ap[3] = {p[0] - s.a[0], p[1] - s.a[1], p[2] - s.a[2]};
  const double l2 = ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2];
  double t = l2 > 0 ? (ap[0] * ab[0] + ap[1] * ab[1] + ap[2] * ab[2]) / l2 : 0.0;
  t = t < 0 ? 0 : (t > 1 ? 1 : t);
  const double d[3] = {ap[0] - ab[0] * t, ap[1] - ab[1] * t, ap[2] - ab[2] * t};
  return std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
}

// Nearest voxel of a world point, or false when the point lies outside the field of view.
bool nearest_voxel(const VolumeGeometry& g, const double w[3], uint64_t* index) {
  double ijk[3];
  g.world_to_index(w, ijk);
  int64_t v[3];
  for (int d = 0; d < 3; ++d) {
    if (!(ijk[d] >= -0.5 && ijk[d] <= double(g.dims[d]) - 0.5)) return false;
    v[d] =
        std::min<int64_t>(g.dims[d] - 1, std::max<int64_t>(0, int64_t(std::floor(ijk[d] + 0.5))));
  }
  *index = (uint64_t(v[2]) * uint64_t(g.dims[1]) + uint64_t(v[1])) * uint64_t(g.dims[0]) +
           uint64_t(v[0]);
  return true;
}

inline double share(double num, double den) { return den > 0 ? num / den : 0.0; }

}  // namespace

Status score_airway_mask(const uint8_t* mask, const VolumeGeometry& geometry,
                         const PhantomTruth& truth, const ScoreParams& params, AirwayScore* score) {
  AIRTREE_FAIL_IF(mask == nullptr, StatusCode::kInvalidArgument, "score: null mask");
  for (int d = 0; d < 3; ++d)
    AIRTREE_FAIL_IF(geometry.dims[d] <= 0 || !(geometry.spacing[d] > 0),
                    StatusCode::kInvalidArgument, "score: empty geometry");
  double probe[3];
  const double zero[3] = {0, 0, 0};
  AIRTREE_FAIL_IF(!geometry.world_to_index(zero, probe), StatusCode::kInvalidArgument,
                  "score: singular direction matrix");
  AIRTREE_FAIL_IF(!(params.sample_step_vox > 0 && params.sample_step_vox <= 1),
                  StatusCode::kInvalidArgument, "score: sample_step_vox must be in (0, 1]");
  AIRTREE_FAIL_IF(!(params.detect_share >= 0 && params.detect_share <= 1),
                  StatusCode::kInvalidArgument, "score: detect_share must be in [0, 1]");
  AIRTREE_FAIL_IF(!(params.leak_distance_vox >= 0), StatusCode::kInvalidArgument,
                  "score: leak_distance_vox must be >= 0");
  AIRTREE_FAIL_IF(truth.branches.empty(), StatusCode::kInvalidArgument,
                  "score: truth has no branches");

  try {
    AirwayScore out;
    int32_t max_gen = 0;
    std::vector<Segment> segments;
    for (const PhantomBranch& b : truth.branches) {
      AIRTREE_FAIL_IF(b.generation < 0 || b.generation > 1000 || !std::isfinite(b.radius_mm),
                      StatusCode::kInvalidArgument,
                      "score: branch " + std::to_string(b.id) + " is malformed");
      max_gen = std::max(max_gen, b.generation);
      for (size_t s = 0; s + 1 < b.centreline_mm.size(); ++s)
        segments.push_back({b.centreline_mm[s], b.centreline_mm[s + 1], b.radius_mm, b.generation});
    }
    AIRTREE_FAIL_IF(segments.empty(), StatusCode::kInvalidArgument,
                    "score: truth has no centreline segment");
    out.per_generation.resize(size_t(max_gen) + 1);
    for (int32_t g = 0; g <= max_gen; ++g) out.per_generation[size_t(g)].generation = g;

    // Tree length and branches: midpoint samples of equal sub-intervals, so the sampled lengths
    // add up exactly to the polyline length.
    const double min_spacing =
        std::min({geometry.spacing[0], geometry.spacing[1], geometry.spacing[2]});
    const double step = params.sample_step_vox * min_spacing;
    out.branch_inside_share.assign(truth.branches.size(), 0.0);
    for (size_t bi = 0; bi < truth.branches.size(); ++bi) {
      const PhantomBranch& b = truth.branches[bi];
      double len = 0, inside = 0;
      for (size_t s = 0; s + 1 < b.centreline_mm.size(); ++s) {
        const V3& p = b.centreline_mm[s];
        const V3& q = b.centreline_mm[s + 1];
        const double d[3] = {q[0] - p[0], q[1] - p[1], q[2] - p[2]};
        const double l = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
        if (!(l > 0)) continue;
        const int64_t n = std::max<int64_t>(1, int64_t(std::ceil(l / step)));
        for (int64_t t = 0; t < n; ++t) {
          const double f = (double(t) + 0.5) / double(n);
          const double w[3] = {p[0] + d[0] * f, p[1] + d[1] * f, p[2] + d[2] * f};
          uint64_t v;
          if (nearest_voxel(geometry, w, &v) && mask[v] != 0) inside += l / double(n);
        }
        len += l;
      }
      const double sh = share(inside, len);
      out.branch_inside_share[bi] = sh;
      GenerationScore& gs = out.per_generation[size_t(b.generation)];
      gs.branch_count += 1;
      gs.length_mm += len;
      gs.length_detected_mm += inside;
      if (len > 0 && sh >= params.detect_share) gs.branches_detected_count += 1;
    }

    // Leakage. Cells of B^3 voxels; for a cell, the candidate segments are those that can be the
    // nearest surface for some point of the cell: lower bound <= the best upper bound, with the
    // bounds d(centre) - r -/+ half-diagonal (distance to a segment is 1-Lipschitz).
    const int64_t nx = geometry.dims[0], ny = geometry.dims[1], nz = geometry.dims[2];
    int64_t cell = 4;
    while ((nx + cell - 1) / cell * ((ny + cell - 1) / cell) * ((nz + cell - 1) / cell) >
           64 * 64 * 64)
      cell *= 2;
    const int64_t cx = (nx + cell - 1) / cell, cy = (ny + cell - 1) / cell,
                  cz = (nz + cell - 1) / cell;
    std::vector<std::vector<int32_t>> candidates(size_t(cx * cy * cz));
    std::vector<uint8_t> built(size_t(cx * cy * cz), 0);
    const double leak_mm = params.leak_distance_vox * geometry.mean_spacing();
    auto build_cell = [&](int64_t ci, int64_t cj, int64_t ck, std::vector<int32_t>* list) {
      const double lo[3] = {double(ci * cell), double(cj * cell), double(ck * cell)};
      const double hi[3] = {double(std::min(nx - 1, ci * cell + cell - 1)),
                            double(std::min(ny - 1, cj * cell + cell - 1)),
                            double(std::min(nz - 1, ck * cell + cell - 1))};
      const double mid[3] = {0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), 0.5 * (lo[2] + hi[2])};
      double centre[3], corner[3];
      geometry.index_to_world(mid, centre);
      geometry.index_to_world(lo, corner);
      const double half = std::sqrt((corner[0] - centre[0]) * (corner[0] - centre[0]) +
                                    (corner[1] - centre[1]) * (corner[1] - centre[1]) +
                                    (corner[2] - centre[2]) * (corner[2] - centre[2])) +
                          1e-9;
      double best_upper = 1e300;
      std::vector<double> dist(segments.size());
      for (size_t s = 0; s < segments.size(); ++s) {
        dist[s] = segment_distance(centre, segments[s]) - segments[s].radius;
        best_upper = std::min(best_upper, dist[s] + half);
      }
      for (size_t s = 0; s < segments.size(); ++s)
        if (dist[s] - half <= best_upper) list->push_back(int32_t(s));
    };
    int64_t mask_count = 0;
    for (int64_t k = 0; k < nz; ++k) {
      for (int64_t j = 0; j < ny; ++j) {
        const uint8_t* row = mask + (uint64_t(k) * uint64_t(ny) + uint64_t(j)) * uint64_t(nx);
        for (int64_t i = 0; i < nx; ++i) {
          if (row[i] == 0) continue;
          ++mask_count;
          const int64_t ci = i / cell, cj = j / cell, ck = k / cell;
          const size_t c = size_t((ck * cy + cj) * cx + ci);
          if (!built[c]) {
            build_cell(ci, cj, ck, &candidates[c]);
            built[c] = 1;
          }
          const double ijk[3] = {double(i), double(j), double(k)};
          double w[3];
          geometry.index_to_world(ijk, w);
          double best = 1e300;
          int32_t best_gen = 0;
          for (int32_t s : candidates[c]) {
            const double d = segment_distance(w, segments[size_t(s)]) - segments[size_t(s)].radius;
            if (d < best) best = d, best_gen = segments[size_t(s)].generation;
          }
          if (best > leak_mm) out.per_generation[size_t(best_gen)].leak_voxel_count += 1;
        }
      }
    }

    out.mask_voxel_count = mask_count;
    for (GenerationScore& gs : out.per_generation) {
      gs.tree_length_detected = share(gs.length_detected_mm, gs.length_mm);
      gs.branches_detected = share(double(gs.branches_detected_count), double(gs.branch_count));
      gs.leakage = share(double(gs.leak_voxel_count), double(mask_count));
      out.branch_count += gs.branch_count;
      out.branches_detected_count += gs.branches_detected_count;
      out.length_mm += gs.length_mm;
      out.length_detected_mm += gs.length_detected_mm;
      out.leak_voxel_count += gs.leak_voxel_count;
    }
    out.tree_length_detected = share(out.length_detected_mm, out.length_mm);
    out.branches_detected = share(double(out.branches_detected_count), double(out.branch_count));
    out.leakage = share(double(out.leak_voxel_count), double(mask_count));
    *score = std::move(out);
  } catch (const std::bad_alloc&) {
    return Status::Error(StatusCode::kLimitExceeded, "score: out of memory");
  }
  return Status::Ok();
}

}  // namespace airtree
