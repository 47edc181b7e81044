// The ATM'22-style scorer against masks whose scores are known by construction, and its leakage
// distance against a brute-force scan of every branch segment.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdint>
#include <vector>

#include "phantom/phantom.h"
#include "phantom/score.h"

using namespace airtree;

namespace {

struct Fixture {
  PhantomTruth truth;
  VolumeGeometry geometry;
  std::vector<uint8_t> lumen;
  Fixture() {
    // Branches at least 0.65 mm in radius: the voxel nearest to a centreline sample lies within
    // half a voxel diagonal (0.61 mm on the default grid), so the true lumen mask holds every sample.
    PhantomParams p;
    p.min_radius_mm = 0.65;
    REQUIRE(make_phantom_truth(p, &truth, &geometry).ok());
    REQUIRE(phantom_lumen_mask(truth, geometry, &lumen).ok());
  }
  AirwayScore score(const std::vector<uint8_t>& mask) const {
    AirwayScore s;
    const Status st = score_airway_mask(mask.data(), geometry, truth, ScoreParams{}, &s);
    REQUIRE_MESSAGE(st.ok(), st.detail);
    return s;
  }
  uint64_t index(int64_t i, int64_t j, int64_t k) const {
    return (uint64_t(k) * uint64_t(geometry.dims[1]) + uint64_t(j)) * uint64_t(geometry.dims[0]) +
           uint64_t(i);
  }
};

int64_t count_nonzero(const std::vector<uint8_t>& m) {
  int64_t n = 0;
  for (uint8_t v : m) n += v != 0;
  return n;
}

// Independent surface distance: every segment of every branch, no pruning.
double brute_surface_distance(const PhantomTruth& t, const double w[3], int32_t* generation) {
  double best = 1e300;
  for (const PhantomBranch& b : t.branches) {
    for (size_t s = 0; s + 1 < b.centreline_mm.size(); ++s) {
      const auto& a = b.centreline_mm[s];
      const auto& c = b.centreline_mm[s + 1];
      double ab[3], ap[3], l2 = 0, dp = 0;
      for (int d = 0; d < 3; ++d)
        ab[d] = c[d] - a[d], ap[d] = w[d] - a[d], l2 += ab[d] * ab[d], dp += ab[d] * ap[d];
      const double t01 = std::fmin(1.0, std::fmax(0.0, dp / l2));
      double d2 = 0;
      for (int d = 0; d < 3; ++d) d2 += (ap[d] - ab[d] * t01) * (ap[d] - ab[d] * t01);
      const double dist = std::sqrt(d2) - b.radius_mm;
      if (dist < best) best = dist, *generation = b.generation;
    }
  }
  return best;
}

}  // namespace

TEST_CASE("the truth's own lumen mask detects the whole tree and leaks nothing") {
  const Fixture f;
  const AirwayScore s = f.score(f.lumen);
  CHECK(s.branch_count == int64_t(f.truth.branches.size()));
  // Every radius exceeds the largest distance from a point to its nearest voxel centre
  // (half the voxel diagonal, 1.08 mm here), so every centreline sample lands in the lumen.
  CHECK(s.tree_length_detected == doctest::Approx(1.0).epsilon(1e-12));
  CHECK(s.branches_detected == 1.0);
  CHECK(s.leakage == 0.0);
  CHECK(s.mask_voxel_count == count_nonzero(f.lumen));
  for (const GenerationScore& g : s.per_generation) {
    CHECK(g.branches_detected == 1.0);
    CHECK(g.leak_voxel_count == 0);
  }
  // The sampled length is the exact polyline length.
  double len = 0;
  for (const PhantomBranch& b : f.truth.branches)
    for (size_t p = 0; p + 1 < b.centreline_mm.size(); ++p) {
      double d2 = 0;
      for (int d = 0; d < 3; ++d)
        d2 += std::pow(b.centreline_mm[p + 1][d] - b.centreline_mm[p][d], 2);
      len += std::sqrt(d2);
    }
  CHECK(s.length_mm == doctest::Approx(len).epsilon(1e-12));
}

TEST_CASE("an empty mask scores zero on every metric") {
  const Fixture f;
  const std::vector<uint8_t> empty(f.lumen.size(), 0);
  const AirwayScore s = f.score(empty);
  CHECK(s.tree_length_detected == 0.0);
  CHECK(s.branches_detected == 0.0);
  CHECK(s.leakage == 0.0);
  CHECK(s.mask_voxel_count == 0);
  for (const GenerationScore& g : s.per_generation) CHECK(g.tree_length_detected == 0.0);
}

TEST_CASE("a blob far from the tree leaks exactly its share of the mask voxels") {
  const Fixture f;
  std::vector<uint8_t> mask = f.lumen;
  // A 12^3 cube in the corner of the field of view (air outside the body, far from any branch).
  int64_t blob = 0;
  for (int64_t k = 2; k < 14; ++k)
    for (int64_t j = 2; j < 14; ++j)
      for (int64_t i = 2; i < 14; ++i) mask[f.index(i, j, k)] = 1, ++blob;
  const int64_t lumen = count_nonzero(f.lumen);
  const AirwayScore s = f.score(mask);
  CHECK(s.leak_voxel_count == blob);
  CHECK(s.mask_voxel_count == lumen + blob);
  CHECK(s.leakage == double(blob) / double(lumen + blob));
  CHECK(s.branches_detected == 1.0);
  int64_t per_gen = 0;
  for (const GenerationScore& g : s.per_generation) per_gen += g.leak_voxel_count;
  CHECK(per_gen == blob);
}

TEST_CASE("a mask without one leaf branch does not detect that branch and detects all others") {
  const Fixture f;
  // The last branch is a deepest-generation leaf (ids are breadth-first).
  const size_t removed = f.truth.branches.size() - 1;
  PhantomTruth without = f.truth;
  without.branches.erase(without.branches.begin() + long(removed));
  std::vector<uint8_t> mask;
  REQUIRE(phantom_lumen_mask(without, f.geometry, &mask).ok());
  const AirwayScore s = f.score(mask);
  // Only the part of its centreline inside the parent's lumen (about its parent's radius) remains.
  CHECK(s.branch_inside_share[removed] < 0.8);
  CHECK(s.branch_inside_share[removed] > 0.0);
  CHECK(s.branches_detected_count == s.branch_count - 1);
  const GenerationScore& g = s.per_generation[size_t(f.truth.branches[removed].generation)];
  CHECK(g.branches_detected_count == g.branch_count - 1);
  CHECK(s.tree_length_detected < 1.0);
  CHECK(s.leakage == 0.0);
}

TEST_CASE("leakage and its generation match a brute-force distance to every branch") {
  const Fixture f;
  std::vector<uint8_t> mask(f.lumen.size(), 0);
  // Fixed-seed random voxels near the tree (within 12 mm of a random centreline point), where
  // the candidate pruning matters, plus a thin shell around the lumen at the 2-voxel threshold.
  uint64_t state = 12345;
  auto next = [&state]() {
    state = state * 6364136223846793005ull + 1442695040888963407ull;
    return double(state >> 11) * (1.0 / 9007199254740992.0);
  };
  for (int n = 0; n < 20000; ++n) {
    const PhantomBranch& b = f.truth.branches[size_t(next() * double(f.truth.branches.size()))];
    const auto& a = b.centreline_mm.front();
    const auto& c = b.centreline_mm.back();
    const double t = next();
    double w[3], ijk[3];
    for (int d = 0; d < 3; ++d) w[d] = a[d] + (c[d] - a[d]) * t + (next() - 0.5) * 24.0;
    f.geometry.world_to_index(w, ijk);
    int64_t v[3];
    bool in = true;
    for (int d = 0; d < 3; ++d) {
      v[d] = int64_t(std::floor(ijk[d] + 0.5));
      in = in && v[d] >= 0 && v[d] < f.geometry.dims[d];
    }
    if (in) mask[f.index(v[0], v[1], v[2])] = 1;
  }
  const double leak_mm = 2.0 * f.geometry.mean_spacing();
  int64_t expected = 0, near_threshold = 0;
  std::vector<int64_t> expected_gen(f.truth.branches.size() + 1, 0);
  for (int64_t k = 0; k < f.geometry.dims[2]; ++k)
    for (int64_t j = 0; j < f.geometry.dims[1]; ++j)
      for (int64_t i = 0; i < f.geometry.dims[0]; ++i) {
        if (!mask[f.index(i, j, k)]) continue;
        const double ijk[3] = {double(i), double(j), double(k)};
        double w[3];
        f.geometry.index_to_world(ijk, w);
        int32_t gen = 0;
        const double d = brute_surface_distance(f.truth, w, &gen);
        if (std::fabs(d - leak_mm) < 0.5) ++near_threshold;
        if (d > leak_mm) ++expected, ++expected_gen[size_t(gen)];
      }
  REQUIRE(near_threshold > 100);  // the threshold is actually exercised
  REQUIRE(expected > 1000);
  const AirwayScore s = f.score(mask);
  CHECK(s.leak_voxel_count == expected);
  for (const GenerationScore& g : s.per_generation)
    CHECK(g.leak_voxel_count == expected_gen[size_t(g.generation)]);
}

TEST_CASE("invalid scorer arguments are rejected with invalid_argument") {
  const Fixture f;
  AirwayScore s;
  CHECK(score_airway_mask(nullptr, f.geometry, f.truth, ScoreParams{}, &s).code ==
        StatusCode::kInvalidArgument);
  ScoreParams bad;
  bad.sample_step_vox = 0;
  CHECK(score_airway_mask(f.lumen.data(), f.geometry, f.truth, bad, &s).code ==
        StatusCode::kInvalidArgument);
  PhantomTruth empty;
  CHECK(score_airway_mask(f.lumen.data(), f.geometry, empty, ScoreParams{}, &s).code ==
        StatusCode::kInvalidArgument);
}
