// DICOM series reader: the real LIDC-IDRI-0001 series against values computed independently with
// pydicom + numpy, files written by pydicom (the fuzz seeds), synthetic series written here
// (Explicit and Implicit VR Little Endian, with sequences, private UN elements, signed and
// unsigned pixels, rescale, an oblique orientation), and malformed series, each with its message.
#include <doctest/doctest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <map>
#include <string>
#include <vector>

#include "airtree/io/dicom.h"
#include "airtree/io/volume_file.h"
#include "test_util.h"

using airtree::Status;
using airtree::StatusCode;
using airtree::VoxelType;
using airtree::io::read_dicom_files;
using airtree::io::read_dicom_folder;
using airtree::io::ReadOptions;
using airtree::io::VolumeFile;

namespace {

constexpr const char* kImplicit = "1.2.840.10008.1.2";
constexpr const char* kExplicit = "1.2.840.10008.1.2.1";

// ---- a tiny DICOM Part 10 writer (PS3.10 §7, PS3.5 §7), independent of the reader ----

struct SliceSpec {
  std::string ts = kExplicit;
  uint16_t rows = 6, columns = 5, bits = 16, pixel_rep = 1;
  double position[3] = {0, 0, 0};
  double orientation[6] = {1, 0, 0, 0, 1, 0};
  double pixel_spacing[2] = {0.5, 0.75};  // row spacing, column spacing
  std::string slope = "1", intercept = "0";
  std::string series = "1.2.826.0.1.3680043.2.1143.1";
  std::vector<uint8_t> pixels;  // raw little-endian bytes; empty: none written
  bool with_sequences = true;   // nested SQ/items of undefined length and a private UN element
  std::string photometric = "MONOCHROME2";
  std::string frames;        // Number of Frames, written when not empty
  bool omit_pixels = false;  // no Pixel Data element at all
  std::string image_type;    // Image Type (0008,0008), written when not empty
};

struct Written {
  std::vector<uint8_t> bytes;
  std::map<uint32_t, size_t> offset;  // tag -> offset of its element header
};

class Writer {
 public:
  explicit Writer(bool explicit_vr) : ex_(explicit_vr) {}
  std::vector<uint8_t> b;

  void u16(uint32_t v) { b.push_back(uint8_t(v)), b.push_back(uint8_t(v >> 8)); }
  void u32(uint32_t v) { u16(v & 0xFFFF), u16(v >> 16); }
  void tag(uint16_t g, uint16_t e) { u16(g), u16(e); }
  static bool long_vr(const std::string& vr) {
    for (const char* l :
         {"OB", "OW", "SQ", "UN", "UT", "OF", "UC", "UR", "OD", "OL", "OV", "SV", "UV"})
      if (vr == l) return true;
    return false;
  }
  void header(uint16_t g, uint16_t e, const std::string& vr, uint32_t len, bool explicit_vr) {
    tag(g, e);
    if (!explicit_vr) return u32(len);
    b.push_back(uint8_t(vr[0])), b.push_back(uint8_t(vr[1]));
    if (long_vr(vr))
      u16(0), u32(len);
    else
      u16(len);
  }
  void raw(uint16_t g, uint16_t e, const std::string& vr, const std::vector<uint8_t>& v) {
    header(g, e, vr, uint32_t(v.size()), ex_);
    b.insert(b.end(), v.begin(), v.end());
  }
  void str(uint16_t g, uint16_t e, const std::string& vr, std::string s) {
    if (s.size() % 2) s += (vr == "UI" ? '\0' : ' ');
    raw(g, e, vr, std::vector<uint8_t>(s.begin(), s.end()));
  }
  void us(uint16_t g, uint16_t e, uint16_t v) { raw(g, e, "US", {uint8_t(v), uint8_t(v >> 8)}); }
  void item_start() { tag(0xFFFE, 0xE000), u32(0xFFFFFFFFu); }
  void item_end() { tag(0xFFFE, 0xE00D), u32(0); }
  void seq_end() { tag(0xFFFE, 0xE0DD), u32(0); }

 private:
  bool ex_;
};

std::string ds(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

Written make_dicom(const SliceSpec& s) {
  const bool ex = s.ts != kImplicit;
  Written w;
  Writer meta(true);
  meta.raw(0x0002, 0x0001, "OB", {0, 1});
  meta.str(0x0002, 0x0002, "UI", "1.2.840.10008.5.1.4.1.1.2");
  meta.str(0x0002, 0x0003, "UI", "1.2.3.4.5.6.7");
  meta.str(0x0002, 0x0010, "UI", s.ts);
  Writer head(true);
  head.b.assign(128, 0);
  for (char ch : std::string("DICM")) head.b.push_back(uint8_t(ch));
  head.raw(0x0002, 0x0000, "UL",
           {uint8_t(meta.b.size()), uint8_t(meta.b.size() >> 8), uint8_t(meta.b.size() >> 16), 0});
  w.bytes = head.b;
  w.bytes.insert(w.bytes.end(), meta.b.begin(), meta.b.end());

  Writer d(ex);
  const auto mark = [&](uint16_t g, uint16_t e) {
    w.offset[(uint32_t(g) << 16) | e] = w.bytes.size() + d.b.size();
  };
  if (!s.image_type.empty()) d.str(0x0008, 0x0008, "CS", s.image_type);
  mark(0x0008, 0x0016);
  d.str(0x0008, 0x0016, "UI", "1.2.840.10008.5.1.4.1.1.2");
  mark(0x0008, 0x0060);
  d.str(0x0008, 0x0060, "CS", "CT");
  if (s.with_sequences) {
    // Referenced Image Sequence, undefined length, holding an undefined-length item (with a nested
    // defined-length sequence whose item carries a decoy Rows) and a defined-length item.
    d.header(0x0008, 0x1140, "SQ", 0xFFFFFFFFu, ex);
    d.item_start();
    d.str(0x0008, 0x1150, "UI", "1.2.840.10008.5.1.4.1.1.2");
    Writer inner(ex);
    inner.us(0x0028, 0x0010, 999);  // must not be taken as the image's Rows
    Writer item(ex);
    item.tag(0xFFFE, 0xE000), item.u32(uint32_t(inner.b.size()));
    item.b.insert(item.b.end(), inner.b.begin(), inner.b.end());
    d.header(0x0008, 0x9215, "SQ", uint32_t(item.b.size()), ex);
    d.b.insert(d.b.end(), item.b.begin(), item.b.end());
    d.item_end();
    d.tag(0xFFFE, 0xE000), d.u32(4);
    d.tag(0x0000, 0x0000);
    d.seq_end();
    // A private element of VR UN and undefined length: its items are Implicit VR (PS3.5 §6.2.2).
    d.str(0x0009, 0x0010, "LO", "AIRTREE TEST");
    d.header(0x0009, 0x1001, "UN", 0xFFFFFFFFu, ex);
    d.item_start();
    d.header(0x0028, 0x0011, "", 2, false), d.u16(777);
    d.item_end();
    d.seq_end();
  }
  d.str(0x0018, 0x0050, "DS", "2.5");
  d.str(0x0020, 0x000E, "UI", s.series);
  d.str(0x0020, 0x0032, "DS",
        ds(s.position[0]) + "\\" + ds(s.position[1]) + "\\" + ds(s.position[2]));
  std::string iop;
  for (int i = 0; i < 6; ++i) iop += (i ? "\\" : "") + ds(s.orientation[i]);
  d.str(0x0020, 0x0037, "DS", iop);
  d.us(0x0028, 0x0002, 1);
  d.str(0x0028, 0x0004, "CS", s.photometric);
  if (!s.frames.empty()) d.str(0x0028, 0x0008, "IS", s.frames);
  mark(0x0028, 0x0010);
  d.us(0x0028, 0x0010, s.rows);
  d.us(0x0028, 0x0011, s.columns);
  d.str(0x0028, 0x0030, "DS", ds(s.pixel_spacing[0]) + "\\" + ds(s.pixel_spacing[1]));
  d.us(0x0028, 0x0100, s.bits);
  d.us(0x0028, 0x0101, s.bits);
  d.us(0x0028, 0x0102, uint16_t(s.bits - 1));
  d.us(0x0028, 0x0103, s.pixel_rep);
  d.str(0x0028, 0x1052, "DS", s.intercept);
  d.str(0x0028, 0x1053, "DS", s.slope);
  if (!s.pixels.empty() && !s.omit_pixels) {
    mark(0x7FE0, 0x0010);
    std::vector<uint8_t> px = s.pixels;
    if (px.size() % 2) px.push_back(0);
    d.raw(0x7FE0, 0x0010, s.bits == 8 ? "OB" : "OW", px);
  }
  w.bytes.insert(w.bytes.end(), d.b.begin(), d.b.end());
  return w;
}

void write_file(const std::string& path, const std::vector<uint8_t>& bytes) {
  FILE* f = std::fopen(path.c_str(), "wb");
  REQUIRE(f != nullptr);
  REQUIRE(std::fwrite(bytes.data(), 1, bytes.size(), f) == bytes.size());
  std::fclose(f);
}

// Fixed-seed generator for stored pixel values.
struct Lcg {
  uint64_t s;
  uint32_t next() {
    s = s * 6364136223846793005ull + 1442695040888963407ull;
    return uint32_t(s >> 33);
  }
};

// Stored value of a voxel, decoded here from the raw bytes (little endian).
double stored_value(const std::vector<uint8_t>& px, size_t idx, uint16_t bits, bool sign) {
  const size_t bytes = bits / 8;
  uint32_t u = 0;
  for (size_t b = 0; b < bytes; ++b) u |= uint32_t(px[idx * bytes + b]) << (8 * b);
  if (!sign) return double(u);
  if (bits == 8) return double(int8_t(uint8_t(u)));
  if (bits == 16) return double(int16_t(uint16_t(u)));
  return double(int32_t(u));
}

std::vector<uint8_t> random_pixels(const SliceSpec& s, uint64_t seed) {
  Lcg g{seed};
  std::vector<uint8_t> px(size_t(s.rows) * s.columns * (s.bits / 8));
  for (uint8_t& v : px) v = uint8_t(g.next());
  return px;
}

struct Series {
  std::string dir;
  std::vector<std::string> files;
  std::vector<SliceSpec> specs;  // in file order
};

// Writes count slices at positions base + t[k] * normal into a fresh folder, in the order given.
Series write_series(SliceSpec proto, const std::vector<double>& t, uint64_t seed) {
  Series out;
  out.dir = airtree_test::temp_dir();
  const double* o = proto.orientation;
  const double n[3] = {o[1] * o[5] - o[2] * o[4], o[2] * o[3] - o[0] * o[5],
                       o[0] * o[4] - o[1] * o[3]};
  const double base[3] = {-12.5, 30.25, 100.0};
  for (size_t k = 0; k < t.size(); ++k) {
    SliceSpec s = proto;
    for (int a = 0; a < 3; ++a) s.position[a] = base[a] + t[k] * n[a];
    if (s.pixels.empty()) s.pixels = random_pixels(s, seed + k);
    char name[32];
    std::snprintf(name, sizeof name, "/s%03zu.dcm", k);
    out.files.push_back(out.dir + name);
    write_file(out.files.back(), make_dicom(s).bytes);
    out.specs.push_back(s);
  }
  return out;
}

Status read_folder(const std::string& dir, VolumeFile* v) {
  return read_dicom_folder(dir, ReadOptions{}, v);
}

bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

}  // namespace

TEST_CASE("the LIDC-IDRI-0001 series matches pydicom and numpy") {
  AIRTREE_REQUIRE_SHARED(dir, "lidc-idri-0001/dicom");
  VolumeFile v;
  const Status st = read_folder(dir, &v);
  REQUIRE_MESSAGE(st.ok(), st.detail);
  const auto& view = v.view();
  const auto& g = view.geometry;
  CHECK(v.format() == "dicom");
  CHECK(v.mapping_count() == 133);
  CHECK(g.dims[0] == 512);
  CHECK(g.dims[1] == 512);
  CHECK(g.dims[2] == 133);
  CHECK(view.type == VoxelType::kI16);
  CHECK(view.slope == 1.0);
  CHECK(view.intercept == -1024.0);
  // pydicom: PixelSpacing [0.703125, 0.703125]; IPP sorted by projection on cross(row, col) =
  // (0,0,1): first 1-133.dcm at (-166, -171.699997, -340), last 1-001.dcm at z = -10, step 2.5.
  CHECK(g.spacing[0] == doctest::Approx(0.703125).epsilon(1e-9));
  CHECK(g.spacing[1] == doctest::Approx(0.703125).epsilon(1e-9));
  CHECK(g.spacing[2] == doctest::Approx(2.5).epsilon(1e-9));
  CHECK(v.slice_thickness_mm() == 2.5);  // pydicom: SliceThickness 2.500000 (issue 17)
  CHECK(g.origin[0] == doctest::Approx(-166.0));
  CHECK(g.origin[1] == doctest::Approx(-171.699997));
  CHECK(g.origin[2] == doctest::Approx(-340.0));
  const double ident[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  for (int i = 0; i < 9; ++i) CHECK(g.direction[i] == doctest::Approx(ident[i]));
  // HU = pixel_array * RescaleSlope + RescaleIntercept, volume indexed [k, j, i] after sorting,
  // computed with /usr/bin/python3 (pydicom 2.x, numpy).
  struct Probe {
    int i, j, k;
    double hu;
  };
  const Probe probes[] = {{0, 0, 0, -2048.0},      {256, 256, 0, -12.0},     {255, 200, 66, 192.0},
                          {100, 300, 132, -144.0}, {511, 511, 132, -2048.0}, {300, 150, 40, 70.0},
                          {256, 100, 90, -1003.0}, {400, 256, 10, -97.0}};
  for (const Probe& p : probes) CHECK(view.hu(p.i, p.j, p.k) == doctest::Approx(p.hu));
  // Slice sums and the whole-volume sum (numpy float64): every voxel of every slice is checked
  // in aggregate, which also pins the slice order.
  std::vector<float> row(512);
  double total = 0;
  std::map<int, double> slice_sum;
  for (int k = 0; k < 133; ++k) {
    double sk = 0;
    for (int j = 0; j < 512; ++j) {
      view.read_row(j, k, row.data());
      for (float x : row) sk += x;
    }
    slice_sum[k] = sk;
    total += sk;
  }
  CHECK(slice_sum[0] == -206998942.0);
  CHECK(slice_sum[66] == -229858558.0);
  CHECK(slice_sum[132] == -216608900.0);
  CHECK(total == -28831525777.0);
}

TEST_CASE("an explicit list of the LIDC files in any order gives the same volume") {
  AIRTREE_REQUIRE_SHARED(dir, "lidc-idri-0001/dicom");
  std::vector<std::string> files;
  for (int i = 1; i <= 133; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "/1-%03d.dcm", (i * 37) % 133 + 1);  // a permutation
    files.push_back(dir + name);
  }
  VolumeFile v;
  const Status st = read_dicom_files(files, ReadOptions{}, &v);
  REQUIRE_MESSAGE(st.ok(), st.detail);
  CHECK(v.view().geometry.dims[2] == 133);
  CHECK(v.view().geometry.origin[2] == doctest::Approx(-340.0));
  CHECK(v.view().hu(255, 200, 66) == doctest::Approx(192.0));
  CHECK(v.view().hu(100, 300, 132) == doctest::Approx(-144.0));
}

TEST_CASE("files written by pydicom read back with the values pydicom wrote") {
  // fuzz/make_dicom_seeds.py wrote these with pydicom; stored pixel (i, j) = (7*i + 13*j) % 251
  // minus 100 for the signed files; geometry as asserted below.
  struct Seed {
    const char* name;
    VoxelType type;
    double offset;
  };
  const Seed seeds[] = {{"explicit_i16.dcm", VoxelType::kI16, -100},
                        {"implicit_u16.dcm", VoxelType::kU16, 0},
                        {"explicit_u8.dcm", VoxelType::kU8, 0},
                        {"explicit_i16_sequences.dcm", VoxelType::kI16, -100}};
  for (const Seed& s : seeds) {
    CAPTURE(s.name);
    const std::string path = std::string(AIRTREE_FUZZ_DIR) + "/corpus/dicom/" + s.name;
    VolumeFile v;
    const Status st = read_dicom_files({path}, ReadOptions{}, &v);
    REQUIRE_MESSAGE(st.ok(), st.detail);
    const auto& view = v.view();
    CHECK(view.type == s.type);
    CHECK(view.geometry.dims[0] == 16);
    CHECK(view.geometry.dims[1] == 12);
    CHECK(view.geometry.dims[2] == 1);
    CHECK(view.geometry.spacing[0] == doctest::Approx(0.8));  // Pixel Spacing 0.6\0.8
    CHECK(view.geometry.spacing[1] == doctest::Approx(0.6));
    CHECK(view.geometry.spacing[2] == doctest::Approx(1.25));  // Slice Thickness
    CHECK(view.geometry.origin[0] == doctest::Approx(-20.0));
    CHECK(view.geometry.origin[1] == doctest::Approx(10.5));
    CHECK(view.geometry.origin[2] == doctest::Approx(-7.0));
    CHECK(view.slope == doctest::Approx(2.0));
    CHECK(view.intercept == doctest::Approx(-1000.0));
    bool all = true;
    for (int j = 0; j < 12; ++j)
      for (int i = 0; i < 16; ++i)
        all = all && view.hu(i, j, 0) == float(2.0 * ((7 * i + 13 * j) % 251 + s.offset) - 1000.0);
    CHECK(all);
  }
}

TEST_CASE("synthetic series in both VR encodings and all pixel types read back as written") {
  struct Case {
    const char* ts;
    uint16_t bits, rep;
    VoxelType type;
  };
  const Case cases[] = {{kExplicit, 16, 1, VoxelType::kI16}, {kImplicit, 16, 1, VoxelType::kI16},
                        {kExplicit, 16, 0, VoxelType::kU16}, {kImplicit, 16, 0, VoxelType::kU16},
                        {kExplicit, 8, 0, VoxelType::kU8},   {kImplicit, 8, 1, VoxelType::kI8},
                        {kExplicit, 32, 1, VoxelType::kI32}, {kImplicit, 32, 0, VoxelType::kU32}};
  uint64_t seed = 1;
  for (const Case& c : cases) {
    CAPTURE(c.ts);
    CAPTURE(c.bits);
    CAPTURE(c.rep);
    SliceSpec proto;
    proto.ts = c.ts;
    proto.bits = c.bits;
    proto.pixel_rep = c.rep;
    proto.slope = "0.5";
    proto.intercept = "-1024";
    // Sagittal: row cosine +y (P), column cosine -z (I); normal = row x col = -x.
    const double iop[6] = {0, 1, 0, 0, 0, -1};
    std::copy(iop, iop + 6, proto.orientation);
    // Files written out of order: slice positions along the normal are 3*t.
    const std::vector<double> t = {6, 0, 9, 3};
    const Series s = write_series(proto, t, seed += 10);
    VolumeFile v;
    const Status st = read_folder(s.dir, &v);
    REQUIRE_MESSAGE(st.ok(), st.detail);
    const auto& view = v.view();
    const auto& g = view.geometry;
    CHECK(view.type == c.type);
    CHECK(g.dims[0] == 5);
    CHECK(g.dims[1] == 6);
    CHECK(g.dims[2] == 4);
    CHECK(g.spacing[0] == doctest::Approx(0.75));  // Pixel Spacing[1]: between columns
    CHECK(g.spacing[1] == doctest::Approx(0.5));   // Pixel Spacing[0]: between rows
    CHECK(g.spacing[2] == doctest::Approx(3.0));
    CHECK(view.slope == 0.5);
    CHECK(view.intercept == -1024.0);
    // Direction columns: row cosine, column cosine, normal (-x).
    const double dir[9] = {0, 0, -1, 1, 0, 0, 0, -1, 0};
    for (int i = 0; i < 9; ++i) CHECK(g.direction[i] == doctest::Approx(dir[i]));
    // Slice k is the file with the k-th smallest t; its first voxel sits at its IPP, and every
    // voxel decodes to what was written.
    std::vector<size_t> order = {1, 3, 0, 2};
    bool values_ok = true;
    for (int k = 0; k < 4; ++k) {
      const SliceSpec& sp = s.specs[order[size_t(k)]];
      const double ijk[3] = {0, 0, double(k)};
      double w[3];
      g.index_to_world(ijk, w);
      for (int a = 0; a < 3; ++a) CHECK(w[a] == doctest::Approx(sp.position[a]));
      for (int j = 0; j < 6; ++j)
        for (int i = 0; i < 5; ++i) {
          const double expect =
              0.5 * stored_value(sp.pixels, size_t(j) * 5 + size_t(i), c.bits, c.rep == 1) - 1024.0;
          values_ok = values_ok && view.hu(i, j, k) == float(expect);
        }
    }
    CHECK(values_ok);
  }
}

TEST_CASE("a folder reader skips non-DICOM files and subfolders, a file list does not") {
  SliceSpec proto;
  const Series s = write_series(proto, {0, 1, 2}, 77);
  write_file(s.dir + "/README.txt", {'h', 'e', 'l', 'l', 'o', '\n'});
  std::vector<uint8_t> junk(300, 'x');
  write_file(s.dir + "/notes.bin", junk);
  ::mkdir((s.dir + "/sub").c_str(), 0700);
  VolumeFile v;
  Status st = read_folder(s.dir, &v);
  REQUIRE_MESSAGE(st.ok(), st.detail);
  CHECK(v.view().geometry.dims[2] == 3);
  std::vector<std::string> files = s.files;
  files.push_back(s.dir + "/README.txt");
  st = read_dicom_files(files, ReadOptions{}, &v);
  CHECK(st.code == StatusCode::kInvalidInput);
  CHECK(st.detail == s.dir +
                         "/README.txt: dicom: not a DICOM Part 10 file (no \"DICM\" after the "
                         "128-byte preamble)");
  CHECK(v.view().slices == nullptr);  // a failed read leaves nothing open
}

TEST_CASE("a one-slice series takes its slice spacing from Slice Thickness") {
  SliceSpec proto;
  const Series s = write_series(proto, {0}, 5);
  VolumeFile v;
  const Status st = read_dicom_files(s.files, ReadOptions{}, &v);
  REQUIRE_MESSAGE(st.ok(), st.detail);
  CHECK(v.view().geometry.dims[2] == 1);
  CHECK(v.view().geometry.spacing[2] == doctest::Approx(2.5));
}

TEST_CASE("slices of mixed sizes are rejected naming the file") {
  SliceSpec proto;
  Series s = write_series(proto, {0, 1, 2}, 9);
  SliceSpec odd = s.specs[2];
  odd.columns = 4;
  odd.pixels = random_pixels(odd, 3);
  write_file(s.files[2], make_dicom(odd).bytes);
  VolumeFile v;
  const Status st = read_folder(s.dir, &v);
  CHECK(st.code == StatusCode::kInvalidInput);
  CHECK(st.detail ==
        s.files[2] + ": dicom: slice size 4x6 differs from the series (s000.dcm has 5x6)");
}

TEST_CASE("a missing slice is reported with the positions around the gap") {
  SliceSpec proto;
  const Series s = write_series(proto, {0, 2, 4, 8, 10}, 11);
  VolumeFile v;
  const Status st = read_folder(s.dir, &v);
  CHECK(st.code == StatusCode::kInvalidInput);
  // base z = 100 along the normal (0,0,1).
  CHECK(st.detail == s.dir +
                         ": dicom: missing slice between z=104 and z=108 (s002.dcm, s003.dcm): "
                         "gap 4 mm is 2 steps of 2 mm");
}

TEST_CASE("duplicate slice positions are rejected") {
  SliceSpec proto;
  const Series s = write_series(proto, {0, 1, 1, 2}, 13);
  VolumeFile v;
  const Status st = read_dicom_files(s.files, ReadOptions{}, &v);
  CHECK(st.code == StatusCode::kInvalidInput);
  CHECK(st.detail == s.files[2] + ": dicom: duplicate slice position z=101 (same as s001.dcm)");
}

TEST_CASE("non-uniform slice spacing is rejected") {
  SliceSpec proto;
  const Series s = write_series(proto, {0, 2, 4, 7, 9, 11}, 15);
  VolumeFile v;
  const Status st = read_folder(s.dir, &v);
  CHECK(st.code == StatusCode::kInvalidInput);
  CHECK(st.detail == s.dir +
                         ": dicom: non-uniform slice spacing: step 3 mm between z=104 and "
                         "z=107 (s002.dcm, s003.dcm), median step 2 mm");
}

TEST_CASE("mixed orientations are rejected") {
  SliceSpec proto;
  Series s = write_series(proto, {0, 1, 2}, 17);
  SliceSpec tilted = s.specs[1];
  const double a = 0.05;  // radians about z
  const double iop[6] = {std::cos(a), std::sin(a), 0, -std::sin(a), std::cos(a), 0};
  std::copy(iop, iop + 6, tilted.orientation);
  write_file(s.files[1], make_dicom(tilted).bytes);
  VolumeFile v;
  const Status st = read_folder(s.dir, &v);
  CHECK(st.code == StatusCode::kInvalidInput);
  CHECK(st.detail == s.files[1] +
                         ": dicom: Image Orientation (Patient) differs from the series "
                         "(s000.dcm has another orientation; cosine 0: 0.99875 vs 1)");
}

TEST_CASE("of two series in one folder the larger is read, or the one named by UID") {
  SliceSpec proto;
  Series s = write_series(proto, {0, 1, 2}, 19);
  SliceSpec other = s.specs[2];
  other.series = "1.2.826.0.1.3680043.2.1143.2";
  write_file(s.files[2], make_dicom(other).bytes);
  VolumeFile v;
  Status st = read_folder(s.dir, &v);
  REQUIRE_MESSAGE(st.ok(), st.detail);
  CHECK(v.view().geometry.dims[2] == 2);
  ReadOptions opt;
  opt.dicom_series = "1.2.826.0.1.3680043.2.1143.2";
  st = read_dicom_folder(s.dir, opt, &v);
  REQUIRE_MESSAGE(st.ok(), st.detail);
  CHECK(v.view().geometry.dims[2] == 1);
  CHECK(v.view().geometry.origin[2] == doctest::Approx(102.0));
  opt.dicom_series = "1.2.3";
  st = read_dicom_folder(s.dir, opt, &v);
  CHECK(st.code == StatusCode::kInvalidInput);
  CHECK(st.detail == s.dir +
                         ": dicom: no series with Series Instance UID 1.2.3; series here: "
                         "1.2.826.0.1.3680043.2.1143.1 (2 slices), "
                         "1.2.826.0.1.3680043.2.1143.2 (1 slices)");
}

TEST_CASE("a rescale that differs between slices is unsupported") {
  SliceSpec proto;
  Series s = write_series(proto, {0, 1, 2}, 21);
  SliceSpec other = s.specs[1];
  other.intercept = "-1000";
  write_file(s.files[1], make_dicom(other).bytes);
  VolumeFile v;
  const Status st = read_folder(s.dir, &v);
  CHECK(st.code == StatusCode::kUnsupported);
  CHECK(st.detail == s.files[1] +
                         ": dicom: Rescale Slope/Intercept 1/-1000 differs from the series "
                         "(s000.dcm has 1/0); per-slice rescale is not supported");
}

TEST_CASE("compressed transfer syntaxes without a decoder are unsupported with their names") {
  struct Ts {
    const char* uid;
    const char* name;
    const char* hint;
  };
  const std::string j2k_hint =
      "; airtree has no JPEG-LS/JPEG 2000 decoder (see docs/dicom.md): decompress first, e.g. "
      "gdcmconv --raw";
  const Ts list[] = {{"1.2.840.10008.1.2.4.90", "JPEG 2000 Image Compression (Lossless Only)", "j"},
                     {"1.2.840.10008.1.2.4.50", "JPEG Baseline (Process 1)", ""},
                     {"1.2.840.10008.1.2.4.80", "JPEG-LS Lossless Image Compression", "j"}};
  for (const Ts& t : list) {
    SliceSpec proto;
    proto.ts = t.uid;
    const Series s = write_series(proto, {0}, 23);
    Written w = make_dicom(s.specs[0]);
    // Encapsulate: undefined length, an empty offset table, one fragment, a delimiter.
    const size_t at = w.offset.at(0x7FE00010u);
    std::vector<uint8_t> px(w.bytes.begin() + long(at) + 12, w.bytes.end());
    w.bytes.resize(at + 8);
    Writer e(true);
    e.u32(0xFFFFFFFFu);
    e.tag(0xFFFE, 0xE000), e.u32(0);
    e.tag(0xFFFE, 0xE000), e.u32(uint32_t(px.size()));
    e.b.insert(e.b.end(), px.begin(), px.end());
    e.tag(0xFFFE, 0xE0DD), e.u32(0);
    w.bytes.insert(w.bytes.end(), e.b.begin(), e.b.end());
    write_file(s.files[0], w.bytes);
    VolumeFile v;
    const Status st = read_folder(s.dir, &v);
    CHECK(st.code == StatusCode::kUnsupported);
    CHECK(st.detail == s.files[0] + ": dicom: unsupported transfer syntax " + t.name + " (" +
                           t.uid + ")" + (*t.hint ? j2k_hint : std::string()));
  }
  SliceSpec proto;
  proto.ts = "1.2.3.999";
  const Series s = write_series(proto, {0}, 23);
  VolumeFile v;
  const Status st = read_folder(s.dir, &v);
  CHECK(st.code == StatusCode::kUnsupported);
  CHECK(st.detail == s.files[0] + ": dicom: unsupported transfer syntax (unknown) (1.2.3.999)");
}

TEST_CASE("truncated pixel data is rejected") {
  SliceSpec proto;
  const Series s = write_series(proto, {0}, 25);
  std::vector<uint8_t> bytes = make_dicom(s.specs[0]).bytes;
  bytes.resize(bytes.size() - 10);
  write_file(s.files[0], bytes);
  VolumeFile v;
  const Status st = read_dicom_files(s.files, ReadOptions{}, &v);
  CHECK(st.code == StatusCode::kInvalidInput);
  CHECK(contains(st.detail, s.files[0] + ": dicom: truncated pixel data: Pixel Data (7FE0,0010) "
                                         "declares 60 bytes at offset "));
  CHECK(contains(st.detail, " but the file has 50 bytes there"));
}

TEST_CASE("pixel data shorter than Rows x Columns is rejected") {
  SliceSpec proto;
  proto.pixels.assign(40, 0);  // 20 voxels where 30 are needed
  const Series s = write_series(proto, {0}, 27);
  VolumeFile v;
  const Status st = read_dicom_files(s.files, ReadOptions{}, &v);
  CHECK(st.code == StatusCode::kInvalidInput);
  CHECK(st.detail == s.files[0] +
                         ": dicom: Pixel Data (7FE0,0010) has 40 bytes, Rows x Columns x "
                         "Bits Allocated/8 = 6x5x2 needs 60");
}

TEST_CASE("a truncated element header is rejected") {
  for (const char* ts : {kExplicit, kImplicit}) {
    CAPTURE(ts);
    SliceSpec proto;
    proto.ts = ts;
    const Series s = write_series(proto, {0}, 29);
    const Written w = make_dicom(s.specs[0]);
    const size_t cut = w.offset.at(0x00280010u) + 5;
    write_file(s.files[0], std::vector<uint8_t>(w.bytes.begin(), w.bytes.begin() + long(cut)));
    VolumeFile v;
    const Status st = read_dicom_files(s.files, ReadOptions{}, &v);
    CHECK(st.code == StatusCode::kInvalidInput);
    CHECK(st.detail == s.files[0] + ": dicom: truncated element header at offset " +
                           std::to_string(cut - 5) + " (5 bytes left)");
  }
}

TEST_CASE("an absurd element length is rejected") {
  for (const char* ts : {kExplicit, kImplicit}) {
    CAPTURE(ts);
    SliceSpec proto;
    proto.ts = ts;
    const Series s = write_series(proto, {0}, 31);
    Written w = make_dicom(s.specs[0]);
    const size_t at = w.offset.at(0x00080060u);  // Modality, CS
    uint32_t len = 0;
    if (std::string(ts) == kExplicit) {
      w.bytes[at + 6] = 0xF0, w.bytes[at + 7] = 0xFF;  // 2-byte length 0xFFF0
      len = 0xFFF0;
    } else {
      for (int b = 0; b < 4; ++b) w.bytes[at + 4 + size_t(b)] = b == 0 ? 0xF0 : 0xFF;
      len = 0xFFFFFFF0u;
    }
    write_file(s.files[0], w.bytes);
    VolumeFile v;
    const Status st = read_dicom_files(s.files, ReadOptions{}, &v);
    CHECK(st.code == StatusCode::kInvalidInput);
    CHECK(st.detail == s.files[0] + ": dicom: element (0008,0060) length " + std::to_string(len) +
                           " at offset " + std::to_string(at) + " runs past the end of the file (" +
                           std::to_string(w.bytes.size()) + " bytes)");
  }
}

TEST_CASE("a folder with no DICOM files is an error") {
  const std::string dir = airtree_test::temp_dir();
  write_file(dir + "/a.txt", {'a'});
  std::vector<uint8_t> fake(200, 0);
  write_file(dir + "/b.dcm", fake);  // right size, no DICM
  VolumeFile v;
  const Status st = read_folder(dir, &v);
  CHECK(st.code == StatusCode::kInvalidInput);
  CHECK(st.detail == dir +
                         ": dicom: no DICOM image files in the folder (2 files, 2 without DICM "
                         "magic, 0 DICOM without Pixel Data)");
  const Status missing = read_folder(dir + "/nope", &v);
  CHECK(missing.code == StatusCode::kIoError);
  CHECK(contains(missing.detail, dir + "/nope: dicom: cannot open folder: "));
}

TEST_CASE("the voxel-count limit is enforced") {
  SliceSpec proto;
  const Series s = write_series(proto, {0, 1, 2}, 33);
  ReadOptions opt;
  opt.max_voxels = 89;  // 5 x 6 x 3 = 90
  VolumeFile v;
  const Status st = read_dicom_folder(s.dir, opt, &v);
  CHECK(st.code == StatusCode::kLimitExceeded);
  CHECK(st.detail == s.dir + ": dicom: 5x6x3 = 90 voxels exceeds the limit of 89");
  opt.max_voxels = 90;
  CHECK(read_dicom_folder(s.dir, opt, &v).ok());
}

TEST_CASE(
    "colour, short multi-frame and wrongly encapsulated images are refused with the attribute "
    "named") {
  {
    SliceSpec proto;
    proto.photometric = "YBR_FULL_422";
    const Series s = write_series(proto, {0}, 35);
    VolumeFile v;
    const Status st = read_dicom_files(s.files, ReadOptions{}, &v);
    CHECK(st.code == StatusCode::kUnsupported);
    CHECK(st.detail == s.files[0] +
                           ": dicom: Photometric Interpretation (0028,0004) = "
                           "\"YBR_FULL_422\" (only MONOCHROME1/2 supported)");
  }
  {
    SliceSpec proto;
    proto.frames = "3";
    const Series s = write_series(proto, {0}, 37);
    VolumeFile v;
    const Status st = read_dicom_files(s.files, ReadOptions{}, &v);
    CHECK(st.code == StatusCode::kInvalidInput);
    CHECK(st.detail == s.files[0] +
                           ": dicom: Pixel Data (7FE0,0010) has 60 bytes, Number of "
                           "Frames x Rows x Columns x Bits Allocated/8 = 3x6x5x2 needs 180");
  }
  {
    SliceSpec proto;
    const Series s = write_series(proto, {0}, 39);
    Written w = make_dicom(s.specs[0]);
    const size_t at = w.offset.at(0x7FE00010u);
    for (int b = 0; b < 4; ++b) w.bytes[at + 8 + size_t(b)] = 0xFF;  // undefined length
    write_file(s.files[0], w.bytes);
    VolumeFile v;
    const Status st = read_dicom_files(s.files, ReadOptions{}, &v);
    CHECK(st.code == StatusCode::kInvalidInput);
    CHECK(st.detail == s.files[0] +
                           ": dicom: Pixel Data (7FE0,0010) is encapsulated (undefined "
                           "length) in Explicit VR Little Endian");
  }
}

TEST_CASE("a DICOM file without pixel data is skipped in a folder and refused in a list") {
  SliceSpec proto;
  Series s = write_series(proto, {0, 1}, 41);
  SliceSpec dir_like = s.specs[0];
  dir_like.omit_pixels = true;
  const std::string extra = s.dir + "/zz_no_pixels.dcm";
  write_file(extra, make_dicom(dir_like).bytes);
  VolumeFile v;
  Status st = read_folder(s.dir, &v);
  REQUIRE_MESSAGE(st.ok(), st.detail);
  CHECK(v.view().geometry.dims[2] == 2);
  st = read_dicom_files({s.files[0], s.files[1], extra}, ReadOptions{}, &v);
  CHECK(st.code == StatusCode::kInvalidInput);
  CHECK(st.detail == extra + ": dicom: no Pixel Data (7FE0,0010): not an image");
}

TEST_CASE("a slice shifted off the line of the others is rejected") {
  SliceSpec proto;
  Series s = write_series(proto, {0, 1, 2, 3}, 43);
  SliceSpec shifted = s.specs[2];
  shifted.position[0] += 0.5;
  write_file(s.files[2], make_dicom(shifted).bytes);
  VolumeFile v;
  const Status st = read_folder(s.dir, &v);
  CHECK(st.code == StatusCode::kInvalidInput);
  CHECK(st.detail == s.files[2] +
                         ": dicom: Image Position (Patient) is 0.5 mm off the line through "
                         "the first and last slice");
}

namespace {

// Replaces the native Pixel Data of w by an encapsulated one: an offset table, the fragments.
void encapsulate(Written* w, const std::vector<uint32_t>& table,
                 const std::vector<std::vector<uint8_t>>& fragments) {
  const size_t at = w->offset.at(0x7FE00010u);
  w->bytes.resize(at);
  Writer e(true);
  e.tag(0x7FE0, 0x0010);
  e.b.push_back('O'), e.b.push_back('B'), e.u16(0), e.u32(0xFFFFFFFFu);
  e.tag(0xFFFE, 0xE000), e.u32(uint32_t(4 * table.size()));
  for (uint32_t t : table) e.u32(t);
  for (const auto& f : fragments) {
    e.tag(0xFFFE, 0xE000), e.u32(uint32_t(f.size()));
    e.b.insert(e.b.end(), f.begin(), f.end());
  }
  e.tag(0xFFFE, 0xE0DD), e.u32(0);
  w->bytes.insert(w->bytes.end(), e.b.begin(), e.b.end());
}

// An RLE frame of 8-bit samples as literal runs (PS3.5 G.3.1).
std::vector<uint8_t> rle8(const std::vector<uint8_t>& px) {
  std::vector<uint8_t> f(64, 0);
  f[0] = 1, f[4] = 64;
  for (size_t i = 0; i < px.size(); i += 128) {
    const size_t n = std::min<size_t>(128, px.size() - i);
    f.push_back(uint8_t(n - 1));
    f.insert(f.end(), px.begin() + long(i), px.begin() + long(i + n));
  }
  if (f.size() % 2) f.push_back(0);
  return f;
}

}  // namespace

TEST_CASE("files without preamble, without file meta and without an extension read the same") {
  SliceSpec proto;
  const Series s = write_series(proto, {0, 1, 2}, 51);
  VolumeFile ref;
  REQUIRE(read_folder(s.dir, &ref).ok());
  const std::string dir = airtree_test::temp_dir();
  for (size_t k = 0; k < s.specs.size(); ++k) {
    const std::vector<uint8_t> b = make_dicom(s.specs[k]).bytes;
    // k = 0: file meta at offset 0 (no preamble); otherwise a bare Explicit VR data set.
    size_t cut = 132;
    if (k > 0) {
      const uint32_t meta_len = uint32_t(b[140]) | uint32_t(b[141]) << 8;
      cut = 132 + 12 + meta_len;
    }
    write_file(dir + "/IM" + std::to_string(k),
               std::vector<uint8_t>(b.begin() + long(cut), b.end()));
  }
  VolumeFile v;
  const Status st = read_folder(dir, &v);
  REQUIRE_MESSAGE(st.ok(), st.detail);
  REQUIRE(v.view().geometry.dims[2] == 3);
  bool same = true;
  for (int k = 0; k < 3; ++k)
    for (int j = 0; j < 6; ++j)
      for (int i = 0; i < 5; ++i) same = same && v.view().hu(i, j, k) == ref.view().hu(i, j, k);
  CHECK(same);
}

TEST_CASE("localizer images and non-image objects in a folder are ignored") {
  SliceSpec proto;
  Series s = write_series(proto, {0, 1, 2}, 53);
  SliceSpec scout = s.specs[0];
  scout.image_type = "ORIGINAL\\PRIMARY\\LOCALIZER";
  scout.columns = 7;
  scout.pixels = random_pixels(scout, 1);
  write_file(s.dir + "/scout.dcm", make_dicom(scout).bytes);
  SliceSpec report = s.specs[0];
  report.omit_pixels = true;
  write_file(s.dir + "/report.dcm", make_dicom(report).bytes);
  VolumeFile v;
  const Status st = read_folder(s.dir, &v);
  REQUIRE_MESSAGE(st.ok(), st.detail);
  CHECK(v.view().geometry.dims[0] == 5);
  CHECK(v.view().geometry.dims[2] == 3);
  airtree::io::DicomSummary sum;
  REQUIRE(airtree::io::describe_dicom(s.dir, ReadOptions{}, &sum).ok());
  CHECK(sum.localizer_count == 1);
  CHECK(sum.non_image_count == 1);
  REQUIRE(sum.series.size() == 1);
  CHECK(sum.series[0].frame_count == 3);
  CHECK(sum.series[0].transfer_syntax == "Explicit VR Little Endian");
}

TEST_CASE("a tilted-gantry series is refused with the angle") {
  SliceSpec proto;
  Series s = write_series(proto, {0, 1, 2, 3}, 55);
  for (size_t k = 0; k < s.specs.size(); ++k) {
    SliceSpec t = s.specs[k];
    t.position[1] += 0.2 * double(k);  // positions drift along the columns: atan(0.2)
    write_file(s.files[k], make_dicom(t).bytes);
  }
  VolumeFile v;
  const Status st = read_folder(s.dir, &v);
  CHECK(st.code == StatusCode::kUnsupported);
  CHECK(st.detail == s.dir +
                         ": dicom: gantry tilt: slice positions run at 11.3099 degrees to the "
                         "slice normal; resample the series to an orthogonal grid first "
                         "(docs/dicom.md)");
}

TEST_CASE("a DICOMDIR lists the files, in subfolders, and the CT series among them is read") {
  const std::string dir = "/usr/lib/python3/dist-packages/pydicom/data/test_files/dicomdirtests";
  std::FILE* f = std::fopen((dir + "/DICOMDIR").c_str(), "rb");
  if (!f) {
    MESSAGE("skipped: python3-pydicom's dicomdirtests not installed");
    return;
  }
  std::fclose(f);
  VolumeFile v;
  const Status st = read_folder(dir, &v);
  REQUIRE_MESSAGE(st.ok(), st.detail);
  // pydicom: 5 CT files of series ...16302.0.6 ("SmartScore - Gated 0.5 sec"), 16 x 16.
  CHECK(v.view().geometry.dims[0] == 16);
  CHECK(v.view().geometry.dims[2] == 5);
  airtree::io::DicomSummary sum;
  REQUIRE(airtree::io::describe_dicom(dir, ReadOptions{}, &sum).ok());
  CHECK(sum.from_dicomdir);
  CHECK(sum.series.size() == 12);
  for (const auto& x : sum.series)
    if (x.selected) CHECK(x.description == "SmartScore - Gated 0.5 sec");
}

TEST_CASE("hostile encapsulated pixel data is refused naming the fragment or frame") {
  SliceSpec proto;
  proto.bits = 8, proto.pixel_rep = 0;
  proto.ts = "1.2.840.10008.1.2.5";  // RLE Lossless
  const Series s = write_series(proto, {0}, 57);
  const SliceSpec& sp = s.specs[0];
  VolumeFile v;
  {  // Well formed: reads back.
    Written w = make_dicom(sp);
    encapsulate(&w, {}, {rle8(sp.pixels)});
    write_file(s.files[0], w.bytes);
    const Status st = read_dicom_files(s.files, ReadOptions{}, &v);
    REQUIRE_MESSAGE(st.ok(), st.detail);
    CHECK(v.view().hu(4, 5, 0) == float(sp.pixels[5 * 5 + 4]));
  }
  {  // A fragment length beyond the file.
    Written w = make_dicom(sp);
    encapsulate(&w, {}, {rle8(sp.pixels)});
    const size_t frag = w.bytes.size() - 8 - rle8(sp.pixels).size() - 8;
    w.bytes[frag + 4] = 0xF0, w.bytes[frag + 5] = 0xFF, w.bytes[frag + 6] = 0xFF,
                   w.bytes[frag + 7] = 0x7F;
    write_file(s.files[0], w.bytes);
    const Status st = read_dicom_files(s.files, ReadOptions{}, &v);
    CHECK(st.code == StatusCode::kInvalidInput);
    CHECK(st.detail == s.files[0] + ": dicom: fragment length 2147483632 at offset " +
                           std::to_string(frag) + " runs past the end of the file (" +
                           std::to_string(w.bytes.size()) + " bytes)");
  }
  {  // Frames x frame size beyond the data: 3 frames, one fragment.
    SliceSpec three = sp;
    three.frames = "3";
    Written w = make_dicom(three);
    encapsulate(&w, {}, {rle8(sp.pixels)});
    write_file(s.files[0], w.bytes);
    const Status st = read_dicom_files(s.files, ReadOptions{}, &v);
    CHECK(st.detail == s.files[0] +
                           ": dicom: Number of Frames (0028,0008) = 3 but only 1 "
                           "fragments in the Pixel Data");
  }
  {  // An offset table that does not point at fragments.
    SliceSpec two = sp;
    two.frames = "2";
    Written w = make_dicom(two);
    const std::vector<uint8_t> f = rle8(sp.pixels);
    encapsulate(&w, {0, 6}, {f, f});
    write_file(s.files[0], w.bytes);
    const Status st = read_dicom_files(s.files, ReadOptions{}, &v);
    CHECK(st.detail == s.files[0] +
                           ": dicom: Basic Offset Table entry 1 = 6 does not start a "
                           "fragment");
  }
  {  // An RLE segment longer than the frame, named with the file.
    std::vector<uint8_t> f(64, 0);
    f[0] = 1, f[4] = 64;
    f.push_back(uint8_t(int8_t(-127))), f.push_back(9);
    Written w = make_dicom(sp);
    encapsulate(&w, {}, {f});
    write_file(s.files[0], w.bytes);
    const Status st = read_dicom_files(s.files, ReadOptions{}, &v);
    CHECK(st.detail == s.files[0] +
                           ": dicom: RLE: segment 1 decodes to more than 30 bytes (5x6): "
                           "a run of 128 at byte 0");
    CHECK(v.view().slices == nullptr);
  }
  {  // Compressed pixel data with a defined length.
    write_file(s.files[0], make_dicom(sp).bytes);
    const Status st = read_dicom_files(s.files, ReadOptions{}, &v);
    CHECK(st.detail == s.files[0] +
                           ": dicom: Pixel Data (7FE0,0010) has a defined length in RLE "
                           "Lossless; compressed pixel data must be encapsulated");
  }
}

TEST_CASE("hostile functional groups are refused: an item past its sequence, too many frames") {
  SliceSpec proto;
  proto.omit_pixels = true;
  const Series s = write_series(proto, {0}, 59);
  VolumeFile v;
  {  // A defined-length Shared Functional Groups Sequence whose undefined-length item only ends,
     // with its delimiter, at the very end of the file, past the sequence.
    Written w = make_dicom(s.specs[0]);
    const size_t seq = w.bytes.size();
    Writer d(true);
    d.header(0x5200, 0x9229, "SQ", 8, true);
    d.item_start();
    d.str(0x0020, 0x4000, "LT", "beyond");
    d.item_end();
    w.bytes.insert(w.bytes.end(), d.b.begin(), d.b.end());
    write_file(s.files[0], w.bytes);
    const Status st = read_dicom_files(s.files, ReadOptions{}, &v);
    CHECK(st.code == StatusCode::kInvalidInput);
    CHECK(st.detail == s.files[0] + ": dicom: sequence (5200,9229) at offset " +
                           std::to_string(seq) + " is not closed before the end of the sequence");
  }
  {  // More Per-frame Functional Groups items than Number of Frames.
    SliceSpec two = s.specs[0];
    two.frames = "2";
    Written w = make_dicom(two);
    Writer d(true);
    d.header(0x5200, 0x9230, "SQ", 0xFFFFFFFFu, true);
    for (int i = 0; i < 3; ++i) d.item_start(), d.item_end();
    d.seq_end();
    w.bytes.insert(w.bytes.end(), d.b.begin(), d.b.end());
    write_file(s.files[0], w.bytes);
    const Status st = read_dicom_files(s.files, ReadOptions{}, &v);
    CHECK(st.detail == s.files[0] +
                           ": dicom: Per-frame Functional Groups Sequence (5200,9230) has "
                           "more items than Number of Frames (2)");
  }
}
