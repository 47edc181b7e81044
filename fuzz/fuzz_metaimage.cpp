// libFuzzer target for the metaimage reader: the whole in-memory decoder (header, geometry, inflation),
// then every voxel of a successfully opened volume is read, so that a view reaching outside its
// bytes is caught by ASan. External data files are refused (the fuzzer must not open files).
#include <cstddef>
#include <cstdint>
#include <vector>

#include "../io/src/readers_internal.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  airtree::io::detail::DecodeOptions options;
  options.read.max_voxels = uint64_t(1) << 22;  // keeps inflation and the voxel sweep fast
  options.allow_external_files = false;
  airtree::io::VolumeFile volume;
  const airtree::Status st = airtree::io::detail::decode_metaimage(data, size, nullptr, "fuzz.input", options, &volume);
  if (!st.ok()) return 0;
  const airtree::VolumeView& v = volume.view();
  std::vector<float> row(size_t(v.geometry.dims[0]));
  volatile float sink = 0;
  for (int64_t k = 0; k < v.geometry.dims[2]; ++k)
    for (int64_t j = 0; j < v.geometry.dims[1]; ++j) {
      v.read_row(j, k, row.data());
      for (float x : row) sink = sink + x;
    }
  return 0;
}
