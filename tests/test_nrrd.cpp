// NRRD reader: the real gzip NRRD (values from a hand-written numpy + gzip parser), and headers
// written here: detached .nhdr, RAS space, big endian, byte skip -1, line skip, type aliases.
#include <doctest/doctest.h>

#include <string>

#include "airtree/io/volume_file.h"
#include "io_test_helpers.h"
#include "test_util.h"

using namespace airtree;
using namespace airtree::io;
using io_test::Bytes;

namespace {

Bytes ramp_u16(int nx, int ny, int nz, bool big) {
  Bytes b;
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        const uint16_t v = uint16_t(i + 20 * j + 400 * k);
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
        REQUIRE(v.hu(i, j, k) == float(i + 20 * j + 400 * k));
}

}  // namespace

TEST_CASE("the COPDGene gzip NRRD matches an independent gzip parse") {
  AIRTREE_REQUIRE_SHARED(path, "copdgene-10002k/ct-64.nrrd");
  VolumeFile vf;
  Status st = open_volume(path, ReadOptions{}, &vf);
  REQUIRE_MESSAGE(st.ok(), st.detail);
  // Expected values: /usr/bin/python3, header split at the first blank line, gzip.decompress,
  // np.frombuffer('<i2').reshape(nz, ny, nx); spacing = norms of the space directions.
  const VolumeView& v = vf.view();
  CHECK(vf.format() == "nrrd");
  CHECK(v.geometry.dims[0] == 64);
  CHECK(v.geometry.dims[1] == 64);
  CHECK(v.geometry.dims[2] == 79);
  CHECK(v.geometry.spacing[0] == doctest::Approx(4.171872).epsilon(1e-12));
  CHECK(v.geometry.spacing[2] == doctest::Approx(3.9873417721518987).epsilon(1e-12));
  CHECK(v.geometry.origin[0] == doctest::Approx(-128.413806).epsilon(1e-12));
  CHECK(v.geometry.origin[1] == doctest::Approx(-264.41380599999997).epsilon(1e-12));
  CHECK(v.geometry.origin[2] == doctest::Approx(-360.25632911392404).epsilon(1e-12));
  for (int i = 0; i < 9; ++i) CHECK(v.geometry.direction[i] == (i % 4 == 0 ? 1.0 : 0.0));
  CHECK(v.hu(0, 0, 0) == -998);
  CHECK(v.hu(32, 32, 39) == -109);
  CHECK(v.hu(63, 63, 78) == -887);
  CHECK(v.hu(21, 42, 19) == -930);
  CHECK(v.hu(63, 0, 39) == -1000);
  CHECK(io_test::sum_volume(v) == -150669474.0);
}

TEST_CASE(
    "a detached RAS header with big-endian data, line skip and byte skip is converted to LPS") {
  const std::string dir = airtree_test::temp_dir();
  io_test::write_text(
      dir + "/d.nhdr",
      "NRRD0005\n# comment\ntype: unsigned short int\ndimension: 3\n"
      "space: right-anterior-superior\nsizes: 5 4 3\n"
      "space directions: (0,2,0) (-1.5, 0, 0) (0,0,3)\nspace origin: (10,20,30)\n"
      "kinds: domain domain domain\nendian: big\nencoding: raw\nline skip: 2\nbyte skip: 3\n"
      "units:=mm\ndata file: d.raw\n");
  io_test::write_file(dir + "/d.raw", io_test::concat(io_test::text_bytes("junk line\nmore\nabc"),
                                                      ramp_u16(5, 4, 3, true)));
  VolumeFile vf;
  Status st = read_nrrd(dir + "/d.nhdr", ReadOptions{}, &vf);
  REQUIRE_MESSAGE(st.ok(), st.detail);
  const VolumeGeometry& g = vf.view().geometry;
  // RAS -> LPS negates x and y: axis 0 = (0,-2,0), axis 1 = (1.5,0,0), origin (-10,-20,30).
  const double d[9] = {0, 1, 0, -1, 0, 0, 0, 0, 1};
  for (int i = 0; i < 9; ++i) CHECK(g.direction[i] == d[i]);
  CHECK(g.spacing[0] == 2.0);
  CHECK(g.spacing[1] == 1.5);
  CHECK(g.origin[0] == -10.0);
  CHECK(g.origin[1] == -20.0);
  CHECK(g.origin[2] == 30.0);
  check_ramp(vf.view());
}

TEST_CASE("byte skip -1 reads the last bytes and spacings apply without a space") {
  const std::string dir = airtree_test::temp_dir();
  const std::string hdr =
      "NRRD0004\ntype: uint16\ndimension: 3\nsizes: 5 4 3\nspacings: 0.5 0.75 2\n"
      "endian: little\nencoding: raw\nbyte skip: -1\n\n";
  io_test::write_file(dir + "/e.nrrd",
                      io_test::concat(io_test::concat(io_test::text_bytes(hdr), Bytes(9, 0)),
                                      ramp_u16(5, 4, 3, false)));
  VolumeFile vf;
  Status st = open_volume(dir + "/e.nrrd", ReadOptions{}, &vf);
  REQUIRE_MESSAGE(st.ok(), st.detail);
  CHECK(vf.view().geometry.spacing[1] == 0.75);
  for (int i = 0; i < 9; ++i) CHECK(vf.view().geometry.direction[i] == (i % 4 == 0 ? 1.0 : 0.0));
  check_ramp(vf.view());
}

TEST_CASE("gzip encoding with a byte skip in the inflated stream") {
  const std::string dir = airtree_test::temp_dir();
  const std::string hdr =
      "NRRD0004\r\ntype: ushort\r\ndimension: 3\r\nsizes: 5 4 3\r\nendian: little\r\n"
      "encoding: gz\r\nbyte skip: 4\r\nspace: LPS\r\nspace directions: (1,0,0) (0,1,0) "
      "(0,0,1)\r\n\r\n";
  io_test::write_file(
      dir + "/f.nrrd",
      io_test::concat(io_test::text_bytes(hdr),
                      io_test::gzip_bytes(io_test::concat(Bytes(4, 0), ramp_u16(5, 4, 3, false)))));
  VolumeFile vf;
  Status st = read_nrrd(dir + "/f.nrrd", ReadOptions{}, &vf);
  REQUIRE_MESSAGE(st.ok(), st.detail);
  check_ramp(vf.view());
}

TEST_CASE("every NRRD type alias of the eight voxel types is accepted") {
  const std::string dir = airtree_test::temp_dir();
  const struct {
    const char* name;
    VoxelType type;
  } aliases[] = {{"signed char", VoxelType::kI8}, {"int8_t", VoxelType::kI8},
                 {"uchar", VoxelType::kU8},       {"uint8", VoxelType::kU8},
                 {"short int", VoxelType::kI16},  {"signed short int", VoxelType::kI16},
                 {"int16_t", VoxelType::kI16},    {"unsigned short", VoxelType::kU16},
                 {"int", VoxelType::kI32},        {"signed int", VoxelType::kI32},
                 {"uint32_t", VoxelType::kU32},   {"unsigned int", VoxelType::kU32},
                 {"float", VoxelType::kF32},      {"double", VoxelType::kF64}};
  for (const auto& a : aliases) {
    const size_t bytes = 2 * 2 * 2 * voxel_type_size(a.type);
    const std::string hdr = std::string("NRRD0004\ntype: ") + a.name +
                            "\ndimension: 3\nsizes: 2 2 2\nendian: little\nencoding: raw\n\n";
    io_test::write_file(dir + "/t.nrrd",
                        io_test::concat(io_test::text_bytes(hdr), Bytes(bytes, 0)));
    VolumeFile vf;
    Status st = read_nrrd(dir + "/t.nrrd", ReadOptions{}, &vf);
    CHECK_MESSAGE(st.ok(), a.name, ": ", st.detail);
    CHECK(vf.view().type == a.type);
  }
}
