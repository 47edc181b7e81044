// compute_voxel_stats: the statistics `airtree info` prints, and the non-finite check.
#include <cmath>
#include <limits>
#include <vector>

#include "airtree/io/boundary.h"
#include "airtree/io/volume_file.h"

namespace airtree::io {

Status compute_voxel_stats(const VolumeView& v, VoxelStats* out) {
  *out = VoxelStats{};
  AIRTREE_FAIL_IF(v.slices == nullptr, StatusCode::kInvalidArgument,
                  "voxel statistics: the view has no voxels");
  return guarded("voxel statistics", [&] {
    const VolumeGeometry& g = v.geometry;
    double lo = std::numeric_limits<double>::infinity(), hi = -lo, sum = 0;
    uint64_t finite = 0, nan = 0, inf = 0;
    std::vector<float> row(size_t(g.dims[0]));
    for (int64_t k = 0; k < g.dims[2]; ++k)
      for (int64_t j = 0; j < g.dims[1]; ++j) {
        v.read_row(j, k, row.data());
        double rs = 0;
        for (float x : row) {
          if (std::isnan(x)) {
            ++nan;
          } else if (std::isinf(x)) {
            ++inf;
          } else {
            lo = std::min(lo, double(x));
            hi = std::max(hi, double(x));
            rs += x;
            ++finite;
          }
        }
        sum += rs;
      }
    const double kNan = std::numeric_limits<double>::quiet_NaN();
    out->min = finite ? lo : kNan;
    out->max = finite ? hi : kNan;
    out->mean = finite ? sum / double(finite) : kNan;
    out->finite_count = finite;
    out->nan_count = nan;
    out->infinite_count = inf;
    return Status::Ok();
  });
}

}  // namespace airtree::io
