#include "airtree/io/volume_file.h"

#include <utility>

namespace airtree::io {

void VolumeFile::set_contiguous(const unsigned char* base, const VolumeGeometry& g, VoxelType type,
                                bool big_endian, double slope, double intercept,
                                std::string format) {
  const size_t slice_bytes = size_t(g.dims[0]) * size_t(g.dims[1]) * voxel_type_size(type);
  std::vector<const unsigned char*> slices(size_t(g.dims[2]));
  for (size_t k = 0; k < slices.size(); ++k) slices[k] = base + k * slice_bytes;
  set_slices(std::move(slices), g, type, big_endian, slope, intercept, std::move(format));
}

void VolumeFile::set_slices(std::vector<const unsigned char*> slices, const VolumeGeometry& g,
                            VoxelType type, bool big_endian, double slope, double intercept,
                            std::string format) {
  slice_ptrs_ = std::move(slices);
  view_ = VolumeView{};
  view_.geometry = g;
  view_.type = type;
  view_.big_endian = big_endian;
  view_.slope = slope;
  view_.intercept = intercept;
  view_.slices = slice_ptrs_.data();
  format_ = std::move(format);
}

void VolumeFile::release_voxels() noexcept {
  view_.slices = nullptr;
  view_.slice_gain = nullptr;
  std::vector<const unsigned char*>().swap(slice_ptrs_);  // frees without allocating
  mappings_.clear();  // unmaps: the file's pages and any inflated copy leave this process
}

uint64_t VolumeFile::inflated_bytes() const noexcept {
  uint64_t n = 0;
  for (const MappedFile& m : mappings_)
    if (m.anonymous()) n += m.size();
  return n;
}

void VolumeFile::reset() {
  sources_.clear();
  view_ = VolumeView{};
  slice_ptrs_.clear();
  mappings_.clear();
  format_.clear();
  slice_thickness_mm_ = 0;
}

}  // namespace airtree::io
