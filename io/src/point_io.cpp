// Point sets as binary little-endian PLY: atomic writers and a bounded, validating reader.
#include "airtree/io/point_io.h"

#include <cmath>
#include <cstdint>
#include <cstring>
#include <new>

#include "airtree/io/atomic_file.h"
#include "airtree/io/boundary.h"
#include "airtree/io/mapped_file.h"
#include "ply.h"
#include "text_header.h"

namespace airtree::io {

namespace {

namespace ply = detail::ply;

// Writes the header + count records of record_size bytes produced by encode(i, dst) through one
// AtomicFile, in batches (the temporary is removed on every failure).
template <typename Encode>
Status write_records(const std::string& path, const std::string& header, size_t count,
                     size_t record_size, Encode&& encode) {
  AtomicFile f;
  AIRTREE_TRY(f.open(path, "ply"));
  AIRTREE_TRY(f.write(header.data(), header.size()));
  const size_t batch = 4096;
  std::vector<unsigned char> buf(batch * record_size);
  for (size_t b = 0; b < count; b += batch) {
    const size_t e = std::min(count, b + batch);
    for (size_t i = b; i < e; ++i) encode(i, &buf[(i - b) * record_size]);
    AIRTREE_TRY(f.write(buf.data(), (e - b) * record_size));
  }
  return f.commit();
}

std::string header_for(size_t count, const std::vector<std::pair<ply::Type, const char*>>& props) {
  ply::Element el;
  el.name = "vertex";
  el.count = count;
  for (const auto& [type, name] : props) {
    ply::Property p;
    p.type = type;
    p.name = name;
    el.properties.push_back(p);
  }
  return ply::write_header({"airtree points, ijk coordinates"}, {el});
}

}  // namespace

Status write_core_points_ply(const std::string& path, const std::vector<CorePoint>& points) {
  return guarded(path + ": ply", [&] {
    const std::string h = header_for(points.size(), {{ply::Type::kF32, "x"},
                                                     {ply::Type::kF32, "y"},
                                                     {ply::Type::kF32, "z"},
                                                     {ply::Type::kF32, "uncertainty"},
                                                     {ply::Type::kF32, "threshold"},
                                                     {ply::Type::kU8, "orientation"},
                                                     {ply::Type::kU32, "size"}});
    return write_records(path, h, points.size(), 25, [&](size_t i, unsigned char* d) {
      const CorePoint& p = points[i];
      ply::put_f32(d, p.x), ply::put_f32(d + 4, p.y), ply::put_f32(d + 8, p.z);
      ply::put_f32(d + 12, p.uncertainty), ply::put_f32(d + 16, p.threshold);
      d[20] = p.orientation;
      ply::put_u32(d + 21, p.size);
    });
  });
}

Status write_wall_points_ply(const std::string& path, const std::vector<WallPoint>& points) {
  return guarded(path + ": ply", [&] {
    const std::string h = header_for(points.size(), {{ply::Type::kF32, "x"},
                                                     {ply::Type::kF32, "y"},
                                                     {ply::Type::kF32, "z"},
                                                     {ply::Type::kF32, "uncertainty"}});
    return write_records(path, h, points.size(), 16, [&](size_t i, unsigned char* d) {
      const WallPoint& p = points[i];
      ply::put_f32(d, p.x), ply::put_f32(d + 4, p.y), ply::put_f32(d + 8, p.z),
          ply::put_f32(d + 12, p.uncertainty);
    });
  });
}

// ---------------------------------------------------------------------------------------------
// Reader.

namespace {

const char* const kFields[7] = {"x", "y", "z", "uncertainty", "threshold", "orientation", "size"};

Status parse_impl(const unsigned char* data, size_t size, const std::string& name,
                  std::vector<CorePoint>* out, size_t max_points) {
  out->clear();
  auto bad = [&](const std::string& what) {
    return Status::Error(StatusCode::kInvalidInput, name + ": ply: " + what);
  };
  ply::Header header;
  AIRTREE_TRY(ply::parse_header(data, size, name, &header));
  const size_t pos = header.body;
  using Element = ply::Element;
  const std::vector<Element>& elems = header.elements;
  // Skip elements before vertex (fixed-size records only).
  size_t offset = pos;
  const Element* vertex = nullptr;
  size_t off[7];
  ply::Type type[7];
  for (const Element& el : elems) {
    if (el.name == "vertex") {
      vertex = &el;
      break;
    }
    AIRTREE_FAIL_IF(el.has_list, StatusCode::kUnsupported,
                    name + ": ply: element " + el.name + ": list before vertex is not supported");
    const uint64_t bytes = el.count * uint64_t(el.stride);
    if (el.stride != 0 && el.count > (size - offset) / el.stride)
      return bad("element " + detail::quote(el.name) + ": truncated");
    offset += size_t(bytes);
  }
  if (vertex == nullptr) return bad("element vertex: missing");
  if (vertex->has_list)
    return Status::Error(StatusCode::kUnsupported,
                         name + ": ply: element vertex: list properties are not supported");
  for (int f = 0; f < 7; ++f) {
    const ply::Property* p = vertex->find(kFields[f]);
    off[f] = p ? p->offset : SIZE_MAX;
    type[f] = p ? p->type : ply::Type::kBad;
    if (f < 3 && p == nullptr) return bad(std::string("property ") + kFields[f] + ": missing");
  }
  AIRTREE_FAIL_IF(vertex->stride == 0, StatusCode::kInvalidInput,
                  name + ": ply: element vertex: no properties");
  AIRTREE_FAIL_IF(vertex->count > max_points, StatusCode::kLimitExceeded,
                  name + ": ply: element vertex: count " + std::to_string(vertex->count) +
                      " exceeds the limit");
  if (vertex->count > (size - offset) / vertex->stride) return bad("element vertex: truncated");
  out->resize(size_t(vertex->count));
  for (size_t i = 0; i < out->size(); ++i) {
    const unsigned char* rec = data + offset + i * vertex->stride;
    double v[7] = {0, 0, 0, 0, 0, 0, 0};
    for (int f = 0; f < 7; ++f)
      if (off[f] != SIZE_MAX) v[f] = ply::load(rec + off[f], type[f]);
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
  if (out == nullptr)
    return Status::Error(StatusCode::kInvalidArgument, name + ": ply: out is null");
  return guarded(
      name + ": ply", [&] { return parse_impl(data, size, name, out, max_points); },
      [&] { out->clear(); });
}

Status read_core_points_ply(const std::string& path, std::vector<CorePoint>* out,
                            size_t max_points) {
  MappedFile f;
  AIRTREE_TRY(MappedFile::map_file(path, &f));
  return parse_core_points_ply(f.data(), f.size(), path, out, max_points);
}

Status read_wall_points_ply(const std::string& path, std::vector<WallPoint>* out,
                            size_t max_points) {
  if (out == nullptr)
    return Status::Error(StatusCode::kInvalidArgument, path + ": ply: out is null");
  std::vector<CorePoint> tmp;
  Status s = read_core_points_ply(path, &tmp, max_points);
  out->clear();
  if (!s.ok()) return s;
  return guarded(
      path + ": ply",
      [&] {
        out->resize(tmp.size());
        for (size_t i = 0; i < tmp.size(); ++i)
          (*out)[i] = WallPoint{tmp[i].x, tmp[i].y, tmp[i].z, tmp[i].uncertainty};
        return Status::Ok();
      },
      [&] { out->clear(); });
}

}  // namespace airtree::io
