// Point PLY writers and reader: round trips, byte layout checked field by field against the
// format description, malformed headers and truncation, atomicity.
#include <doctest/doctest.h>

#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "../engine/src/random.h"
#include "airtree/io/point_io.h"
#include "test_util.h"

using namespace airtree;

namespace {

std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

Status parse(const std::string& bytes, std::vector<CorePoint>* out,
             size_t max_points = size_t(1) << 28) {
  return io::parse_core_points_ply(reinterpret_cast<const unsigned char*>(bytes.data()),
                                   bytes.size(), "mem.ply", out, max_points);
}

std::vector<CorePoint> sample_cores() {
  Rng rng(8);
  std::vector<CorePoint> v(257);
  for (size_t i = 0; i < v.size(); ++i) {
    v[i].x = float(512 * rng.uniform()), v[i].y = float(-3 * rng.uniform()), v[i].z = float(i);
    v[i].uncertainty = float(rng.uniform()), v[i].threshold = float(-1000 + 500 * rng.uniform());
    v[i].orientation = uint8_t(i % 3);
    v[i].size = uint32_t(rng.next_u64());
  }
  return v;
}

}  // namespace

TEST_CASE("core points round-trip through PLY with the documented byte layout") {
  const std::string dir = airtree_test::temp_dir();
  const std::string path = dir + "/cores.ply";
  const std::vector<CorePoint> v = sample_cores();
  REQUIRE(io::write_core_points_ply(path, v).ok());
  const std::string bytes = slurp(path);
  const std::string header =
      "ply\nformat binary_little_endian 1.0\ncomment airtree points, ijk coordinates\n"
      "element vertex 257\nproperty float x\nproperty float y\nproperty float z\n"
      "property float uncertainty\nproperty float threshold\nproperty uchar orientation\n"
      "property uint size\nend_header\n";
  REQUIRE(bytes.size() == header.size() + 257 * 25);
  CHECK(bytes.substr(0, header.size()) == header);
  // Record 5 decoded by hand (little endian, packed, in header order).
  const unsigned char* r =
      reinterpret_cast<const unsigned char*>(bytes.data()) + header.size() + 5 * 25;
  float f[5];
  std::memcpy(f, r, 20);  // this test host is little endian, like the format
  CHECK(f[0] == v[5].x);
  CHECK(f[1] == v[5].y);
  CHECK(f[2] == v[5].z);
  CHECK(f[3] == v[5].uncertainty);
  CHECK(f[4] == v[5].threshold);
  CHECK(r[20] == v[5].orientation);
  CHECK(uint32_t(r[21] | r[22] << 8 | r[23] << 16 | uint32_t(r[24]) << 24) == v[5].size);

  std::vector<CorePoint> back;
  REQUIRE(io::read_core_points_ply(path, &back).ok());
  REQUIRE(back.size() == v.size());
  for (size_t i = 0; i < v.size(); ++i) {
    CHECK(back[i].x == v[i].x);
    CHECK(back[i].threshold == v[i].threshold);
    CHECK(back[i].orientation == v[i].orientation);
    CHECK(back[i].size == v[i].size);
  }
  std::remove(path.c_str());
  ::rmdir(dir.c_str());
}

TEST_CASE("wall points round-trip through PLY; an empty set is a valid file") {
  const std::string dir = airtree_test::temp_dir();
  const std::string path = dir + "/wall.ply";
  std::vector<WallPoint> w = {{1.5f, 2.25f, -3.0f, 0.125f}, {0, 0, 0, 0}, {1e6f, -1e-6f, 7, 99}};
  REQUIRE(io::write_wall_points_ply(path, w).ok());
  CHECK(slurp(path).find("property float uncertainty\nend_header\n") != std::string::npos);
  std::vector<WallPoint> back;
  REQUIRE(io::read_wall_points_ply(path, &back).ok());
  REQUIRE(back.size() == 3);
  for (size_t i = 0; i < 3; ++i)
    CHECK((back[i].x == w[i].x && back[i].y == w[i].y && back[i].z == w[i].z &&
           back[i].uncertainty == w[i].uncertainty));
  REQUIRE(io::write_wall_points_ply(path, {}).ok());
  REQUIRE(io::read_wall_points_ply(path, &back).ok());
  CHECK(back.empty());
  std::remove(path.c_str());
  ::rmdir(dir.c_str());
}

TEST_CASE("the reader accepts other writers' layouts: extra properties, doubles, other elements") {
  // Hand-written file: a `camera` element before the vertices, double coordinates, an extra
  // property between them, CRLF line ends.
  std::string s =
      "ply\r\nformat binary_little_endian 1.0\r\nelement camera 2\r\nproperty short id\r\n"
      "element vertex 2\r\nproperty double x\r\nproperty uchar red\r\nproperty double y\r\n"
      "property double z\r\nend_header\r\n";
  s += std::string(4, '\x07');  // two cameras
  for (int i = 0; i < 2; ++i) {
    const double x = 1.5 + i, y = -2.0, z = 1e3;
    s.append(reinterpret_cast<const char*>(&x), 8);
    s.push_back('\xff');
    s.append(reinterpret_cast<const char*>(&y), 8);
    s.append(reinterpret_cast<const char*>(&z), 8);
  }
  std::vector<CorePoint> out;
  REQUIRE(parse(s, &out).ok());
  REQUIRE(out.size() == 2);
  CHECK(out[1].x == 2.5f);
  CHECK(out[1].y == -2.0f);
  CHECK(out[1].z == 1000.0f);
  CHECK(out[1].uncertainty == 0.0f);
}

TEST_CASE("the reader rejects malformed, truncated and oversized files with the field named") {
  const std::string ok_header =
      "ply\nformat binary_little_endian 1.0\nelement vertex 2\n"
      "property float x\nproperty float y\nproperty float z\nend_header\n";
  std::vector<CorePoint> out;
  CHECK(parse(ok_header + std::string(24, '\0'), &out).ok());
  Status s = parse(ok_header + std::string(23, '\0'), &out);
  CHECK(s.code == StatusCode::kInvalidInput);
  CHECK(s.detail == "mem.ply: ply: element vertex: truncated");
  CHECK(parse("plx\n", &out).code == StatusCode::kInvalidInput);
  CHECK(parse("", &out).code == StatusCode::kInvalidInput);
  CHECK(
      parse("ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nend_header\n", &out).code ==
      StatusCode::kUnsupported);
  s = parse(
      "ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
      "end_header\n" +
          std::string(8, '\0'),
      &out);
  CHECK(s.detail == "mem.ply: ply: property z: missing");
  s = parse(
      "ply\nformat binary_little_endian 1.0\nelement vertex 99999999999999999999\nend_header\n",
      &out);
  CHECK(s.code == StatusCode::kInvalidInput);
  s = parse(
      "ply\nformat binary_little_endian 1.0\nelement vertex 1000\nproperty float x\nproperty float "
      "y\n"
      "property float z\nend_header\n",
      &out, 10);
  CHECK(s.code == StatusCode::kLimitExceeded);
  CHECK(parse("ply\nformat binary_little_endian 1.0\nelement vertex 1\n", &out).code ==
        StatusCode::kInvalidInput);
  s = parse(
      "ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
      "property float z\nproperty float orientation\nend_header\n" +
          std::string(12, '\0') + "\x00\x00\xc0\x7f",
      &out);  // orientation = NaN
  CHECK(s.code == StatusCode::kInvalidInput);
  CHECK(out.empty());
}

TEST_CASE("a failed write leaves no file and no temporary behind") {
  const std::string dir = airtree_test::temp_dir();
  Status s = io::write_wall_points_ply(dir + "/missing/wall.ply", {{1, 2, 3, 4}});
  CHECK(s.code == StatusCode::kIoError);
  CHECK(s.detail.rfind(dir + "/missing/wall.ply: ply: ", 0) == 0);
  // The target is a directory: rename fails, the temporary must be removed.
  const std::string target = dir + "/adir";
  REQUIRE(::mkdir(target.c_str(), 0755) == 0);
  s = io::write_wall_points_ply(target, {{1, 2, 3, 4}});
  CHECK(s.code == StatusCode::kIoError);
  std::string listing;
  int entries = 0;
  if (FILE* p = ::popen(("ls -A " + dir).c_str(), "r")) {
    char buf[256];
    while (std::fgets(buf, sizeof buf, p)) listing += buf, ++entries;
    ::pclose(p);
  }
  CHECK(entries == 1);  // only adir
  ::rmdir(target.c_str());
  ::rmdir(dir.c_str());
}
