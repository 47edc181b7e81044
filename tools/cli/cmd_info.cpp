// airtree info: geometry, voxel type, rescale, HU statistics and the memory a reconstruction needs.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <vector>

#include "airtree/io/dicom.h"
#include "airtree/io/volume_file.h"
#include "airtree/pipeline.h"
#include "cli.h"
#include "json_writer.h"

namespace airtree::cli {

int cmd_info(Args& args) {
  const bool json = args.flag("--json");
  InputOptions in;
  std::string series;
  args.take("--series", &series);
  std::string err;
  if (!parse_input_options(args, &in, &err)) return usage_error(err);
  std::vector<std::string> pos;
  if (!args.positionals(&pos, &err)) return usage_error(err);
  if (pos.empty()) return usage_error("info: missing INPUT");
  if (pos.size() != 1) return usage_error("info: one INPUT expected, also got '" + pos[1] + "'");

  io::ReadOptions ro;
  ro.dicom_series = series;
  ro.allow_external_data = in.allow_external_data;
  if (in.memory_limit_bytes != 0) ro.max_inflated_bytes = in.memory_limit_bytes;
  io::VolumeFile file;
  Status s = io::open_volume(pos[0], ro, &file);
  if (!s.ok()) return fail(s);
  // DICOM: the series in the folder, which one was read, its transfer syntax and origin.
  io::DicomSummary dicom;
  const bool is_dicom = file.format() == "dicom" && io::describe_dicom(pos[0], ro, &dicom).ok();
  const io::DicomSeriesInfo* chosen = nullptr;
  if (is_dicom)
    for (const io::DicomSeriesInfo& x : dicom.series)
      if (x.selected) chosen = &x;
  const VolumeView& v = file.view();
  const VolumeGeometry& g = v.geometry;

  // HU statistics over the finite voxels, and the count of the others (NaN, infinite).
  io::VoxelStats stats;
  if (!(s = io::compute_voxel_stats(v, &stats)).ok()) return fail(s);
  const double lo = stats.min, hi = stats.max, mean = stats.mean;
  const uint64_t volume_bytes = g.voxel_count() * voxel_type_size(v.type);
  const uint64_t engine_bytes = estimate_reconstruct_memory(g, ReconstructParams{}, Execution{});

  if (json) {
    JsonWriter w;
    w.begin_object();
    w.key("input").value(pos[0]);
    w.key("format").value(file.format());
    w.key("dims").array(g.dims, 3);
    w.key("spacing").array(g.spacing, 3);
    w.key("origin").array(g.origin, 3);
    w.key("direction").array(g.direction, 9);
    w.key("space").value("LPS");
    w.key("type").value(voxel_type_name(v.type));
    w.key("rescale")
        .begin_object()
        .key("slope")
        .value(v.slope)
        .key("intercept")
        .value(v.intercept)
        .end_object();
    w.key("hu")
        .begin_object()
        .key("min")
        .value(lo)
        .key("max")
        .value(hi)
        .key("mean")
        .value(mean)
        .end_object();
    w.key("nonfinite")
        .begin_object()
        .key("nan")
        .value(stats.nan_count)
        .key("infinite")
        .value(stats.infinite_count)
        .end_object();
    w.key("voxels").value(g.voxel_count());
    slice_fields_json(w, file);
    if (chosen) {
      w.key("dicom")
          .begin_object()
          .key("series_uid")
          .value(chosen->uid)
          .key("series_description")
          .value(chosen->description)
          .key("modality")
          .value(chosen->modality)
          .key("manufacturer")
          .value(chosen->manufacturer)
          .key("transfer_syntax")
          .value(chosen->transfer_syntax)
          .key("transfer_syntax_uid")
          .value(chosen->transfer_syntax_uid)
          .key("files")
          .value(chosen->file_count)
          .key("slices")
          .value(chosen->frame_count)
          .key("localizers_ignored")
          .value(dicom.localizer_count)
          .key("non_images_ignored")
          .value(dicom.non_image_count);
      w.key("series").begin_array();
      for (const io::DicomSeriesInfo& x : dicom.series)
        w.begin_object()
            .key("uid")
            .value(x.uid)
            .key("description")
            .value(x.description)
            .key("modality")
            .value(x.modality)
            .key("slices")
            .value(x.frame_count)
            .key("selected")
            .value(x.selected)
            .end_object();
      w.end_array();
      w.end_object();
    }
    w.key("memory")
        .begin_object()
        .key("volume_bytes")
        .value(volume_bytes)
        .key("reconstruct_engine_bytes")
        .value(engine_bytes)
        .key("reconstruct_total_bytes")
        .value(volume_bytes + engine_bytes)
        .end_object();
    w.end_object();
    std::fputs(w.str().c_str(), stdout);
    return kExitOk;
  }
  std::printf("input      %s (%s)\n", pos[0].c_str(), file.format().c_str());
  std::printf("dims       %lld x %lld x %lld (%llu voxels)\n", (long long)g.dims[0],
              (long long)g.dims[1], (long long)g.dims[2], (unsigned long long)g.voxel_count());
  std::printf("spacing    %.6g x %.6g x %.6g mm\n", g.spacing[0], g.spacing[1], g.spacing[2]);
  if (file.slice_thickness_mm() > 0)
    std::printf("thickness  %.6g mm (DICOM Slice Thickness)\n", file.slice_thickness_mm());
  std::printf("origin     %.6g %.6g %.6g mm (LPS)\n", g.origin[0], g.origin[1], g.origin[2]);
  double dir[9];
  for (int i = 0; i < 9; ++i) dir[i] = g.direction[i] + 0.0;  // no "-0"
  std::printf("direction  %.6g %.6g %.6g / %.6g %.6g %.6g / %.6g %.6g %.6g (rows)\n", dir[0],
              dir[1], dir[2], dir[3], dir[4], dir[5], dir[6], dir[7], dir[8]);
  std::printf("type       %s, HU = %.6g * stored + %.6g\n", voxel_type_name(v.type), v.slope,
              v.intercept);
  if (stats.finite_count > 0)
    std::printf("HU         min %.1f, max %.1f, mean %.1f\n", lo, hi, mean);
  else
    std::printf("HU         none: no voxel is finite\n");
  if (stats.nan_count + stats.infinite_count > 0)
    std::printf(
        "non-finite %llu NaN, %llu infinite voxels (left out of the HU statistics; reconstruct "
        "refuses "
        "such a volume)\n",
        (unsigned long long)stats.nan_count, (unsigned long long)stats.infinite_count);
  if (chosen) {
    const auto or_none = [](const std::string& v) { return v.empty() ? std::string("(none)") : v; };
    std::printf("dicom      %s, %llu slices in %llu files\n", chosen->transfer_syntax.c_str(),
                (unsigned long long)chosen->frame_count, (unsigned long long)chosen->file_count);
    std::printf("series     %s \"%s\", %s, %s\n", or_none(chosen->uid).c_str(),
                chosen->description.c_str(), or_none(chosen->modality).c_str(),
                or_none(chosen->manufacturer).c_str());
    if (dicom.series.size() > 1 || dicom.localizer_count || dicom.non_image_count) {
      std::printf("folder     %zu series, %llu localizers and %llu non-image objects ignored%s\n",
                  dicom.series.size(), (unsigned long long)dicom.localizer_count,
                  (unsigned long long)dicom.non_image_count,
                  dicom.from_dicomdir ? " (files from DICOMDIR)" : "");
      for (const io::DicomSeriesInfo& x : dicom.series)
        std::printf("  %s %s  %s  %llu slices  \"%s\"\n", x.selected ? "*" : " ",
                    or_none(x.uid).c_str(), or_none(x.modality).c_str(),
                    (unsigned long long)x.frame_count, x.description.c_str());
    }
  }
  std::printf("memory     volume %.1f MB (mapped), reconstruction about %.1f MB more\n",
              double(volume_bytes) / 1048576.0, double(engine_bytes) / 1048576.0);
  const double slice = std::max({g.spacing[0], g.spacing[1], g.spacing[2]});
  if (slice > 3.0)
    std::fprintf(
        stderr,
        "airtree: warning: %.3g mm slices: only the trachea and the main and lobar bronchi "
        "can show; the self-check refuses a reconstruction that is not an airway tree\n",
        slice);
  return kExitOk;
}

}  // namespace airtree::cli
