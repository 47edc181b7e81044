// End to end on the full LIDC-IDRI-0001 series re-encoded by dcmtk as JPEG Lossless SV1
// (dcmcjpeg +e1, 133 files, about 15 s to encode): the decoded volume is voxel-identical to the
// uncompressed one and the reconstruction gives the identical mesh (same vertices, same
// triangles). Skips with a message when the data or dcmtk is missing.
#include <doctest/doctest.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "airtree/io/volume_file.h"
#include "airtree/pipeline.h"
#include "test_util.h"

using namespace airtree;

TEST_CASE(
    "LIDC-IDRI-0001 as JPEG Lossless reads and reconstructs identically to the uncompressed "
    "series") {
  AIRTREE_REQUIRE_SHARED(dicom, "lidc-idri-0001/dicom");
  if (std::system("command -v dcmcjpeg >/dev/null 2>&1") != 0) {
    MESSAGE("skipped: dcmtk (dcmcjpeg) not installed");
    return;
  }
  const std::string dir = airtree_test::temp_dir();
  for (int i = 1; i <= 133; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "/1-%03d.dcm", i);
    REQUIRE(std::system(("dcmcjpeg +e1 " + dicom + name + " " + dir + name).c_str()) == 0);
  }
  io::VolumeFile raw, jpeg;
  REQUIRE(io::open_volume(dicom, io::ReadOptions{}, &raw).ok());
  const Status st = io::open_volume(dir, io::ReadOptions{}, &jpeg);
  REQUIRE_MESSAGE(st.ok(), st.detail);
  const VolumeView& a = raw.view();
  const VolumeView& b = jpeg.view();
  for (int i = 0; i < 3; ++i) {
    CHECK(a.geometry.dims[i] == b.geometry.dims[i]);
    CHECK(a.geometry.spacing[i] == b.geometry.spacing[i]);
    CHECK(a.geometry.origin[i] == b.geometry.origin[i]);
  }
  for (int i = 0; i < 9; ++i) CHECK(a.geometry.direction[i] == b.geometry.direction[i]);
  CHECK(a.type == b.type);
  CHECK(a.slope == b.slope);
  CHECK(a.intercept == b.intercept);
  int differing = 0;
  for (int64_t k = 0; k < a.geometry.dims[2]; ++k)
    differing += std::memcmp(a.slices[k], b.slices[k], 512 * 512 * 2) != 0;
  CHECK(differing == 0);

  ReconstructResult ra, rb;
  REQUIRE(reconstruct(a, ReconstructParams{}, Execution{}, &ra).ok());
  REQUIRE(reconstruct(b, ReconstructParams{}, Execution{}, &rb).ok());
  CHECK(ra.mesh.triangle_count() > 1000);
  CHECK(ra.mesh.vertices == rb.mesh.vertices);
  CHECK(ra.mesh.triangles == rb.mesh.triangles);
}
