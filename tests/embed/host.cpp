// The embedding host: opens a volume it wrote itself and reads its voxels through the library.
#include <cstdio>
#include <vector>

#include "airtree/io/volume_file.h"
#include "airtree/io/volume_writers.h"

int main(int argc, char** argv) {
  if (argc != 2) return 2;
  const std::string path = std::string(argv[1]) + "/host.nii.gz";
  airtree::VolumeGeometry g;
  g.dims[0] = 8, g.dims[1] = 6, g.dims[2] = 4;
  std::vector<int16_t> v(8 * 6 * 4, -1000);
  airtree::Status s = airtree::io::write_nifti(path, g, airtree::VoxelType::kI16, v.data());
  if (!s.ok()) return std::fprintf(stderr, "%s\n", s.detail.c_str()), 1;
  airtree::io::VolumeFile f;
  if (!(s = airtree::io::open_volume(path, {}, &f)).ok())
    return std::fprintf(stderr, "%s\n", s.detail.c_str()), 1;
  std::vector<float> row(8);
  f.view().read_row(5, 3, row.data());
  std::printf("host: %s, voxel %g\n", f.format().c_str(), double(row[7]));
  return row[7] == -1000.0f ? 0 : 1;
}
