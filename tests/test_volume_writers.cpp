// Writers: write_nifti / write_metaimage then re-read gives the original geometry and every
// voxel, for .nii, .nii.gz, .mha (compressed and not) and .mhd + .raw/.zraw; failures leave no
// file behind.
#include <doctest/doctest.h>

#include <dirent.h>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "airtree/io/volume_file.h"
#include "airtree/io/volume_writers.h"
#include "io_test_helpers.h"
#include "test_util.h"

using namespace airtree;
using namespace airtree::io;

namespace {

// An oblique, non-axis-aligned geometry: rotation by 30 degrees about (1,1,1)/sqrt(3), with a
// reflection on the third axis (det -1) to exercise the NIfTI qfac.
VolumeGeometry oblique_geometry() {
  VolumeGeometry g;
  g.dims[0] = 7, g.dims[1] = 5, g.dims[2] = 4;
  g.spacing[0] = 0.75, g.spacing[1] = 1.25, g.spacing[2] = 2.5;
  g.origin[0] = -120.5, g.origin[1] = 33.25, g.origin[2] = 801.0;
  const double t = M_PI / 6, c = std::cos(t), s = std::sin(t), u = 1 / std::sqrt(3.0);
  const double x = u, y = u, z = u;
  const double R[9] = {c + x * x * (1 - c),     x * y * (1 - c) - z * s, x * z * (1 - c) + y * s,
                       y * x * (1 - c) + z * s, c + y * y * (1 - c),     y * z * (1 - c) - x * s,
                       z * x * (1 - c) - y * s, z * y * (1 - c) + x * s, c + z * z * (1 - c)};
  for (int r = 0; r < 3; ++r)
    for (int col = 0; col < 3; ++col)
      g.direction[3 * r + col] = R[3 * r + col] * (col == 2 ? -1.0 : 1.0);
  return g;
}

std::vector<int16_t> random_voxels(const VolumeGeometry& g, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> d(-1024, 3071);
  std::vector<int16_t> v(g.voxel_count());
  for (auto& x : v) x = int16_t(d(rng));
  return v;
}

// Reads back and compares geometry (within float precision for NIfTI) and every voxel.
void check_round_trip(const std::string& path, const VolumeGeometry& g,
                      const std::vector<int16_t>& v, double slope, double intercept, double tol) {
  VolumeFile vf;
  Status st = open_volume(path, ReadOptions{}, &vf);
  REQUIRE_MESSAGE(st.ok(), st.detail);
  const VolumeView& view = vf.view();
  for (int a = 0; a < 3; ++a) {
    CHECK(view.geometry.dims[a] == g.dims[a]);
    CHECK(std::fabs(view.geometry.spacing[a] - g.spacing[a]) < tol);
    CHECK(std::fabs(view.geometry.origin[a] - g.origin[a]) < tol * 1000);
  }
  for (int i = 0; i < 9; ++i) CHECK(std::fabs(view.geometry.direction[i] - g.direction[i]) < tol);
  CHECK(view.type == VoxelType::kI16);
  size_t n = 0, bad = 0;
  for (int64_t k = 0; k < g.dims[2]; ++k)
    for (int64_t j = 0; j < g.dims[1]; ++j)
      for (int64_t i = 0; i < g.dims[0]; ++i, ++n)
        if (view.hu(i, j, k) != float(slope * v[n] + intercept)) ++bad;
  CHECK(bad == 0);
}

size_t count_files(const std::string& dir) {
  size_t n = 0;
  DIR* d = opendir(dir.c_str());
  while (dirent* e = readdir(d))
    if (e->d_name[0] != '.') ++n;
  closedir(d);
  return n;
}

}  // namespace

TEST_CASE("NIfTI files written as .nii and .nii.gz read back identically") {
  const std::string dir = airtree_test::temp_dir();
  const VolumeGeometry g = oblique_geometry();
  const std::vector<int16_t> v = random_voxels(g, 1);
  for (const char* name : {"/a.nii", "/b.nii.gz"}) {
    REQUIRE(write_nifti(dir + name, g, VoxelType::kI16, v.data(), 1.0, 0.0).ok());
    check_round_trip(dir + name, g, v, 1.0, 0.0, 1e-5);
  }
  const Status st = write_nifti(dir + "/c.nii", g, VoxelType::kI16, v.data(), 0.5, -1024.0);
  REQUIRE(st.ok());
  check_round_trip(dir + "/c.nii", g, v, 0.5, -1024.0, 1e-5);
  io_test::Bytes b = io_test::read_file(dir + "/b.nii.gz");
  REQUIRE(b.size() > 2);
  CHECK(b[0] == 0x1f);
  CHECK(b[1] == 0x8b);
  CHECK(count_files(dir) == 3);  // no temporary left behind
}

TEST_CASE("a NIfTI file read through its qform alone keeps the written geometry") {
  // The writer stores the same geometry twice; zeroing sform_code makes the reader use the qform.
  const std::string dir = airtree_test::temp_dir();
  const VolumeGeometry g = oblique_geometry();
  const std::vector<int16_t> v = random_voxels(g, 2);
  REQUIRE(write_nifti(dir + "/q.nii", g, VoxelType::kI16, v.data()).ok());
  io_test::Bytes b = io_test::read_file(dir + "/q.nii");
  b[254] = b[255] = 0;
  io_test::write_file(dir + "/q.nii", b);
  check_round_trip(dir + "/q.nii", g, v, 1.0, 0.0, 1e-5);
}

TEST_CASE("MetaImage files written as .mha and .mhd, plain and compressed, read back identically") {
  const std::string dir = airtree_test::temp_dir();
  const VolumeGeometry g = oblique_geometry();
  const std::vector<int16_t> v = random_voxels(g, 3);
  struct Case {
    const char* name;
    bool compress;
  } cases[] = {{"/a.mha", false}, {"/b.mha", true}, {"/c.mhd", false}, {"/d.mhd", true}};
  for (const Case& c : cases) {
    Status st = write_metaimage(dir + c.name, g, VoxelType::kI16, v.data(), c.compress);
    REQUIRE_MESSAGE(st.ok(), st.detail);
    check_round_trip(dir + c.name, g, v, 1.0, 0.0, 1e-12);
  }
  CHECK(io_test::file_exists(dir + "/c.raw"));
  CHECK(io_test::file_exists(dir + "/d.zraw"));
  CHECK(count_files(dir) == 6);
}

TEST_CASE("NRRD files read back identically, and a .seg.nrrd carries Slicer's segment fields") {
  const std::string dir = airtree_test::temp_dir();
  const VolumeGeometry g = oblique_geometry();
  const std::vector<int16_t> v = random_voxels(g, 4);
  Status st = write_nrrd(dir + "/a.nrrd", g, VoxelType::kI16, v.data(), {{"note", "x y"}});
  REQUIRE_MESSAGE(st.ok(), st.detail);
  check_round_trip(dir + "/a.nrrd", g, v, 1.0, 0.0, 1e-12);
  CHECK(write_nrrd(dir + "/b.nrrd", g, VoxelType::kI16, v.data(), {{"bad:=key", "v"}}).code ==
        StatusCode::kInvalidArgument);
  CHECK(write_nrrd(dir + "/b.nii", g, VoxelType::kI16, v.data()).code ==
        StatusCode::kInvalidArgument);
  // A one-segment segmentation: the labelmap reads back as written; the fields Slicer's storage
  // node reads (vtkMRMLSegmentationStorageNode: Segment<N>_<Key>, Segmentation_<Key>) are there.
  std::vector<uint8_t> mask(g.voxel_count(), 0);
  mask[g.dims[0] * (1 + g.dims[1] * 2) + 3] = 1;  // voxel (3, 1, 2)
  mask[g.dims[0] * (2 + g.dims[1] * 3) + 5] = 1;  // voxel (5, 2, 3)
  const double color[3] = {0.89, 0.68, 0.55};
  REQUIRE(write_segmentation_nrrd(dir + "/m.seg.nrrd", g, mask.data(), "airway", color).ok());
  VolumeFile vf;
  REQUIRE(open_volume(dir + "/m.seg.nrrd", ReadOptions{}, &vf).ok());
  CHECK(vf.view().type == VoxelType::kU8);
  size_t n = 0, bad = 0;
  for (int64_t k = 0; k < g.dims[2]; ++k)
    for (int64_t j = 0; j < g.dims[1]; ++j)
      for (int64_t i = 0; i < g.dims[0]; ++i, ++n) bad += vf.view().hu(i, j, k) != float(mask[n]);
  CHECK(bad == 0);
  const io_test::Bytes b = io_test::read_file(dir + "/m.seg.nrrd");
  const std::string header(b.begin(), b.begin() + std::min<size_t>(b.size(), 2000));
  for (const char* line : {"\nSegment0_ID:=Segment_1\n", "\nSegment0_Name:=airway\n",
                           "\nSegment0_LabelValue:=1\n", "\nSegment0_Layer:=0\n",
                           "\nSegment0_Color:=0.89 0.68 0.55\n", "\nSegment0_Extent:=3 5 1 2 2 3\n",
                           "\nSegmentation_MasterRepresentation:=Binary labelmap\n",
                           "\nspace: left-posterior-superior\n"})
    CHECK_MESSAGE(header.find(line) != std::string::npos, line);
  CHECK(header.find("-0,") == std::string::npos);
}

TEST_CASE("a write that fails leaves neither the file nor a temporary") {
  const std::string dir = airtree_test::temp_dir();
  const VolumeGeometry g = oblique_geometry();
  const std::vector<int16_t> v = random_voxels(g, 4);
  Status st = write_nifti(dir + "/missing/x.nii", g, VoxelType::kI16, v.data());
  CHECK(st.code == StatusCode::kIoError);
  CHECK(st.detail.find("x.nii: nifti: cannot create a temporary file") != std::string::npos);
  VolumeGeometry bad = g;
  bad.spacing[1] = std::nan("");
  CHECK(write_nifti(dir + "/y.nii", bad, VoxelType::kI16, v.data()).code ==
        StatusCode::kInvalidArgument);
  CHECK(write_metaimage(dir + "/y.mha", bad, VoxelType::kI16, v.data()).code ==
        StatusCode::kInvalidArgument);
  CHECK(write_metaimage(dir + "/y.nii", g, VoxelType::kI16, v.data()).code ==
        StatusCode::kInvalidArgument);
  CHECK(count_files(dir) == 0);
}

TEST_CASE("a file written over an existing one replaces it whole") {
  const std::string dir = airtree_test::temp_dir();
  const VolumeGeometry g = oblique_geometry();
  io_test::write_text(dir + "/old.nii", "not a nifti file");
  const std::vector<int16_t> v = random_voxels(g, 5);
  REQUIRE(write_nifti(dir + "/old.nii", g, VoxelType::kI16, v.data()).ok());
  check_round_trip(dir + "/old.nii", g, v, 1.0, 0.0, 1e-5);
  CHECK(count_files(dir) == 1);
}
