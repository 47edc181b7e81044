// Slice intensity equalization (paper IV): the paper divides each slice by its mean intensity; we
// do it on u = max(HU + 1024, 0) so that negative HU and -2048 padding behave (see equalize.h).
#include "airtree/equalize.h"

#include <algorithm>
#include <new>
#include <string>

namespace airtree {

Status compute_slice_gains(const VolumeView& volume, const EqualizeParams& params,
                           const Execution& exec, std::vector<float>* gains) {
  AIRTREE_FAIL_IF(gains == nullptr, StatusCode::kInvalidArgument, "equalize: gains is null");
  const int64_t* d = volume.geometry.dims;
  AIRTREE_FAIL_IF(d[0] < 0 || d[1] < 0 || d[2] < 0, StatusCode::kInvalidArgument,
                  "equalize: negative dims");
  try {
    gains->assign(size_t(d[2]), 1.0f);
    if (!params.enabled || d[0] == 0 || d[1] == 0 || d[2] == 0) return Status::Ok();
    AIRTREE_FAIL_IF(volume.slices == nullptr, StatusCode::kInvalidArgument,
                    "equalize: volume has no slices");
    VolumeView raw = volume;  // gains are computed on raw HU, whatever is attached
    raw.slice_gain = nullptr;
    std::vector<float> row(static_cast<size_t>(d[0]));
    std::vector<double> mean(static_cast<size_t>(d[2]), 0.0);
    const int64_t step = std::max<int64_t>(1, d[2] / 200);
    if (!exec.progress.report(Stage::kEqualize, 0, uint64_t(d[2])))
      return Status::Error(StatusCode::kCancelled, "equalize: cancelled");
    double sum_all = 0;
    for (int64_t k = 0; k < d[2]; ++k) {
      double s = 0;
      for (int64_t j = 0; j < d[1]; ++j) {
        raw.read_row(j, k, row.data());
        double r = 0;
        for (int64_t i = 0; i < d[0]; ++i) r += std::max(double(row[size_t(i)]) + 1024.0, 0.0);
        s += r;
      }
      mean[size_t(k)] = s / (double(d[0]) * double(d[1]));
      sum_all += mean[size_t(k)];
      if ((k + 1) % step == 0 || k + 1 == d[2]) {
        if (!exec.progress.report(Stage::kEqualize, uint64_t(k + 1), uint64_t(d[2])))
          return Status::Error(StatusCode::kCancelled, "equalize: cancelled");
      }
    }
    // All slices have the same voxel count, so the volume mean is the mean of slice means.
    const double mean_all = sum_all / double(d[2]);
    // A slice with mean 0 (all at or below -1024 HU) has nothing to scale: gain 1.
    for (int64_t k = 0; k < d[2]; ++k) {
      const double m = mean[size_t(k)];
      (*gains)[size_t(k)] = (m > 0 && mean_all > 0) ? float(mean_all / m) : 1.0f;
    }
    return Status::Ok();
  } catch (const std::bad_alloc&) {
    return Status::Error(StatusCode::kLimitExceeded, "equalize: out of memory");
  }
}

}  // namespace airtree
