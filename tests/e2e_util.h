// Helpers for the end-to-end suites: a VolumeView over an in-memory int16 buffer; a box
// dilation of a voxel mask.
#pragma once

#include <algorithm>
#include <cstdint>
#include <vector>

#include "airtree/volume.h"

namespace airtree_test {

struct MemoryVolume {
  std::vector<int16_t> voxels;
  std::vector<const unsigned char*> slices;
  airtree::VolumeView view;

  void attach(const airtree::VolumeGeometry& g) {
    const size_t slice = size_t(g.dims[0]) * size_t(g.dims[1]);
    slices.resize(size_t(g.dims[2]));
    for (size_t k = 0; k < slices.size(); ++k)
      slices[k] = reinterpret_cast<const unsigned char*>(voxels.data() + k * slice);
    view = airtree::VolumeView{};
    view.geometry = g;
    view.type = airtree::VoxelType::kI16;
    view.slices = slices.data();
  }
};

// Separable box dilation of a dims[0] x dims[1] x dims[2] mask (i fastest) along one axis by r
// voxels either side, clipped to the grid.
inline void dilate_axis(std::vector<uint8_t>* mask, const int64_t dims[3], int axis, int64_t r) {
  const int64_t stride[3] = {1, dims[0], dims[0] * dims[1]};
  std::vector<uint8_t> out(mask->size(), 0);
  for (size_t v = 0; v < mask->size(); ++v) {
    if (!(*mask)[v]) continue;
    const int64_t c = (int64_t(v) / stride[axis]) % dims[axis];
    for (int64_t d = std::max<int64_t>(-r, -c); d <= std::min<int64_t>(r, dims[axis] - 1 - c); ++d)
      out[size_t(int64_t(v) + d * stride[axis])] = 1;
  }
  mask->swap(out);
}

}  // namespace airtree_test
