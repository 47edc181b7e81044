// The per-generation, per-stage diagnosis (tools/phantom/include/phantom/diagnose.h) on a tiny
// synthetic case whose answer is known by construction.
#include <doctest/doctest.h>

#include <cmath>
#include <vector>

#include "phantom/diagnose.h"
#include "phantom/phantom.h"

using namespace airtree;

namespace {

constexpr double kPi = 3.14159265358979323846;

// A 1 mm grid of 64^3 voxels centred on the origin; branch 0 (generation 0) runs along z through
// the centre from z = +20 to z = -20 mm with radius 4 mm; branch 1 (generation 1) continues from
// its end along +x for 20 mm with radius 2 mm.
struct Case {
  VolumeGeometry g;
  PhantomTruth truth;
  Case() {
    for (int d = 0; d < 3; ++d) {
      g.dims[d] = 64;
      g.spacing[d] = 1.0;
      g.origin[d] = -31.5;
    }
    PhantomBranch a;
    a.id = 0, a.parent = -1, a.generation = 0, a.radius_mm = 4, a.wall_mm = 1;
    a.centreline_mm = {{0, 0, 20}, {0, 0, -20}};
    PhantomBranch b;
    b.id = 1, b.parent = 0, b.generation = 1, b.radius_mm = 2, b.wall_mm = 0.5;
    b.centreline_mm = {{0, 0, -20}, {20, 0, -20}};
    truth.branches = {a, b};
  }
  std::array<double, 3> ijk(double x, double y, double z) const {
    const double w[3] = {x, y, z};
    std::array<double, 3> out;
    g.world_to_index(w, out.data());
    return out;
  }
  CorePoint core_at(double z) const {
    const auto p = ijk(0, 0, z);
    CorePoint c;
    c.x = float(p[0]), c.y = float(p[1]), c.z = float(p[2]);
    return c;
  }
};

}  // namespace

TEST_CASE(
    "the diagnosis reports each stage's share of centreline, Dice and radius bias per generation") {
  const Case c;
  // Core points on the upper half of branch 0 only (z in [0, 20], one per mm), the selected ones
  // on its upper quarter, no filtered point; wall points on a ring of radius 4 mm all along
  // branch 0 (so every one of its samples has wall points in all four quadrants), none on branch 1.
  std::vector<CorePoint> core, selected, filtered;
  for (int z = 0; z <= 20; ++z) core.push_back(c.core_at(z));
  for (int z = 10; z <= 20; ++z) selected.push_back(c.core_at(z));
  std::vector<WallPoint> wall;
  for (double z = -20; z <= 20; z += 0.5)
    for (int a = 0; a < 16; ++a) {
      const auto p = c.ijk(4 * std::cos(2 * kPi * a / 16), 4 * std::sin(2 * kPi * a / 16), z);
      WallPoint w;
      w.x = float(p[0]), w.y = float(p[1]), w.z = float(p[2]);
      wall.push_back(w);
    }
  // The mask: exactly the true lumen of branch 0.
  PhantomTruth only0 = c.truth;
  only0.branches.resize(1);
  std::vector<uint8_t> mask, lumen;
  REQUIRE(phantom_lumen_mask(only0, c.g, &mask).ok());
  REQUIRE(phantom_lumen_mask(c.truth, c.g, &lumen).ok());
  uint64_t n_mask = 0, n_lumen = 0;
  for (size_t v = 0; v < mask.size(); ++v) n_mask += mask[v], n_lumen += lumen[v];

  DiagnoseInputs in;
  in.core = &core;
  in.selected = &selected;
  in.filtered = &filtered;
  in.wall = &wall;
  in.mask = mask.data();
  Diagnosis d;
  REQUIRE(diagnose_reconstruction(c.truth, c.g, in, ScoreParams{}, &d).ok());
  REQUIRE(d.per_generation.size() == 2);
  const GenerationDiagnosis& g0 = d.per_generation[0];
  const GenerationDiagnosis& g1 = d.per_generation[1];
  // A sample counts for a core point within max(r, 1 mm) = 4 mm: the upper half plus 4 mm below
  // z = 0 (24 of 40 mm), the upper quarter plus 4 mm below z = 10 (14 of 40 mm).
  CHECK(g0.core == doctest::Approx(24.0 / 40.0).epsilon(0.02));
  CHECK(g0.selected == doctest::Approx(14.0 / 40.0).epsilon(0.03));
  CHECK(g0.filtered == 0.0);
  CHECK(g0.walled == doctest::Approx(1.0));
  CHECK(g0.carved == doctest::Approx(1.0));
  CHECK(g0.branches_detected_count == 1);
  // Branch 1 (at z = -20) is 20 mm from the nearest core point; the only wall points near it are
  // branch 0's ring, around its first few mm only; branch 0's lumen covers its first 4 mm.
  CHECK(g1.core == 0.0);
  CHECK(g1.selected == 0.0);
  CHECK(g1.carved < 0.25);  // only where branch 0's lumen covers the junction
  CHECK(g1.branches_detected_count == 0);
  CHECK(g1.walled < 0.25);
  // Dice of the lumen of branch 0 against the whole true lumen, and the volumes.
  CHECK(d.dice == doctest::Approx(2.0 * double(n_mask) / double(n_mask + n_lumen)));
  CHECK(d.mask_volume_ml == doctest::Approx(double(n_mask) / 1000.0));
  CHECK(d.lumen_volume_ml == doctest::Approx(double(n_lumen) / 1000.0));
  // The mask is the true lumen: the radius from its volume is the true radius to a tenth of a
  // voxel; the wall ring lies on the lumen surface.
  CHECK(g0.radius_branch_count == 1);
  CHECK(std::fabs(g0.radius_bias_mm) < 0.1);
  CHECK(std::fabs(g0.wall_offset_mm) < 0.05);
  CHECK(g0.wall_inside == 0.0);
  CHECK(g1.radius_branch_count == 0);
  // All selected points lie on the airway.
  CHECK(d.selected_outside_share == 0.0);
  // One branch per generation: each branch's shares are its generation's.
  REQUIRE(d.per_branch.size() == 2);
  for (int b = 0; b < 2; ++b) {
    const BranchDiagnosis& x = d.per_branch[size_t(b)];
    const GenerationDiagnosis& gd = d.per_generation[size_t(b)];
    CHECK(x.generation == b);
    CHECK(x.radius_mm == c.truth.branches[size_t(b)].radius_mm);
    CHECK(x.length_mm == doctest::Approx(gd.length_mm));
    CHECK(x.core == doctest::Approx(gd.core));
    CHECK(x.selected == doctest::Approx(gd.selected));
    CHECK(x.filtered == doctest::Approx(gd.filtered));
    CHECK(x.walled == doctest::Approx(gd.walled));
    CHECK(x.carved == doctest::Approx(gd.carved));
    CHECK(x.detected == (gd.branches_detected_count == 1));
  }
}

TEST_CASE("the per-branch shares of two branches of one generation add up to the generation's") {
  // Branch 1 of the case split at x = 5 mm into two generation-1 branches; wall points on a ring
  // of radius 2 mm around the second one only, the mask its lumen only.
  Case c;
  PhantomBranch b1 = c.truth.branches[1], b2 = b1;
  b1.centreline_mm = {{0, 0, -20}, {5, 0, -20}};
  b2.id = 2;
  b2.centreline_mm = {{5, 0, -20}, {20, 0, -20}};
  c.truth.branches = {c.truth.branches[0], b1, b2};
  std::vector<WallPoint> wall;
  for (double x = 5; x <= 20; x += 0.5)
    for (int a = 0; a < 16; ++a) {
      const auto p = c.ijk(x, 2 * std::cos(2 * kPi * a / 16), -20 + 2 * std::sin(2 * kPi * a / 16));
      WallPoint w;
      w.x = float(p[0]), w.y = float(p[1]), w.z = float(p[2]);
      wall.push_back(w);
    }
  PhantomTruth only2 = c.truth;
  only2.branches = {b2};
  only2.branches[0].id = 0, only2.branches[0].parent = -1;
  std::vector<uint8_t> mask;
  REQUIRE(phantom_lumen_mask(only2, c.g, &mask).ok());
  DiagnoseInputs in;
  in.wall = &wall;
  in.mask = mask.data();
  Diagnosis d;
  REQUIRE(diagnose_reconstruction(c.truth, c.g, in, ScoreParams{}, &d).ok());
  REQUIRE(d.per_branch.size() == 3);
  const BranchDiagnosis &x1 = d.per_branch[1], &x2 = d.per_branch[2];
  const GenerationDiagnosis& g1 = d.per_generation[1];
  CHECK(x1.length_mm + x2.length_mm == doctest::Approx(g1.length_mm));
  CHECK((x1.walled * x1.length_mm + x2.walled * x2.length_mm) / g1.length_mm ==
        doctest::Approx(g1.walled));
  CHECK((x1.carved * x1.length_mm + x2.carved * x2.length_mm) / g1.length_mm ==
        doctest::Approx(g1.carved).epsilon(0.02));
  // The second is walled and carved along its length, the first (5 mm, inside branch 0's wall
  // ring at its start, no ring of its own) is neither detected nor walled as a whole.
  CHECK(x2.walled > 0.9);
  CHECK(x2.carved > 0.9);
  CHECK(x2.detected);
  CHECK(!x1.detected);
  CHECK(x1.walled < 0.9);
  CHECK(g1.branches_detected_count == 1);
}

TEST_CASE("a mask one voxel too wide shows as a positive radius bias of about a voxel") {
  const Case c;
  PhantomTruth wide = c.truth;
  wide.branches[0].radius_mm += 1.0;
  std::vector<uint8_t> mask;
  REQUIRE(phantom_lumen_mask(wide, c.g, &mask).ok());
  DiagnoseInputs in;
  in.mask = mask.data();
  Diagnosis d;
  REQUIRE(diagnose_reconstruction(c.truth, c.g, in, ScoreParams{}, &d).ok());
  CHECK(d.per_generation[0].radius_bias_mm == doctest::Approx(1.0).epsilon(0.1));
  // No point set given: their shares are 0.
  CHECK(d.per_generation[0].core == 0.0);
  CHECK(d.per_generation[0].walled == 0.0);
}

TEST_CASE("the diagnosis refuses a null mask") {
  const Case c;
  Diagnosis d;
  CHECK(diagnose_reconstruction(c.truth, c.g, DiagnoseInputs{}, ScoreParams{}, &d).code ==
        StatusCode::kInvalidArgument);
}
