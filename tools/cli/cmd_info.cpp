// airtree info: geometry, voxel type, rescale, HU statistics and the memory a reconstruction needs.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <vector>

#include "airtree/io/volume_file.h"
#include "airtree/pipeline.h"
#include "cli.h"
#include "json_writer.h"

namespace airtree::cli {

int cmd_info(Args& args) {
  const bool json = args.flag("--json");
  InputOptions in;
  std::string err;
  if (!parse_input_options(args, &in, &err)) return usage_error(err);
  std::vector<std::string> pos;
  if (!args.positionals(&pos, &err)) return usage_error(err);
  if (pos.size() != 1) return usage_error("info takes exactly one INPUT");

  io::ReadOptions ro;
  ro.allow_external_data = in.allow_external_data;
  if (in.memory_limit_bytes != 0) ro.max_inflated_bytes = in.memory_limit_bytes;
  io::VolumeFile file;
  Status s = io::open_volume(pos[0], ro, &file);
  if (!s.ok()) return fail(s);
  const VolumeView& v = file.view();
  const VolumeGeometry& g = v.geometry;

  // HU statistics over the finite voxels, and the count of the others (NaN, infinite).
  io::VoxelStats stats;
  if (!(s = io::compute_voxel_stats(v, &stats)).ok()) return fail(s);
  const double lo = stats.min, hi = stats.max, mean = stats.mean;
  const uint64_t volume_bytes = g.voxel_count() * voxel_type_size(v.type);
  const uint64_t engine_bytes = estimate_reconstruct_memory(g, ReconstructParams{});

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
    w.key("rescale").begin_object().key("slope").value(v.slope).key("intercept").value(v.intercept).end_object();
    w.key("hu").begin_object().key("min").value(lo).key("max").value(hi).key("mean").value(mean).end_object();
    w.key("nonfinite").begin_object().key("nan").value(stats.nan_count).key("infinite").value(stats.infinite_count)
        .end_object();
    w.key("voxels").value(g.voxel_count());
    w.key("memory").begin_object()
        .key("volume_bytes").value(volume_bytes)
        .key("reconstruct_engine_bytes").value(engine_bytes)
        .key("reconstruct_total_bytes").value(volume_bytes + engine_bytes)
        .end_object();
    w.end_object();
    std::fputs(w.str().c_str(), stdout);
    return kExitOk;
  }
  std::printf("input      %s (%s)\n", pos[0].c_str(), file.format().c_str());
  std::printf("dims       %lld x %lld x %lld (%llu voxels)\n", (long long)g.dims[0], (long long)g.dims[1],
              (long long)g.dims[2], (unsigned long long)g.voxel_count());
  std::printf("spacing    %.6g x %.6g x %.6g mm\n", g.spacing[0], g.spacing[1], g.spacing[2]);
  std::printf("origin     %.6g %.6g %.6g mm (LPS)\n", g.origin[0], g.origin[1], g.origin[2]);
  double dir[9];
  for (int i = 0; i < 9; ++i) dir[i] = g.direction[i] + 0.0;  // no "-0"
  std::printf("direction  %.6g %.6g %.6g / %.6g %.6g %.6g / %.6g %.6g %.6g (rows)\n", dir[0], dir[1],
              dir[2], dir[3], dir[4], dir[5], dir[6], dir[7], dir[8]);
  std::printf("type       %s, HU = %.6g * stored + %.6g\n", voxel_type_name(v.type), v.slope, v.intercept);
  if (stats.finite_count > 0)
    std::printf("HU         min %.1f, max %.1f, mean %.1f\n", lo, hi, mean);
  else
    std::printf("HU         none: no voxel is finite\n");
  if (stats.nan_count + stats.infinite_count > 0)
    std::printf("non-finite %llu NaN, %llu infinite voxels (left out of the HU statistics; reconstruct refuses "
                "such a volume)\n",
                (unsigned long long)stats.nan_count, (unsigned long long)stats.infinite_count);
  std::printf("memory     volume %.1f MB (mapped), reconstruction about %.1f MB more\n",
              double(volume_bytes) / 1048576.0, double(engine_bytes) / 1048576.0);
  return kExitOk;
}

}  // namespace airtree::cli
