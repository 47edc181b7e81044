// NIfTI-1 reader: the real scans (values from nibabel), and files built byte by byte for both
// byte orders, qform/sform/pixdim geometry, pairs, gzip by magic, every datatype and 4D.
#include <doctest/doctest.h>

#include <cmath>
#include <string>

#include "airtree/io/volume_file.h"
#include "io_test_helpers.h"
#include "test_util.h"

using namespace airtree;
using namespace airtree::io;
using io_test::Bytes;
using io_test::NiftiHeader;

namespace {

void check_geometry(const VolumeGeometry& g, const int64_t dims[3], const double sp[3],
                    const double org[3], const double dir[9], double tol = 1e-4) {
  for (int a = 0; a < 3; ++a) {
    CHECK(g.dims[a] == dims[a]);
    CHECK(g.spacing[a] == doctest::Approx(sp[a]).epsilon(1e-6));
    CHECK(std::fabs(g.origin[a] - org[a]) < tol);
  }
  for (int i = 0; i < 9; ++i) CHECK(std::fabs(g.direction[i] - dir[i]) < 1e-6);
}

// Little-endian int16 voxels v(i,j,k) = i + 10 j + 100 k - 50.
Bytes ramp_i16(int nx, int ny, int nz, bool big) {
  Bytes b;
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        const int16_t v = int16_t(i + 10 * j + 100 * k - 50);
        const unsigned char lo = static_cast<unsigned char>(uint16_t(v) & 0xff),
                            hi = static_cast<unsigned char>(uint16_t(v) >> 8);
        if (big)
          b.push_back(hi), b.push_back(lo);
        else
          b.push_back(lo), b.push_back(hi);
      }
  return b;
}

}  // namespace

TEST_CASE("the LIDC NIfTI scan matches the geometry and voxels nibabel reports") {
  AIRTREE_REQUIRE_SHARED(path, "lidc-idri-0001/ct_small.nii.gz");
  VolumeFile vf;
  Status st = read_nifti(path, ReadOptions{}, &vf);
  REQUIRE_MESSAGE(st.ok(), st.detail);
  // Expected values: /usr/bin/python3 + nibabel: img.affine with rows x, y negated (RAS -> LPS),
  // spacing = column norms; voxels from np.asarray(img.dataobj) (scl_slope NaN = no scaling).
  const int64_t dims[3] = {197, 153, 118};
  const double sp[3] = {1.40625, 1.40625, 2.5}, org[3] = {-122.7578125, -94.70780944824219, -302.5};
  const double dir[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  check_geometry(vf.view().geometry, dims, sp, org, dir);
  CHECK(vf.format() == "nifti");
  CHECK(vf.view().type == VoxelType::kI16);
  CHECK(vf.view().slope == 1.0);
  CHECK(vf.view().intercept == 0.0);
  const VolumeView& v = vf.view();
  CHECK(v.hu(0, 0, 0) == -1012);
  CHECK(v.hu(98, 76, 59) == 400);
  CHECK(v.hu(196, 152, 117) == -925);
  CHECK(v.hu(65, 102, 29) == -898);
  CHECK(v.hu(196, 0, 59) == -1012);
  CHECK(io_test::sum_volume(v) == -977449691.0);
}

TEST_CASE("the chest CTA NIfTI scan uses its sform (code 2) as nibabel does") {
  AIRTREE_REQUIRE_SHARED(path, "chest-cta-crop/ct.nii.gz");
  VolumeFile vf;
  Status st = open_volume(path, ReadOptions{}, &vf);
  REQUIRE_MESSAGE(st.ok(), st.detail);
  // Expected values from nibabel as above.
  const int64_t dims[3] = {120, 126, 164};
  const double sp[3] = {1.5, 1.5, 1.5}, org[3] = {-71.658203125, -255.658203125, 540.2000122070312};
  const double dir[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  check_geometry(vf.view().geometry, dims, sp, org, dir);
  const VolumeView& v = vf.view();
  CHECK(v.hu(0, 0, 0) == -108);
  CHECK(v.hu(60, 63, 82) == 422);
  CHECK(v.hu(119, 125, 163) == 66);
  CHECK(v.hu(40, 84, 41) == 43);
  CHECK(v.hu(119, 0, 82) == 21);
  CHECK(io_test::sum_volume(v) == -497705824.0);
}

TEST_CASE("a big-endian qform file gives the rotated LPS geometry and rescaled voxels") {
  const std::string dir = airtree_test::temp_dir();
  NiftiHeader n = NiftiHeader::basic(4, 3, 2, 4, 16, /*big_endian=*/true);
  n.f32(76, -1.0f);  // qfac
  n.f32(80, 2.0f);
  n.f32(84, 3.0f);
  n.f32(88, 4.0f);
  n.i16(252, 1);  // qform_code
  // 90 degrees about z: b = c = 0, d = sin(45 deg); a is implied.
  n.f32(264, float(std::sqrt(0.5)));
  n.f32(268, 10.0f);
  n.f32(272, 20.0f);
  n.f32(276, 30.0f);
  n.f32(112, 2.0f);      // scl_slope
  n.f32(116, -1024.0f);  // scl_inter
  io_test::write_file(dir + "/q.nii", io_test::concat(n.h, ramp_i16(4, 3, 2, true)));
  VolumeFile vf;
  Status st = read_nifti(dir + "/q.nii", ReadOptions{}, &vf);
  REQUIRE_MESSAGE(st.ok(), st.detail);
  // By hand: R = [[0,-1,0],[1,0,0],[0,0,1]] (RAS); columns scaled by (2, 3, 4 * qfac); then x and
  // y negated: column 0 = (0,-2,0), column 1 = (3,0,0), column 2 = (0,0,-4).
  const int64_t dims[3] = {4, 3, 2};
  const double sp[3] = {2, 3, 4}, org[3] = {-10, -20, 30};
  const double d[9] = {0, 1, 0, -1, 0, 0, 0, 0, -1};
  check_geometry(vf.view().geometry, dims, sp, org, d);
  CHECK(vf.view().big_endian);
  for (int k = 0; k < 2; ++k)
    for (int j = 0; j < 3; ++j)
      for (int i = 0; i < 4; ++i)
        CHECK(vf.view().hu(i, j, k) == 2.0f * float(i + 10 * j + 100 * k - 50) - 1024.0f);
}

TEST_CASE("the sform is preferred to the qform when sform_code is positive") {
  const std::string dir = airtree_test::temp_dir();
  NiftiHeader n = NiftiHeader::basic(4, 3, 2, 4, 16);
  n.i16(252, 1);
  n.f32(268, 99.0f);  // qform origin, must be ignored
  n.i16(254, 1);
  n.srow(0, 0.0f, 0.0f, 2.5f, 5.0f);
  n.srow(1, 0.5f, 0.0f, 0.0f, 6.0f);
  n.srow(2, 0.0f, -1.5f, 0.0f, 7.0f);
  io_test::write_file(dir + "/s.nii", io_test::concat(n.h, ramp_i16(4, 3, 2, false)));
  VolumeFile vf;
  Status st = read_nifti(dir + "/s.nii", ReadOptions{}, &vf);
  REQUIRE_MESSAGE(st.ok(), st.detail);
  // LPS columns: c0 = (0,-0.5,0), c1 = (0,0,-1.5), c2 = (-2.5,0,0); origin (-5,-6,7).
  const int64_t dims[3] = {4, 3, 2};
  const double sp[3] = {0.5, 1.5, 2.5}, org[3] = {-5, -6, 7};
  const double d[9] = {0, 0, -1, -1, 0, 0, 0, -1, 0};
  check_geometry(vf.view().geometry, dims, sp, org, d);
  CHECK(vf.view().hu(3, 2, 1) == float(3 + 20 + 100 - 50));
}

TEST_CASE("without qform or sform the pixdim spacing is used on RAS axes") {
  const std::string dir = airtree_test::temp_dir();
  NiftiHeader n = NiftiHeader::basic(4, 3, 2, 4, 16);
  n.f32(80, 0.7f);
  n.f32(84, 0.8f);
  n.f32(88, 1.25f);
  n.f32(112, 0.0f);  // slope 0: no scaling
  n.f32(116, 500.0f);
  io_test::write_file(dir + "/p.nii", io_test::concat(n.h, ramp_i16(4, 3, 2, false)));
  VolumeFile vf;
  REQUIRE(read_nifti(dir + "/p.nii", ReadOptions{}, &vf).ok());
  const int64_t dims[3] = {4, 3, 2};
  const double sp[3] = {0.7, 0.8, 1.25}, org[3] = {0, 0, 0};
  const double d[9] = {-1, 0, 0, 0, -1, 0, 0, 0, 1};
  check_geometry(vf.view().geometry, dims, sp, org, d);
  CHECK(vf.view().slope == 1.0);
  CHECK(vf.view().intercept == 0.0);
}

TEST_CASE("a gzip file is recognised by its magic, whatever its name") {
  const std::string dir = airtree_test::temp_dir();
  NiftiHeader n = NiftiHeader::basic(4, 3, 2, 4, 16);
  Bytes whole = io_test::concat(n.h, ramp_i16(4, 3, 2, false));
  io_test::write_file(dir + "/g.nii", io_test::gzip_bytes(whole));
  VolumeFile vf;
  Status st = read_nifti(dir + "/g.nii", ReadOptions{}, &vf);
  REQUIRE_MESSAGE(st.ok(), st.detail);
  CHECK(vf.view().hu(2, 1, 1) == float(2 + 10 + 100 - 50));
  CHECK(io_test::sum_volume(vf.view()) == doctest::Approx(24 * (1.5 + 10 + 50 - 50)));
}

TEST_CASE("an hdr/img pair is read from either name") {
  const std::string dir = airtree_test::temp_dir();
  NiftiHeader n = NiftiHeader::basic(4, 3, 2, 4, 16, true);
  n.f32(108, 0.0f);
  std::memcpy(n.h.data() + 344, "ni1\0", 4);
  io_test::write_file(dir + "/pair.hdr", Bytes(n.h.begin(), n.h.begin() + 348));
  io_test::write_file(dir + "/pair.img", ramp_i16(4, 3, 2, true));
  for (const char* name : {"/pair.hdr", "/pair.img"}) {
    VolumeFile vf;
    Status st = open_volume(dir + name, ReadOptions{}, &vf);
    REQUIRE_MESSAGE(st.ok(), st.detail);
    CHECK(vf.view().hu(3, 2, 1) == float(3 + 20 + 100 - 50));
    CHECK(vf.view().hu(0, 0, 0) == -50.0f);
  }
}

TEST_CASE("every supported datatype decodes to its value") {
  const std::string dir = airtree_test::temp_dir();
  struct Case {
    int code, bits;
    VoxelType type;
    Bytes voxel;  // one little-endian voxel, repeated
    float expect;
  };
  const Case cases[] = {
      {2, 8, VoxelType::kU8, {200}, 200.0f},
      {256, 8, VoxelType::kI8, {0xfd}, -3.0f},
      {512, 16, VoxelType::kU16, {0x10, 0x27}, 10000.0f},
      {4, 16, VoxelType::kI16, {0x18, 0xfc}, -1000.0f},
      {768, 32, VoxelType::kU32, {0x40, 0x42, 0x0f, 0x00}, 1000000.0f},
      {8, 32, VoxelType::kI32, {0xc0, 0xbd, 0xf0, 0xff}, -1000000.0f},
      {16, 32, VoxelType::kF32, {0x00, 0x00, 0xc0, 0x3f}, 1.5f},
      {64, 64, VoxelType::kF64, {0, 0, 0, 0, 0, 0, 0x04, 0xc0}, -2.5f},
  };
  for (const Case& c : cases) {
    NiftiHeader n = NiftiHeader::basic(2, 2, 2, c.code, c.bits);
    Bytes b = n.h;
    for (int v = 0; v < 8; ++v) b.insert(b.end(), c.voxel.begin(), c.voxel.end());
    const std::string p = dir + "/t" + std::to_string(c.code) + ".nii";
    io_test::write_file(p, b);
    VolumeFile vf;
    Status st = read_nifti(p, ReadOptions{}, &vf);
    REQUIRE_MESSAGE(st.ok(), st.detail);
    CHECK(vf.view().type == c.type);
    CHECK(vf.view().hu(1, 1, 1) == c.expect);
  }
}

TEST_CASE("a 4D file is read as its first volume") {
  const std::string dir = airtree_test::temp_dir();
  NiftiHeader n = NiftiHeader::basic(4, 3, 2, 4, 16);
  n.dims(4, 4, 3, 2, 2);
  Bytes second(4 * 3 * 2 * 2, 0x7f);
  io_test::write_file(
      dir + "/4d.nii.gz",
      io_test::gzip_bytes(io_test::concat(io_test::concat(n.h, ramp_i16(4, 3, 2, false)), second)));
  VolumeFile vf;
  Status st = read_nifti(dir + "/4d.nii.gz", ReadOptions{}, &vf);
  REQUIRE_MESSAGE(st.ok(), st.detail);
  CHECK(vf.view().geometry.dims[2] == 2);
  CHECK(vf.view().hu(3, 2, 1) == float(3 + 20 + 100 - 50));
}
