// Helpers for the end-to-end suites: a VolumeView over an in-memory int16 buffer.
#pragma once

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

}  // namespace airtree_test
