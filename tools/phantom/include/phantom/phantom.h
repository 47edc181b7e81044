// airtree — a synthetic chest CT with a known airway tree (the ground truth for quality targets).
//
// Conventions (LPS world, as the rest of airtree):
//   index i -> world +x (patient left), j -> +y (posterior), k -> +z (superior); direction is the
//   identity, so the top slice k = dims[2]-1 is the most superior one and the trachea enters there.
//   The field of view is centred on the world origin: origin = -(dims-1)/2 * spacing, so the box
//   covered by the voxels is [-dims*spacing/2, +dims*spacing/2] on each axis.
//
// The anatomy is defined in millimetres relative to that centre and depends only on the seed and
// the anatomical parameters, never on dims or spacing: phantom_params_for_dims() keeps the field of
// view (kPhantomFieldOfViewMm) and changes the spacing, so a phantom twice as fine holds the same
// tree in mm. Only the image effects that are naturally per voxel (partial-volume blur in voxels,
// per-voxel noise) change with the grid.
//
// Anatomy: air outside an elliptic body (-1000 HU); soft tissue (40 HU); mediastinal fat (-90 HU)
// around trachea and esophagus; two ellipsoidal lungs (-850 HU with a smooth texture); the airway
// tree (lumen -1000 HU, wall -100..+50 HU) from the top slice down to a carina, main bronchi, then
// random bifurcations kept inside the lungs; pulmonary vessels (40 HU, no wall); an esophagus (soft
// tissue) behind the trachea with an air pocket.
//
// Bronchial tree (morphometry): Weibel's symmetric model (E. R. Weibel, Morphometry of the Human
// Lung, 1963: lumen diameters about 18, 12.2, 8.3, 5.6, 4.5, 3.5, 2.8, 2.3, 1.9, 1.5, 1.3 mm for
// generations 0-10, lengths about three diameters) made asymmetric as in Horsfield's model (K.
// Horsfield, G. Cumming, J Appl Physiol 24:373, 1968; the two children of a bronchus differ, here
// 0.82 and 0.68 of the parent's radius, so that a generation holds a range of calibres and the
// mean ratio ~0.75 follows Weibel's ~0.8 decline). Trachea lumen radius 7.5 mm; wall a fifth of the
// lumen diameter (2r/5; ~2 mm for the trachea); the minor child leaves at 35-60 degrees, the major
// at 20-35; each bifurcation plane is turned 60-120 degrees from its parent's. A child that would
// leave its lung or come within 1 mm of another bronchus's wall is rolled about its parent's axis,
// then shortened to 0.7 and 0.5 of its length, else dropped: ~1400 branches to generation 10 in the
// default seed. An artery of the same calibre runs beside every bronchus from generation 1. The lungs are
// the ellipsoids centred at (-46, 4, -2) mm (right) and (+46, 4, -2) mm (left), semi-axes
// (33, 60, 90) mm.
//
// Vessels: an artery beside every bronchus from generation 1 and, in each lung, a vascular tree
// that fills the parenchyma, because the paper's core points (III-A) rely on real lung slices never
// being hole-free: every axial/coronal/sagittal lung slice must show dozens of bright vessel
// sections. vessel_roots trunks per lung enter at the hilum (2 mm inside the mediastinum, around
// the end of the main bronchus); the lung is sampled with 6 points per terminal vessel
// (vessel_density terminals per mL) and each branch serves a territory of points: Murray's law
// r = vessel_min_radius_mm * cbrt(points / 6), so a split at share q gives the ratio cbrt(q)
// (q in 0.35..0.65: ~0.70-0.87, ~0.79 typical); a branch runs 85-100 % of the way to its
// territory's centroid, limited to 4-6 r; the territory is split along its principal axis and
// each child turns 20-50 degrees toward its half. Every tree vessel keeps its surface at least the
// airway wall + 1 mm outside every airway lumen and 1 mm inside the lung (blocked branches roll
// about the parent axis, then shorten to 0.7 and 0.5, then hand their two halves to thinner
// branches). Default: ~6800 tree segments, ~3400 terminals of 0.6-0.75 mm radius, trunks ~5 mm;
// ~10 % of the lung volume is vessel (real CT: ~5-12 % incl. partial volume); 20-30 vessel holes
// per lung in a mid-lung axial slice at 1.25 mm (30-45 at 0.39 x 0.35 x 0.5 mm). Then a Gaussian partial-volume blur, a per-slice gain drift
// (value = (HU + 1024) * gain[k] - 1024) and noise (sum of 4 uniforms, i.e. nearly Gaussian, with
// the given standard deviation), clamped to [-1024, 3071] and stored as int16.
//
// Cost: every primitive is rasterized only inside its bounding box, the blur is separable, so a
// 512x512x400 volume takes about 2.5 s on one core (without writing it); the anatomy with the
// vascular trees ~0.1 s.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "airtree/status.h"
#include "airtree/volume.h"

namespace airtree {

// Field of view (mm) of the default phantom and of phantom_params_for_dims().
constexpr double kPhantomFieldOfViewMm[3] = {200.0, 180.0, 200.0};

struct PhantomParams {
  // Grid. The default is issue 10's reference case: 308 x 277 x 250 voxels of 0.65 x 0.65 x
  // 0.8 mm (a thin-slice chest protocol), i.e. kPhantomFieldOfViewMm.
  int64_t dims[3] = {308, 277, 250};
  double spacing[3] = {0.65, 0.65, 0.8};
  uint64_t seed = 1;
  // Deepest generation generated (trachea = 0, main bronchi = 1). Branching also stops when a
  // child's lumen radius would fall below min_radius_mm (in mm so that the tree is grid-independent).
  int generations = 10;
  double min_radius_mm = 0.45;
  // The bronchial tree follows the published morphometry (see the header comment): lumen radius of
  // the trachea, the major and minor child's share of the parent's radius (Horsfield's asymmetric
  // branching; +-0.03 per bifurcation), branch length in lumen diameters (Weibel: about 3, +-20 %),
  // wall thickness as a share of the lumen diameter (about a fifth in small bronchi), and the
  // radius of the artery beside each bronchus as a share of the bronchus's (about the same calibre).
  double trachea_radius_mm = 7.5;
  double major_ratio = 0.82;
  double minor_ratio = 0.68;
  double length_diameters = 3.0;
  double wall_share = 0.2;
  double artery_ratio = 1.0;
  // Image effects.
  double noise_hu = 40.0;         // standard deviation of the additive noise (0: none)
  double blur_sigma_vox = 0.7;    // partial-volume Gaussian, in voxels of each axis (0: none)
  double gain_drift = 0.03;       // amplitude of the per-slice gain variation (0: gain 1)
  double lung_texture_hu = 30.0;  // peak amplitude of the smooth lung texture
  bool esophagus = true;          // esophagus with an air pocket behind the trachea
  // Pulmonary vessels (40 HU): arteries beside the bronchi plus, in each lung, a vascular tree
  // from vessel_roots hilar trunks down to vessel_min_radius_mm (see the header comment).
  bool vessels = true;  // false: no vessels at all
  double vessel_density =
      3.0;  // terminal vessels per mL of lung (0: only the beside-bronchus arteries)
  double vessel_min_radius_mm = 0.6;
  int vessel_roots = 4;  // hilar trunks per lung
};

// The default anatomy on a grid of the given dims: spacing = kPhantomFieldOfViewMm / dims (so it
// may be anisotropic), everything else default. E.g. 512 x 512 x 400 -> 0.39 x 0.35 x 0.5 mm.
PhantomParams phantom_params_for_dims(int64_t nx, int64_t ny, int64_t nz);

struct PhantomBranch {
  int32_t id = 0;       // index in PhantomTruth::branches (parents come before children)
  int32_t parent = -1;  // -1 for the trachea
  int32_t generation = 0;
  double radius_mm = 0;  // lumen radius, constant along the branch
  double wall_mm = 0;    // wall thickness
  // Centreline polyline, world mm (LPS), from the branch's proximal end to its distal end. A child
  // starts exactly at its parent's last point. The trachea starts on the top face of the field of
  // view (half a voxel above the centre of the top slice).
  std::vector<std::array<double, 3>> centreline_mm;
};

// One straight vessel segment (a capsule: every point within radius_mm of segment a-b is vessel).
struct PhantomVessel {
  int32_t parent = -1;           // index in PhantomTruth::vessels, -1 for a trunk
  int32_t generation = 0;        // 0 for a trunk
  bool beside_bronchus = false;  // artery running beside a bronchus (not part of a lung tree)
  double radius_mm = 0;
  std::array<double, 3> a_mm{}, b_mm{};  // proximal and distal end, world mm; a = parent's b
};

struct PhantomTruth {
  std::vector<PhantomBranch> branches;
  std::vector<PhantomVessel> vessels;  // empty when vessels = false; parents before children
  std::vector<float> slice_gain;       // dims[2] gains applied (1 when gain_drift = 0)
  // The esophageal air pocket (not airway): a capsule between two points, world mm.
  bool has_esophagus_air = false;
  std::array<double, 3> esophagus_air_mm[2] = {};
  double esophagus_air_radius_mm = 0;
};

// Geometry of the phantom grid for these params (identity direction, centred origin).
// Returns kInvalidArgument for dims < 8 or > 4096 on any axis or a spacing that is not finite and
// positive.
Status phantom_geometry(const PhantomParams& params, VolumeGeometry* geometry);

// The anatomy only (tree, gains, esophagus), without the voxels: cheap, for scoring a mask on the
// phantom grid without regenerating the volume. Same result as make_phantom for the same params.
// Statuses as phantom_geometry.
Status make_phantom_truth(const PhantomParams& params, PhantomTruth* truth,
                          VolumeGeometry* geometry);

// Generates the phantom: hu receives dims[0]*dims[1]*dims[2] int16 HU values (i fastest, resized by
// the call; the caller owns it), geometry and truth as make_phantom_truth. Deterministic for a
// given params (whatever the platform: own RNG, no std distributions).
// Returns kInvalidArgument as phantom_geometry, kLimitExceeded when the allocation fails.
Status make_phantom(const PhantomParams& params, std::vector<int16_t>* hu, VolumeGeometry* geometry,
                    PhantomTruth* truth);

// The truth's lumen as a label volume on geometry: mask[v] = 1 where the voxel centre lies within
// radius_mm of a branch centreline (the exact rule make_phantom paints the lumen with), else 0.
// mask is resized to the voxel count (caller owns it). Works for any geometry (general direction).
// Returns kInvalidArgument for an empty or singular geometry, kLimitExceeded if allocation fails.
Status phantom_lumen_mask(const PhantomTruth& truth, const VolumeGeometry& geometry,
                          std::vector<uint8_t>* mask);

// World mm -> continuous ijk on geometry (convenience for the truth's centrelines).
std::array<double, 3> phantom_to_ijk(const VolumeGeometry& geometry,
                                     const std::array<double, 3>& mm);

// Writes the truth as JSON (the only file io of this library):
//   {"convention": "...", "geometry": {"dims", "spacing", "origin", "direction"},
//    "branches": [{"id", "parent", "generation", "radius_mm", "wall_mm",
//                  "centreline_ijk": [[i,j,k],...], "centreline_mm": [[x,y,z],...]}],
//    "slice_gain": [...], "esophagus_air": {"a_mm", "b_mm", "radius_mm"} (when present)}
// The file is written to a temporary name next to path and renamed, so no partial file remains.
// Returns kIoError (with the path and errno text) when it cannot be written.
Status write_truth_json(const std::string& path, const PhantomTruth& truth,
                        const VolumeGeometry& geometry);

}  // namespace airtree
