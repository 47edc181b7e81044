// Fuzz target: one input = one DICOM file, read as a one-slice series through the public API.
// The bytes go to a memfd so the reader maps them exactly as it maps a real file; on success
// every voxel is decoded (read_row), so a Pixel Data offset or length the parser got wrong would
// read outside the mapping and trip ASan.
#include <sys/mman.h>
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "airtree/io/volume_file.h"

#include "fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const int fd = ::memfd_create("fuzz_dicom", MFD_CLOEXEC);
  if (fd < 0) return 0;
  size_t done = 0;
  while (done < size) {
    const ssize_t n = ::write(fd, data + done, size - done);
    if (n <= 0) {
      ::close(fd);
      return 0;
    }
    done += size_t(n);
  }
  const std::string path = "/proc/self/fd/" + std::to_string(fd);
  airtree::io::ReadOptions options;
  options.max_voxels = uint64_t(1) << 24;
  airtree::io::VolumeFile volume;
  const airtree::Status st = airtree::io::read_dicom_files({path}, options, &volume);
  fuzz_check(st, volume);
  volume.reset();
  ::close(fd);
  return 0;
}
