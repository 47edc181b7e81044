// airtree — the image classes of the voxels around the surface, taken while the volume is mapped
// and read after it is released: by the self-check (self_check.h, which also computes them with
// classify_intensities from its thresholds) and by the carving's wall-face rule (carve.h).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace airtree {

// 2 bits per voxel over the box [lo, lo + dims) of the grid: 3 = darker than the lumen threshold
// (SelfCheckParams::lumen_hu), 1 = darker than the air threshold (dark_hu), 2 = brighter than the
// tissue threshold (bright_hu), 0 = between. The pipeline takes them at the end of the wall points
// and releases the volume before the Delaunay stage. Empty bits: no classes.
struct IntensityClasses {
  int64_t lo[3] = {0, 0, 0};
  int64_t dims[3] = {0, 0, 0};
  std::vector<uint8_t> bits;                                // 4 voxels per byte, i fastest
  int at(int64_t i, int64_t j, int64_t k) const noexcept {  // indices relative to lo
    const uint64_t v =
        uint64_t(i) + uint64_t(dims[0]) * (uint64_t(j) + uint64_t(dims[1]) * uint64_t(k));
    return (bits[size_t(v >> 2)] >> (2 * (v & 3))) & 3;
  }
};

}  // namespace airtree
