// libFuzzer target for the nifti reader: the whole in-memory decoder (header, geometry, inflation),
// then every voxel of a successfully opened volume is read, so that a view reaching outside its
// bytes is caught by ASan. External data files are refused (the fuzzer must not open files).
#include <cstddef>
#include <cstdint>
#include <vector>

#include "../io/src/readers_internal.h"

#include "fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  airtree::io::detail::DecodeOptions options;
  options.read.max_voxels = uint64_t(1) << 22;  // keeps inflation and the voxel sweep fast
  options.allow_external_files = false;
  airtree::io::VolumeFile volume;
  const airtree::Status st =
      airtree::io::detail::decode_nifti(data, size, nullptr, "fuzz.input", options, &volume);
  fuzz_check(st, volume);
  return 0;
}
