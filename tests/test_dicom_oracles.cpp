// DICOM transfer syntaxes against independent encoders and decoders:
//  - dcmtk (dcmcjpeg, dcmcrle, dcmconv) re-encodes the first 10 slices of LIDC-IDRI-0001 into
//    JPEG Lossless (SV1 and process 14 with each predictor, several fragments per frame, an empty
//    offset table), RLE, Big Endian, Deflated and Implicit VR; each must read voxel-identical to
//    the uncompressed files, with the same geometry. A point transform (lossy by design) is
//    compared with dcmtk's own decoder (dcmdjpeg).
//  - pydicom builds a multi-frame Enhanced CT (native and RLE) from the same slices, frames
//    shuffled; it must read to the same volume and geometry, also once dcmcjpeg has compressed
//    it (with an offset table; with several fragments per frame and none).
//  - pydicom's test files (RLE, Big Endian, Deflated, multi-frame 32-bit RTDOSE) and GDCM's JPEG
//    Lossless encodings of them decode frame by frame to pydicom's values.
// A missing tool or data set skips its case with a message (tools/deps.sh installs them in CI).
#include <doctest/doctest.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "../io/src/dicom_parse.h"
#include "../io/src/dicom_pixels.h"
#include "airtree/io/dicom.h"
#include "airtree/io/volume_file.h"
#include "test_util.h"

using airtree::Status;
using airtree::io::ReadOptions;
using airtree::io::VolumeFile;
namespace dd = airtree::io::dicom_detail;

namespace {

constexpr const char* kPython = "/usr/bin/python3";
constexpr int kSubset = 10;
const std::string kTests = std::string(AIRTREE_FUZZ_DIR) + "/../tests";

bool have(const std::string& tool) {
  return std::system(("command -v " + tool + " >/dev/null 2>&1").c_str()) == 0;
}
bool have_pydicom() {
  return std::system((std::string(kPython) + " -c 'import pydicom, numpy' 2>/dev/null").c_str()) ==
         0;
}
bool have_gdcm() {
  return std::system((std::string(kPython) + " -c 'import gdcm' 2>/dev/null").c_str()) == 0;
}
int run(const std::string& cmd) { return std::system((cmd + " >/dev/null 2>&1").c_str()); }

std::string lidc_dir() { return airtree_test::shared_data("lidc-idri-0001/dicom"); }
bool readable(const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (f) std::fclose(f);
  return f != nullptr;
}
bool have_lidc() { return readable(lidc_dir() + "/1-001.dcm"); }

std::vector<std::string> subset_names() {
  std::vector<std::string> n;
  for (int i = 1; i <= kSubset; ++i) {
    char b[32];
    std::snprintf(b, sizeof b, "1-%03d.dcm", i);
    n.push_back(b);
  }
  return n;
}

std::vector<std::string> subset_files() {
  std::vector<std::string> f;
  for (const std::string& n : subset_names()) f.push_back(lidc_dir() + "/" + n);
  return f;
}

// Runs `tool ARGS in out` on each subset file into a new folder; returns the folder.
std::string convert(const std::string& tool_and_args) {
  const std::string dir = airtree_test::temp_dir();
  for (const std::string& n : subset_names())
    REQUIRE(run(tool_and_args + " " + lidc_dir() + "/" + n + " " + dir + "/" + n) == 0);
  return dir;
}

// Same geometry, type, rescale and every stored voxel.
void check_identical(const VolumeFile& a, const VolumeFile& b) {
  const auto& va = a.view();
  const auto& vb = b.view();
  for (int i = 0; i < 3; ++i) {
    CHECK(va.geometry.dims[i] == vb.geometry.dims[i]);
    CHECK(va.geometry.spacing[i] == doctest::Approx(vb.geometry.spacing[i]).epsilon(1e-12));
    CHECK(va.geometry.origin[i] == doctest::Approx(vb.geometry.origin[i]).epsilon(1e-12));
  }
  for (int i = 0; i < 9; ++i)
    CHECK(va.geometry.direction[i] == doctest::Approx(vb.geometry.direction[i]));
  CHECK(va.type == vb.type);
  CHECK(va.slope == vb.slope);
  CHECK(va.intercept == vb.intercept);
  CHECK(va.big_endian == vb.big_endian);
  const size_t slice =
      size_t(va.geometry.dims[0] * va.geometry.dims[1]) * airtree::voxel_type_size(va.type);
  int64_t differing = 0;
  for (int64_t k = 0; k < va.geometry.dims[2] && k < vb.geometry.dims[2]; ++k)
    differing += std::memcmp(va.slices[k], vb.slices[k], slice) != 0;
  CHECK(differing == 0);
}

std::string selected_syntax(const std::string& dir) {
  airtree::io::DicomSummary s;
  const Status st = airtree::io::describe_dicom(dir, ReadOptions{}, &s);
  REQUIRE_MESSAGE(st.ok(), st.detail);
  for (const auto& x : s.series)
    if (x.selected) return x.transfer_syntax_uid;
  return "";
}

}  // namespace

TEST_CASE("dcmtk re-encodings of LIDC slices read voxel-identical to the uncompressed files") {
  if (!have_lidc()) {
    MESSAGE("skipped: " << lidc_dir() << " not found");
    return;
  }
  if (!have("dcmcjpeg") || !have("dcmcrle") || !have("dcmconv")) {
    MESSAGE("skipped: dcmtk (dcmcjpeg, dcmcrle, dcmconv) not installed");
    return;
  }
  VolumeFile ref;
  Status st = airtree::io::read_dicom_files(subset_files(), ReadOptions{}, &ref);
  REQUIRE_MESSAGE(st.ok(), st.detail);
  struct Variant {
    std::string command, uid;
  };
  std::vector<Variant> variants = {
      {"dcmcjpeg +e1", "1.2.840.10008.1.2.4.70"},
      {"dcmcjpeg +e1 +fs 8 -ot", "1.2.840.10008.1.2.4.70"},  // 8 KB fragments, no offset table
      {"dcmcrle", "1.2.840.10008.1.2.5"},
      {"dcmcrle +fs 16", "1.2.840.10008.1.2.5"},
      {"dcmconv +tb", "1.2.840.10008.1.2.2"},
      {"dcmconv +td", "1.2.840.10008.1.2.1.99"},
      {"dcmconv +ti", "1.2.840.10008.1.2"},
  };
  for (int sv = 1; sv <= 7; ++sv)
    variants.push_back({"dcmcjpeg +el +sv " + std::to_string(sv), "1.2.840.10008.1.2.4.57"});
  for (const Variant& v : variants) {
    CAPTURE(v.command);
    const std::string dir = convert(v.command);
    CHECK(selected_syntax(dir) == v.uid);
    for (int threads : {1, 2}) {
      ReadOptions opt;
      opt.threads = threads;
      VolumeFile got;
      st = airtree::io::read_dicom_folder(dir, opt, &got);
      REQUIRE_MESSAGE(st.ok(), st.detail);
      check_identical(got, ref);
    }
  }
  // A point transform drops low bits: dcmtk's decoder is the oracle.
  const std::string pt = convert("dcmcjpeg +el +sv 5 +pt 3");
  const std::string pt_ref = airtree_test::temp_dir();
  for (const std::string& n : subset_names())
    REQUIRE(run("dcmdjpeg " + pt + "/" + n + " " + pt_ref + "/" + n) == 0);
  VolumeFile a, b;
  st = airtree::io::read_dicom_folder(pt, ReadOptions{}, &a);
  REQUIRE_MESSAGE(st.ok(), st.detail);
  st = airtree::io::read_dicom_folder(pt_ref, ReadOptions{}, &b);
  REQUIRE_MESSAGE(st.ok(), st.detail);
  check_identical(a, b);
}

TEST_CASE("an Enhanced CT built by pydicom from LIDC slices reads like the single-frame files") {
  if (!have_lidc() || !have_pydicom()) {
    MESSAGE("skipped: LIDC data or pydicom missing");
    return;
  }
  VolumeFile ref;
  Status st = airtree::io::read_dicom_files(subset_files(), ReadOptions{}, &ref);
  REQUIRE_MESSAGE(st.ok(), st.detail);
  // Frames in a shuffled order: the reader sorts them by position.
  std::vector<std::string> files = subset_files();
  std::vector<std::string> shuffled;
  for (size_t i = 0; i < files.size(); ++i) shuffled.push_back(files[(i * 7) % files.size()]);
  std::string list;
  for (const std::string& f : shuffled) list += " " + f;
  for (const char* flag : {"", " --rle"}) {
    CAPTURE(flag);
    const std::string dir = airtree_test::temp_dir();
    const std::string out = dir + "/enhanced.dcm";
    REQUIRE(run(std::string(kPython) + " " + kTests + "/make_enhanced_ct.py " + out + flag +
                list) == 0);
    VolumeFile got;
    st = airtree::io::read_dicom_files({out}, ReadOptions{}, &got);
    REQUIRE_MESSAGE(st.ok(), st.detail);
    check_identical(got, ref);
    airtree::io::DicomSummary sum;
    REQUIRE(airtree::io::describe_dicom(dir, ReadOptions{}, &sum).ok());
    REQUIRE(sum.series.size() == 1);
    CHECK(sum.series[0].file_count == 1);
    CHECK(sum.series[0].frame_count == uint64_t(kSubset));
    CHECK(sum.series[0].description == "enhanced from single-frame");
    CHECK(sum.series[0].manufacturer == "GE MEDICAL SYSTEMS");
    if (*flag || !have("dcmcjpeg")) continue;
    // dcmcjpeg on the multi-frame object: with a Basic Offset Table, and with 8 KB fragments and
    // no table (frames found by their SOI markers).
    for (const char* opts : {"+e1", "+e1 +fs 8 -ot", "+el +sv 4 +fs 8"}) {
      CAPTURE(opts);
      const std::string jpeg = dir + "/enhanced_jpeg.dcm";
      REQUIRE(run(std::string("dcmcjpeg ") + opts + " " + out + " " + jpeg) == 0);
      VolumeFile j;
      st = airtree::io::read_dicom_files({jpeg}, ReadOptions{}, &j);
      REQUIRE_MESSAGE(st.ok(), st.detail);
      check_identical(j, ref);
    }
  }
}

namespace {

// Decodes every frame of one file with the reader's decoders (no series geometry: some of
// pydicom's files are not volumes) and compares with dicom_oracle.py's values.
void check_against_pydicom(const std::string& path) {
  CAPTURE(path);
  const std::string out = airtree_test::temp_dir() + "/values";
  REQUIRE(run(std::string(kPython) + " " + kTests + "/dicom_oracle.py " + path + " " + out) == 0);
  std::FILE* f = std::fopen(out.c_str(), "rb");
  REQUIRE(f != nullptr);
  unsigned rows = 0, cols = 0, frames = 0;
  REQUIRE(std::fscanf(f, "%u %u %u", &rows, &cols, &frames) == 3);
  std::fgetc(f);
  std::vector<int32_t> want(size_t(rows) * cols * frames);
  REQUIRE(std::fread(want.data(), 4, want.size(), f) == want.size());
  std::fclose(f);

  dd::DicomFile file;
  file.path = path;
  REQUIRE(airtree::io::MappedFile::map_file(path, &file.map).ok());
  std::vector<unsigned char> inflated;
  Status st = dd::parse_dicom_header(file.map.data(), file.map.size(), path, uint64_t(1) << 30,
                                     &inflated, &file.h);
  REQUIRE_MESSAGE(st.ok(), st.detail);
  if (file.h.encapsulated)
    REQUIRE(dd::frame_fragments(file.h, file.map.data(), &file.ranges, path).ok());
  CHECK(file.h.rows == rows);
  CHECK(file.h.columns == cols);
  CHECK(file.h.frames == int64_t(frames));
  const unsigned bytes = file.h.bits_allocated / 8;
  const bool sign = file.h.pixel_representation == 1;
  const size_t slice = size_t(rows) * cols * bytes;
  std::vector<unsigned char> px(slice);
  dd::DecodeScratch scratch;
  int64_t differing = 0;
  for (unsigned k = 0; k < frames; ++k) {
    st = dd::decode_frame(file, 0, k, px.data(), slice, ReadOptions{}, &scratch);
    REQUIRE_MESSAGE(st.ok(), st.detail);
    for (size_t i = 0; i < size_t(rows) * cols; ++i) {
      int64_t v = 0;
      if (bytes == 1) v = sign ? int8_t(px[i]) : px[i];
      if (bytes == 2) {
        uint16_t u;
        std::memcpy(&u, &px[2 * i], 2);
        v = sign ? int16_t(u) : u;
      }
      if (bytes == 4) {
        uint32_t u;
        std::memcpy(&u, &px[4 * i], 4);
        v = sign ? int64_t(int32_t(u)) : int64_t(u);
      }
      differing += v != int64_t(want[size_t(k) * rows * cols + i]);
    }
  }
  CHECK(differing == 0);
}

}  // namespace

TEST_CASE("pydicom's test files and GDCM's JPEG Lossless encodings decode to pydicom's values") {
  const std::string t = "/usr/lib/python3/dist-packages/pydicom/data/test_files/";
  if (!have_pydicom() || !readable(t + "MR_small_RLE.dcm")) {
    MESSAGE("skipped: python3-pydicom (and its test files) not installed");
    return;
  }
  for (const char* name : {"MR_small_RLE.dcm", "MR_small_bigendian.dcm", "image_dfl.dcm",
                           "rtdose_rle.dcm", "rtdose_rle_1frame.dcm", "rtdose_expb.dcm",
                           "CT_small.dcm", "MR_small_implicit.dcm", "MR_small_expb.dcm"})
    check_against_pydicom(t + name);
  if (!have_gdcm()) {
    MESSAGE("skipped the GDCM encodings: python3-gdcm not installed");
    return;
  }
  const std::string dir = airtree_test::temp_dir();
  for (const char* name : {"CT_small.dcm", "MR_small.dcm"})
    for (const char* ts : {"57", "70"}) {
      const std::string out = dir + "/" + ts + "_" + name;
      REQUIRE(run(std::string(kPython) + " " + kTests + "/gdcm_jpeg_lossless.py " + t + name + " " +
                  out + " " + ts) == 0);
      check_against_pydicom(out);
    }
}
