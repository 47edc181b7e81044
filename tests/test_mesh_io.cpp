// Mesh writers and readers: round trips in every format and space, winding under mirroring
// geometry, atomic failure, and readers on hand-built (independent) and broken files.
#include <doctest/doctest.h>

#include <dirent.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "airtree/io/mesh_io.h"
#include "airtree/mesh.h"
#include "mesh_test_shapes.h"
#include "test_util.h"

using airtree::StatusCode;
using airtree::TriMesh;
using airtree::io::MeshSpace;

namespace {

bool exists(const std::string& p) {
  struct stat st;
  return ::stat(p.c_str(), &st) == 0;
}
size_t entries(const std::string& dir) {
  size_t n = 0;
  if (DIR* d = ::opendir(dir.c_str())) {
    while (dirent* e = ::readdir(d))
      n += std::strcmp(e->d_name, ".") && std::strcmp(e->d_name, "..");
    ::closedir(d);
  }
  return n;
}
void write_bytes(const std::string& path, const std::string& b) {
  FILE* f = std::fopen(path.c_str(), "wb");
  REQUIRE(f);
  std::fwrite(b.data(), 1, b.size(), f);
  std::fclose(f);
}
double signed_volume(const TriMesh& m) {
  double v6 = 0;
  for (size_t t = 0; t < m.triangle_count(); ++t) {
    const float* a = &m.vertices[3 * m.triangles[3 * t]];
    const float* b = &m.vertices[3 * m.triangles[3 * t + 1]];
    const float* c = &m.vertices[3 * m.triangles[3 * t + 2]];
    v6 += double(a[0]) * (double(b[1]) * c[2] - double(b[2]) * c[1]) -
          double(a[1]) * (double(b[0]) * c[2] - double(b[2]) * c[0]) +
          double(a[2]) * (double(b[0]) * c[1] - double(b[1]) * c[0]);
  }
  return v6 / 6;
}

airtree::VolumeGeometry oblique_geometry(bool mirror) {
  airtree::VolumeGeometry g;
  g.dims[0] = g.dims[1] = g.dims[2] = 50;
  g.spacing[0] = 0.7;
  g.spacing[1] = 0.8;
  g.spacing[2] = 1.25;
  g.origin[0] = -120.5;
  g.origin[1] = 33.25;
  g.origin[2] = -250;
  const double c = std::cos(0.3), s = std::sin(0.3);
  const double d[9] = {c, -s, 0, s, c, 0, 0, 0, mirror ? -1.0 : 1.0};
  for (int k = 0; k < 9; ++k) g.direction[k] = d[k];
  return g;
}

}  // namespace

TEST_CASE("ijk round trips reproduce the mesh exactly in every format") {
  const std::string dir = airtree_test::temp_dir();
  const double c[3] = {20.25, 19.5, 21.125};
  const TriMesh m = airtree_test::sphere_mesh(c, 9.3, 12, 24);
  const airtree::VolumeGeometry g = oblique_geometry(true);
  for (const char* ext : {".ply", ".stl", ".obj", ".PLY"}) {
    CAPTURE(ext);
    const std::string path = dir + "/mesh" + ext;
    airtree::Status s = airtree::io::write_mesh(path, m, g, MeshSpace::kIjk);
    REQUIRE_MESSAGE(s.ok(), s.detail);
    TriMesh back;
    std::string e = ext;
    if (e == ".ply" || e == ".PLY") s = airtree::io::read_mesh_ply(path, &back);
    if (e == ".stl") s = airtree::io::read_mesh_stl(path, &back);
    if (e == ".obj") s = airtree::io::read_mesh_obj(path, &back);
    REQUIRE_MESSAGE(s.ok(), s.detail);
    CHECK(back.vertices == m.vertices);
    CHECK(back.triangles == m.triangles);
    ::unlink(path.c_str());
  }
  CHECK(entries(dir) == 0);  // no temporary files left behind
  ::rmdir(dir.c_str());
}

TEST_CASE("world coordinates are LPS through the geometry, winding flipped when it mirrors") {
  const std::string dir = airtree_test::temp_dir();
  const float centre[3] = {10, 12, 14};
  const TriMesh m = airtree_test::octahedron_mesh(centre, 4);
  for (bool mirror : {false, true}) {
    CAPTURE(mirror);
    const airtree::VolumeGeometry g = oblique_geometry(mirror);
    const std::string path = dir + "/world.ply";
    REQUIRE(airtree::io::write_mesh(path, m, g).ok());  // kWorld is the default
    TriMesh back;
    REQUIRE(airtree::io::read_mesh_ply(path, &back).ok());
    REQUIRE(back.vertex_count() == m.vertex_count());
    for (size_t v = 0; v < m.vertex_count(); ++v) {
      const double ijk[3] = {m.vertices[3 * v], m.vertices[3 * v + 1], m.vertices[3 * v + 2]};
      double w[3];
      g.index_to_world(ijk, w);
      for (int a = 0; a < 3; ++a) CHECK(back.vertices[3 * v + a] == float(w[a]));
    }
    // Outward in world: positive volume 4/3 r^3 * |det(M)| either way.
    const double jac = 0.7 * 0.8 * 1.25;
    CHECK(signed_volume(back) == doctest::Approx(4.0 / 3.0 * 64 * jac).epsilon(1e-5));
    // And the STL facet normals agree with the flipped winding.
    const std::string stl = dir + "/world.stl";
    REQUIRE(airtree::io::write_mesh(stl, m, g).ok());
    TriMesh back_stl;
    REQUIRE(airtree::io::read_mesh_stl(stl, &back_stl).ok());
    CHECK(signed_volume(back_stl) == doctest::Approx(4.0 / 3.0 * 64 * jac).epsilon(1e-5));
    ::unlink(path.c_str());
    ::unlink(stl.c_str());
  }
  ::rmdir(dir.c_str());
}

TEST_CASE("the PLY header is the documented binary little-endian layout with Slicer's SPACE=LPS") {
  const std::string dir = airtree_test::temp_dir();
  const float lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
  const TriMesh m = airtree_test::box_mesh(lo, hi);
  const std::string path = dir + "/box.ply";
  REQUIRE(airtree::io::write_mesh(path, m, airtree::VolumeGeometry()).ok());
  FILE* f = std::fopen(path.c_str(), "rb");
  REQUIRE(f);
  std::string b(4096, '\0');
  b.resize(std::fread(&b[0], 1, b.size(), f));
  std::fclose(f);
  const std::string expected_header =
      "ply\nformat binary_little_endian 1.0\ncomment airtree airway mesh\n"
      "comment SPACE=LPS\nelement vertex 8\nproperty float x\nproperty float y\n"
      "property float z\nelement face 12\nproperty list uchar int vertex_indices\nend_header\n";
  CHECK(b.compare(0, expected_header.size(), expected_header) == 0);
  CHECK(b.size() == expected_header.size() + 8 * 12 + 12 * 13);
  ::unlink(path.c_str());
  ::rmdir(dir.c_str());
}

TEST_CASE("every format carries SPACE=LPS for a world mesh and no SPACE token for an ijk mesh") {
  // 3D Slicer takes a model's coordinate system from this token only (PLY comment, STL header,
  // OBJ comment); without it an ijk mesh would load as if it were in LPS millimetres.
  const std::string dir = airtree_test::temp_dir();
  const float lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
  const TriMesh m = airtree_test::box_mesh(lo, hi);
  for (const char* ext : {".ply", ".stl", ".obj"}) {
    for (auto space : {airtree::io::MeshSpace::kWorld, airtree::io::MeshSpace::kIjk}) {
      const std::string path = dir + "/m" + ext;
      REQUIRE(airtree::io::write_mesh(path, m, airtree::VolumeGeometry(), space).ok());
      FILE* f = std::fopen(path.c_str(), "rb");
      REQUIRE(f);
      std::string head(200, '\0');
      head.resize(std::fread(&head[0], 1, head.size(), f));
      std::fclose(f);
      INFO(ext << (space == airtree::io::MeshSpace::kWorld ? " world" : " ijk"));
      const bool world = space == airtree::io::MeshSpace::kWorld;
      CHECK((head.find("SPACE=LPS") != std::string::npos) == world);
      CHECK(head.find("SPACE=") == (world ? head.find("SPACE=LPS") : std::string::npos));
      CHECK((head.find("ijk voxel indices") != std::string::npos) == !world);
      ::unlink(path.c_str());
    }
  }
  ::rmdir(dir.c_str());
}

TEST_CASE("bad extensions and unwritable paths fail without leaving files") {
  const std::string dir = airtree_test::temp_dir();
  const float lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
  const TriMesh m = airtree_test::box_mesh(lo, hi);
  airtree::Status s = airtree::io::write_mesh(dir + "/mesh.vtu", m, airtree::VolumeGeometry());
  CHECK(s.code == StatusCode::kInvalidArgument);
  CHECK_FALSE(exists(dir + "/mesh.vtu"));
  s = airtree::io::write_mesh(dir + "/noext", m, airtree::VolumeGeometry());
  CHECK(s.code == StatusCode::kInvalidArgument);
  s = airtree::io::write_mesh(dir + "/missing/mesh.ply", m, airtree::VolumeGeometry());
  CHECK(s.code == StatusCode::kIoError);
  CHECK(s.detail.find(dir + "/missing/mesh.ply: ply: ") == 0);
  // Renaming over a directory fails after the temporary file was written: it must be removed.
  ::mkdir((dir + "/taken.obj").c_str(), 0755);
  s = airtree::io::write_mesh(dir + "/taken.obj", m, airtree::VolumeGeometry());
  CHECK(s.code == StatusCode::kIoError);
  ::rmdir((dir + "/taken.obj").c_str());
  TriMesh bad = m;
  bad.triangles[5] = 99;
  CHECK(airtree::io::write_mesh(dir + "/bad.ply", bad, airtree::VolumeGeometry()).code ==
        StatusCode::kInvalidArgument);
  CHECK(entries(dir) == 0);
  ::rmdir(dir.c_str());
}

TEST_CASE("readers take independently built files and reject broken ones with the path") {
  const std::string dir = airtree_test::temp_dir();
  // A hand-built PLY: one triangle, little-endian floats 0,0,0 1,0,0 0,1,0 (bytes written here).
  std::string ply =
      "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
      "property float y\nproperty float z\nelement face 1\n"
      "property list uchar int vertex_indices\nend_header\n";
  const unsigned char verts[36] = {0, 0, 0,    0,    0, 0, 0,    0,    0, 0, 0, 0,
                                   0, 0, 0x80, 0x3f, 0, 0, 0,    0,    0, 0, 0, 0,
                                   0, 0, 0,    0,    0, 0, 0x80, 0x3f, 0, 0, 0, 0};
  ply.append(reinterpret_cast<const char*>(verts), 36);
  const unsigned char face[13] = {3, 0, 0, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0};
  ply.append(reinterpret_cast<const char*>(face), 13);
  const std::string p = dir + "/hand.ply";
  write_bytes(p, ply);
  TriMesh m;
  REQUIRE(airtree::io::read_mesh_ply(p, &m).ok());
  CHECK(m.vertices == std::vector<float>{0, 0, 0, 1, 0, 0, 0, 1, 0});
  CHECK(m.triangles == std::vector<uint32_t>{0, 1, 2});

  write_bytes(p, ply.substr(0, ply.size() - 5));
  airtree::Status s = airtree::io::read_mesh_ply(p, &m);
  CHECK(s.code == StatusCode::kInvalidInput);
  CHECK(s.detail.find(p + ": ply: truncated") == 0);
  CHECK(m.triangle_count() == 0);

  std::string bad_index = ply;
  bad_index[bad_index.size() - 4] = 7;
  write_bytes(p, bad_index);
  CHECK(airtree::io::read_mesh_ply(p, &m).code == StatusCode::kInvalidInput);

  std::string ascii = ply;
  ascii.replace(ascii.find("binary_little_endian"), 20, "ascii");
  write_bytes(p, ascii);
  CHECK(airtree::io::read_mesh_ply(p, &m).code == StatusCode::kUnsupported);
  write_bytes(p, "plx\n");
  CHECK(airtree::io::read_mesh_ply(p, &m).code == StatusCode::kInvalidInput);

  const std::string o = dir + "/hand.obj";
  write_bytes(o, "# comment\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 -1//1\n");
  REQUIRE(airtree::io::read_mesh_obj(o, &m).ok());
  CHECK(m.triangles == std::vector<uint32_t>{0, 1, 2});
  write_bytes(o, "v 0 0 0\nf 1 2 3\n");
  CHECK(airtree::io::read_mesh_obj(o, &m).code == StatusCode::kInvalidInput);

  const std::string st = dir + "/short.stl";
  std::string stl(84, '\0');
  stl[80] = 2;  // two triangles declared, none present
  write_bytes(st, stl);
  s = airtree::io::read_mesh_stl(st, &m);
  CHECK(s.code == StatusCode::kInvalidInput);
  CHECK(s.detail.find(st + ": stl: ") == 0);
  CHECK(airtree::io::read_mesh_stl(dir + "/none.stl", &m).code == StatusCode::kIoError);
  ::unlink(p.c_str());
  ::unlink(o.c_str());
  ::unlink(st.c_str());
  ::rmdir(dir.c_str());
}

TEST_CASE("parsing mesh bytes in memory gives what the file readers give, errors included") {
  const std::string dir = airtree_test::temp_dir();
  const double c[3] = {10.5, 9.25, 11.0};
  const TriMesh m = airtree_test::sphere_mesh(c, 4.0, 6, 12);
  const airtree::VolumeGeometry g = oblique_geometry(false);
  const struct {
    const char* ext;
    airtree::io::MeshFormat format;
  } cases[] = {{".ply", airtree::io::MeshFormat::kPly},
               {".stl", airtree::io::MeshFormat::kStl},
               {".obj", airtree::io::MeshFormat::kObj}};
  for (const auto& k : cases) {
    CAPTURE(k.ext);
    const std::string path = dir + "/m" + k.ext;
    REQUIRE(airtree::io::write_mesh(path, m, g, MeshSpace::kIjk).ok());
    std::string bytes;
    FILE* f = std::fopen(path.c_str(), "rb");
    REQUIRE(f != nullptr);
    char buf[4096];
    for (size_t n; (n = std::fread(buf, 1, sizeof buf, f)) > 0;) bytes.append(buf, n);
    std::fclose(f);
    TriMesh from_file, from_bytes;
    if (k.format == airtree::io::MeshFormat::kPly)
      REQUIRE(airtree::io::read_mesh_ply(path, &from_file).ok());
    if (k.format == airtree::io::MeshFormat::kStl)
      REQUIRE(airtree::io::read_mesh_stl(path, &from_file).ok());
    if (k.format == airtree::io::MeshFormat::kObj)
      REQUIRE(airtree::io::read_mesh_obj(path, &from_file).ok());
    const auto* data = reinterpret_cast<const unsigned char*>(bytes.data());
    REQUIRE(airtree::io::parse_mesh(data, bytes.size(), k.format, "mem", &from_bytes).ok());
    CHECK(from_bytes.vertices == from_file.vertices);
    CHECK(from_bytes.triangles == from_file.triangles);
    // Truncated bytes: a one-line error naming the given name, and an empty mesh.
    const airtree::Status s =
        airtree::io::parse_mesh(data, bytes.size() / 2, k.format, "mem", &from_bytes);
    if (k.format != airtree::io::MeshFormat::kObj) {  // half an OBJ can still be a valid OBJ
      CHECK_FALSE(s.ok());
      CHECK(s.detail.rfind("mem: ", 0) == 0);
      CHECK(from_bytes.vertices.empty());
    }
    ::unlink(path.c_str());
  }
  TriMesh none;
  CHECK_FALSE(
      airtree::io::parse_mesh(nullptr, 0, airtree::io::MeshFormat::kPly, "mem", &none).ok());
  ::rmdir(dir.c_str());
}
