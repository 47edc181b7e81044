// VTK polydata writers and strict readers for triangle meshes (mesh_vtk.h).
#include "mesh_vtk.h"

#include <cmath>
#include <cstdlib>
#include <cstring>

#include "text_header.h"

namespace airtree::io::detail::vtk {
namespace {

void put_be32(std::string* b, uint32_t v) {
  const char c[4] = {char(v >> 24), char(v >> 16), char(v >> 8), char(v)};
  b->append(c, 4);
}
void put_be_f32(std::string* b, float f) {
  uint32_t v;
  std::memcpy(&v, &f, 4);
  put_be32(b, v);
}
uint32_t get_be32(const unsigned char* p) {
  return uint32_t(p[0]) << 24 | uint32_t(p[1]) << 16 | uint32_t(p[2]) << 8 | uint32_t(p[3]);
}
float get_be_f32(const unsigned char* p) {
  const uint32_t v = get_be32(p);
  float f;
  std::memcpy(&f, &v, 4);
  return f;
}
void put_le(std::string* b, uint64_t v, int bytes) {
  for (int k = 0; k < bytes; ++k) b->push_back(char(v >> (8 * k)));
}
void put_le_f32(std::string* b, float f) {
  uint32_t v;
  std::memcpy(&v, &f, 4);
  put_le(b, v, 4);
}
uint64_t get_le(const unsigned char* p, int bytes) {
  uint64_t v = 0;
  for (int k = bytes - 1; k >= 0; --k) v = v << 8 | p[k];
  return v;
}

}  // namespace

std::vector<float> vertex_normals(const std::vector<float>& pts, const std::vector<uint32_t>& tri) {
  std::vector<double> acc(pts.size(), 0.0);
  for (size_t t = 0; t + 2 < tri.size(); t += 3) {
    const float* a = &pts[3 * size_t(tri[t])];
    const float* b = &pts[3 * size_t(tri[t + 1])];
    const float* c = &pts[3 * size_t(tri[t + 2])];
    const double u[3] = {double(b[0]) - a[0], double(b[1]) - a[1], double(b[2]) - a[2]};
    const double v[3] = {double(c[0]) - a[0], double(c[1]) - a[1], double(c[2]) - a[2]};
    // |u x v| is twice the area: the sum weights each triangle by its area.
    const double n[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2],
                         u[0] * v[1] - u[1] * v[0]};
    for (int k = 0; k < 3; ++k)
      for (int x = 0; x < 3; ++x) acc[3 * size_t(tri[t + k]) + x] += n[x];
  }
  std::vector<float> out(pts.size(), 0.0f);
  for (size_t v = 0; v + 2 < acc.size(); v += 3) {
    const double len =
        std::sqrt(acc[v] * acc[v] + acc[v + 1] * acc[v + 1] + acc[v + 2] * acc[v + 2]);
    if (len > 0)
      for (int x = 0; x < 3; ++x) out[v + x] = float(acc[v + x] / len);
  }
  return out;
}

std::string legacy_bytes(const PolyData& m, const std::string& title) {
  const size_t nv = m.points->size() / 3, nt = m.triangles->size() / 3;
  std::string t = title.substr(0, 255);
  for (char& c : t)
    if (c == '\n' || c == '\r') c = ' ';
  std::string b = "# vtk DataFile Version 4.2\n" + t + "\nBINARY\nDATASET POLYDATA\n";
  b.reserve(b.size() + 24 * nv + 16 * nt + 128);
  b += "POINTS " + std::to_string(nv) + " float\n";
  for (float f : *m.points) put_be_f32(&b, f);
  b += "\nPOLYGONS " + std::to_string(nt) + " " + std::to_string(4 * nt) + "\n";
  for (size_t k = 0; k < nt; ++k) {
    put_be32(&b, 3);
    for (int c = 0; c < 3; ++c) put_be32(&b, (*m.triangles)[3 * k + c]);
  }
  b += "\nPOINT_DATA " + std::to_string(nv) + "\nNORMALS Normals float\n";
  for (float f : *m.normals) put_be_f32(&b, f);
  b += "\n";
  return b;
}

std::string vtp_bytes(const PolyData& m, const std::string& space, const std::string& comment) {
  const uint64_t nv = m.points->size() / 3, nt = m.triangles->size() / 3;
  // Appended blocks, each a UInt64 byte count then the bytes: points, normals, connectivity,
  // offsets.
  const uint64_t sizes[4] = {12 * nv, 12 * nv, 8 * 3 * nt, 8 * nt};
  uint64_t offset[4], at = 0;
  for (int k = 0; k < 4; ++k) offset[k] = at, at += 8 + sizes[k];
  std::string c = comment;
  for (size_t p; (p = c.find("--")) != std::string::npos;) c.replace(p, 2, "- ");
  auto num = [](uint64_t v) { return std::to_string(v); };
  std::string b = "<?xml version=\"1.0\"?>\n<!-- " + c + " -->\n";
  b += "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" "
       "header_type=\"UInt64\">\n  <PolyData>\n";
  if (!space.empty()) {
    // A vtkStringArray in ASCII: the characters' codes, each string ended by 0.
    std::string codes;
    for (unsigned char ch : space) codes += std::to_string(int(ch)) + " ";
    b += "    <FieldData>\n      <Array type=\"String\" Name=\"SPACE\" NumberOfTuples=\"1\" "
         "format=\"ascii\">" +
         codes + "0</Array>\n    </FieldData>\n";
  }
  b += "    <Piece NumberOfPoints=\"" + num(nv) +
       "\" NumberOfVerts=\"0\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"" +
       num(nt) + "\">\n";
  b += "      <PointData Normals=\"Normals\">\n        <DataArray type=\"Float32\" "
       "Name=\"Normals\" NumberOfComponents=\"3\" format=\"appended\" offset=\"" +
       num(offset[1]) + "\"/>\n      </PointData>\n";
  b += "      <Points>\n        <DataArray type=\"Float32\" Name=\"Points\" "
       "NumberOfComponents=\"3\" format=\"appended\" offset=\"" +
       num(offset[0]) + "\"/>\n      </Points>\n";
  b += "      <Polys>\n        <DataArray type=\"Int64\" Name=\"connectivity\" "
       "format=\"appended\" offset=\"" +
       num(offset[2]) +
       "\"/>\n        <DataArray type=\"Int64\" Name=\"offsets\" format=\"appended\" offset=\"" +
       num(offset[3]) + "\"/>\n      </Polys>\n";
  b += "    </Piece>\n  </PolyData>\n  <AppendedData encoding=\"raw\">\n   _";
  b.reserve(b.size() + at + 64);
  put_le(&b, sizes[0], 8);
  for (float f : *m.points) put_le_f32(&b, f);
  put_le(&b, sizes[1], 8);
  for (float f : *m.normals) put_le_f32(&b, f);
  put_le(&b, sizes[2], 8);
  for (uint32_t i : *m.triangles) put_le(&b, i, 8);
  put_le(&b, sizes[3], 8);
  for (uint64_t k = 1; k <= nt; ++k) put_le(&b, 3 * k, 8);
  b += "\n  </AppendedData>\n</VTKFile>\n";
  return b;
}

namespace {

// A cursor over the legacy header's text lines and binary blocks.
struct Cursor {
  const std::string& s;
  size_t pos = 0;
  // The next line (without '\n'), skipping empty lines; false at the end.
  bool line(std::string* out) {
    while (pos < s.size()) {
      const size_t eol = s.find('\n', pos);
      const size_t end = eol == std::string::npos ? s.size() : eol;
      std::string l = s.substr(pos, std::min<size_t>(end - pos, 1024));
      pos = end == s.size() ? end : end + 1;
      while (!l.empty() && (l.back() == '\r' || l.back() == ' ' || l.back() == '\t')) l.pop_back();
      if (!l.empty()) {
        *out = l;
        return true;
      }
    }
    return false;
  }
};

// "WORD N" or "WORD N M" with decimal counts; false when the line has another form.
bool counts(const std::string& line, const char* word, uint64_t* a, uint64_t* b,
            std::string* rest) {
  const size_t n = std::strlen(word);
  if (line.compare(0, n, word) != 0 || line.size() <= n || line[n] != ' ') return false;
  const char* p = line.c_str() + n;
  char* end = nullptr;
  if (!(*p == ' ' && p[1] >= '0' && p[1] <= '9')) return false;
  *a = std::strtoull(p + 1, &end, 10);
  if (b) {
    if (!(*end == ' ' && end[1] >= '0' && end[1] <= '9')) return false;
    *b = std::strtoull(end + 1, &end, 10);
  }
  *rest = end;
  return true;
}

}  // namespace

Status parse_legacy(const std::string& name, const std::string& bytes, TriMesh* mesh) {
  const std::string pre = name + ": vtk: ";
  Cursor cur{bytes};
  std::string l;
  AIRTREE_FAIL_IF(!cur.line(&l) || l.rfind("# vtk DataFile Version ", 0) != 0,
                  StatusCode::kInvalidInput, pre + "not a legacy VTK file");
  AIRTREE_FAIL_IF(!cur.line(&l), StatusCode::kInvalidInput, pre + "no title line");
  AIRTREE_FAIL_IF(!cur.line(&l), StatusCode::kInvalidInput, pre + "no file type");
  AIRTREE_FAIL_IF(l != "BINARY", StatusCode::kUnsupported,
                  pre + "file type " + detail::quote(l) + " (BINARY expected)");
  AIRTREE_FAIL_IF(!cur.line(&l) || l != "DATASET POLYDATA", StatusCode::kUnsupported,
                  pre + "dataset " + detail::quote(l) + " (DATASET POLYDATA expected)");
  uint64_t nv = 0, nt = 0, size = 0;
  std::string rest;
  AIRTREE_FAIL_IF(!cur.line(&l) || !counts(l, "POINTS", &nv, nullptr, &rest),
                  StatusCode::kInvalidInput, pre + "POINTS expected, got " + detail::quote(l));
  AIRTREE_FAIL_IF(rest != " float", StatusCode::kUnsupported,
                  pre + "points of type" + detail::quote(rest) + " (float expected)");
  AIRTREE_FAIL_IF(nv > 0x7fffffffULL || bytes.size() - cur.pos < 12 * nv, StatusCode::kInvalidInput,
                  pre + "truncated: " + std::to_string(nv) + " points declared");
  const unsigned char* p = reinterpret_cast<const unsigned char*>(bytes.data()) + cur.pos;
  mesh->vertices.resize(3 * nv);
  for (uint64_t k = 0; k < 3 * nv; ++k) mesh->vertices[k] = get_be_f32(p + 4 * k);
  cur.pos += 12 * nv;
  if (!cur.line(&l)) return Status::Ok();  // points only
  AIRTREE_FAIL_IF(!counts(l, "POLYGONS", &nt, &size, &rest) || !rest.empty(),
                  StatusCode::kUnsupported, pre + "POLYGONS expected, got " + detail::quote(l));
  AIRTREE_FAIL_IF(
      nt > 0x7fffffffULL || size != 4 * nt, StatusCode::kUnsupported,
      pre + "POLYGONS " + std::to_string(nt) + " " + std::to_string(size) + " (triangles only)");
  AIRTREE_FAIL_IF(bytes.size() - cur.pos < 16 * nt, StatusCode::kInvalidInput,
                  pre + "truncated: " + std::to_string(nt) + " polygons declared");
  p = reinterpret_cast<const unsigned char*>(bytes.data()) + cur.pos;
  mesh->triangles.resize(3 * nt);
  for (uint64_t t = 0; t < nt; ++t, p += 16) {
    AIRTREE_FAIL_IF(
        get_be32(p) != 3, StatusCode::kUnsupported,
        pre + "polygon " + std::to_string(t) + " has " + std::to_string(get_be32(p)) + " vertices");
    for (int c = 0; c < 3; ++c) {
      const uint32_t idx = get_be32(p + 4 + 4 * c);
      AIRTREE_FAIL_IF(
          idx >= nv, StatusCode::kInvalidInput,
          pre + "polygon " + std::to_string(t) + " index " + std::to_string(int32_t(idx)));
      mesh->triangles[3 * t + c] = idx;
    }
  }
  return Status::Ok();  // POINT_DATA (normals) is not needed
}

namespace {

// The value of attribute `key` in the XML start tag that begins at `tag` (up to its '>'); false
// when absent.
bool attribute(const std::string& s, size_t tag, const char* key, std::string* value) {
  const size_t end = s.find('>', tag);
  if (end == std::string::npos) return false;
  const std::string want = std::string(" ") + key + "=\"";
  const size_t at = s.find(want, tag);
  if (at == std::string::npos || at > end) return false;
  const size_t b = at + want.size(), e = s.find('"', b);
  if (e == std::string::npos || e > end) return false;
  *value = s.substr(b, e - b);
  return true;
}

bool parse_u64(const std::string& v, uint64_t* out) {
  if (v.empty() || v.size() > 19 || v.find_first_not_of("0123456789") != std::string::npos)
    return false;
  *out = std::strtoull(v.c_str(), nullptr, 10);
  return true;
}

}  // namespace

Status parse_vtp(const std::string& name, const std::string& bytes, TriMesh* mesh) {
  const std::string pre = name + ": vtp: ";
  using detail::quote;
  // The XML part ends at the appended data's '_' (raw bytes may hold anything after it).
  const size_t ad = bytes.find("<AppendedData");
  const size_t vf = bytes.find("<VTKFile");
  AIRTREE_FAIL_IF(vf == std::string::npos || vf > 4096, StatusCode::kInvalidInput,
                  pre + "no <VTKFile> element");
  std::string v;
  AIRTREE_FAIL_IF(!attribute(bytes, vf, "type", &v) || v != "PolyData", StatusCode::kUnsupported,
                  pre + "VTKFile type " + quote(v) + " (PolyData expected)");
  AIRTREE_FAIL_IF(attribute(bytes, vf, "compressor", &v), StatusCode::kUnsupported,
                  pre + "compressed data (" + quote(v) + ")");
  AIRTREE_FAIL_IF(!attribute(bytes, vf, "byte_order", &v) || v != "LittleEndian",
                  StatusCode::kUnsupported, pre + "byte order " + quote(v));
  int header_bytes = 4;
  if (attribute(bytes, vf, "header_type", &v)) {
    AIRTREE_FAIL_IF(v != "UInt64" && v != "UInt32", StatusCode::kUnsupported,
                    pre + "header_type " + quote(v));
    header_bytes = v == "UInt64" ? 8 : 4;
  }
  AIRTREE_FAIL_IF(ad == std::string::npos, StatusCode::kUnsupported,
                  pre + "no appended data (only appended raw arrays are read)");
  AIRTREE_FAIL_IF(!attribute(bytes, ad, "encoding", &v) || v != "raw", StatusCode::kUnsupported,
                  pre + "appended encoding " + quote(v) + " (raw expected)");
  const size_t underscore = bytes.find('_', ad);
  AIRTREE_FAIL_IF(underscore == std::string::npos, StatusCode::kInvalidInput,
                  pre + "appended data without '_'");
  const std::string xml = bytes.substr(0, ad);
  const size_t piece = xml.find("<Piece");
  AIRTREE_FAIL_IF(piece == std::string::npos || xml.find("<Piece", piece + 1) != std::string::npos,
                  StatusCode::kUnsupported, pre + "one <Piece> expected");
  uint64_t nv = 0, nt = 0;
  AIRTREE_FAIL_IF(
      !attribute(xml, piece, "NumberOfPoints", &v) || !parse_u64(v, &nv) || nv > 0x7fffffffULL,
      StatusCode::kInvalidInput, pre + "NumberOfPoints " + quote(v));
  AIRTREE_FAIL_IF(
      !attribute(xml, piece, "NumberOfPolys", &v) || !parse_u64(v, &nt) || nt > 0x7fffffffULL,
      StatusCode::kInvalidInput, pre + "NumberOfPolys " + quote(v));
  for (const char* other : {"NumberOfVerts", "NumberOfLines", "NumberOfStrips"}) {
    uint64_t n = 0;
    AIRTREE_FAIL_IF(attribute(xml, piece, other, &v) && (!parse_u64(v, &n) || n != 0),
                    StatusCode::kUnsupported, pre + other + " " + quote(v) + " (triangles only)");
  }
  // One appended array: the data array named `array` after the section tag `section`.
  const unsigned char* data = reinterpret_cast<const unsigned char*>(bytes.data()) + underscore + 1;
  const uint64_t avail = bytes.size() - underscore - 1;
  auto block = [&](const char* section, const char* array, uint64_t count, const char* const* types,
                   int* type_bytes, const unsigned char** out) -> Status {
    const size_t sec = xml.find(std::string("<") + section + ">");
    AIRTREE_FAIL_IF(sec == std::string::npos || sec < piece, StatusCode::kInvalidInput,
                    pre + "no <" + section + ">");
    const size_t arr = xml.find(std::string("Name=\"") + array + "\"", sec);
    const size_t tag = arr == std::string::npos ? arr : xml.rfind("<DataArray", arr);
    AIRTREE_FAIL_IF(tag == std::string::npos || tag < sec, StatusCode::kInvalidInput,
                    pre + "no " + array + " array in <" + section + ">");
    AIRTREE_FAIL_IF(!attribute(xml, tag, "format", &v) || v != "appended", StatusCode::kUnsupported,
                    pre + array + ": format " + quote(v) + " (appended expected)");
    AIRTREE_FAIL_IF(!attribute(xml, tag, "type", &v), StatusCode::kInvalidInput,
                    pre + array + ": no type");
    *type_bytes = 0;
    for (int k = 0; types[k]; ++k)
      if (v == types[k]) *type_bytes = (v == "Int32" || v == "Float32") ? 4 : 8;
    AIRTREE_FAIL_IF(*type_bytes == 0, StatusCode::kUnsupported, pre + array + ": type " + quote(v));
    uint64_t off = 0;
    AIRTREE_FAIL_IF(!attribute(xml, tag, "offset", &v) || !parse_u64(v, &off),
                    StatusCode::kInvalidInput, pre + array + ": offset " + quote(v));
    AIRTREE_FAIL_IF(off > avail || avail - off < uint64_t(header_bytes), StatusCode::kInvalidInput,
                    pre + array + ": offset " + std::to_string(off) + " past the data");
    const uint64_t size = get_le(data + off, header_bytes);
    AIRTREE_FAIL_IF(size != count * uint64_t(*type_bytes), StatusCode::kInvalidInput,
                    pre + array + ": " + std::to_string(size) + " bytes for " +
                        std::to_string(count) + " values");
    AIRTREE_FAIL_IF(avail - off - uint64_t(header_bytes) < size, StatusCode::kInvalidInput,
                    pre + array + ": truncated");
    *out = data + off + header_bytes;
    return Status::Ok();
  };
  static const char* const kFloat[] = {"Float32", nullptr};
  static const char* const kInt[] = {"Int64", "Int32", nullptr};
  int pb = 0, cb = 0, ob = 0;
  const unsigned char *pts = nullptr, *conn = nullptr, *offs = nullptr;
  AIRTREE_TRY(block("Points", "Points", 3 * nv, kFloat, &pb, &pts));
  mesh->vertices.resize(3 * nv);
  for (uint64_t k = 0; k < 3 * nv; ++k) {
    const uint32_t u = uint32_t(get_le(pts + 4 * k, 4));
    std::memcpy(&mesh->vertices[k], &u, 4);
  }
  if (nt == 0) return Status::Ok();
  AIRTREE_TRY(block("Polys", "connectivity", 3 * nt, kInt, &cb, &conn));
  AIRTREE_TRY(block("Polys", "offsets", nt, kInt, &ob, &offs));
  mesh->triangles.resize(3 * nt);
  for (uint64_t t = 0; t < nt; ++t) {
    const uint64_t o = get_le(offs + uint64_t(ob) * t, ob);
    AIRTREE_FAIL_IF(o != 3 * (t + 1), StatusCode::kUnsupported,
                    pre + "polygon " + std::to_string(t) + " is not a triangle");
    for (int c = 0; c < 3; ++c) {
      const uint64_t idx = get_le(conn + uint64_t(cb) * (3 * t + c), cb);
      AIRTREE_FAIL_IF(
          idx >= nv, StatusCode::kInvalidInput,
          pre + "polygon " + std::to_string(t) + " index " + std::to_string(int64_t(idx)));
      mesh->triangles[3 * t + c] = uint32_t(idx);
    }
  }
  return Status::Ok();
}

}  // namespace airtree::io::detail::vtk
