// The phantom's anatomy: the bronchial tree inside the thorax, the beside-bronchus arteries, the
// slice gains, and the grid (see phantom.h for the model).
#include "phantom_internal.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <new>

namespace airtree {
namespace phantom_detail {

double lung_value(int side, const V3& p, double margin) {
  const double dx = (p[0] - side * kLungCx) / std::max(1.0, kLungAx - margin);
  const double dy = (p[1] - kLungCy) / std::max(1.0, kLungAy - margin);
  const double dz = (p[2] - kLungCz) / std::max(1.0, kLungAz - margin);
  return dx * dx + dy * dy + dz * dz;
}

// Wall thickness: wall_share of the lumen diameter in the bronchi (Weibel; about a fifth in small
// bronchi), growing more slowly above a 2.5 mm radius (the trachea's wall is ~2 mm, not 3).
double wall_for(const PhantomParams& p, double r) {
  const double w = 2.0 * p.wall_share * r;
  return r <= 2.5 ? std::max(0.15, w) : 2.0 * p.wall_share * (2.5 + 0.5 * (r - 2.5));
}

// Distance from p to the centreline of node n (all its segments).
double node_distance(const Node& n, const V3& p) {
  const auto& c = n.branch.centreline_mm;
  double best = 1e300;
  for (size_t s = 0; s + 1 < c.size(); ++s)
    best = std::min(best, point_segment_distance(p, c[s], c[s + 1]));
  return best;
}

// A child candidate is kept when its distal part stays inside its lung (shrunk by its outer radius
// and a margin) and clear of every other branch except its parent and sibling. The proximal part
// may cross the mediastinum (main bronchi end there; the hilum is where children enter the lung).
bool candidate_ok(const std::vector<Node>& nodes, int32_t parent, int32_t sibling, int side,
                  int generation, const V3& a, const V3& b, double outer) {
  // Lobar bronchi (generation 2) start at the hilum, so only their distal half must be inside.
  for (double t : {0.5, 0.75, 1.0}) {
    if (generation <= 2 && t < 0.7) continue;
    const V3 p = add(a, mul(sub(b, a), t));
    if (lung_value(side, p, outer + 2.0) > 1.0) return false;
  }
  for (const Node& o : nodes) {
    if (o.branch.id == parent || o.branch.id == sibling) continue;
    const double need = outer + o.branch.radius_mm + o.branch.wall_mm + kBranchMarginMm;
    for (int s = 0; s <= 6; ++s) {
      const double t = 0.35 + 0.65 * s / 6.0;
      if (node_distance(o, add(a, mul(sub(b, a), t))) < need) return false;
    }
  }
  return true;
}

// Builds the tree breadth-first so that ids are in generation order (parents before children).
// Only the seed and the anatomical parameters are used: the tree is independent of the grid.
Anatomy build_anatomy(const PhantomParams& params, double top_z) {
  Anatomy an;
  Rng rng(params.seed, 1);
  const double r0 = params.trachea_radius_mm;

  Node trachea;
  trachea.branch.id = 0;
  trachea.branch.parent = -1;
  trachea.branch.generation = 0;
  trachea.branch.radius_mm = r0;
  trachea.branch.wall_mm = wall_for(params, r0);
  // The trachea runs slightly posterior as it descends (as in a real thorax).
  trachea.branch.centreline_mm = {V3{0, -2, top_z}, V3{0, 0, 0.5 * (top_z + kCarinaZ)},
                                  V3{0, 4, kCarinaZ}};
  trachea.dir = normalized(sub(trachea.branch.centreline_mm[2], trachea.branch.centreline_mm[1]));
  trachea.normal = {0, 1, 0};  // the main bronchi branch in the coronal plane
  trachea.wall_hu = rng.range(kHuWallMin, kHuWallMax);
  an.nodes.push_back(trachea);

  // Main bronchi: right steeper and shorter, left more horizontal and longer (as in adults).
  {
    const V3 carina = trachea.branch.centreline_mm.back();
    const double angle_r = (28 + rng.range(-3, 3)) * kPi / 180,
                 angle_l = (45 + rng.range(-3, 3)) * kPi / 180;
    // Horsfield-style asymmetry from the carina on: the right main bronchus is the major child.
    const double rr = r0 * (params.major_ratio + rng.range(-0.02, 0.02));
    const double rl = r0 * (params.minor_ratio + rng.range(-0.02, 0.02));
    const V3 dr = normalized(V3{-std::sin(angle_r), 0.08, -std::cos(angle_r)});
    const V3 dl = normalized(V3{std::sin(angle_l), 0.08, -std::cos(angle_l)});
    const double lr = 4.5 * rr, ll = 5.5 * rl;
    for (int s = 0; s < 2; ++s) {
      Node m;
      m.branch.id = int32_t(an.nodes.size());
      m.branch.parent = 0;
      m.branch.generation = 1;
      m.branch.radius_mm = s == 0 ? rr : rl;
      m.branch.wall_mm = wall_for(params, m.branch.radius_mm);
      m.dir = s == 0 ? dr : dl;
      m.side = s == 0 ? -1 : 1;
      m.branch.centreline_mm = {carina, add(carina, mul(m.dir, s == 0 ? lr : ll))};
      m.normal = rotate(V3{0, 1, 0}, m.dir, (90 + rng.range(-20, 20)) * kPi / 180);
      m.wall_hu = rng.range(kHuWallMin, kHuWallMax);
      an.nodes.push_back(m);
    }
  }

  for (size_t q = 1; q < an.nodes.size(); ++q) {
    if (an.nodes[q].branch.generation >= params.generations) continue;
    const Node parent = an.nodes[q];  // copy: nodes grows below
    const V3 start = parent.branch.centreline_mm.back();
    // In-plane direction perpendicular to the parent axis.
    V3 u = cross(parent.normal, parent.dir);
    if (dot(u, u) < 1e-12) u = cross(V3{1, 0, 0}, parent.dir);
    u = normalized(u);
    // Major child: larger, smaller angle; minor child: smaller, larger angle (flow-split rule).
    // Ratios about major_ratio and minor_ratio (Horsfield), length length_diameters lumen
    // diameters (Weibel: about three), the minor child at the wider angle.
    const double ratio[2] = {params.major_ratio + rng.range(-0.03, 0.03),
                             params.minor_ratio + rng.range(-0.03, 0.03)};
    const double angle[2] = {rng.range(20, 35) * kPi / 180, rng.range(35, 60) * kPi / 180};
    const double len_factor[2] = {2 * params.length_diameters * rng.range(0.8, 1.2),
                                  2 * params.length_diameters * rng.range(0.8, 1.2)};
    // Each bifurcation plane turns 60-120 degrees from its parent's, so the branches leave the
    // slice planes at every angle.
    const double child_roll = (90 + rng.range(-30, 30)) * kPi / 180;
    const double hu[2] = {rng.range(kHuWallMin, kHuWallMax), rng.range(kHuWallMin, kHuWallMax)};
    const int first = rng.next() & 1 ? 1 : 0;  // which side of the plane the major child takes
    int32_t sibling = -1;
    for (int c = 0; c < 2; ++c) {
      const double r = parent.branch.radius_mm * ratio[c];
      if (r < params.min_radius_mm) continue;
      const double w = wall_for(params, r);
      const double len = len_factor[c] * r;
      const double sign = (c == first) ? 1.0 : -1.0;
      const V3 nominal =
          normalized(add(mul(parent.dir, std::cos(angle[c])), mul(u, sign * std::sin(angle[c]))));
      // Try the nominal direction, then rolls about the parent axis, then a shorter branch.
      static const double kRolls[] = {0, 30, -30, 60, -60, 90, -90, 120, -120, 150, -150, 180};
      bool placed = false;
      for (int attempt = 0; attempt < 3 && !placed; ++attempt) {
        const double l = len * (attempt == 0 ? 1.0 : attempt == 1 ? 0.7 : 0.5);
        for (double roll : kRolls) {
          const V3 d = normalized(rotate(nominal, parent.dir, roll * kPi / 180));
          const V3 end = add(start, mul(d, l));
          if (!candidate_ok(an.nodes, parent.branch.id, sibling, parent.side,
                            parent.branch.generation + 1, start, end, r + w))
            continue;
          Node n;
          n.branch.id = int32_t(an.nodes.size());
          n.branch.parent = parent.branch.id;
          n.branch.generation = parent.branch.generation + 1;
          n.branch.radius_mm = r;
          n.branch.wall_mm = w;
          n.branch.centreline_mm = {start, end};
          n.dir = d;
          n.side = parent.side;
          n.normal = normalized(rotate(parent.normal, d, child_roll));
          n.wall_hu = hu[c];
          sibling = n.branch.id;
          an.nodes.push_back(n);
          placed = true;
          break;
        }
      }
    }
  }

  // Pulmonary arteries: one vessel beside each bronchus from generation 1, continuous from the
  // parent's vessel, on the side of the branch's own plane normal.
  if (params.vessels) {
    std::vector<int32_t> artery_of(an.nodes.size(), -1);
    for (const Node& n : an.nodes) {
      if (n.branch.generation < 1) continue;
      V3 o = sub(n.normal, mul(n.dir, dot(n.normal, n.dir)));
      o = normalized(dot(o, o) < 1e-12 ? cross(n.dir, V3{0, 0, 1}) : o);
      PhantomVessel v;
      v.radius_mm = params.artery_ratio * n.branch.radius_mm;
      v.beside_bronchus = true;
      const double off = n.branch.radius_mm + n.branch.wall_mm + v.radius_mm + 0.8;
      const int32_t pa = artery_of[size_t(n.branch.parent)];
      v.parent = pa;
      v.generation = pa >= 0 ? an.vessels[size_t(pa)].generation + 1 : 0;
      v.a_mm =
          pa >= 0 ? an.vessels[size_t(pa)].b_mm : add(n.branch.centreline_mm.front(), mul(o, off));
      v.b_mm = add(n.branch.centreline_mm.back(), mul(o, off));
      artery_of[size_t(n.branch.id)] = int32_t(an.vessels.size());
      an.vessels.push_back(v);
    }
    if (params.vessel_density > 0)
      for (int side = -1; side <= 1; side += 2)
        build_vascular_tree(params, an.nodes, side, &an.vessels);
  }
  return an;
}

void fill_truth(const PhantomParams& params, const VolumeGeometry& g, const Anatomy& an,
                PhantomTruth* truth) {
  truth->branches.clear();
  for (const Node& n : an.nodes) truth->branches.push_back(n.branch);
  truth->vessels = an.vessels;
  // Slice gain: a slow wave along z (in mm, grid-independent) plus slice-to-slice jitter.
  truth->slice_gain.assign(size_t(g.dims[2]), 1.0f);
  Rng rng(params.seed, 4);
  const double phase = rng.range(0, 2 * kPi);
  for (int64_t k = 0; k < g.dims[2]; ++k) {
    const double z = g.origin[2] + g.spacing[2] * double(k);
    const double wave = std::sin(2 * kPi * 1.3 * z / kPhantomFieldOfViewMm[2] + phase);
    truth->slice_gain[size_t(k)] =
        float(1.0 + params.gain_drift * (0.7 * wave + 0.3 * rng.range(-1, 1)));
  }
  truth->has_esophagus_air = params.esophagus;
  truth->esophagus_air_mm[0] = {kEsoX, kEsoY, kCarinaZ + 20};
  truth->esophagus_air_mm[1] = {kEsoX, kEsoY, kCarinaZ - 10};
  truth->esophagus_air_radius_mm = params.esophagus ? 3.5 : 0.0;
}

}  // namespace phantom_detail

using namespace phantom_detail;

namespace {

Status check_params(const PhantomParams& p) {
  for (int d = 0; d < 3; ++d) {
    AIRTREE_FAIL_IF(
        p.dims[d] < 8 || p.dims[d] > 4096, StatusCode::kInvalidArgument,
        "phantom: dims[" + std::to_string(d) + "] = " + std::to_string(p.dims[d]) + " (8..4096)");
    AIRTREE_FAIL_IF(!(std::isfinite(p.spacing[d]) && p.spacing[d] > 0 && p.spacing[d] < 100),
                    StatusCode::kInvalidArgument,
                    "phantom: spacing[" + std::to_string(d) + "] out of range");
  }
  AIRTREE_FAIL_IF(p.generations < 0 || p.generations > 12, StatusCode::kInvalidArgument,
                  "phantom: generations = " + std::to_string(p.generations) + " (0..12)");
  AIRTREE_FAIL_IF(!(p.trachea_radius_mm >= 2 && p.trachea_radius_mm <= 15),
                  StatusCode::kInvalidArgument, "phantom: trachea_radius_mm out of range (2..15)");
  AIRTREE_FAIL_IF(!(p.min_radius_mm > 0), StatusCode::kInvalidArgument,
                  "phantom: min_radius_mm must be > 0");
  AIRTREE_FAIL_IF(
      !(p.vessel_density >= 0 && p.vessel_density <= 20 && p.vessel_min_radius_mm >= 0.2 &&
        p.vessel_min_radius_mm <= 5 && p.vessel_roots >= 1 && p.vessel_roots <= 12),
      StatusCode::kInvalidArgument, "phantom: a vessel parameter is out of range");
  AIRTREE_FAIL_IF(!(p.noise_hu >= 0 && p.noise_hu <= 1000 && p.blur_sigma_vox >= 0 &&
                    p.blur_sigma_vox <= 10 && p.gain_drift >= 0 && p.gain_drift <= 0.5 &&
                    p.lung_texture_hu >= 0 && p.lung_texture_hu <= 500),
                  StatusCode::kInvalidArgument,
                  "phantom: an image-effect parameter is out of range");
  return Status::Ok();
}

}  // namespace

PhantomParams phantom_params_for_dims(int64_t nx, int64_t ny, int64_t nz) {
  PhantomParams p;
  const int64_t d[3] = {nx, ny, nz};
  for (int a = 0; a < 3; ++a) {
    p.dims[a] = d[a];
    p.spacing[a] = d[a] > 0 ? kPhantomFieldOfViewMm[a] / double(d[a]) : 1.0;
  }
  return p;
}

std::array<double, 3> phantom_to_ijk(const VolumeGeometry& geometry,
                                     const std::array<double, 3>& mm) {
  std::array<double, 3> ijk{0, 0, 0};
  geometry.world_to_index(mm.data(), ijk.data());
  return ijk;
}

Status phantom_geometry(const PhantomParams& params, VolumeGeometry* geometry) {
  AIRTREE_TRY(check_params(params));
  VolumeGeometry g;
  for (int d = 0; d < 3; ++d) {
    g.dims[d] = params.dims[d];
    g.spacing[d] = params.spacing[d];
    g.origin[d] = -0.5 * double(params.dims[d] - 1) * params.spacing[d];
  }
  *geometry = g;
  return Status::Ok();
}

Status make_phantom_truth(const PhantomParams& params, PhantomTruth* truth,
                          VolumeGeometry* geometry) {
  VolumeGeometry g;
  AIRTREE_TRY(phantom_geometry(params, &g));
  try {
    // The trachea starts on the top face of the field of view, wherever the voxels fall.
    const Anatomy an = build_anatomy(params, 0.5 * double(g.dims[2]) * g.spacing[2]);
    fill_truth(params, g, an, truth);
  } catch (const std::bad_alloc&) {
    return Status::Error(StatusCode::kLimitExceeded, "phantom: out of memory");
  }
  *geometry = g;
  return Status::Ok();
}

}  // namespace airtree
