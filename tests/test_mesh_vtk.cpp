// VTK polydata output (.vtk legacy binary big endian, .vtp XML appended raw): read back by VTK's
// own readers (tests/vtk_mesh_oracle.py, python3-vtk9; skipped with a message without it) with
// the same points as the PLY of the same mesh, triangles, outward unit normals "Normals",
// vtkMassProperties volume equal to mesh_stats within 1e-6, Slicer's SPACE token for world
// meshes only; our own readers round-trip the coordinates exactly and refuse broken files.
#include <doctest/doctest.h>

#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "airtree/io/mesh_io.h"
#include "airtree/mesh_stats.h"
#include "mesh_test_shapes.h"
#include "test_util.h"

using airtree::StatusCode;
using airtree::TriMesh;
using airtree::io::MeshSpace;

namespace {

const std::string kOracle = std::string(AIRTREE_TEST_DATA) + "/../vtk_mesh_oracle.py";

bool have_vtk() {
  return std::system("/usr/bin/python3 -c 'import vtk, numpy' >/dev/null 2>&1") == 0;
}

std::string read_bytes(const std::string& path) {
  std::string b;
  FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return b;
  char buf[65536];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) b.append(buf, n);
  std::fclose(f);
  return b;
}

void write_bytes(const std::string& path, const std::string& b) {
  FILE* f = std::fopen(path.c_str(), "wb");
  REQUIRE(f);
  std::fwrite(b.data(), 1, b.size(), f);
  std::fclose(f);
}

// An oblique, anisotropic geometry; mirror: a direction of negative determinant.
airtree::VolumeGeometry geometry(bool mirror) {
  airtree::VolumeGeometry g;
  g.dims[0] = g.dims[1] = g.dims[2] = 64;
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

airtree::Status read_vtk_any(const std::string& path, TriMesh* m) {
  return path.back() == 'p' ? airtree::io::read_mesh_vtp(path, m)
                            : airtree::io::read_mesh_vtk(path, m);
}

}  // namespace

TEST_CASE("VTK and VTP meshes read back in VTK like the PLY of the same mesh, with normals") {
  const std::string dir = airtree_test::temp_dir();
  const double c[3] = {30.25, 29.5, 31.125};
  const TriMesh m = airtree_test::sphere_mesh(c, 9.3, 12, 24);
  const bool vtk = have_vtk();
  if (!vtk) MESSAGE("skipped the VTK oracle: /usr/bin/python3 vtk missing (tools/deps.sh)");
  for (bool mirror : {false, true}) {
    for (MeshSpace space : {MeshSpace::kWorld, MeshSpace::kIjk}) {
      CAPTURE(mirror);
      CAPTURE(int(space));
      const airtree::VolumeGeometry g = geometry(mirror);
      const std::string ply = dir + "/m.ply";
      REQUIRE(airtree::io::write_mesh(ply, m, g, space).ok());
      TriMesh ref;
      REQUIRE(airtree::io::read_mesh_ply(ply, &ref).ok());
      // The volume the file should enclose: mesh_stats in world, the plain ijk volume in ijk.
      airtree::VolumeGeometry unit;
      const double volume_ml = space == MeshSpace::kWorld ? airtree::mesh_stats(m, g).volume_ml
                                                          : airtree::mesh_stats(m, unit).volume_ml;
      for (const char* ext : {".vtk", ".vtp", ".VTK"}) {
        CAPTURE(ext);
        const std::string path = dir + "/m" + ext;
        const airtree::Status s = airtree::io::write_mesh(path, m, g, space);
        REQUIRE_MESSAGE(s.ok(), s.detail);
        TriMesh back;
        REQUIRE_MESSAGE(read_vtk_any(path, &back).ok(), path);
        CHECK(back.vertices == ref.vertices);    // the PLY's float coordinates, bit for bit
        CHECK(back.triangles == ref.triangles);  // and its (flipped when mirrored) winding
        if (vtk && std::string(ext) != ".VTK") {
          char vol[64];
          std::snprintf(vol, sizeof vol, "%.12g", volume_ml);
          const std::string cmd = "/usr/bin/python3 " + kOracle + " " + path + " --ply " + ply +
                                  " --volume-ml " + vol + " --space " +
                                  (space == MeshSpace::kWorld ? "LPS" : "none");
          CHECK_MESSAGE(std::system(cmd.c_str()) == 0, cmd);
        }
        ::unlink(path.c_str());
      }
      ::unlink(ply.c_str());
    }
  }
  ::rmdir(dir.c_str());
}

TEST_CASE("the legacy file is big endian with Slicer's SPACE=LPS in its title line") {
  const std::string dir = airtree_test::temp_dir();
  const float lo[3] = {0, 0, 0}, hi[3] = {1, 2, 3};
  const TriMesh m = airtree_test::box_mesh(lo, hi);
  const std::string path = dir + "/box.vtk";
  REQUIRE(airtree::io::write_mesh(path, m, airtree::VolumeGeometry()).ok());
  const std::string b = read_bytes(path);
  const std::string head =
      "# vtk DataFile Version 4.2\nairtree airway mesh SPACE=LPS\nBINARY\nDATASET POLYDATA\n"
      "POINTS 8 float\n";
  REQUIRE(b.compare(0, head.size(), head) == 0);
  // Vertex 7 is (1, 2, 3): big-endian 1.0f is 3f 80 00 00.
  const unsigned char* p = reinterpret_cast<const unsigned char*>(b.data()) + head.size() + 7 * 12;
  CHECK(p[0] == 0x3f);
  CHECK(p[1] == 0x80);
  CHECK(p[2] == 0);
  CHECK(b.find("\nPOLYGONS 12 48\n") != std::string::npos);
  CHECK(b.find("\nPOINT_DATA 8\nNORMALS Normals float\n") != std::string::npos);
  // An ijk mesh claims no patient space.
  REQUIRE(airtree::io::write_mesh(path, m, airtree::VolumeGeometry(), MeshSpace::kIjk).ok());
  CHECK(read_bytes(path).find("SPACE=") == std::string::npos);
  const std::string vtp = dir + "/box.vtp";
  REQUIRE(airtree::io::write_mesh(vtp, m, airtree::VolumeGeometry(), MeshSpace::kIjk).ok());
  CHECK(read_bytes(vtp).find("SPACE") == std::string::npos);
  ::unlink(path.c_str());
  ::unlink(vtp.c_str());
  ::rmdir(dir.c_str());
}

TEST_CASE("the VTK readers refuse truncated, inconsistent and other flavours of files") {
  const std::string dir = airtree_test::temp_dir();
  const float lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
  const TriMesh m = airtree_test::box_mesh(lo, hi);
  for (const char* ext : {".vtk", ".vtp"}) {
    CAPTURE(ext);
    const std::string path = dir + "/good" + ext;
    REQUIRE(airtree::io::write_mesh(path, m, airtree::VolumeGeometry()).ok());
    const std::string good = read_bytes(path);
    const std::string bad = dir + "/bad" + ext;
    // Cut anywhere inside the data: refused (or, cut after the triangles, still the mesh).
    for (size_t cut : {size_t(10), good.size() / 3, good.size() / 2, good.size() - 200}) {
      CAPTURE(cut);
      write_bytes(bad, good.substr(0, cut));
      TriMesh back;
      const airtree::Status s = read_vtk_any(bad, &back);
      if (s.ok()) {
        CHECK(back.triangles == m.triangles);
      } else {
        CHECK(back.vertices.empty());
        CHECK(s.detail.find('\n') == std::string::npos);
        CHECK(s.detail.find(bad) == 0);
      }
    }
    // A triangle index out of range.
    std::string broken = good;
    if (std::string(ext) == ".vtk") {
      const size_t at = broken.find("POLYGONS 12 48\n") + 15 + 4;
      broken[at] = char(0x7f);  // big-endian high byte of the first index
    } else {
      broken.replace(broken.find("NumberOfPoints=\"8\""), 18, "NumberOfPoints=\"7\"");
    }
    write_bytes(bad, broken);
    TriMesh back;
    CHECK(read_vtk_any(bad, &back).code == StatusCode::kInvalidInput);
    ::unlink(bad.c_str());
    ::unlink(path.c_str());
  }
  // Other flavours: ASCII legacy, compressed or inline XML arrays.
  const std::string ascii = dir + "/a.vtk";
  write_bytes(ascii,
              "# vtk DataFile Version 4.2\nx\nASCII\nDATASET POLYDATA\nPOINTS 1 float\n0 0 0\n");
  TriMesh back;
  CHECK(airtree::io::read_mesh_vtk(ascii, &back).code == StatusCode::kUnsupported);
  const std::string z = dir + "/z.vtp";
  write_bytes(z,
              "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" byte_order=\"LittleEndian\" "
              "compressor=\"vtkZLibDataCompressor\"><PolyData></PolyData></VTKFile>\n");
  CHECK(airtree::io::read_mesh_vtp(z, &back).code == StatusCode::kUnsupported);
  const std::string grid = dir + "/g.vtp";
  write_bytes(grid, "<VTKFile type=\"UnstructuredGrid\" byte_order=\"LittleEndian\">");
  CHECK(airtree::io::read_mesh_vtp(grid, &back).code == StatusCode::kUnsupported);
  for (const std::string& p : {ascii, z, grid}) ::unlink(p.c_str());
  ::rmdir(dir.c_str());
}
