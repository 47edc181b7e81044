// Mesh writers (PLY binary LE, STL binary, OBJ) with atomic replace, and strict readers.
#include "airtree/io/mesh_io.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <new>
#include <sstream>
#include <unordered_map>
#include <vector>

#include "airtree/io/atomic_file.h"
#include "airtree/io/boundary.h"
#include "airtree/io/mapped_file.h"
#include "mesh_vtk.h"
#include "ply.h"
#include "text_header.h"

namespace airtree {
namespace io {
namespace {

std::string lower_ext(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  const size_t dot = path.find_last_of('.');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return "";
  std::string e = path.substr(dot);
  for (char& c : e) c = char(std::tolower(static_cast<unsigned char>(c)));
  return e;
}

void put_u32(std::string* b, uint32_t v) {
  unsigned char c[4];
  detail::ply::put_u32(c, v);
  b->append(reinterpret_cast<char*>(c), 4);
}
void put_f32(std::string* b, float f) {
  unsigned char c[4];
  detail::ply::put_f32(c, f);
  b->append(reinterpret_cast<char*>(c), 4);
}
using detail::ply::get_f32;
using detail::ply::get_u32;

Status write_impl(const std::string& path, const TriMesh& mesh, const VolumeGeometry& g,
                  MeshSpace space) {
  const std::string ext = lower_ext(path);
  const std::string fmt = ext.empty() ? std::string("mesh") : ext.substr(1);
  AIRTREE_FAIL_IF(
      ext != ".ply" && ext != ".stl" && ext != ".obj" && ext != ".vtk" && ext != ".vtp",
      StatusCode::kInvalidArgument,
      path + ": unknown mesh extension '" + ext + "' (use .ply, .stl, .obj, .vtk or .vtp)");
  const size_t nv = mesh.vertex_count(), nt = mesh.triangle_count();
  AIRTREE_FAIL_IF(mesh.vertices.size() % 3 != 0 || mesh.triangles.size() % 3 != 0,
                  StatusCode::kInvalidArgument,
                  path + ": " + fmt + ": mesh arrays not multiples of 3");
  AIRTREE_FAIL_IF(nv > 0x7fffffffu || nt > 0x7fffffffu, StatusCode::kInvalidArgument,
                  path + ": " + fmt + ": too many vertices or triangles");
  for (size_t k = 0; k < 3 * nt; ++k)
    AIRTREE_FAIL_IF(mesh.triangles[k] >= nv, StatusCode::kInvalidArgument,
                    path + ": " + fmt + ": triangle index " + std::to_string(mesh.triangles[k]) +
                        " out of range");

  // Output coordinates and winding.
  std::vector<float> out(3 * nv);
  for (size_t v = 0; v < nv; ++v) {
    if (space == MeshSpace::kIjk) {
      for (int a = 0; a < 3; ++a) out[3 * v + a] = mesh.vertices[3 * v + a];
    } else {
      const double ijk[3] = {mesh.vertices[3 * v], mesh.vertices[3 * v + 1],
                             mesh.vertices[3 * v + 2]};
      double w[3];
      g.index_to_world(ijk, w);
      for (int a = 0; a < 3; ++a) out[3 * v + a] = float(w[a]);
    }
  }
  const double* d = g.direction;
  const double det = d[0] * (d[4] * d[8] - d[5] * d[7]) - d[1] * (d[3] * d[8] - d[5] * d[6]) +
                     d[2] * (d[3] * d[7] - d[4] * d[6]);
  const bool flip = space == MeshSpace::kWorld && det < 0;
  auto tri = [&](size_t t, int c) -> uint32_t {
    if (flip && c > 0) c = 3 - c;  // (a, b, c) -> (a, c, b)
    return mesh.triangles[3 * t + c];
  };
  // 3D Slicer reads a model's coordinate system only from the token "SPACE=LPS" (or RAS) in the
  // header; an ijk mesh carries no SPACE token, so nothing claims a patient space for it.
  const char* space_tag = space == MeshSpace::kWorld
                              ? "SPACE=LPS"
                              : "coordinates: ijk voxel indices (no patient space)";

  std::string b;
  if (ext == ".ply") {
    namespace ply = detail::ply;
    ply::Element vertex, face;
    vertex.name = "vertex";
    vertex.count = nv;
    for (const char* axis : {"x", "y", "z"}) {
      ply::Property p;
      p.type = ply::Type::kF32;
      p.name = axis;
      vertex.properties.push_back(p);
    }
    face.name = "face";
    face.count = nt;
    ply::Property list;
    list.is_list = true;
    list.count_type = ply::Type::kU8;
    list.type = ply::Type::kI32;
    list.name = "vertex_indices";
    face.properties.push_back(list);
    b += ply::write_header({"airtree airway mesh", space_tag}, {vertex, face});
    b.reserve(b.size() + 12 * nv + 13 * nt);
    for (float f : out) put_f32(&b, f);
    for (size_t t = 0; t < nt; ++t) {
      b.push_back(char(3));
      for (int c = 0; c < 3; ++c) put_u32(&b, tri(t, c));
    }
  } else if (ext == ".stl") {
    std::string header = std::string("airtree airway mesh ") + space_tag;
    header.resize(80, ' ');
    b += header;
    AIRTREE_FAIL_IF(nt > 0xffffffffu, StatusCode::kInvalidArgument,
                    path + ": stl: too many triangles");
    put_u32(&b, uint32_t(nt));
    b.reserve(84 + 50 * nt);
    for (size_t t = 0; t < nt; ++t) {
      const float* p[3] = {&out[3 * size_t(tri(t, 0))], &out[3 * size_t(tri(t, 1))],
                           &out[3 * size_t(tri(t, 2))]};
      const double u[3] = {double(p[1][0]) - p[0][0], double(p[1][1]) - p[0][1],
                           double(p[1][2]) - p[0][2]};
      const double v[3] = {double(p[2][0]) - p[0][0], double(p[2][1]) - p[0][1],
                           double(p[2][2]) - p[0][2]};
      double n[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2],
                     u[0] * v[1] - u[1] * v[0]};
      const double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
      for (double& x : n) x = len > 0 ? x / len : 0;
      for (double x : n) put_f32(&b, float(x));
      for (int c = 0; c < 3; ++c)
        for (int a = 0; a < 3; ++a) put_f32(&b, p[c][a]);
      b.push_back(0);
      b.push_back(0);
    }
  } else if (ext == ".vtk" || ext == ".vtp") {
    std::vector<uint32_t> tris(3 * nt);
    for (size_t t = 0; t < nt; ++t)
      for (int c = 0; c < 3; ++c) tris[3 * t + c] = tri(t, c);
    const std::vector<float> normals = detail::vtk::vertex_normals(out, tris);
    const detail::vtk::PolyData pd{&out, &tris, &normals};
    b = ext == ".vtk"
            ? detail::vtk::legacy_bytes(pd, std::string("airtree airway mesh ") + space_tag)
            : detail::vtk::vtp_bytes(pd, space == MeshSpace::kWorld ? "LPS" : "",
                                     std::string("airtree airway mesh, ") + space_tag);
  } else {
    b += std::string("# airtree airway mesh\n# ") + space_tag + "\n";
    b.reserve(b.size() + 40 * nv + 30 * nt);
    char line[128];
    for (size_t v = 0; v < nv; ++v) {
      const int n = std::snprintf(line, sizeof line, "v %.9g %.9g %.9g\n", double(out[3 * v]),
                                  double(out[3 * v + 1]), double(out[3 * v + 2]));
      b.append(line, size_t(n));
    }
    for (size_t t = 0; t < nt; ++t) {
      const int n = std::snprintf(line, sizeof line, "f %u %u %u\n", tri(t, 0) + 1, tri(t, 1) + 1,
                                  tri(t, 2) + 1);
      b.append(line, size_t(n));
    }
  }
  return write_file_atomic(path, fmt, b.data(), b.size());
}

constexpr size_t kMaxMeshFileBytes = size_t(1) << 32;

Status read_all(const std::string& path, const char* fmt, std::string* bytes) {
  int fd = -1;
  uint64_t size = 0;
  Status st = open_regular_file(path, &fd, &size);
  if (!st.ok()) {
    std::string d = st.detail;
    if (d.compare(0, path.size() + 2, path + ": ") == 0) d = d.substr(path.size() + 2);
    return Status::Error(st.code, path + ": " + fmt + ": " + d);
  }
  if (size > kMaxMeshFileBytes) {
    ::close(fd);
    return Status::Error(StatusCode::kLimitExceeded, path + ": " + fmt + ": file too large");
  }
  bytes->resize(size_t(size));
  size_t done = 0;
  while (done < bytes->size()) {
    const ssize_t r = ::read(fd, &(*bytes)[done], bytes->size() - done);
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) {
      ::close(fd);
      return Status::Error(StatusCode::kIoError, path + ": " + fmt + ": read failed");
    }
    done += size_t(r);
  }
  ::close(fd);
  return Status::Ok();
}

Status parse_ply(const std::string& path, const std::string& bytes, TriMesh* mesh) {
  namespace ply = detail::ply;
  const std::string pre = path + ": ply: ";
  using detail::quote;
  ply::Header h;
  AIRTREE_TRY(ply::parse_header(reinterpret_cast<const unsigned char*>(bytes.data()), bytes.size(),
                                path, &h));
  // The mesh reader takes what write_mesh writes: float x y z, then a uchar/int face list.
  AIRTREE_FAIL_IF(h.elements.empty() || h.elements[0].name != "vertex", StatusCode::kInvalidInput,
                  pre + "vertex x y z missing");
  AIRTREE_FAIL_IF(h.elements.size() > 2 || (h.elements.size() == 2 && h.elements[1].name != "face"),
                  StatusCode::kUnsupported, pre + "element " + quote(h.elements.back().name));
  const ply::Element& ve = h.elements[0];
  const char* want[3] = {"x", "y", "z"};
  AIRTREE_FAIL_IF(ve.properties.size() != 3, StatusCode::kUnsupported,
                  pre + "vertex properties: " + std::to_string(ve.properties.size()) +
                      " (float x y z expected)");
  for (int k = 0; k < 3; ++k) {
    const ply::Property& p = ve.properties[size_t(k)];
    AIRTREE_FAIL_IF(p.is_list || p.type != ply::Type::kF32 || p.name != want[k],
                    StatusCode::kUnsupported,
                    pre + "vertex property " + ply::type_name(p.type) + " " + quote(p.name));
  }
  const bool seen_face = h.elements.size() == 2;
  if (seen_face) {
    const ply::Element& fe = h.elements[1];
    AIRTREE_FAIL_IF(fe.properties.size() != 1, StatusCode::kUnsupported, pre + "face list missing");
    const ply::Property& p = fe.properties[0];
    AIRTREE_FAIL_IF(!p.is_list || p.count_type != ply::Type::kU8 || p.type != ply::Type::kI32,
                    StatusCode::kUnsupported,
                    pre + "face property " + quote(p.name) + " (list uchar int expected)");
  }
  for (const ply::Element& el : h.elements)
    AIRTREE_FAIL_IF(el.count > 0x7fffffffULL, StatusCode::kInvalidInput,
                    pre + "element " + el.name + " count " + std::to_string(el.count));
  const uint64_t nv = ve.count, nt = seen_face ? h.elements[1].count : 0;
  const size_t body = h.body;
  const uint64_t need = 12 * nv + 13 * nt;
  AIRTREE_FAIL_IF(bytes.size() - body < need, StatusCode::kInvalidInput,
                  pre + "truncated (" + std::to_string(bytes.size() - body) + " of " +
                      std::to_string(need) + " bytes)");
  const unsigned char* p = reinterpret_cast<const unsigned char*>(bytes.data()) + body;
  mesh->vertices.resize(3 * nv);
  for (uint64_t k = 0; k < 3 * nv; ++k) mesh->vertices[k] = get_f32(p + 4 * k);
  p += 12 * nv;
  mesh->triangles.resize(3 * nt);
  for (uint64_t t = 0; t < nt; ++t, p += 13) {
    AIRTREE_FAIL_IF(
        p[0] != 3, StatusCode::kUnsupported,
        pre + "face " + std::to_string(t) + " has " + std::to_string(p[0]) + " vertices");
    for (int c = 0; c < 3; ++c) {
      const uint32_t idx = get_u32(p + 1 + 4 * c);
      AIRTREE_FAIL_IF(idx >= nv, StatusCode::kInvalidInput,
                      pre + "face " + std::to_string(t) + " index " + std::to_string(int32_t(idx)));
      mesh->triangles[3 * t + c] = idx;
    }
  }
  return Status::Ok();
}

Status parse_stl(const std::string& path, const std::string& bytes, TriMesh* mesh) {
  const std::string pre = path + ": stl: ";
  AIRTREE_FAIL_IF(bytes.size() < 84, StatusCode::kInvalidInput, pre + "shorter than 84 bytes");
  const unsigned char* p = reinterpret_cast<const unsigned char*>(bytes.data());
  const uint64_t nt = get_u32(p + 80);
  AIRTREE_FAIL_IF(bytes.size() - 84 < 50 * nt, StatusCode::kInvalidInput,
                  pre + "truncated: " + std::to_string(nt) + " triangles declared");
  struct Key {
    uint32_t b[3];
    bool operator==(const Key& o) const {
      return b[0] == o.b[0] && b[1] == o.b[1] && b[2] == o.b[2];
    }
  };
  struct Hash {
    size_t operator()(const Key& k) const {
      return (size_t(k.b[0]) * 0x9e3779b97f4a7c15ull) ^ (size_t(k.b[1]) * 0xc2b2ae3d27d4eb4full) ^
             size_t(k.b[2]);
    }
  };
  std::unordered_map<Key, uint32_t, Hash> index;
  mesh->triangles.resize(3 * nt);
  for (uint64_t t = 0; t < nt; ++t) {
    const unsigned char* f = p + 84 + 50 * t + 12;
    for (int c = 0; c < 3; ++c) {
      Key k{{get_u32(f + 12 * c), get_u32(f + 12 * c + 4), get_u32(f + 12 * c + 8)}};
      auto it = index.find(k);
      uint32_t id;
      if (it == index.end()) {
        id = uint32_t(mesh->vertices.size() / 3);
        index.emplace(k, id);
        for (int a = 0; a < 3; ++a) mesh->vertices.push_back(get_f32(f + 12 * c + 4 * a));
      } else {
        id = it->second;
      }
      mesh->triangles[3 * t + c] = id;
    }
  }
  return Status::Ok();
}

Status parse_obj(const std::string& path, const std::string& bytes, TriMesh* mesh) {
  const std::string pre = path + ": obj: ";
  std::vector<long long> face_refs;  // raw 1-based (or negative) references, resolved below
  std::vector<size_t> face_vcount;   // vertex count at the time of each face (for negatives)
  size_t pos = 0, line_no = 0;
  while (pos < bytes.size()) {
    size_t eol = bytes.find('\n', pos);
    if (eol == std::string::npos) eol = bytes.size();
    std::string line = bytes.substr(pos, eol - pos);
    pos = eol + 1;
    ++line_no;
    if (line.size() >= 2 && line[0] == 'v' && (line[1] == ' ' || line[1] == '\t')) {
      double x, y, z;
      AIRTREE_FAIL_IF(std::sscanf(line.c_str() + 2, "%lf %lf %lf", &x, &y, &z) != 3,
                      StatusCode::kInvalidInput,
                      pre + "line " + std::to_string(line_no) + ": bad vertex");
      mesh->vertices.push_back(float(x));
      mesh->vertices.push_back(float(y));
      mesh->vertices.push_back(float(z));
    } else if (line.size() >= 2 && line[0] == 'f' && (line[1] == ' ' || line[1] == '\t')) {
      std::istringstream ls(line.substr(2));
      std::string tok;
      int n = 0;
      while (ls >> tok) {
        char* endp = nullptr;
        errno = 0;
        const long long r = std::strtoll(tok.c_str(), &endp, 10);
        AIRTREE_FAIL_IF(
            endp == tok.c_str() || errno != 0 || r == 0, StatusCode::kInvalidInput,
            pre + "line " + std::to_string(line_no) + ": bad face index " + detail::quote(tok));
        AIRTREE_FAIL_IF(
            ++n > 3, StatusCode::kUnsupported,
            pre + "line " + std::to_string(line_no) + ": polygon with more than 3 vertices");
        face_refs.push_back(r);
        face_vcount.push_back(mesh->vertices.size() / 3);
      }
      AIRTREE_FAIL_IF(n != 3, StatusCode::kInvalidInput,
                      pre + "line " + std::to_string(line_no) + ": face with " + std::to_string(n) +
                          " vertices");
    }
  }
  const long long nv = (long long)(mesh->vertices.size() / 3);
  mesh->triangles.resize(face_refs.size());
  for (size_t k = 0; k < face_refs.size(); ++k) {
    const long long r = face_refs[k];
    const long long idx = r > 0 ? r - 1 : (long long)face_vcount[k] + r;
    AIRTREE_FAIL_IF(idx < 0 || idx >= nv, StatusCode::kInvalidInput,
                    pre + "face index " + std::to_string(r) + " out of range");
    mesh->triangles[k] = uint32_t(idx);
  }
  return Status::Ok();
}

// bytes == nullptr: read the file at path; otherwise parse size bytes (path names them).
template <typename Parse>
Status read_with(const std::string& path, const char* fmt, TriMesh* mesh, Parse parse,
                 const unsigned char* data = nullptr, size_t size = 0) {
  if (!mesh) return Status::Error(StatusCode::kInvalidArgument, path + ": " + fmt + ": null mesh");
  mesh->vertices.clear();
  mesh->triangles.clear();
  return guarded(
      path + ": " + fmt,
      [&] {
        std::string bytes;
        if (data == nullptr)
          AIRTREE_TRY(read_all(path, fmt, &bytes));
        else
          bytes.assign(reinterpret_cast<const char*>(data), size);
        return parse(path, bytes, mesh);
      },
      [&] {
        mesh->vertices.clear();
        mesh->triangles.clear();
      });
}

}  // namespace

Status write_mesh(const std::string& path, const TriMesh& mesh, const VolumeGeometry& geometry,
                  MeshSpace space) {
  return guarded(path + ": mesh", [&] { return write_impl(path, mesh, geometry, space); });
}

Status read_mesh_ply(const std::string& path, TriMesh* mesh) {
  return read_with(path, "ply", mesh, parse_ply);
}
Status read_mesh_stl(const std::string& path, TriMesh* mesh) {
  return read_with(path, "stl", mesh, parse_stl);
}
Status read_mesh_obj(const std::string& path, TriMesh* mesh) {
  return read_with(path, "obj", mesh, parse_obj);
}
Status read_mesh_vtk(const std::string& path, TriMesh* mesh) {
  return read_with(path, "vtk", mesh, detail::vtk::parse_legacy);
}
Status read_mesh_vtp(const std::string& path, TriMesh* mesh) {
  return read_with(path, "vtp", mesh, detail::vtk::parse_vtp);
}

Status parse_mesh(const unsigned char* data, size_t size, MeshFormat format,
                  const std::string& name, TriMesh* mesh) {
  static const unsigned char kEmpty = 0;
  if (data == nullptr) data = &kEmpty, size = 0;
  if (uint64_t(size) > kMaxMeshFileBytes)
    return Status::Error(StatusCode::kLimitExceeded, name + ": mesh: too large");
  switch (format) {
    case MeshFormat::kPly:
      return read_with(name, "ply", mesh, parse_ply, data, size);
    case MeshFormat::kStl:
      return read_with(name, "stl", mesh, parse_stl, data, size);
    case MeshFormat::kObj:
      return read_with(name, "obj", mesh, parse_obj, data, size);
    case MeshFormat::kVtk:
      return read_with(name, "vtk", mesh, detail::vtk::parse_legacy, data, size);
    case MeshFormat::kVtp:
      return read_with(name, "vtp", mesh, detail::vtk::parse_vtp, data, size);
  }
  return Status::Error(StatusCode::kInvalidArgument, name + ": unknown mesh format");
}

}  // namespace io
}  // namespace airtree
