// Series assembly: selection, consistency, geometry, then the pixels (in place or decoded).
// Geometry from PS3.3 C.7.6.2 (Image Plane module): Image Orientation (Patient) gives the row and
// column direction cosines, Image Position (Patient) the centre of the first voxel, Pixel Spacing
// the row spacing then the column spacing; all in LPS. Enhanced CT frames take the same
// attributes from their functional groups (PS3.3 C.7.6.16.2).
//
// Known limits (viewing in place rules out per-voxel fix-ups):
//  - Bits Stored < Bits Allocated: the unused high bits are assumed to be a sign extension (signed)
//    or zero (unsigned), as CT scanners write them; they are not masked.
//  - MONOCHROME1 is accepted and not inverted: HU come from the rescale, not from the display sense.
//  - One rescale per volume: slices whose Rescale Slope/Intercept differ are refused (kUnsupported).
//  - Gantry tilt (slice positions not along the slice normal) and non-uniform slice spacing are
//    refused with the angle or the step named (docs/dicom.md).
#include "dicom_series.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <utility>

#include "dicom_pixels.h"

namespace airtree::io::dicom_detail {
namespace {

std::string base_name(const std::string& p) {
  const size_t s = p.find_last_of('/');
  return s == std::string::npos ? p : p.substr(s + 1);
}
bool close_rel(double a, double b, double rel) {
  return std::fabs(a - b) <= rel * std::max({1.0, std::fabs(a), std::fabs(b)});
}
uint32_t stored_bits(const DicomHeader& h) {
  return h.has_bits_stored ? h.bits_stored : h.bits_allocated;
}

struct Context {
  const std::vector<DicomFile>& files;
  const std::string& where;
  // Series-level messages name the folder, or the file for a list of files.
  Status fail(StatusCode c, const DicomFrame& f, const std::string& what) const {
    return Status::Error(c, (where.empty() ? name(f) : where) + ": dicom: " + what);
  }
  std::string name(const DicomFrame& f) const { return frame_name(files[f.file], f.index); }
  std::string base(const DicomFrame& f) const {
    const DicomFile& file = files[f.file];
    return base_name(file.path) +
           (file.h.frames > 1 ? " frame " + std::to_string(f.index + 1) : std::string());
  }
};

// Phase 2: every frame has the first frame's size, pixel format, orientation, spacing, rescale.
Status check_series(const Context& cx, const std::vector<DicomFrame>& frames) {
  const DicomFrame& f0 = frames[0];
  const DicomHeader& h0 = cx.files[f0.file].h;
  const PlaneAttributes& p0 = f0.plane;
  const std::string vs = " (" + cx.base(f0) + " has ";
  for (const DicomFrame& f : frames) {
    const DicomHeader& h = cx.files[f.file].h;
    const PlaneAttributes& p = f.plane;
    const std::string at = cx.name(f) + ": dicom: ";
    if (h.rows != h0.rows || h.columns != h0.columns)
      return Status::Error(StatusCode::kInvalidInput,
                           at + "slice size " + std::to_string(h.columns) + "x" +
                               std::to_string(h.rows) + " differs from the series" + vs +
                               std::to_string(h0.columns) + "x" + std::to_string(h0.rows) + ")");
    if (h.bits_allocated != h0.bits_allocated ||
        h.pixel_representation != h0.pixel_representation || stored_bits(h) != stored_bits(h0))
      return Status::Error(
          StatusCode::kInvalidInput,
          at + "Bits Allocated/Stored/Pixel Representation " + std::to_string(h.bits_allocated) +
              "/" + std::to_string(h.bits_stored) + "/" + std::to_string(h.pixel_representation) +
              " differ from the series" + vs + std::to_string(h0.bits_allocated) + "/" +
              std::to_string(h0.bits_stored) + "/" + std::to_string(h0.pixel_representation) + ")");
    for (int c = 0; c < 6; ++c)
      if (std::fabs(p.orientation[c] - p0.orientation[c]) > 1e-3)
        return Status::Error(StatusCode::kInvalidInput,
                             at + "Image Orientation (Patient) differs from the series" + vs +
                                 "another orientation; cosine " + std::to_string(c) + ": " +
                                 num(p.orientation[c]) + " vs " + num(p0.orientation[c]) + ")");
    if (!close_rel(p.pixel_spacing[0], p0.pixel_spacing[0], 1e-4) ||
        !close_rel(p.pixel_spacing[1], p0.pixel_spacing[1], 1e-4))
      return Status::Error(StatusCode::kInvalidInput,
                           at + "Pixel Spacing " + num(p.pixel_spacing[0]) + "\\" +
                               num(p.pixel_spacing[1]) + " differs from the series" + vs +
                               num(p0.pixel_spacing[0]) + "\\" + num(p0.pixel_spacing[1]) + ")");
    // The view has one rescale for the whole volume (VolumeView::slope/intercept).
    if (!close_rel(p.slope, p0.slope, 1e-9) || !close_rel(p.intercept, p0.intercept, 1e-9))
      return Status::Error(StatusCode::kUnsupported,
                           at + "Rescale Slope/Intercept " + num(p.slope) + "/" + num(p.intercept) +
                               " differs from the series" + vs + num(p0.slope) + "/" +
                               num(p0.intercept) + "); per-slice rescale is not supported");
  }
  return Status::Ok();
}

// Phase 3: sorts the frames along the slice normal and derives the geometry. Uniform steps are
// required (a missing slice and a varying step are named); the slice positions must run along
// the normal (a gantry tilt is refused with its angle) and lie on one line.
Status slice_geometry(const Context& cx, std::vector<DicomFrame>* frames_in, VolumeGeometry* g) {
  std::vector<DicomFrame>& s = *frames_in;
  const DicomHeader& h0 = cx.files[s[0].file].h;
  // Direction cosines, normalised (validate_image bounded their error to 1e-3).
  double r[3], c[3], n[3];
  {
    const double* o = s[0].plane.orientation;
    const double nr = std::sqrt(o[0] * o[0] + o[1] * o[1] + o[2] * o[2]);
    const double nc = std::sqrt(o[3] * o[3] + o[4] * o[4] + o[5] * o[5]);
    for (int a = 0; a < 3; ++a) r[a] = o[a] / nr, c[a] = o[3 + a] / nc;
    n[0] = r[1] * c[2] - r[2] * c[1];
    n[1] = r[2] * c[0] - r[0] * c[2];
    n[2] = r[0] * c[1] - r[1] * c[0];
    const double nn = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    for (double& v : n) v /= nn;
  }
  for (DicomFrame& f : s)
    f.z = f.plane.position[0] * n[0] + f.plane.position[1] * n[1] + f.plane.position[2] * n[2];
  std::stable_sort(s.begin(), s.end(),
                   [](const DicomFrame& a, const DicomFrame& b) { return a.z < b.z; });

  double k_axis[3] = {n[0], n[1], n[2]};
  double k_spacing = 1.0;
  const size_t count = s.size();
  if (count == 1) {
    // No second position: the slab thickness is the only hint of the slice spacing.
    if (h0.has_spacing_between && h0.spacing_between > 0)
      k_spacing = h0.spacing_between;
    else if (s[0].plane.has_thickness && s[0].plane.thickness > 0)
      k_spacing = s[0].plane.thickness;
  } else {
    constexpr double kDuplicateTolerance = 0.01;  // mm
    std::vector<double> steps(count - 1);
    for (size_t k = 0; k + 1 < count; ++k) {
      steps[k] = s[k + 1].z - s[k].z;
      if (steps[k] < kDuplicateTolerance)
        return Status::Error(StatusCode::kInvalidInput,
                             cx.name(s[k + 1]) + ": dicom: duplicate slice position z=" +
                                 num(s[k + 1].z) + " (same as " + cx.base(s[k]) + ")");
    }
    std::vector<double> sorted = steps;
    std::nth_element(sorted.begin(), sorted.begin() + long(sorted.size() / 2), sorted.end());
    const double m = sorted[sorted.size() / 2];
    // Positions are written with a few decimals: 1% of a step, at least 0.01 mm.
    const double tol = std::max(0.01, 0.01 * m);
    for (size_t k = 0; k + 1 < count; ++k) {
      const double d = steps[k];
      if (std::fabs(d - m) <= tol) continue;
      const double q = std::round(d / m);
      const std::string between = "between z=" + num(s[k].z) + " and z=" + num(s[k + 1].z) + " (" +
                                  cx.base(s[k]) + ", " + cx.base(s[k + 1]) + ")";
      if (q >= 2 && std::fabs(d - q * m) <= tol * q)
        return cx.fail(StatusCode::kInvalidInput, s[k + 1],
                       "missing slice " + between + ": gap " + num(d) + " mm is " + num(q) +
                           " steps of " + num(m) + " mm");
      return cx.fail(StatusCode::kInvalidInput, s[k + 1],
                     "non-uniform slice spacing: step " + num(d) + " mm " + between +
                         ", median step " + num(m) + " mm");
    }
    // k axis: along increasing position; it must be the normal (no gantry tilt).
    const double* p0 = s.front().plane.position;
    const double* p1 = s.back().plane.position;
    double len = 0;
    for (int a = 0; a < 3; ++a) k_axis[a] = p1[a] - p0[a], len += k_axis[a] * k_axis[a];
    len = std::sqrt(len);
    for (double& v : k_axis) v /= len;
    const double cos_tilt = std::min(1.0, k_axis[0] * n[0] + k_axis[1] * n[1] + k_axis[2] * n[2]);
    const double angle = std::acos(std::max(-1.0, cos_tilt)) * 57.29577951308232;
    // Positions are rounded to ~0.01 mm over a series hundreds of mm long: 0.1 degree is noise.
    constexpr double kMaxTiltDegrees = 0.1;
    if (angle > kMaxTiltDegrees)
      return cx.fail(StatusCode::kUnsupported, s.back(),
                     "gantry tilt: slice positions run at " + num(angle) +
                         " degrees to the slice normal" +
                         (h0.has_tilt ? " (Gantry/Detector Tilt (0018,1120) = " + num(h0.tilt) + ")"
                                      : std::string()) +
                         "; resample the series to an orthogonal grid first (docs/dicom.md)");
    k_spacing = m / cos_tilt;
    // Every position must lie on the line through the first and last (no shifted slice).
    const double line_tol = std::max(0.05, 0.01 * m);
    for (const DicomFrame& f : s) {
      double d[3], along = 0, off = 0;
      for (int a = 0; a < 3; ++a) d[a] = f.plane.position[a] - p0[a], along += d[a] * k_axis[a];
      for (int a = 0; a < 3; ++a) off += (d[a] - along * k_axis[a]) * (d[a] - along * k_axis[a]);
      if (std::sqrt(off) > line_tol)
        return Status::Error(StatusCode::kInvalidInput,
                             cx.name(f) + ": dicom: Image Position (Patient) is " +
                                 num(std::sqrt(off)) +
                                 " mm off the line through the first and last slice");
    }
  }
  g->dims[0] = h0.columns;
  g->dims[1] = h0.rows;
  g->dims[2] = int64_t(count);
  g->spacing[0] = s[0].plane.pixel_spacing[1];  // column spacing: between adjacent columns, along i
  g->spacing[1] = s[0].plane.pixel_spacing[0];  // row spacing: between adjacent rows, along j
  g->spacing[2] = k_spacing;
  for (int a = 0; a < 3; ++a) {
    g->origin[a] = s[0].plane.position[a];
    g->direction[3 * a + 0] = r[a];
    g->direction[3 * a + 1] = c[a];
    g->direction[3 * a + 2] = k_axis[a];
  }
  return Status::Ok();
}

}  // namespace

uint64_t max_inflated_bytes(const ReadOptions& options) {
  // A deflated file holds at most the whole volume at 4 bytes a voxel, plus its header.
  const uint64_t v = std::min<uint64_t>(options.max_voxels, uint64_t(1) << 40);
  return 4 * v + (uint64_t(64) << 20);
}

bool is_localizer(const DicomHeader& h) {
  return h.image_type.find("LOCALIZER") != std::string::npos;
}

Status select_series(const std::vector<DicomFile>& files, const ReadOptions& options,
                     const std::string& where, std::vector<size_t>* chosen, DicomSummary* summary) {
  struct Group {
    DicomSeriesInfo info;
    std::vector<size_t> files;
  };
  std::vector<Group> groups;
  for (size_t i = 0; i < files.size(); ++i) {
    const DicomHeader& h = files[i].h;
    auto it = std::find_if(groups.begin(), groups.end(),
                           [&](const Group& g) { return g.info.uid == h.series_uid; });
    if (it == groups.end()) {
      Group g;
      g.info.uid = h.series_uid;
      g.info.modality = h.modality;
      g.info.description = h.series_description;
      g.info.manufacturer = h.manufacturer;
      const char* ts = transfer_syntax_name(h.transfer_syntax);
      g.info.transfer_syntax = ts ? ts : h.transfer_syntax;
      g.info.transfer_syntax_uid = h.transfer_syntax;
      groups.push_back(std::move(g));
      it = groups.end() - 1;
    }
    it->files.push_back(i);
    ++it->info.file_count;
    it->info.frame_count += uint64_t(std::max<int64_t>(1, h.frames));
  }
  size_t pick = groups.size();
  if (!options.dicom_series.empty()) {
    for (size_t g = 0; g < groups.size(); ++g)
      if (groups[g].info.uid == options.dicom_series) pick = g;
  } else {
    // The largest CT series; among all image series when none is CT. Ties: the first found.
    bool any_ct = false;
    for (const Group& g : groups) any_ct |= g.info.modality == "CT";
    for (size_t g = 0; g < groups.size(); ++g) {
      if (any_ct && groups[g].info.modality != "CT") continue;
      if (pick == groups.size() || groups[g].info.frame_count > groups[pick].info.frame_count)
        pick = g;
    }
  }
  if (summary) {
    summary->series.clear();
    for (size_t g = 0; g < groups.size(); ++g) {
      summary->series.push_back(groups[g].info);
      summary->series.back().selected = g == pick;
    }
  }
  if (pick == groups.size()) {
    std::string list;
    for (size_t g = 0; g < groups.size() && g < 8; ++g)
      list += (g ? ", " : "") + (groups[g].info.uid.empty() ? "(none)" : groups[g].info.uid) +
              " (" + std::to_string(groups[g].info.frame_count) + " slices)";
    if (groups.size() > 8) list += ", ...";
    const std::string at = where.empty() ? files[0].path : where;
    return Status::Error(StatusCode::kInvalidInput,
                         at + ": dicom: no series with Series Instance UID " +
                             printable(options.dicom_series) + "; series here: " + list);
  }
  *chosen = groups[pick].files;
  return Status::Ok();
}

Status assemble_series(std::vector<DicomFile>* files_in, const std::string& where,
                       const ReadOptions& options, VolumeFile* out) {
  std::vector<DicomFile>& files = *files_in;
  const Context cx{files, where};
  // One slice per frame.
  std::vector<DicomFrame> frames;
  uint64_t frame_total = 0;
  for (const DicomFile& f : files) frame_total += uint64_t(std::max<int64_t>(1, f.h.frames));
  const DicomHeader& h0 = files[0].h;
  const uint64_t voxels = uint64_t(h0.rows) * h0.columns * frame_total;
  if (voxels > options.max_voxels)
    return Status::Error(StatusCode::kLimitExceeded,
                         (where.empty() ? files[0].path : where) + ": dicom: " +
                             std::to_string(h0.columns) + "x" + std::to_string(h0.rows) + "x" +
                             std::to_string(frame_total) + " = " + std::to_string(voxels) +
                             " voxels exceeds the limit of " + std::to_string(options.max_voxels));
  // Each slice carries its plane attributes: a bound on their count keeps a file of a million
  // one-pixel frames from costing gigabytes before the voxel limit would bite.
  constexpr uint64_t kMaxSlices = uint64_t(1) << 20;
  if (frame_total > kMaxSlices)
    return Status::Error(StatusCode::kLimitExceeded, (where.empty() ? files[0].path : where) +
                                                         ": dicom: " + std::to_string(frame_total) +
                                                         " slices exceeds the limit of " +
                                                         std::to_string(kMaxSlices));
  frames.reserve(size_t(frame_total));
  for (size_t i = 0; i < files.size(); ++i)
    for (int64_t k = 0; k < std::max<int64_t>(1, files[i].h.frames); ++k) {
      DicomFrame f;
      f.file = i;
      f.index = k;
      f.plane = frame_plane(files[i].h, k);
      frames.push_back(f);
    }
  AIRTREE_TRY(check_series(cx, frames));
  VolumeGeometry g;
  AIRTREE_TRY(slice_geometry(cx, &frames, &g));

  VoxelType type = VoxelType::kU16;
  const bool sign = h0.pixel_representation == 1;
  switch (h0.bits_allocated) {
    case 8:
      type = sign ? VoxelType::kI8 : VoxelType::kU8;
      break;
    case 16:
      type = sign ? VoxelType::kI16 : VoxelType::kU16;
      break;
    default:
      type = sign ? VoxelType::kI32 : VoxelType::kU32;
      break;
  }
  const double slope = frames[0].plane.slope, intercept = frames[0].plane.intercept;
  const size_t count = frames.size();
  const size_t slice_bytes = size_t(h0.rows) * h0.columns * (h0.bits_allocated / 8);
  bool in_place = true;
  for (const DicomFile& f : files) in_place = in_place && viewable_in_place(f.h);
  out->reset();
  const PlaneAttributes& first = frames[0].plane;
  const double thickness = first.has_thickness && std::isfinite(first.thickness) &&
                                   first.thickness > 0 && first.thickness <= 1000
                               ? first.thickness
                               : 0.0;
  if (in_place) {
    std::vector<const unsigned char*> ptrs(count);
    for (size_t k = 0; k < count; ++k)
      ptrs[k] = files[frames[k].file].map.data() + files[frames[k].file].h.pixel_offset +
                size_t(frames[k].index) * slice_bytes;
    for (DicomFile& f : files) out->add_mapping(std::move(f.map));  // moving keeps the addresses
    out->set_slices(std::move(ptrs), g, type, false, slope, intercept, "dicom");
    out->set_slice_thickness_mm(thickness);
    return Status::Ok();
  }
  MappedFile volume;
  AIRTREE_TRY(MappedFile::map_anonymous(slice_bytes * count, &volume));
  AIRTREE_TRY(decode_frames(&files, frames, slice_bytes, volume.writable_data(), options));
  for (DicomFile& f : files) f.map.reset();  // the compressed bytes are no longer needed
  volume.seal();
  const unsigned char* base = volume.data();
  out->add_mapping(std::move(volume));
  out->set_contiguous(base, g, type, false, slope, intercept, "dicom");
  out->set_slice_thickness_mm(thickness);
  return Status::Ok();
}

}  // namespace airtree::io::dicom_detail
