// The parameter registry: one row per tunable, with accessors into ReconstructParams.
#include "airtree/parameters.h"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <string>

namespace airtree {
namespace {

struct Row {
  ParamInfo info;
  double (*get)(const ReconstructParams&);
  void (*set)(ReconstructParams&, double);
};

constexpr double kInf = std::numeric_limits<double>::infinity();

#define AIRTREE_PARAM(NAME, FIELD, STAGE, KIND, LO, HI, INF, UNIT, PAPER, HELP, TYPE) \
  Row {                                                                               \
    ParamInfo{NAME, #FIELD, STAGE, ParamKind::KIND, LO, HI, INF, UNIT, PAPER, HELP},  \
        [](const ReconstructParams& p) { return double(p.FIELD); },                   \
        [](ReconstructParams& p, double v) { p.FIELD = TYPE(v); }                     \
  }

const Row kRows[] = {
    AIRTREE_PARAM("equalize", equalize.enabled, "equalize", kBoolean, 0, 1, false, "", nullptr,
                  "divide each axial slice by its mean intensity (paper IV)", bool),
    AIRTREE_PARAM("airway_max_hu", core.airway_max_hu, "core_points", kReal, -1100, 3000, false,
                  "HU", nullptr, "conservative upper bound on airway lumen intensity", float),
    AIRTREE_PARAM("max_component_area_mm2", core.max_component_area_mm2, "core_points", kReal, 0,
                  1e7, false, "mm2", "0", "largest slice component that may yield a core point",
                  double),
    AIRTREE_PARAM("stop_above_hu", core.stop_above_hu, "core_points", kReal, -1100, 3100, true,
                  "HU", "inf", "end each slice's threshold sweep at this intensity", float),
    AIRTREE_PARAM("min_component_area_mm2", core.min_component_area_mm2, "core_points", kReal, 0,
                  1e6, false, "mm2", "0",
                  "smallest slice component that may yield a core point (thin-slice scans)",
                  double),
    AIRTREE_PARAM("min_area_max_spacing_mm", core.min_area_max_spacing_mm, "core_points", kReal, 0,
                  1e3, false, "mm", nullptr,
                  "min_component_area_mm2 applies when the largest spacing is at most this",
                  double),
    AIRTREE_PARAM("upsample", core.upsample, "core_points", kReal, 1, 4, false, "", "1",
                  "find core points on slices resampled this many times finer", double),
    AIRTREE_PARAM("upsample_min_pixel_mm", core.upsample_min_pixel_mm, "core_points", kReal, 0.01,
                  1e3, false, "mm", nullptr, "upsample is lowered so no fine pixel is below this",
                  double),
    AIRTREE_PARAM("upsample_max_spacing_mm", core.upsample_max_spacing_mm, "core_points", kReal, 0,
                  1e3, false, "mm", nullptr,
                  "upsample applies when the largest spacing is at most this", double),
    AIRTREE_PARAM(
        "selected_count", filter.selected_count, "filter", kInteger, 0, 1e8, false, "", nullptr,
        "K lowest-uncertainty core points filtered (0: 15000 x cbrt(voxels / 80 M))", int64_t),
    AIRTREE_PARAM("directions", filter.directions, "filter", kInteger, 1, 1e6, false, "", nullptr,
                  "D random directions tried per core point", int),
    AIRTREE_PARAM("streak_length", filter.streak_length, "filter", kReal, 1e-3, 1e4, false,
                  "spacings", nullptr, "lambda, the length of a streak segment", double),
    AIRTREE_PARAM("streak_epsilon", filter.streak_epsilon, "filter", kReal, 1e-3, 1e4, false,
                  "spacings", nullptr, "epsilon, the distance to a streak segment that counts",
                  double),
    AIRTREE_PARAM("streak_min_count", filter.streak_min_count, "filter", kInteger, 0, 1e6, false,
                  "", nullptr, "N, the count a best streak must exceed", int),
    AIRTREE_PARAM("streak_refine", filter.streak_refine, "filter", kBoolean, 0, 1, false, "", "0",
                  "also try the principal axes of q's neighbours after the D directions", int),
    AIRTREE_PARAM("refine_max_spacing_mm", filter.refine_max_spacing_mm, "filter", kReal, 0, 1e3,
                  false, "mm", nullptr,
                  "streak_refine applies when the largest spacing is at most this", double),
    AIRTREE_PARAM("streak_slices", filter.streak_slices, "filter", kReal, 0, 1e4, false, "spacings",
                  "0", "a streak is at least this x (largest - smallest spacing) long", double),
    AIRTREE_PARAM("continue_min_count", filter.continue_min_count, "filter", kInteger, 0, 1e6,
                  false, "", "0",
                  "a streak continuing the accepted tree (within lambda) must exceed only this "
                  "(thin-slice scans)",
                  int),
    AIRTREE_PARAM("continue_max_spacing_mm", filter.continue_max_spacing_mm, "filter", kReal, 0,
                  1e3, false, "mm", nullptr,
                  "continue_min_count applies when the largest spacing is at most this", double),
    AIRTREE_PARAM(
        "continue_wide_ratio", filter.continue_wide_ratio, "filter", kReal, 0, 1e3, false, "", "0",
        "no continuation within 1.5 r + 2 spacings of an accepted point this much wider", double),
    AIRTREE_PARAM("band_share", filter.band_share, "filter", kReal, 0, 1, false, "", "0",
                  "no component-size band (1, 2-3, 4-7, ... pixels) takes more than this share of "
                  "the K selected (thin-slice scans)",
                  double),
    AIRTREE_PARAM("band_max_spacing_mm", filter.band_max_spacing_mm, "filter", kReal, 0, 1e3, false,
                  "mm", nullptr, "band_share applies when the largest spacing is at most this",
                  double),
    AIRTREE_PARAM("rays", wall.rays, "wall_points", kInteger, 1, 1e5, false, "", nullptr,
                  "R rays cast from each filtered core point", int),
    AIRTREE_PARAM("ray_pattern", wall.ray_pattern, "wall_points", kInteger, 0, 1, false, "", "0",
                  "ray directions: 0 independent random, 1 stratified (rotated Fibonacci lattice)",
                  int),
    AIRTREE_PARAM("ray_step", wall.ray_step, "wall_points", kReal, 1e-3, 1e3, false, "spacings",
                  nullptr, "marching step along a ray", double),
    AIRTREE_PARAM("ray_tolerance", wall.ray_tolerance, "wall_points", kReal, 1e-9, 1e3, false,
                  "spacings", nullptr, "bisection tolerance of a ray's threshold crossing", double),
    AIRTREE_PARAM("edge_window", wall.edge_window, "wall_points", kReal, 0, 100, false, "spacings",
                  "0", "window past the crossing searched for the half-maximum edge", double),
    AIRTREE_PARAM("ray_fine_anisotropy", wall.ray_fine_anisotropy, "wall_points", kReal, 0, 1e3,
                  false, "", "0",
                  "above this largest/smallest spacing ratio, ray_step and edge_window are in "
                  "smallest spacings (thick slices)",
                  double),
    AIRTREE_PARAM("fine_edge_window", wall.fine_edge_window, "wall_points", kReal, 0, 100, false,
                  "spacings", "0",
                  "on those grids the edge window instead, in smallest spacings (0: edge_window)",
                  double),
    AIRTREE_PARAM(
        "ridge_shift", wall.ridge_shift, "wall_points", kReal, 0, 1, false, "", "0",
        "share of the way from the half maximum to a thin wall's crest (thin-slice scans)", double),
    AIRTREE_PARAM("ridge_max_spacing_mm", wall.ridge_max_spacing_mm, "wall_points", kReal, 0, 1e3,
                  false, "mm", nullptr,
                  "ridge_shift applies when the largest spacing is at most this", double),
    AIRTREE_PARAM("ray_length_factor", wall.ray_length_factor, "wall_points", kReal, 0, 1e5, false,
                  "", "0", "drop a ray longer than this x its component's disk radius + 2 spacings",
                  double),
    AIRTREE_PARAM("min_ray_length_factor", wall.min_ray_length_factor, "wall_points", kReal, 0, 100,
                  false, "", "0",
                  "drop a ray crossing closer than this x its component's disk radius", double),
    AIRTREE_PARAM("space_skipping", wall.space_skipping, "wall_points", kBoolean, 0, 1, false, "",
                  nullptr, "skip 8^3 blocks below a ray's threshold (same output)", int),
    AIRTREE_PARAM("decimate_radius", decimate.decimate_radius, "decimate", kReal, 1e-3, 100, false,
                  "spacings", nullptr, "decimation radius (the paper: a third of a voxel)", double),
    AIRTREE_PARAM("feature_fraction", decimate.feature_fraction, "decimate", kReal, 0, 100, false,
                  "", "0", "decimation radius as a fraction of the lumen radius, where larger",
                  double),
    AIRTREE_PARAM("min_radius_mm", decimate.min_radius_mm, "decimate", kReal, 0, 100, false, "mm",
                  "0", "least decimation radius (mm)", double),
    AIRTREE_PARAM("seed_count", seed_count, "carve", kInteger, 1, 1e6, false, "", nullptr,
                  "automatic seeds: the lowest-uncertainty filtered core points", int),
    AIRTREE_PARAM("retry_seed_area_mm2", retry_seed_area_mm2, "carve", kReal, 0, 1e6, false, "mm2",
                  "0", "a refused surface is carved again from the highest components this wide",
                  double),
    AIRTREE_PARAM("retry_seed_count", retry_seed_count, "carve", kInteger, 1, 1e6, false, "",
                  nullptr, "seeds of that second carving", int),
    AIRTREE_PARAM("retry_cavity_split", retry_cavity_split, "carve", kBoolean, 0, 1, false, "", "0",
                  "that second carving splits a cavity set at its necks (its O is the trachea)",
                  bool),
    AIRTREE_PARAM("runs", runs, "carve", kInteger, 1, 100, false, "", "1",
                  "thick slices: runs of the random stages; the one with the most air is kept",
                  int),
    AIRTREE_PARAM("runs_min_spacing_mm", runs_min_spacing_mm, "carve", kReal, 0, 1e3, false, "mm",
                  nullptr, "runs applies when the largest spacing exceeds this", double),
    AIRTREE_PARAM("runs_min_gain", runs_min_gain, "carve", kReal, 0, 10, false, "", nullptr,
                  "a later run is kept only with this share more air", double),
    AIRTREE_PARAM("size_limit", carve.size_limit, "carve", kInteger, 0, 4294967295.0, false,
                  "tetrahedra", nullptr,
                  "an unclassified set larger than this never joins the boundary set", uint32_t),
    AIRTREE_PARAM("max_tet_radius_mm", carve.max_tet_radius_mm, "carve", kReal, 0, 1e6, false, "mm",
                  "0", "a tetrahedron with a wider circumsphere starts in the boundary set",
                  double),
    AIRTREE_PARAM("cavity_ratio", carve.cavity_ratio, "carve", kReal, 0, 1e6, false, "", "0",
                  "a large set meeting the airway through a triangle this much narrower joins B",
                  double),
    AIRTREE_PARAM("split_min_lumen_share", carve.split_min_lumen_share, "carve", kReal, 0, 1, false,
                  "", nullptr,
                  "a part the cavity split keeps must be this share darker than -900 HU", double),
    AIRTREE_PARAM("wall_face_min_tets", carve.wall_face_min_tets, "carve", kInteger, 0, 1e9, false,
                  "", "0",
                  "a set this large meeting the airway through a triangle centred in wall or "
                  "tissue (not darker than -500 HU) joins the boundary set",
                  uint32_t),
    AIRTREE_PARAM("wall_face_max_spacing_mm", carve.wall_face_max_spacing_mm, "carve", kReal, 0,
                  1e3, false, "mm", nullptr,
                  "wall_face_min_tets applies when the largest spacing is at most this", double),
    AIRTREE_PARAM(
        "limit_radius_mm", carve.limit_radius_mm, "carve", kReal, 0, 1e3, false, "mm", "0",
        "below this circumradius the size limit shrinks with the triangle (thin-slice scans)",
        double),
    AIRTREE_PARAM("limit_floor", carve.limit_floor, "carve", kInteger, 0, 4294967295.0, false,
                  "tetrahedra", nullptr, "the least size limit of the feature-size rule", uint32_t),
    AIRTREE_PARAM("limit_max_spacing_mm", carve.limit_max_spacing_mm, "carve", kReal, 0, 1e3, false,
                  "mm", nullptr, "limit_radius_mm applies when the largest spacing is at most this",
                  double),
    AIRTREE_PARAM("lumen_seed_factor", carve.lumen_seed_factor, "carve", kReal, 0, 1e3, false, "",
                  "0",
                  "a filtered core point whose tetrahedron is at most this x its lumen radius "
                  "wide seeds the airway set (thin-slice scans)",
                  double),
    AIRTREE_PARAM("lumen_seed_max_radius_mm", carve.lumen_seed_max_radius_mm, "carve", kReal, 0,
                  1e3, false, "mm", nullptr, "only lumen points this thin seed the airway set",
                  double),
    AIRTREE_PARAM("lumen_seed_max_spacing_mm", carve.lumen_seed_max_spacing_mm, "carve", kReal, 0,
                  1e3, false, "mm", nullptr,
                  "lumen_seed_factor applies when the largest spacing is at most this", double),
    AIRTREE_PARAM("surface_offset_mm", carve.surface_offset_mm, "carve", kReal, -5, 5, false, "mm",
                  "0", "move the carved surface out along its normals by this (thin-slice scans)",
                  double),
    AIRTREE_PARAM("offset_max_spacing_mm", carve.offset_max_spacing_mm, "carve", kReal, 0, 1e3,
                  false, "mm", nullptr,
                  "surface_offset_mm applies when the largest spacing is at most this", double),
    AIRTREE_PARAM("manifold", carve.manifold, "carve", kBoolean, 0, 1, false, "", "0",
                  "split the edges and vertices where two airway pieces touch (a manifold output)",
                  bool),
    AIRTREE_PARAM("keep_largest_component", carve.keep_largest_component, "carve", kBoolean, 0, 1,
                  false, "", nullptr,
                  "keep only the largest edge-connected component of the surface", bool),
    AIRTREE_PARAM("smooth_iterations", smooth.smooth_iterations, "carve", kInteger, 0, 1000, false,
                  "", nullptr, "Taubin lambda/mu smoothing pass pairs after carving (0: none)",
                  int),
    AIRTREE_PARAM("smooth_lambda", smooth.smooth_lambda, "carve", kReal, 1e-3, 1, false, "",
                  nullptr, "Taubin's shrinking factor lambda", double),
    AIRTREE_PARAM("smooth_mu", smooth.smooth_mu, "carve", kReal, -1, -1e-3, false, "", nullptr,
                  "Taubin's inflating factor mu (|mu| > lambda)", double),
    AIRTREE_PARAM("self_check", check.enabled, "check", kBoolean, 0, 1, false, "", "0",
                  "measure every result and refuse one that is not an airway tree", bool),
    AIRTREE_PARAM("check_enforce", check.enforce, "check", kBoolean, 0, 1, false, "", "0",
                  "a result failing the self-check is an error (0: a warning; the CLI's --force)",
                  bool),
    AIRTREE_PARAM("check_dark_hu", check.dark_hu, "check", kReal, -1100, 3000, false, "HU", nullptr,
                  "enclosed voxels darker than this count as air", float),
    AIRTREE_PARAM("check_bright_hu", check.bright_hu, "check", kReal, -1100, 3000, false, "HU",
                  nullptr, "enclosed voxels brighter than this count as tissue", float),
    AIRTREE_PARAM("check_lumen_hu", check.lumen_hu, "check", kReal, -1100, 3000, false, "HU",
                  nullptr, "enclosed voxels darker than this count as airway lumen", float),
    AIRTREE_PARAM("check_min_lumen_share", check.min_lumen_share, "check", kReal, 0, 1, false, "",
                  nullptr, "least share of lumen inside the surface (0: rule off)", double),
    AIRTREE_PARAM("check_min_dark_share", check.min_dark_share, "check", kReal, 0, 1, false, "",
                  nullptr, "least share of air inside the surface (0: rule off)", double),
    AIRTREE_PARAM("check_max_bright_share", check.max_bright_share, "check", kReal, 0, 1, false, "",
                  nullptr, "largest share of tissue inside the surface (0: rule off)", double),
    AIRTREE_PARAM(
        "check_max_edge_gap_mm", check.max_edge_gap_mm, "check", kReal, 0, 1e6, false, "mm",
        nullptr,
        "the surface must come this close to an edge of the field of view, plus one slice "
        "(the largest spacing; 0: rule off)",
        double),
    AIRTREE_PARAM("check_min_volume_ml", check.min_volume_ml, "check", kReal, 0, 1e6, false, "mL",
                  nullptr, "least enclosed volume (0: rule off)", double),
    AIRTREE_PARAM("check_max_volume_ml", check.max_volume_ml, "check", kReal, 0, 1e6, false, "mL",
                  nullptr, "largest enclosed volume (0: rule off)", double),
    AIRTREE_PARAM("check_min_surface_to_volume", check.min_surface_to_volume, "check", kReal, 0,
                  1e3, false, "1/mm", nullptr,
                  "least area / volume: tubes, not blobs (0: rule off)", double),
    // The airway tree (tree.h; with reconstruct --tree, and airtree analyze).
    AIRTREE_PARAM("grid_mm", tree.grid_mm, "tree", kReal, 0, 10, false, "mm", nullptr,
                  "spacing of the analysis grid (0: the scan's smallest, at least 0.4 mm)", double),
    AIRTREE_PARAM("bin_mm", tree.bin_mm, "tree", kReal, 0, 20, false, "mm", nullptr,
                  "width of a level set of the distance from the root (0: 1.5 grid spacings)",
                  double),
    AIRTREE_PARAM("spur_factor", tree.spur_factor, "tree", kReal, 0, 100, false, "radii", nullptr,
                  "a terminal branch shorter than this x its parent's radius is a spur", double),
    AIRTREE_PARAM("stub_fold_factor", tree.stub_fold_factor, "tree", kReal, 0, 100, false, "radii",
                  nullptr, "a middle branch beside a stub folds into its parent's split below this",
                  double),
    AIRTREE_PARAM("merge_factor", tree.merge_factor, "tree", kReal, 0, 100, false, "radii", nullptr,
                  "an internal branch shorter than this x its radius joins its two branch points",
                  double),
    AIRTREE_PARAM("child_axis_min_span", tree.child_axis_min_span, "tree", kReal, 0, 100, false,
                  "radii", nullptr, "a child axis spanning less than this widens its window",
                  double),
    AIRTREE_PARAM("root_slab_mm", tree.root_slab_mm, "tree", kReal, 0.1, 1000, false, "mm", nullptr,
                  "the root is the widest lumen within this of the airway's top", double),
    AIRTREE_PARAM("sample_mm", tree.sample_mm, "tree", kReal, 0, 100, false, "mm", nullptr,
                  "centreline sample step (0: half the grid spacing, at least 0.5 mm)", double),
    AIRTREE_PARAM("section_rays", tree.section_rays, "tree", kInteger, 8, 4096, false, "", nullptr,
                  "rays per lumen cross-section", int),
    AIRTREE_PARAM("measure_in_image", tree.measure_in_image, "tree", kBoolean, 0, 1, false, "",
                  nullptr, "measure calibres in the CT (half maximum) instead of the mesh", bool),
    AIRTREE_PARAM("wall_rise_hu", tree.wall_rise_hu, "tree", kReal, 0, 4000, false, "HU", nullptr,
                  "least rise of a wall above the lumen for measure_in_image", double),
};
#undef AIRTREE_PARAM

constexpr size_t kRowCount = sizeof(kRows) / sizeof(kRows[0]);

bool same_name(const char* a, const char* b) {
  for (; *a && *b; ++a, ++b) {
    const char x = *a == '-' ? '_' : *a, y = *b == '-' ? '_' : *b;
    if (x != y) return false;
  }
  return *a == *b;
}

const Row* find_row(const char* name) {
  if (name == nullptr) return nullptr;
  for (const Row& r : kRows)
    if (same_name(r.info.name, name)) return &r;
  return nullptr;
}

std::string number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}

}  // namespace

size_t parameter_count() noexcept { return kRowCount; }

const ParamInfo* parameter_info(size_t index) noexcept {
  return index < kRowCount ? &kRows[index].info : nullptr;
}

const ParamInfo* find_parameter(const char* name) noexcept {
  const Row* r = find_row(name);
  return r ? &r->info : nullptr;
}

Status set_parameter(ReconstructParams* params, const char* name, double value) {
  const Row* r = find_row(name);
  AIRTREE_FAIL_IF(r == nullptr, StatusCode::kInvalidArgument,
                  std::string("unknown parameter '") + (name ? name : "(null)") + "'");
  AIRTREE_FAIL_IF(params == nullptr, StatusCode::kInvalidArgument, "set_parameter: params is null");
  const ParamInfo& p = r->info;
  const bool whole = p.kind != ParamKind::kReal;
  const bool ok = (p.allows_infinity && value == kInf) ||
                  (std::isfinite(value) && value >= p.min && value <= p.max &&
                   (!whole || value == std::floor(value)));
  if (!ok) {
    const std::string what = p.kind == ParamKind::kBoolean
                                 ? "0 or 1"
                                 : std::string(whole ? "an integer" : "a number") + " in [" +
                                       number(p.min) + ", " + number(p.max) + "]" +
                                       (p.allows_infinity ? " or inf" : "");
    return Status::Error(StatusCode::kInvalidArgument,
                         std::string(p.name) + " = " + number(value) + ": expected " + what);
  }
  r->set(*params, value);
  return Status::Ok();
}

Status get_parameter(const ReconstructParams& params, const char* name, double* value) {
  const Row* r = find_row(name);
  AIRTREE_FAIL_IF(r == nullptr || value == nullptr, StatusCode::kInvalidArgument,
                  std::string("unknown parameter '") + (name ? name : "(null)") + "'");
  *value = r->get(params);
  return Status::Ok();
}

}  // namespace airtree
