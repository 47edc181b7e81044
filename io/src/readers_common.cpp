// Checks shared by the volume readers (STYLE.md "Reading hostile files": checked arithmetic,
// limits before mapping, finite geometry).
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <new>
#include <string>

#include "airtree/io/boundary.h"
#include "airtree/volume.h"
#include "readers_internal.h"
#include "text_header.h"

namespace airtree::io::detail {

namespace {
std::string num(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}
}  // namespace

Status check_volume_size(const int64_t dims[3], size_t voxel_size, const ReadOptions& options,
                         const std::string& context, uint64_t* bytes) {
  uint64_t count = 1;
  for (int a = 0; a < 3; ++a) {
    AIRTREE_FAIL_IF(
        dims[a] < 1, StatusCode::kInvalidInput,
        context + ": size of axis " + std::to_string(a) + " = " + std::to_string(dims[a]));
    AIRTREE_FAIL_IF(mul_overflows(count, uint64_t(dims[a]), &count), StatusCode::kInvalidInput,
                    context + ": dimensions " + std::to_string(dims[0]) + " x " +
                        std::to_string(dims[1]) + " x " + std::to_string(dims[2]) + " overflow");
  }
  AIRTREE_FAIL_IF(count > options.max_voxels, StatusCode::kLimitExceeded,
                  context + ": " + std::to_string(count) + " voxels exceed the limit of " +
                      std::to_string(options.max_voxels));
  AIRTREE_FAIL_IF(
      mul_overflows(count, uint64_t(voxel_size), bytes) || *bytes > uint64_t(PTRDIFF_MAX),
      StatusCode::kInvalidInput, context + ": data size overflows");
  return Status::Ok();
}

Status check_geometry(const VolumeGeometry& g, const std::string& context) {
  for (int a = 0; a < 3; ++a) {
    AIRTREE_FAIL_IF(!std::isfinite(g.spacing[a]) || !(g.spacing[a] >= kMinSpacingMm) ||
                        !(g.spacing[a] <= kMaxSpacingMm),
                    StatusCode::kInvalidInput,
                    context + ": spacing of axis " + std::to_string(a) + " = " + num(g.spacing[a]) +
                        " mm (accepted: " + num(kMinSpacingMm) + " to " + num(kMaxSpacingMm) +
                        " mm)");
    AIRTREE_FAIL_IF(!std::isfinite(g.origin[a]) || !(std::fabs(g.origin[a]) <= kMaxAbsOriginMm),
                    StatusCode::kInvalidInput,
                    context + ": origin[" + std::to_string(a) + "] = " + num(g.origin[a]) +
                        " mm (accepted: |origin| <= " + num(kMaxAbsOriginMm) + " mm)");
  }
  for (int i = 0; i < 9; ++i)
    AIRTREE_FAIL_IF(!std::isfinite(g.direction[i]), StatusCode::kInvalidInput,
                    context + ": direction[" + std::to_string(i) + "] = " + num(g.direction[i]));
  const double* m = g.direction;
  const double det = m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6]) +
                     m[2] * (m[3] * m[7] - m[4] * m[6]);
  AIRTREE_FAIL_IF(!(std::fabs(det) > 1e-6), StatusCode::kInvalidInput,
                  context + ": direction matrix is singular (determinant " + num(det) + ")");
  // Columns = world directions of the index axes: unit length and pairwise orthogonal.
  for (int c = 0; c < 3; ++c) {
    const double len = std::sqrt(m[c] * m[c] + m[3 + c] * m[3 + c] + m[6 + c] * m[6 + c]);
    AIRTREE_FAIL_IF(!(std::fabs(len - 1.0) <= kDirectionTolerance), StatusCode::kInvalidInput,
                    context + ": direction of axis " + std::to_string(c) + " has length " +
                        num(len) + " (accepted: 1 within " + num(kDirectionTolerance) + ")");
    for (int d = c + 1; d < 3; ++d) {
      const double dot = m[c] * m[d] + m[3 + c] * m[3 + d] + m[6 + c] * m[6 + d];
      AIRTREE_FAIL_IF(!(std::fabs(dot) <= kDirectionTolerance), StatusCode::kInvalidInput,
                      context + ": directions of axes " + std::to_string(c) + " and " +
                          std::to_string(d) + " are not orthogonal (cosine " + num(dot) +
                          ", accepted: within " + num(kDirectionTolerance) + ")");
    }
  }
  return Status::Ok();
}

}  // namespace airtree::io::detail

namespace airtree::io::detail {

Status map_input(const std::string& path, const char* format, MappedFile* out) {
  Status st = MappedFile::map_file(path, out);
  if (st.ok()) return st;
  std::string d = st.detail;
  if (d.compare(0, path.size() + 2, path + ": ") == 0) d = d.substr(path.size() + 2);
  return Status::Error(st.code, path + ": " + format + ": " + d);
}

Status read_mapped(const std::string& map_path, const std::string& message_path, const char* format,
                   const ReadOptions& options, Decoder decode, VolumeFile* out) {
  out->reset();
  return guarded(
      message_path + ": " + format,
      [&] {
        MappedFile file;
        AIRTREE_TRY(map_input(map_path, format, &file));
        DecodeOptions opts;
        opts.read = options;
        AIRTREE_TRY(decode(file.data(), file.size(), &file, map_path, opts, out));
        out->add_source_path(map_path);
        return Status::Ok();
      },
      [&] { out->reset(); });
}

void geometry_from_columns(const double columns[3][3], const double origin[3], VolumeGeometry* g) {
  for (int c = 0; c < 3; ++c) {
    const double* v = columns[c];
    const double len = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    g->spacing[c] = len;
    for (int r = 0; r < 3; ++r) g->direction[3 * r + c] = len > 0 ? v[r] / len : 0.0;
    g->origin[c] = origin[c];
  }
}

}  // namespace airtree::io::detail
