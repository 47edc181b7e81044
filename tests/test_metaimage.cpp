// MetaImage reader: the real compressed .mha (values from a hand-written numpy + zlib parser),
// and .mhd/.mha files written here as text + bytes: TransformMatrix convention, byte order,
// HeaderSize (positive and -1), ElementSize fallback, external data files.
#include <doctest/doctest.h>

#include <cmath>
#include <string>

#include "airtree/io/volume_file.h"
#include "io_test_helpers.h"
#include "test_util.h"

using namespace airtree;
using namespace airtree::io;
using io_test::Bytes;

namespace {

// int16 voxels v(i,j,k) = 3 i - 7 j + 11 k, in the requested byte order.
Bytes ramp(int nx, int ny, int nz, bool big) {
  Bytes b;
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        const uint16_t v = uint16_t(int16_t(3 * i - 7 * j + 11 * k));
        if (big)
          b.push_back(static_cast<unsigned char>(v >> 8)),
              b.push_back(static_cast<unsigned char>(v & 0xff));
        else
          b.push_back(static_cast<unsigned char>(v & 0xff)),
              b.push_back(static_cast<unsigned char>(v >> 8));
      }
  return b;
}

void check_ramp(const VolumeView& v) {
  for (int k = 0; k < v.geometry.dims[2]; ++k)
    for (int j = 0; j < v.geometry.dims[1]; ++j)
      for (int i = 0; i < v.geometry.dims[0]; ++i)
        REQUIRE(v.hu(i, j, k) == float(3 * i - 7 * j + 11 * k));
}

}  // namespace

TEST_CASE("the elastix compressed MetaImage matches an independent zlib parse") {
  AIRTREE_REQUIRE_SHARED(path, "elastix-3dct-lung/ct_small.mha");
  VolumeFile vf;
  Status st = open_volume(path, ReadOptions{}, &vf);
  REQUIRE_MESSAGE(st.ok(), st.detail);
  // Expected values: /usr/bin/python3, header split at "ElementDataFile = LOCAL\n",
  // zlib.decompress of the rest, np.frombuffer('<i2').reshape(nz, ny, nx).
  const VolumeView& v = vf.view();
  CHECK(vf.format() == "metaimage");
  CHECK(v.geometry.dims[0] == 57);
  CHECK(v.geometry.dims[1] == 78);
  CHECK(v.geometry.dims[2] == 64);
  CHECK(v.geometry.spacing[0] == 2.732);
  CHECK(v.geometry.spacing[2] == 5.0);
  CHECK(v.geometry.origin[0] == -152.461);
  CHECK(v.geometry.origin[1] == -148.986);
  CHECK(v.geometry.origin[2] == -1432.0);
  for (int i = 0; i < 9; ++i) CHECK(v.geometry.direction[i] == (i % 4 == 0 ? 1.0 : 0.0));
  CHECK(v.hu(0, 0, 0) == -1030);
  CHECK(v.hu(28, 39, 32) == -921);
  CHECK(v.hu(56, 77, 63) == -351);
  CHECK(v.hu(19, 52, 16) == -123);
  CHECK(v.hu(56, 0, 32) == -22);
  CHECK(io_test::sum_volume(v) == -99576319.0);
}

TEST_CASE("TransformMatrix lists the direction of each index axis in turn, as ITK reads it") {
  const std::string dir = airtree_test::temp_dir();
  // Axis 0 points along world y, axis 1 along -x, axis 2 along z (ITK: SetDirection(ii, TM[3ii..])).
  const std::string hdr =
      "ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = True\n"
      "TransformMatrix = 0 1 0 -1 0 0 0 0 1\nOffset = 1.5 -2 3\nElementSpacing = 0.5 0.25 2\n"
      "DimSize = 5 4 3\nElementType = MET_SHORT\nElementDataFile = LOCAL\n";
  io_test::write_file(dir + "/r.mha",
                      io_test::concat(io_test::text_bytes(hdr), ramp(5, 4, 3, true)));
  VolumeFile vf;
  Status st = read_metaimage(dir + "/r.mha", ReadOptions{}, &vf);
  REQUIRE_MESSAGE(st.ok(), st.detail);
  const VolumeGeometry& g = vf.view().geometry;
  const double expect_dir[9] = {0, -1, 0, 1, 0, 0, 0, 0, 1};  // row-major; column c = axis c
  for (int i = 0; i < 9; ++i) CHECK(g.direction[i] == expect_dir[i]);
  CHECK(g.spacing[1] == 0.25);
  CHECK(g.origin[0] == 1.5);
  const double ijk[3] = {1, 0, 0};
  double w[3];
  g.index_to_world(ijk, w);
  CHECK(w[1] == doctest::Approx(-2 + 0.5));
  CHECK(vf.view().big_endian);
  check_ramp(vf.view());
}

TEST_CASE("an mhd with a raw file, a HeaderSize and ElementSize is read") {
  const std::string dir = airtree_test::temp_dir();
  io_test::write_text(dir + "/a.mhd",
                      "NDims = 3\nDimSize = 5 4 3\nElementSize = 1 2 3\nHeaderSize = 16\n"
                      "ElementType = MET_SHORT\nElementDataFile = a.raw\n");
  io_test::write_file(dir + "/a.raw", io_test::concat(Bytes(16, 0xee), ramp(5, 4, 3, false)));
  VolumeFile vf;
  Status st = open_volume(dir + "/a.mhd", ReadOptions{}, &vf);
  REQUIRE_MESSAGE(st.ok(), st.detail);
  CHECK(vf.view().geometry.spacing[2] == 3.0);
  CHECK_FALSE(vf.view().big_endian);
  check_ramp(vf.view());
}

TEST_CASE("HeaderSize -1 takes the last bytes of the data file") {
  const std::string dir = airtree_test::temp_dir();
  io_test::write_text(dir + "/b.mhd",
                      "NDims = 3\nDimSize = 5 4 3\nHeaderSize = -1\nElementByteOrderMSB = False\n"
                      "ElementType = MET_SHORT\nElementDataFile = b.raw\n");
  io_test::write_file(dir + "/b.raw", io_test::concat(Bytes(37, 0x11), ramp(5, 4, 3, false)));
  VolumeFile vf;
  Status st = read_metaimage(dir + "/b.mhd", ReadOptions{}, &vf);
  REQUIRE_MESSAGE(st.ok(), st.detail);
  check_ramp(vf.view());
}

TEST_CASE("a compressed mha without CompressedDataSize inflates the rest of the file") {
  const std::string dir = airtree_test::temp_dir();
  const std::string hdr =
      "NDims = 3\nDimSize = 5 4 3\nCompressedData = True\nElementType = MET_SHORT\nElementDataFile "
      "= LOCAL\n";
  io_test::write_file(dir + "/c.mha", io_test::concat(io_test::text_bytes(hdr),
                                                      io_test::zlib_bytes(ramp(5, 4, 3, false))));
  VolumeFile vf;
  Status st = read_metaimage(dir + "/c.mha", ReadOptions{}, &vf);
  REQUIRE_MESSAGE(st.ok(), st.detail);
  check_ramp(vf.view());
}
