// The self-check of a result (self_check.h): image classes inside the carved surface, its reach
// to the field's edge, its volume and its surface-to-volume ratio.
#include "airtree/self_check.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <new>

#include "airtree/mesh_stats.h"
#include "airtree/rasterize.h"
#include "spacing.h"
#include "stage_ticker.h"

namespace airtree {
namespace {

std::string percent(double share) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%.0f %%", 100.0 * share);
  return buf;
}

std::string number(double v, const char* fmt = "%.1f") {
  char buf[32];
  std::snprintf(buf, sizeof buf, fmt, v);
  return buf;
}

// The first rule the measurements fail, or "".
std::string failed_rule(const SelfCheck& c, const SelfCheckParams& p) {
  if (p.max_bright_share > 0 && c.bright_share > p.max_bright_share)
    return "the reconstruction is " + percent(c.bright_share) + " tissue (brighter than " +
           number(p.bright_hu, "%.0f") + " HU; at most " + percent(p.max_bright_share) +
           "): not an airway tree";
  if (p.min_dark_share > 0 && c.dark_share < p.min_dark_share)
    return "only " + percent(c.dark_share) + " of the reconstruction is air (darker than " +
           number(p.dark_hu, "%.0f") + " HU; at least " + percent(p.min_dark_share) +
           "): not an airway lumen";
  if (p.min_lumen_share > 0 && c.lumen_share < p.min_lumen_share)
    return "only " + percent(c.lumen_share) + " of the reconstruction is darker than " +
           number(p.lumen_hu, "%.0f") + " HU (at least " + percent(p.min_lumen_share) +
           "): it is lung parenchyma, not airway lumen";
  // One slice more than max_edge_gap_mm: a thick-slice tree may end one slab short of the face.
  if (p.max_edge_gap_mm > 0 && c.edge_gap_mm > p.max_edge_gap_mm + c.slice_spacing_mm)
    return "the reconstruction stays " + number(c.edge_gap_mm) +
           " mm from every edge of the field of view (at most " +
           number(p.max_edge_gap_mm + c.slice_spacing_mm) +
           " mm): a closed pocket, not a tree entering the scan";
  if (p.min_volume_ml > 0 && c.volume_ml < p.min_volume_ml)
    return "the reconstruction encloses " + number(c.volume_ml, "%.2f") + " mL (at least " +
           number(p.min_volume_ml) + " mL for an airway tree)";
  if (p.max_volume_ml > 0 && c.volume_ml > p.max_volume_ml)
    return "the reconstruction encloses " + number(c.volume_ml, "%.0f") + " mL (at most " +
           number(p.max_volume_ml, "%.0f") + " mL for an airway tree): it has leaked";
  if (p.min_surface_to_volume > 0 && c.surface_to_volume < p.min_surface_to_volume)
    return "the reconstruction is a compact blob (surface/volume " +
           number(c.surface_to_volume, "%.3f") + " per mm; at least " +
           number(p.min_surface_to_volume, "%.2f") + " for airways)";
  return std::string();
}

}  // namespace

Status classify_intensities(const VolumeView& volume, const std::vector<WallPoint>& points,
                            int64_t margin, const SelfCheckParams& params, const Execution& exec,
                            IntensityClasses* out) {
  detail::StageTicker ticker(exec.progress, Stage::kWallPoints);
  AIRTREE_FAIL_IF(out == nullptr, StatusCode::kInvalidArgument, "self-check: out is null");
  AIRTREE_FAIL_IF(volume.slices == nullptr, StatusCode::kInvalidArgument, "self-check: no slices");
  *out = IntensityClasses{};
  const VolumeGeometry& g = volume.geometry;
  double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  for (const WallPoint& w : points) {
    const double p[3] = {w.x, w.y, w.z};
    for (int a = 0; a < 3; ++a)
      if (std::isfinite(p[a])) lo[a] = std::min(lo[a], p[a]), hi[a] = std::max(hi[a], p[a]);
  }
  if (!(lo[0] <= hi[0] && lo[1] <= hi[1] && lo[2] <= hi[2])) return Status::Ok();  // empty box
  for (int a = 0; a < 3; ++a) {
    const int64_t l = std::max<int64_t>(0, int64_t(std::floor(lo[a])) - margin);
    const int64_t h = std::min<int64_t>(g.dims[a] - 1, int64_t(std::ceil(hi[a])) + margin);
    out->lo[a] = l;
    out->dims[a] = std::max<int64_t>(0, h - l + 1);
  }
  const uint64_t n = uint64_t(out->dims[0]) * uint64_t(out->dims[1]) * uint64_t(out->dims[2]);
  try {
    out->bits.assign(size_t((n + 3) / 4), 0);
  } catch (const std::bad_alloc&) {
    *out = IntensityClasses{};
    return Status::Error(StatusCode::kLimitExceeded, "self-check: out of memory");
  }
  uint64_t v = 0;
  for (int64_t k = 0; k < out->dims[2]; ++k)
    for (int64_t j = 0; j < out->dims[1]; ++j) {
      const Status s = ticker.report_if_due(1, 1);
      if (!s.ok()) {
        *out = IntensityClasses{};
        return s;
      }
      for (int64_t i = 0; i < out->dims[0]; ++i, ++v) {
        const float hu = volume.hu(out->lo[0] + i, out->lo[1] + j, out->lo[2] + k);
        const int c = hu < params.lumen_hu && hu < params.dark_hu ? 3
                      : hu < params.dark_hu                       ? 1
                      : hu > params.bright_hu                     ? 2
                                                                  : 0;
        out->bits[size_t(v >> 2)] |= uint8_t(c << (2 * (v & 3)));
      }
    }
  return Status::Ok();
}

Status self_check(const TriMesh& mesh, const IntensityClasses& classes, const VolumeGeometry& g,
                  const SelfCheckParams& params, SelfCheck* out) {
  AIRTREE_FAIL_IF(out == nullptr, StatusCode::kInvalidArgument, "self-check: out is null");
  *out = SelfCheck{};
  out->ran = true;
  out->slice_spacing_mm = detail::max_spacing(g);
  const MeshStats ms = mesh_stats(mesh, g);
  out->volume_ml = ms.volume_ml;
  out->area_mm2 = ms.area_mm2;
  out->surface_to_volume = ms.volume_ml > 0 ? ms.area_mm2 / (1000.0 * ms.volume_ml) : 0.0;

  // Reach: the surface's bounding box against the faces of the grid, in mm.
  double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  for (size_t v = 0; v < mesh.vertex_count(); ++v)
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], double(mesh.vertices[3 * v + size_t(a)]));
      hi[a] = std::max(hi[a], double(mesh.vertices[3 * v + size_t(a)]));
    }
  double gap = mesh.vertex_count() ? INFINITY : 0.0;
  for (int a = 0; a < 3 && mesh.vertex_count(); ++a)
    gap =
        std::min(gap, std::max(0.0, std::min(lo[a], double(g.dims[a] - 1) - hi[a])) * g.spacing[a]);
  out->edge_gap_mm = gap;

  // Image classes of the enclosed voxels: the mesh scan-converted on the classes' box.
  if (classes.dims[0] > 0 && classes.dims[1] > 0 && classes.dims[2] > 0) {
    TriMesh shifted = mesh;
    for (size_t v = 0; v < shifted.vertex_count(); ++v)
      for (int a = 0; a < 3; ++a) shifted.vertices[3 * v + size_t(a)] -= float(classes.lo[a]);
    VolumeGeometry box;
    for (int a = 0; a < 3; ++a) box.dims[a] = classes.dims[a];
    std::vector<uint8_t> inside;
    AIRTREE_TRY(rasterize_mesh(shifted, box, &inside));
    uint64_t n = 0, dark = 0, lumen = 0, bright = 0, v = 0;
    for (int64_t k = 0; k < box.dims[2]; ++k)
      for (int64_t j = 0; j < box.dims[1]; ++j)
        for (int64_t i = 0; i < box.dims[0]; ++i, ++v) {
          if (!inside[size_t(v)]) continue;
          ++n;
          const int c = classes.at(i, j, k);
          dark += c == 1 || c == 3;
          lumen += c == 3;
          bright += c == 2;
        }
    out->voxels = n;
    out->dark_share = n ? double(dark) / double(n) : 0.0;
    out->bright_share = n ? double(bright) / double(n) : 0.0;
    out->lumen_share = n ? double(lumen) / double(n) : 0.0;
  }
  out->reason = failed_rule(*out, params);
  if (!out->reason.empty() && out->slice_spacing_mm > 3.0)
    out->reason = number(out->slice_spacing_mm, "%.3g") + " mm slices: " + out->reason;
  out->passed = out->reason.empty();
  return Status::Ok();
}

}  // namespace airtree
