// Malformed NIfTI, MetaImage and NRRD files, each made by mutating a valid file in memory: every
// one must fail with its status code and a one-line "PATH: FORMAT: ..." message naming the
// problem.
#include <doctest/doctest.h>

#include <dirent.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <string>

#include "airtree/io/volume_file.h"
#include "io_test_helpers.h"
#include "test_util.h"

using namespace airtree;
using namespace airtree::io;
using io_test::Bytes;
using io_test::NiftiHeader;

namespace {

const std::string& dir() {
  static const std::string d = airtree_test::temp_dir();
  return d;
}

// Writes the bytes to NAME, opens it with open_volume and checks code, prefix and substring.
void expect_failure(const std::string& name, const Bytes& bytes, StatusCode code,
                    const std::string& format, const std::string& what,
                    const ReadOptions& options = ReadOptions{}) {
  const std::string path = dir() + "/" + name;
  io_test::write_file(path, bytes);
  VolumeFile vf;
  const Status st = open_volume(path, options, &vf);
  INFO(name, " -> ", st.detail);
  CHECK(st.code == code);
  CHECK(st.detail.rfind(path + ": " + format + ": ", 0) == 0);
  CHECK(st.detail.find(what) != std::string::npos);
  CHECK(st.detail.find('\n') == std::string::npos);
  CHECK(vf.format().empty());
}

Bytes nifti_file(NiftiHeader n, size_t data_bytes = 4 * 3 * 2 * 2) {
  return io_test::concat(n.h, Bytes(data_bytes, 1));
}
NiftiHeader nifti_header() { return NiftiHeader::basic(4, 3, 2, 4, 16); }

const std::string kMeta =
    "ObjectType = Image\nNDims = 3\nDimSize = 4 3 2\nElementSpacing = 1 1 1\nElementType = "
    "MET_SHORT\n";
Bytes mha(const std::string& header_lines, const Bytes& data = Bytes(48, 1)) {
  return io_test::concat(io_test::text_bytes(header_lines + "ElementDataFile = LOCAL\n"), data);
}

const std::string kNrrd = "NRRD0004\ntype: short\ndimension: 3\nsizes: 4 3 2\nendian: little\n";
Bytes nrrd(const std::string& extra, const Bytes& data = Bytes(48, 1)) {
  return io_test::concat(io_test::text_bytes(kNrrd + extra + "\n"), data);
}

}  // namespace

TEST_CASE("the valid files that the malformed ones derive from open") {
  for (const auto& [name, bytes] :
       {std::pair<std::string, Bytes>{"ok.nii", nifti_file(nifti_header())},
        {"ok.mha", mha(kMeta)},
        {"ok.nrrd", nrrd("encoding: raw\n")}}) {
    const std::string path = dir() + "/" + name;
    io_test::write_file(path, bytes);
    VolumeFile vf;
    const Status st = open_volume(path, ReadOptions{}, &vf);
    CHECK_MESSAGE(st.ok(), st.detail);
  }
}

TEST_CASE("NIfTI: truncated headers and data are reported") {
  const Bytes h = nifti_header().h;
  expect_failure("short.nii", Bytes(h.begin(), h.begin() + 100), StatusCode::kInvalidInput, "nifti",
                 "header truncated");
  expect_failure("shortdata.nii", nifti_file(nifti_header(), 47), StatusCode::kInvalidInput,
                 "nifti", "data truncated");
  Bytes gz = io_test::gzip_bytes(nifti_file(nifti_header()));
  expect_failure("shortgz.nii.gz", Bytes(gz.begin(), gz.begin() + long(gz.size() / 2)),
                 StatusCode::kInvalidInput, "nifti", "truncated");
  Bytes gzh = io_test::gzip_bytes(Bytes(h.begin(), h.begin() + 200));
  expect_failure("shorthdr.nii.gz", gzh, StatusCode::kInvalidInput, "nifti", "header truncated");
  expect_failure("empty.nii", Bytes(), StatusCode::kInvalidInput, "nifti", "header truncated");
}

TEST_CASE("NIfTI: zero, negative and overflowing dims are named") {
  NiftiHeader z = nifti_header();
  z.i16(44, 0);
  expect_failure("zero.nii", nifti_file(z), StatusCode::kInvalidInput, "nifti", "dim[2] = 0");
  NiftiHeader n = nifti_header();
  n.i16(46, -5);
  expect_failure("neg.nii", nifti_file(n), StatusCode::kInvalidInput, "nifti", "dim[3] = -5");
  NiftiHeader r = nifti_header();
  r.i16(40, 9);
  expect_failure("rank.nii", nifti_file(r), StatusCode::kInvalidInput, "nifti", "dim[0] = 9");
  NiftiHeader o = nifti_header();
  o.i16(40, 7);
  for (size_t d = 1; d <= 7; ++d) o.i16(40 + 2 * d, 32767);
  ReadOptions big;
  big.max_voxels = std::numeric_limits<uint64_t>::max();
  expect_failure("overflow.nii", nifti_file(o), StatusCode::kInvalidInput, "nifti", "overflows",
                 big);
  NiftiHeader l = nifti_header();
  l.dims(3, 32767, 32767, 32767);
  expect_failure("limit.nii", nifti_file(l), StatusCode::kLimitExceeded, "nifti",
                 "exceed the limit");
}

TEST_CASE("NIfTI: NaN and zero spacing are named") {
  NiftiHeader a = nifti_header();
  a.f32(80, std::nanf(""));
  expect_failure("nan.nii", nifti_file(a), StatusCode::kInvalidInput, "nifti", "pixdim[1] = nan");
  NiftiHeader b = nifti_header();
  b.f32(84, 0.0f);
  expect_failure("zerosp.nii", nifti_file(b), StatusCode::kInvalidInput, "nifti", "pixdim[2] = 0");
  NiftiHeader c = nifti_header();
  c.i16(254, 1);
  c.srow(0, 1, 0, 0, 0);
  c.srow(1, 0, 0, 0, 0);
  c.srow(2, 0, 0, 1, 0);
  expect_failure("zerosform.nii", nifti_file(c), StatusCode::kInvalidInput, "nifti (sform)",
                 "spacing of axis 1 = 0");
  NiftiHeader d = nifti_header();
  d.i16(254, 1);
  d.srow(0, 1, 0, 0, std::numeric_limits<float>::infinity());
  d.srow(1, 0, 1, 0, 0);
  d.srow(2, 0, 0, 1, 0);
  expect_failure("infsform.nii", nifti_file(d), StatusCode::kInvalidInput, "nifti (sform)",
                 "origin[0] = -inf");
}

TEST_CASE("NIfTI: vox_offset past the end, bad magic, sizeof_hdr and datatype are refused") {
  NiftiHeader v = nifti_header();
  v.f32(108, 100000.0f);
  expect_failure("voxoff.nii", nifti_file(v), StatusCode::kInvalidInput, "nifti",
                 "vox_offset = 100000 is past the end");
  NiftiHeader w = nifti_header();
  w.f32(108, 100.0f);
  expect_failure("voxin.nii", nifti_file(w), StatusCode::kInvalidInput, "nifti",
                 "vox_offset = 100 lies inside the header");
  NiftiHeader m = nifti_header();
  std::memcpy(m.h.data() + 344, "xyz\0", 4);
  expect_failure("magic.nii", nifti_file(m), StatusCode::kInvalidInput, "nifti", "magic 'xyz'");
  NiftiHeader s = nifti_header();
  s.i32(0, 350);
  expect_failure("sizeof.nii", nifti_file(s), StatusCode::kInvalidInput, "nifti",
                 "sizeof_hdr = 350");
  NiftiHeader t = nifti_header();
  t.i16(70, 1234);
  expect_failure("dtype.nii", nifti_file(t), StatusCode::kUnsupported, "nifti", "datatype = 1234");
}

TEST_CASE("NIfTI: a gzip stream that inflates past its declared size is refused") {
  expect_failure("long.nii.gz", io_test::gzip_bytes(nifti_file(nifti_header(), 48 + 1)),
                 StatusCode::kInvalidInput, "nifti", "inflates past its declared size");
  Bytes corrupt = io_test::gzip_bytes(nifti_file(nifti_header()));
  for (size_t i = 20; i < corrupt.size() - 8; ++i) corrupt[i] ^= 0x5a;
  expect_failure("corrupt.nii.gz", corrupt, StatusCode::kInvalidInput, "nifti", "");
}

TEST_CASE("MetaImage: a missing data file is named with the system's reason") {
  expect_failure("missing.mhd", io_test::text_bytes(kMeta + "ElementDataFile = x.raw\n"),
                 StatusCode::kIoError, "metaimage",
                 "ElementDataFile 'x.raw' cannot be opened: No such file");
}

TEST_CASE("MetaImage: bad dims, spacing and truncation are named") {
  expect_failure("negdim.mha", mha("NDims = 3\nDimSize = 4 3 -5\nElementType = MET_SHORT\n"),
                 StatusCode::kInvalidInput, "metaimage", "DimSize[2] = -5");
  expect_failure("zerodim.mha", mha("NDims = 3\nDimSize = 0 3 2\nElementType = MET_SHORT\n"),
                 StatusCode::kInvalidInput, "metaimage", "DimSize[0] = 0");
  expect_failure(
      "ovf.mha",
      mha("NDims = 3\nDimSize = 4294967296 4294967296 4294967296\nElementType = MET_SHORT\n"),
      StatusCode::kInvalidInput, "metaimage", "overflow");
  expect_failure("nansp.mha", mha(kMeta + "ElementSpacing = nan 1 1\n"), StatusCode::kInvalidInput,
                 "metaimage", "ElementSpacing = 'nan 1 1'");
  expect_failure("zerosp.mha", mha(kMeta + "ElementSpacing = 1 0 1\n"), StatusCode::kInvalidInput,
                 "metaimage", "ElementSpacing[1] = 0");
  expect_failure("shortdata.mha", mha(kMeta, Bytes(47, 1)), StatusCode::kInvalidInput, "metaimage",
                 "data truncated");
  expect_failure("nofile.mha", io_test::text_bytes(kMeta), StatusCode::kInvalidInput, "metaimage",
                 "no ElementDataFile");
  expect_failure("chan.mha", mha(kMeta + "ElementNumberOfChannels = 3\n"), StatusCode::kUnsupported,
                 "metaimage", "ElementNumberOfChannels = '3'");
  expect_failure("ndims.mha", mha("NDims = 2\nDimSize = 4 3\nElementType = MET_SHORT\n"),
                 StatusCode::kUnsupported, "metaimage", "NDims = '2'");
  expect_failure("type.mha", mha("NDims = 3\nDimSize = 4 3 2\nElementType = MET_LONG_LONG\n"),
                 StatusCode::kUnsupported, "metaimage", "ElementType = 'MET_LONG_LONG'");
  expect_failure("singular.mha", mha(kMeta + "TransformMatrix = 1 0 0 1 0 0 0 0 1\n"),
                 StatusCode::kInvalidInput, "metaimage (TransformMatrix)", "singular");
}

TEST_CASE("MetaImage: compressed data past the declared size or past the file are refused") {
  expect_failure("long.mha",
                 mha(kMeta + "CompressedData = True\n", io_test::zlib_bytes(Bytes(49, 1))),
                 StatusCode::kInvalidInput, "metaimage", "inflates past its declared size");
  const Bytes z = io_test::zlib_bytes(Bytes(48, 1));
  expect_failure("cds.mha",
                 mha(kMeta + "CompressedData = True\nCompressedDataSize = " +
                         std::to_string(z.size() + 10) + "\n",
                     z),
                 StatusCode::kInvalidInput, "metaimage", "truncated");
  expect_failure("shortz.mha",
                 mha(kMeta + "CompressedData = True\n", Bytes(z.begin(), z.end() - 6)),
                 StatusCode::kInvalidInput, "metaimage", "truncated");
}

TEST_CASE("NRRD: bad magic, bad encoding and truncated headers are refused") {
  expect_failure("magic.nrrd", io_test::text_bytes("NRRX0004\ntype: short\n\n"),
                 StatusCode::kInvalidInput, "nrrd", "bad magic 'NRRX0004'");
  expect_failure("enc.nrrd", nrrd("encoding: bzip2\n"), StatusCode::kUnsupported, "nrrd",
                 "encoding 'bzip2' is not supported");
  expect_failure("enc2.nrrd", nrrd("encoding: hex\n"), StatusCode::kUnsupported, "nrrd",
                 "encoding 'hex'");
  expect_failure("nohdr.nrrd", io_test::text_bytes(kNrrd), StatusCode::kInvalidInput, "nrrd",
                 "header truncated");
  expect_failure("noend.nrrd",
                 io_test::text_bytes("NRRD0004\ntype: short\ndimension: 3\nsizes: 4 3 2\n\n"),
                 StatusCode::kInvalidInput, "nrrd", "endian is missing");
}

TEST_CASE("NRRD: bad sizes, spacings and data are named") {
  expect_failure(
      "zero.nrrd",
      io_test::text_bytes("NRRD0004\ntype: short\ndimension: 3\nsizes: 4 0 2\nendian: little\n\n"),
      StatusCode::kInvalidInput, "nrrd", "sizes[1] = 0");
  expect_failure("nansp.nrrd", nrrd("spacings: nan 1 1\n"), StatusCode::kInvalidInput, "nrrd",
                 "spacings[0] = 'nan'");
  expect_failure("zerodir.nrrd", nrrd("space: LPS\nspace directions: (1,0,0) (0,0,0) (0,0,1)\n"),
                 StatusCode::kInvalidInput, "nrrd (space directions)", "spacing of axis 1 = 0");
  expect_failure("short.nrrd", nrrd("encoding: raw\n", Bytes(47, 1)), StatusCode::kInvalidInput,
                 "nrrd", "data truncated");
  expect_failure("skip.nrrd", nrrd("byte skip: 1000\n"), StatusCode::kInvalidInput, "nrrd",
                 "byte skip: 1000 is past the end");
  expect_failure("long.nrrd", nrrd("encoding: gzip\n", io_test::gzip_bytes(Bytes(50, 1))),
                 StatusCode::kInvalidInput, "nrrd", "inflates past its declared size");
  expect_failure("detached.nhdr", io_test::text_bytes(kNrrd + "data file: nope.raw\n"),
                 StatusCode::kIoError, "nrrd", "data file 'nope.raw' cannot be opened");
  expect_failure("space.nrrd", nrrd("space: scanner-xyz\n"), StatusCode::kUnsupported, "nrrd",
                 "space: 'scanner-xyz'");
}

TEST_CASE("every committed fuzz seed is a valid file, so that fuzzing starts deep in the parser") {
  for (const char* reader : {"nifti", "metaimage", "nrrd"}) {
    const std::string seeds = std::string(AIRTREE_FUZZ_DIR) + "/corpus/" + reader;
    DIR* d = opendir(seeds.c_str());
    REQUIRE(d != nullptr);
    int n = 0;
    while (dirent* e = readdir(d)) {
      if (e->d_name[0] == '.') continue;
      VolumeFile vf;
      const Status st = open_volume(seeds + "/" + e->d_name, ReadOptions{}, &vf);
      CHECK_MESSAGE(st.ok(), st.detail);
      CHECK(vf.format() == reader);
      ++n;
    }
    closedir(d);
    CHECK(n >= 3);
  }
}

TEST_CASE("files without a known extension are recognised by their content") {
  const struct {
    const char* name;
    Bytes bytes;
    const char* format;
  } cases[] = {{"sniff_a", nifti_file(nifti_header()), "nifti"},
               {"sniff_b", io_test::gzip_bytes(nifti_file(nifti_header())), "nifti"},
               {"sniff_c", mha(kMeta), "metaimage"},
               {"sniff_d", nrrd("encoding: raw\n"), "nrrd"}};
  for (const auto& c : cases) {
    const std::string path = dir() + "/" + c.name;
    io_test::write_file(path, c.bytes);
    VolumeFile vf;
    const Status st = open_volume(path, ReadOptions{}, &vf);
    CHECK_MESSAGE(st.ok(), st.detail);
    CHECK(vf.format() == c.format);
  }
  io_test::write_text(dir() + "/sniff_e", "hello, world");
  VolumeFile vf;
  const Status st = open_volume(dir() + "/sniff_e", ReadOptions{}, &vf);
  CHECK(st.code == StatusCode::kUnsupported);
  CHECK(st.detail.find("unknown format") != std::string::npos);
}
