// Point sets as binary little-endian PLY: atomic writers and a bounded, validating reader.
#include "airtree/io/point_io.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <new>

#include "airtree/io/mapped_file.h"

namespace airtree::io {

namespace {

Status io_error(const std::string& path, const char* what, int err) {
  return Status::Error(StatusCode::kIoError, path + ": ply: " + what + ": " + std::strerror(err));
}

inline void put_u32(unsigned char* p, uint32_t v) noexcept {
  p[0] = uint8_t(v), p[1] = uint8_t(v >> 8), p[2] = uint8_t(v >> 16), p[3] = uint8_t(v >> 24);
}
inline void put_f32(unsigned char* p, float f) noexcept {
  uint32_t v;
  std::memcpy(&v, &f, 4);
  put_u32(p, v);
}

// Writes header + count records of record_size bytes produced by encode(i, dst) to a temporary
// file next to path, then renames it over path. The temporary is removed on every failure.
template <typename Encode>
Status write_atomic(const std::string& path, const std::string& header, size_t count,
                    size_t record_size, Encode&& encode) {
  std::string tmpl = path + ".tmp.XXXXXX";
  std::vector<char> name(tmpl.begin(), tmpl.end());
  name.push_back('\0');
  const int fd = ::mkstemp(name.data());
  if (fd < 0) return io_error(path, "cannot create temporary file", errno);
  const std::string tmp(name.data());
  auto fail = [&](const char* what, int err) {
    ::unlink(tmp.c_str());
    return io_error(path, what, err);
  };
  ::fchmod(fd, 0644);
  FILE* f = ::fdopen(fd, "wb");
  if (f == nullptr) {
    const int err = errno;
    ::close(fd);
    return fail("cannot open temporary file", err);
  }
  bool ok = std::fwrite(header.data(), 1, header.size(), f) == header.size();
  std::vector<unsigned char> buf;
  const size_t batch = 4096;
  buf.resize(batch * record_size);
  for (size_t b = 0; ok && b < count; b += batch) {
    const size_t e = std::min(count, b + batch);
    for (size_t i = b; i < e; ++i) encode(i, &buf[(i - b) * record_size]);
    ok = std::fwrite(buf.data(), record_size, e - b, f) == e - b;
  }
  int err = ok ? 0 : errno;
  if (ok && std::fflush(f) != 0) ok = false, err = errno;
  if (std::fclose(f) != 0 && ok) ok = false, err = errno;
  if (!ok) return fail("write failed", err ? err : EIO);
  if (std::rename(tmp.c_str(), path.c_str()) != 0) return fail("cannot rename temporary file", errno);
  return Status::Ok();
}

std::string header_for(size_t count, const char* props) {
  return std::string("ply\nformat binary_little_endian 1.0\ncomment airtree points, ijk coordinates\n") +
         "element vertex " + std::to_string(count) + "\n" + props + "end_header\n";
}

}  // namespace

Status write_core_points_ply(const std::string& path, const std::vector<CorePoint>& points) {
  try {
    const std::string h = header_for(points.size(),
                                     "property float x\nproperty float y\nproperty float z\n"
                                     "property float uncertainty\nproperty float threshold\n"
                                     "property uchar orientation\nproperty uint size\n");
    return write_atomic(path, h, points.size(), 25, [&](size_t i, unsigned char* d) {
      const CorePoint& p = points[i];
      put_f32(d, p.x), put_f32(d + 4, p.y), put_f32(d + 8, p.z);
      put_f32(d + 12, p.uncertainty), put_f32(d + 16, p.threshold);
      d[20] = p.orientation;
      put_u32(d + 21, p.size);
    });
  } catch (const std::bad_alloc&) {
    return Status::Error(StatusCode::kLimitExceeded, path + ": ply: out of memory");
  }
}

Status write_wall_points_ply(const std::string& path, const std::vector<WallPoint>& points) {
  try {
    const std::string h = header_for(points.size(),
                                     "property float x\nproperty float y\nproperty float z\n"
                                     "property float uncertainty\n");
    return write_atomic(path, h, points.size(), 16, [&](size_t i, unsigned char* d) {
      const WallPoint& p = points[i];
      put_f32(d, p.x), put_f32(d + 4, p.y), put_f32(d + 8, p.z), put_f32(d + 12, p.uncertainty);
    });
  } catch (const std::bad_alloc&) {
    return Status::Error(StatusCode::kLimitExceeded, path + ": ply: out of memory");
  }
}

// ---------------------------------------------------------------------------------------------
// Reader.

namespace {

enum class PlyType { kI8, kU8, kI16, kU16, kI32, kU32, kF32, kF64, kBad };

PlyType parse_type(const std::string& s) {
  if (s == "char" || s == "int8") return PlyType::kI8;
  if (s == "uchar" || s == "uint8") return PlyType::kU8;
  if (s == "short" || s == "int16") return PlyType::kI16;
  if (s == "ushort" || s == "uint16") return PlyType::kU16;
  if (s == "int" || s == "int32") return PlyType::kI32;
  if (s == "uint" || s == "uint32") return PlyType::kU32;
  if (s == "float" || s == "float32") return PlyType::kF32;
  if (s == "double" || s == "float64") return PlyType::kF64;
  return PlyType::kBad;
}

size_t type_size(PlyType t) {
  switch (t) {
    case PlyType::kI8: case PlyType::kU8: return 1;
    case PlyType::kI16: case PlyType::kU16: return 2;
    case PlyType::kI32: case PlyType::kU32: case PlyType::kF32: return 4;
    case PlyType::kF64: return 8;
    case PlyType::kBad: return 0;
  }
  return 0;
}

double load(const unsigned char* p, PlyType t) {
  uint64_t v = 0;
  const size_t n = type_size(t);
  for (size_t i = 0; i < n; ++i) v |= uint64_t(p[i]) << (8 * i);
  switch (t) {
    case PlyType::kI8: return double(int8_t(uint8_t(v)));
    case PlyType::kU8: return double(uint8_t(v));
    case PlyType::kI16: return double(int16_t(uint16_t(v)));
    case PlyType::kU16: return double(uint16_t(v));
    case PlyType::kI32: return double(int32_t(uint32_t(v)));
    case PlyType::kU32: return double(uint32_t(v));
    case PlyType::kF32: { const uint32_t u = uint32_t(v); float f; std::memcpy(&f, &u, 4); return f; }
    case PlyType::kF64: { double d; std::memcpy(&d, &v, 8); return d; }
    case PlyType::kBad: return 0;
  }
  return 0;
}

struct Element {
  std::string name;
  uint64_t count = 0;
  size_t stride = 0;
  bool has_list = false;
  // offsets of the properties we read, or SIZE_MAX
  size_t off[7] = {SIZE_MAX, SIZE_MAX, SIZE_MAX, SIZE_MAX, SIZE_MAX, SIZE_MAX, SIZE_MAX};
  PlyType type[7] = {};
};

const char* const kFields[7] = {"x", "y", "z", "uncertainty", "threshold", "orientation", "size"};

bool parse_count(const std::string& s, uint64_t* out) {
  if (s.empty() || s.size() > 19) return false;
  uint64_t v = 0;
  for (char c : s) {
    if (c < '0' || c > '9') return false;
    v = v * 10 + uint64_t(c - '0');
  }
  *out = v;
  return true;
}

std::vector<std::string> split_words(const std::string& line) {
  std::vector<std::string> w;
  size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    size_t j = i;
    while (j < line.size() && line[j] != ' ' && line[j] != '\t') ++j;
    if (j > i) w.push_back(line.substr(i, j - i));
    i = j;
  }
  return w;
}

Status parse_impl(const unsigned char* data, size_t size, const std::string& name,
                  std::vector<CorePoint>* out, size_t max_points) {
  out->clear();
  auto bad = [&](const std::string& what) { return Status::Error(StatusCode::kInvalidInput, name + ": ply: " + what); };
  AIRTREE_FAIL_IF(size < 4 || std::memcmp(data, "ply", 3) != 0 || (data[3] != '\n' && data[3] != '\r'),
                  StatusCode::kInvalidInput, name + ": ply: bad magic");
  const size_t limit = std::min<size_t>(size, 65536);
  size_t pos = 0;
  std::vector<Element> elems;
  bool format_ok = false, ended = false;
  for (int line_no = 0; pos < limit; ++line_no) {
    size_t e = pos;
    while (e < limit && data[e] != '\n') ++e;
    if (e >= limit) break;
    std::string line(reinterpret_cast<const char*>(data) + pos, e - pos);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    pos = e + 1;
    if (line_no == 0) continue;  // "ply"
    const std::vector<std::string> w = split_words(line);
    if (w.empty()) continue;
    if (w[0] == "end_header") { ended = true; break; }
    if (w[0] == "comment" || w[0] == "obj_info") continue;
    if (w[0] == "format") {
      AIRTREE_FAIL_IF(w.size() != 3, StatusCode::kInvalidInput, name + ": ply: format: malformed line");
      AIRTREE_FAIL_IF(w[1] == "ascii" || w[1] == "binary_big_endian", StatusCode::kUnsupported,
                      name + ": ply: format: " + w[1] + " is not supported");
      if (w[1] != "binary_little_endian") return bad("format: unknown '" + w[1] + "'");
      format_ok = true;
    } else if (w[0] == "element") {
      if (w.size() != 3) return bad("element: malformed line");
      Element el;
      el.name = w[1];
      if (!parse_count(w[2], &el.count)) return bad("element " + w[1] + ": bad count '" + w[2] + "'");
      elems.push_back(el);
    } else if (w[0] == "property") {
      if (elems.empty()) return bad("property before any element");
      Element& el = elems.back();
      if (w.size() >= 2 && w[1] == "list") {
        if (w.size() != 5) return bad("property list: malformed line");
        el.has_list = true;
        continue;
      }
      if (w.size() != 3) return bad("property: malformed line");
      const PlyType t = parse_type(w[1]);
      if (t == PlyType::kBad) return bad("property " + w[2] + ": unknown type '" + w[1] + "'");
      for (int f = 0; f < 7; ++f)
        if (w[2] == kFields[f] && el.off[f] == SIZE_MAX) el.off[f] = el.stride, el.type[f] = t;
      el.stride += type_size(t);
      if (el.stride > 4096) return bad("element " + el.name + ": too many properties");
    } else {
      return bad("header: unknown keyword '" + w[0] + "'");
    }
  }
  if (!ended) return bad("header: no end_header in the first 64 KiB");
  if (!format_ok) return bad("format: missing");
  // Skip elements before vertex (fixed-size records only).
  size_t offset = pos;
  const Element* vertex = nullptr;
  for (const Element& el : elems) {
    if (el.name == "vertex") { vertex = &el; break; }
    AIRTREE_FAIL_IF(el.has_list, StatusCode::kUnsupported,
                    name + ": ply: element " + el.name + ": list before vertex is not supported");
    const uint64_t bytes = el.count * uint64_t(el.stride);
    if (el.stride != 0 && el.count > (size - offset) / el.stride) return bad("element " + el.name + ": truncated");
    offset += size_t(bytes);
  }
  if (vertex == nullptr) return bad("element vertex: missing");
  if (vertex->has_list) return Status::Error(StatusCode::kUnsupported, name + ": ply: element vertex: list properties are not supported");
  for (int f = 0; f < 3; ++f)
    if (vertex->off[f] == SIZE_MAX) return bad(std::string("property ") + kFields[f] + ": missing");
  AIRTREE_FAIL_IF(vertex->count > max_points, StatusCode::kLimitExceeded,
                  name + ": ply: element vertex: count " + std::to_string(vertex->count) + " exceeds the limit");
  if (vertex->count > (size - offset) / vertex->stride) return bad("element vertex: truncated");
  out->resize(size_t(vertex->count));
  for (size_t i = 0; i < out->size(); ++i) {
    const unsigned char* rec = data + offset + i * vertex->stride;
    double v[7] = {0, 0, 0, 0, 0, 0, 0};
    for (int f = 0; f < 7; ++f)
      if (vertex->off[f] != SIZE_MAX) v[f] = load(rec + vertex->off[f], vertex->type[f]);
    CorePoint& p = (*out)[i];
    p.x = float(v[0]), p.y = float(v[1]), p.z = float(v[2]);
    p.uncertainty = float(v[3]), p.threshold = float(v[4]);
    if (!(std::isfinite(v[5]) && v[5] >= 0 && v[5] <= 255))
      return bad("vertex " + std::to_string(i) + ": orientation out of range");
    if (!(std::isfinite(v[6]) && v[6] >= 0 && v[6] <= 4294967295.0))
      return bad("vertex " + std::to_string(i) + ": size out of range");
    p.orientation = uint8_t(v[5]);
    p.size = uint32_t(v[6]);
  }
  return Status::Ok();
}

}  // namespace

Status parse_core_points_ply(const unsigned char* data, size_t size, const std::string& name,
                             std::vector<CorePoint>* out, size_t max_points) {
  if (out == nullptr) return Status::Error(StatusCode::kInvalidArgument, name + ": ply: out is null");
  try {
    Status s = parse_impl(data, size, name, out, max_points);
    if (!s.ok()) out->clear();
    return s;
  } catch (const std::bad_alloc&) {
    out->clear();
    return Status::Error(StatusCode::kLimitExceeded, name + ": ply: out of memory");
  }
}

Status read_core_points_ply(const std::string& path, std::vector<CorePoint>* out, size_t max_points) {
  MappedFile f;
  AIRTREE_TRY(MappedFile::map_file(path, &f));
  return parse_core_points_ply(f.data(), f.size(), path, out, max_points);
}

Status read_wall_points_ply(const std::string& path, std::vector<WallPoint>* out, size_t max_points) {
  if (out == nullptr) return Status::Error(StatusCode::kInvalidArgument, path + ": ply: out is null");
  std::vector<CorePoint> tmp;
  Status s = read_core_points_ply(path, &tmp, max_points);
  out->clear();
  if (!s.ok()) return s;
  try {
    out->resize(tmp.size());
  } catch (const std::bad_alloc&) {
    return Status::Error(StatusCode::kLimitExceeded, path + ": ply: out of memory");
  }
  for (size_t i = 0; i < tmp.size(); ++i)
    (*out)[i] = WallPoint{tmp[i].x, tmp[i].y, tmp[i].z, tmp[i].uncertainty};
  return Status::Ok();
}

}  // namespace airtree::io
