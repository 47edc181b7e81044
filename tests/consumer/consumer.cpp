// The C++ API from an installed airtree: open the bundled crop, reconstruct, print the volume.
#include <cstdio>

#include "airtree/io/volume_file.h"
#include "airtree/pipeline.h"
#include "airtree/version.h"

int main(int argc, char** argv) {
  if (argc != 2) return 2;
  airtree::io::VolumeFile ct;
  airtree::Status s = airtree::io::open_volume(argv[1], {}, &ct);
  airtree::ReconstructResult r;
  if (s.ok())
    s = airtree::reconstruct(ct.view(), airtree::ReconstructParams{}, airtree::Execution{}, &r);
  if (!s.ok()) {
    std::fprintf(stderr, "%s\n", s.detail.c_str());
    return 1;
  }
  std::printf("airtree %s (%d): %zu triangles, %.2f mL\n", AIRTREE_VERSION_STRING,
              AIRTREE_VERSION_NUMBER, r.mesh.triangle_count(), r.mesh_stats.volume_ml);
  return r.mesh.triangle_count() > 0 ? 0 : 1;
}
