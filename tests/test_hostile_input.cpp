// Hostile files and surroundings (ISSUE 16): FIFOs and devices, decompression bombs, endless
// header lines, detached data files outside the header's folder, absurd geometry (fuzzed
// against an independent plausibility oracle), NaN voxels, and raw bytes in messages.
#include <doctest/doctest.h>

#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "airtree/io/volume_file.h"
#include "io_test_helpers.h"
#include "test_util.h"

using namespace airtree;
using namespace airtree::io;
using io_test::Bytes;

namespace {

const std::string& dir() {
  static const std::string d = airtree_test::temp_dir();
  return d;
}

// Runs fn in a child process and waits at most `seconds`: the child's exit code (fn's result),
// or -1 when it had to be killed because it blocked. A reader that hangs on a FIFO fails the
// test instead of hanging the suite.
int run_with_deadline(const std::function<int()>& fn, double seconds) {
  const pid_t pid = ::fork();
  if (pid == 0) ::_exit(fn());
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  int status = 0;
  while (std::chrono::steady_clock::now() < until) {
    if (::waitpid(pid, &status, WNOHANG) == pid)
      return WIFEXITED(status) ? WEXITSTATUS(status) : 100;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ::kill(pid, SIGKILL);
  ::waitpid(pid, &status, 0);
  return -1;
}

// 0 when open_volume fails with kIoError naming a FIFO, 1 otherwise (run in the child).
int expect_fifo_refused(const std::string& path, const std::string& what) {
  VolumeFile vf;
  const Status s = open_volume(path, ReadOptions{}, &vf);
  const bool ok = s.code == StatusCode::kIoError &&
                  s.detail.find("not a regular file (a FIFO)") != std::string::npos &&
                  s.detail.find(what) != std::string::npos;
  if (!ok) std::fprintf(stderr, "unexpected: %s\n", s.detail.c_str());
  return ok ? 0 : 1;
}

std::string fifo(const std::string& name) {
  const std::string p = dir() + "/" + name;
  ::unlink(p.c_str());
  REQUIRE(::mkfifo(p.c_str(), 0644) == 0);
  return p;
}

const std::string kMeta =
    "ObjectType = Image\nNDims = 3\nDimSize = 4 3 2\nElementSpacing = 1 1 1\nElementType = "
    "MET_SHORT\n";
const std::string kNrrd = "NRRD0004\ntype: short\ndimension: 3\nsizes: 4 3 2\nendian: little\n";

Status open_bytes(const std::string& name, const Bytes& b, const ReadOptions& o = ReadOptions{}) {
  const std::string p = dir() + "/" + name;
  io_test::write_file(p, b);
  VolumeFile vf;
  return open_volume(p, o, &vf);
}

// A decompression bomb of a few MB: a NIfTI header declaring 1024 x 1024 x 2047 int16 voxels
// (4.29 GB, under the default voxel limit), then concatenated gzip members of 64 MB of zeros each
// (gzip allows members one after another; the readers follow them), 4.3 MB in all.
Bytes nifti_bomb() {
  io_test::NiftiHeader h = io_test::NiftiHeader::basic(1024, 1024, 2047, 4, 16);
  Bytes out = io_test::gzip_bytes(h.h);
  const Bytes member = io_test::gzip_bytes(Bytes(size_t(64) << 20, 0));
  for (int i = 0; i < 64; ++i) out.insert(out.end(), member.begin(), member.end());
  return out;
}

bool is_ascii_line(const std::string& s) {
  for (unsigned char c : s)
    if (c < 0x20 || c >= 0x7f) return false;
  return true;
}

}  // namespace

TEST_CASE(
    "a FIFO is refused without blocking: as the input, the ElementDataFile, the NRRD data file and "
    "the .img") {
  const std::string in = fifo("x.nii");
  CHECK(run_with_deadline([&] { return expect_fifo_refused(in, "x.nii"); }, 10) == 0);
  const std::string unknown = fifo("noext");
  CHECK(run_with_deadline([&] { return expect_fifo_refused(unknown, "noext"); }, 10) == 0);

  fifo("meta.raw");
  io_test::write_text(dir() + "/meta.mhd", kMeta + "ElementDataFile = meta.raw\n");
  CHECK(run_with_deadline(
            [&] { return expect_fifo_refused(dir() + "/meta.mhd", "ElementDataFile 'meta.raw'"); },
            10) == 0);

  fifo("nrrd.raw");
  io_test::write_text(dir() + "/d.nhdr", kNrrd + "encoding: raw\ndata file: nrrd.raw\n");
  CHECK(run_with_deadline(
            [&] { return expect_fifo_refused(dir() + "/d.nhdr", "data file 'nrrd.raw'"); }, 10) ==
        0);

  io_test::NiftiHeader h = io_test::NiftiHeader::basic(4, 3, 2, 4, 16);
  h.f32(108, 0.0f);
  std::memcpy(h.h.data() + 344, "ni1\0", 4);
  io_test::write_file(dir() + "/pair.hdr", Bytes(h.h.begin(), h.h.begin() + 348));
  fifo("pair.img");
  CHECK(run_with_deadline(
            [&] { return expect_fifo_refused(dir() + "/pair.hdr", "image file 'pair.img'"); },
            10) == 0);
}

TEST_CASE("a character device is not a volume") {
  VolumeFile vf;
  const Status s = open_volume("/dev/zero", ReadOptions{}, &vf);
  CHECK(s.code == StatusCode::kIoError);
  CHECK(s.detail == "/dev/zero: not a regular file (a character device)");
}

TEST_CASE("a decompression bomb is refused from its declared size, before anything is inflated") {
  const Bytes bomb = nifti_bomb();
  CHECK(bomb.size() < (size_t(5) << 20));
  const std::string p = dir() + "/bomb.nii.gz";
  io_test::write_file(p, bomb);
  VolumeFile vf;
  Status s = open_volume(p, ReadOptions{}, &vf);  // default: 2048 MB for an inflated copy
  CHECK(s.code == StatusCode::kLimitExceeded);
  CHECK(s.detail == p + ": nifti: the compressed voxels inflate to 4094 MB, over the limit of 2048 "
                        "MB for an inflated "
                        "copy (ReadOptions::max_inflated_bytes, CLI --memory-mb)");
  ReadOptions low;
  low.max_inflated_bytes = uint64_t(64) << 20;
  s = open_volume(p, low, &vf);
  CHECK(s.code == StatusCode::kLimitExceeded);
  CHECK(s.detail.find("over the limit of 64 MB") != std::string::npos);
  CHECK(vf.format().empty());
}

TEST_CASE("a compressed stream too short for its declared size is truncated, whatever the limit") {
  // 4 KB of deflate cannot produce 4 GB (deflate inflates at most 1032:1): refused at once.
  io_test::NiftiHeader h = io_test::NiftiHeader::basic(1024, 1024, 2047, 4, 16);
  const Bytes small = io_test::gzip_bytes(io_test::concat(h.h, Bytes(size_t(1) << 20, 0)));
  ReadOptions unlimited;
  unlimited.max_inflated_bytes = 0;
  const Status s = open_bytes("short.nii.gz", small, unlimited);
  CHECK(s.code == StatusCode::kInvalidInput);
  CHECK(s.detail.find("compressed bytes cannot inflate to the 4292870496 bytes declared") !=
        std::string::npos);
}

TEST_CASE("the inflated-copy limit admits a compressed volume that fits and counts it") {
  io_test::NiftiHeader h = io_test::NiftiHeader::basic(64, 64, 64, 4, 16);
  const Bytes gz = io_test::gzip_bytes(io_test::concat(h.h, Bytes(64 * 64 * 64 * 2, 7)));
  const std::string p = dir() + "/fits.nii.gz";
  io_test::write_file(p, gz);
  ReadOptions o;
  o.max_inflated_bytes = 64 * 64 * 64 * 2;
  VolumeFile vf;
  REQUIRE(open_volume(p, o, &vf).ok());
  CHECK(vf.inflated_bytes() == 64 * 64 * 64 * 2);
  o.max_inflated_bytes -= 1;
  CHECK(open_volume(p, o, &vf).code == StatusCode::kLimitExceeded);
  // Raw data are mapped in place: nothing inflated, the limit does not apply.
  io_test::write_file(dir() + "/raw.nii", io_test::concat(h.h, Bytes(64 * 64 * 64 * 2, 7)));
  o.max_inflated_bytes = 1;
  REQUIRE(open_volume(dir() + "/raw.nii", o, &vf).ok());
  CHECK(vf.inflated_bytes() == 0);
}

TEST_CASE("a header line longer than 64 KiB is refused before it is copied") {
  const std::string longline(size_t(1) << 19, 'x');
  Status s = open_bytes(
      "long.nrrd", io_test::text_bytes("NRRD0004\n# " + longline + "\n" + kNrrd.substr(9) + "\n"));
  CHECK(s.code == StatusCode::kInvalidInput);
  CHECK(s.detail.find("nrrd: header line 2 is longer than 65536 bytes") != std::string::npos);
  s = open_bytes("long.mha", io_test::text_bytes("ObjectType = Image\nComment = " + longline +
                                                 "\n" + kMeta + "ElementDataFile = LOCAL\n"));
  CHECK(s.code == StatusCode::kInvalidInput);
  CHECK(s.detail.find("metaimage: header line 2 is longer than 65536 bytes") != std::string::npos);
  // A line just under the bound is fine.
  const std::string ok_comment(60000, 'y');
  s = open_bytes("ok.nrrd", io_test::concat(io_test::text_bytes(kNrrd + "# " + ok_comment +
                                                                "\nencoding: raw\n\n"),
                                            Bytes(48, 1)));
  CHECK_MESSAGE(s.ok(), s.detail);
}

TEST_CASE("detached data files stay in the header's folder unless allowed") {
  const std::string sub = dir() + "/confine";
  ::mkdir(sub.c_str(), 0755);
  ::mkdir((sub + "/h").c_str(), 0755);
  ::mkdir((sub + "/h/data").c_str(), 0755);
  io_test::write_file(sub + "/outside.raw", Bytes(48, 1));
  io_test::write_file(sub + "/h/data/inside.raw", Bytes(48, 1));
  auto meta = [&](const std::string& name, const std::string& file,
                  const ReadOptions& o = ReadOptions{}) {
    io_test::write_text(sub + "/h/" + name, kMeta + "ElementDataFile = " + file + "\n");
    VolumeFile vf;
    return open_volume(sub + "/h/" + name, o, &vf);
  };
  auto nrrd = [&](const std::string& name, const std::string& file,
                  const ReadOptions& o = ReadOptions{}) {
    io_test::write_text(sub + "/h/" + name, kNrrd + "encoding: raw\ndata file: " + file + "\n");
    VolumeFile vf;
    return open_volume(sub + "/h/" + name, o, &vf);
  };
  for (const std::string& bad : {std::string("/etc/passwd"), std::string("../outside.raw"),
                                 std::string("data/../../outside.raw"), sub + "/outside.raw"}) {
    Status s = meta("a.mhd", bad);
    CHECK(s.code == StatusCode::kInvalidInput);
    CHECK(s.detail.find("ElementDataFile '" + bad + "' is outside the header's folder") !=
          std::string::npos);
    s = nrrd("a.nhdr", bad);
    CHECK(s.code == StatusCode::kInvalidInput);
    CHECK(s.detail.find("data file '" + bad + "' is outside the header's folder") !=
          std::string::npos);
  }
  CHECK(meta("b.mhd", "data/inside.raw").ok());
  CHECK(nrrd("b.nhdr", "data/./inside.raw").ok());
  ReadOptions allow;
  allow.allow_external_data = true;
  CHECK(meta("c.mhd", "../outside.raw", allow).ok());
  CHECK(nrrd("c.nhdr", sub + "/outside.raw", allow).ok());
  VolumeFile vf;
  REQUIRE(open_volume(sub + "/h/b.mhd", ReadOptions{}, &vf).ok());
  REQUIRE(vf.source_paths().size() == 2);
  CHECK(vf.source_paths()[0] == sub + "/h/data/inside.raw");
  CHECK(vf.source_paths()[1] == sub + "/h/b.mhd");
}

namespace {

// The oracle of the geometry fuzz, written from the documented ranges (volume_file.h), not from
// the reader's code.
bool plausible(const double spacing[3], const double origin[3], const double dir_cols[3][3]) {
  for (int a = 0; a < 3; ++a) {
    if (!std::isfinite(spacing[a]) || spacing[a] < 1e-3 || spacing[a] > 100) return false;
    if (!std::isfinite(origin[a]) || std::fabs(origin[a]) > 1e6) return false;
  }
  for (int c = 0; c < 3; ++c) {
    double len = 0;
    for (int r = 0; r < 3; ++r) {
      if (!std::isfinite(dir_cols[c][r])) return false;
      len += dir_cols[c][r] * dir_cols[c][r];
    }
    if (std::fabs(std::sqrt(len) - 1) > 1e-2) return false;
    for (int d = c + 1; d < 3; ++d) {
      double dot = 0;
      for (int r = 0; r < 3; ++r) dot += dir_cols[c][r] * dir_cols[d][r];
      if (std::fabs(dot) > 1e-2) return false;
    }
  }
  return true;
}

std::string g17(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

}  // namespace

TEST_CASE("geometry fuzzing: a header is accepted exactly when its geometry is plausible") {
  std::mt19937_64 rng(16);
  const double kSpacings[] = {1e-30, 1e-4, 9.9e-4, 1e-3, 0.7, 1.25, 2.5, 100, 100.5, 1e9, 3e38};
  const double kOrigins[] = {0, -170.5, 1e5, 999999, 1e6, 1.000001e6, 1e7, 3e38, -3e38};
  std::uniform_int_distribution<int> pick_s(0, 10), pick_o(0, 8), pick_kind(0, 4);
  std::normal_distribution<double> normal(0, 1);
  int accepted = 0, refused = 0;
  for (int trial = 0; trial < 240; ++trial) {
    double spacing[3], origin[3], cols[3][3];
    for (int a = 0; a < 3; ++a) {
      spacing[a] = (trial & 1) ? 1.25 : kSpacings[pick_s(rng)];
      origin[a] = (trial & 2) ? -120.0 : kOrigins[pick_o(rng)];
    }
    // Directions: a rotation, slightly perturbed, sheared, nearly parallel, or scaled.
    const double ang = normal(rng);
    const double c = std::cos(ang), s = std::sin(ang);
    const double rot[3][3] = {{c, s, 0}, {-s, c, 0}, {0, 0, 1}};
    const int kind = (trial & 4) ? (trial >> 3) % 2 : pick_kind(rng);
    for (int k = 0; k < 3; ++k)
      for (int r = 0; r < 3; ++r) cols[k][r] = rot[k][r];
    if (kind == 1) cols[0][2] += 0.004;                    // within tolerance
    if (kind == 2) cols[1][0] += 0.2, cols[1][1] *= 0.98;  // sheared
    if (kind == 3)
      cols[2][0] = cols[0][0], cols[2][1] = cols[0][1], cols[2][2] = 1e-3;  // near parallel
    if (kind == 4)
      for (double& x : cols[2]) x *= 1.5;  // not unit length
    // MetaImage stores spacing and direction apart (TransformMatrix columns as given), so every
    // case above reaches the reader unchanged.
    std::string h = "ObjectType = Image\nNDims = 3\nDimSize = 4 3 2\nElementType = MET_SHORT\n";
    h += "ElementSpacing = " + g17(spacing[0]) + " " + g17(spacing[1]) + " " + g17(spacing[2]) +
         "\n";
    h += "Offset = " + g17(origin[0]) + " " + g17(origin[1]) + " " + g17(origin[2]) + "\n";
    h += "TransformMatrix =";
    for (int k = 0; k < 3; ++k)
      for (int r = 0; r < 3; ++r) h += " " + g17(cols[k][r]);
    h += "\nElementDataFile = LOCAL\n";
    const Status st = open_bytes("geo.mha", io_test::concat(io_test::text_bytes(h), Bytes(48, 0)));
    const bool want = plausible(spacing, origin, cols);
    INFO("trial ", trial, ": ", st.detail);
    CHECK(st.ok() == want);
    if (!st.ok()) {
      CHECK(st.code == StatusCode::kInvalidInput);
      CHECK(st.detail.find('\n') == std::string::npos);
      CHECK(st.detail.find("metaimage (TransformMatrix): ") != std::string::npos);
    }
    (st.ok() ? accepted : refused)++;
  }
  CHECK(accepted > 20);
  CHECK(refused > 100);
}

TEST_CASE("NIfTI and NRRD geometry: the issue's origin of 3e38 and spacing of 1e-30 are refused") {
  io_test::NiftiHeader n = io_test::NiftiHeader::basic(4, 3, 2, 4, 16);
  n.i16(254, 1);
  n.srow(0, -1, 0, 0, 3e38f);
  n.srow(1, 0, -1, 0, 0);
  n.srow(2, 0, 0, 1, 0);
  Status s = open_bytes("far.nii", io_test::concat(n.h, Bytes(48, 0)));
  CHECK(s.code == StatusCode::kInvalidInput);
  INFO(s.detail);
  CHECK(s.detail.find(
            "nifti (sform): origin[0] = -3.00000001e+38 mm (accepted: |origin| <= 1000000 mm)") !=
        std::string::npos);
  n.srow(0, -1e-30f, 0, 0, 0);
  s = open_bytes("tiny.nii", io_test::concat(n.h, Bytes(48, 0)));
  CHECK(s.code == StatusCode::kInvalidInput);
  CHECK(s.detail.find("spacing of axis 0") != std::string::npos);
  s = open_bytes(
      "tiny.nrrd",
      io_test::concat(io_test::text_bytes(kNrrd + "encoding: raw\nspacings: 1e-30 1 1\n\n"),
                      Bytes(48, 0)));
  CHECK(s.code == StatusCode::kInvalidInput);
  CHECK(
      s.detail.find("nrrd (spacings): spacing of axis 0 = 1e-30 mm (accepted: 0.001 to 100 mm)") !=
      std::string::npos);
  s = open_bytes(
      "far.nrrd",
      io_test::concat(io_test::text_bytes(kNrrd + "encoding: raw\nspace: LPS\n"
                                                  "space directions: (1,0,0) (0,1,0) (0,0,1)\n"
                                                  "space origin: (0,0,2e7)\n\n"),
                      Bytes(48, 0)));
  CHECK(s.code == StatusCode::kInvalidInput);
  CHECK(s.detail.find("origin[2] = 20000000 mm") != std::string::npos);
}

TEST_CASE("NaN and infinite voxels are counted and left out of the statistics") {
  std::vector<float> v(24, -500.0f);
  v[3] = std::numeric_limits<float>::quiet_NaN();
  v[7] = std::numeric_limits<float>::quiet_NaN();
  v[9] = std::numeric_limits<float>::infinity();
  v[10] = 100.0f;
  Bytes data(v.size() * 4);
  std::memcpy(data.data(), v.data(), data.size());
  const std::string p = dir() + "/nan.mha";
  io_test::write_file(
      p, io_test::concat(io_test::text_bytes("ObjectType = Image\nNDims = 3\nDimSize = 4 3 2\n"
                                             "ElementType = MET_FLOAT\nElementDataFile = LOCAL\n"),
                         data));
  VolumeFile vf;
  REQUIRE(open_volume(p, ReadOptions{}, &vf).ok());
  VoxelStats st;
  REQUIRE(compute_voxel_stats(vf.view(), &st).ok());
  CHECK(st.nan_count == 2);
  CHECK(st.infinite_count == 1);
  CHECK(st.finite_count == 21);
  CHECK(st.min == -500.0);
  CHECK(st.max == 100.0);
  CHECK(st.mean == doctest::Approx((20 * -500.0 + 100.0) / 21));
  // All NaN: no statistics at all (not "min inf, max -inf").
  std::fill(v.begin(), v.end(), std::numeric_limits<float>::quiet_NaN());
  std::memcpy(data.data(), v.data(), data.size());
  io_test::write_file(
      p, io_test::concat(io_test::text_bytes("ObjectType = Image\nNDims = 3\nDimSize = 4 3 2\n"
                                             "ElementType = MET_FLOAT\nElementDataFile = LOCAL\n"),
                         data));
  REQUIRE(open_volume(p, ReadOptions{}, &vf).ok());
  REQUIRE(compute_voxel_stats(vf.view(), &st).ok());
  CHECK(st.nan_count == 24);
  CHECK(st.finite_count == 0);
  CHECK(std::isnan(st.min));
  CHECK(std::isnan(st.mean));
}

TEST_CASE("bytes >= 0x80 and control bytes from a file are escaped in messages") {
  Status s =
      open_bytes("hi.nrrd", io_test::text_bytes(kNrrd + "encoding: \xff\x9b[31m\x1b]0;x\n\n"));
  CHECK(s.code == StatusCode::kUnsupported);
  CHECK(s.detail.find("encoding '\\xff\\x9b[31m\\x1b]0;x' is not supported") != std::string::npos);
  CHECK(is_ascii_line(s.detail));
  s = open_bytes("hi.mha", io_test::text_bytes("ObjectType = Im\xc3\xa4ge\n"));
  CHECK(is_ascii_line(s.detail));
  CHECK(s.detail.find("'Im\\xc3\\xa4ge'") != std::string::npos);
}
