// MetaImage reader (.mha with LOCAL data, .mhd + raw file), after the MetaIO conventions that
// ITK and SimpleITK write:
//  - TransformMatrix (or Rotation/Orientation) lists the direction of index axis 0, then of axis 1,
//    then of axis 2 (ITK MetaImageIO: SetDirection(ii, TM[ii*3 .. ii*3+2])), so airtree's
//    row-major direction is its transpose.
//  - Offset (or Origin/Position) is the LPS position of voxel 0; AnatomicalOrientation is ignored
//    (as ITK does).
//  - CompressedData is a zlib stream (gzip accepted too); CompressedDataSize bounds the input.
//  - HeaderSize skips bytes at the start of an external data file; -1 means the data are the
//    last bytes of the data file (or of the .mha for LOCAL). A positive HeaderSize with LOCAL data
//    is ignored: the data start after the ElementDataFile line.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <new>
#include <string>
#include <utility>

#include "airtree/io/volume_file.h"
#include "data_file.h"
#include "inflate.h"
#include "readers_internal.h"
#include "text_header.h"

namespace airtree::io {
namespace detail {
namespace {

constexpr size_t kMaxHeaderBytes = size_t(1) << 20;

std::string fmt_g(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

bool meta_type(const std::string& s, VoxelType* t) {
  static const struct {
    const char* name;
    VoxelType type;
  } kTypes[] = {{"MET_UCHAR", VoxelType::kU8},   {"MET_CHAR", VoxelType::kI8},
                {"MET_USHORT", VoxelType::kU16}, {"MET_SHORT", VoxelType::kI16},
                {"MET_UINT", VoxelType::kU32},   {"MET_INT", VoxelType::kI32},
                {"MET_FLOAT", VoxelType::kF32},  {"MET_DOUBLE", VoxelType::kF64}};
  for (const auto& e : kTypes)
    if (iequals(s, e.name)) {
      *t = e.type;
      return true;
    }
  return false;
}

bool parse_bool(const std::string& s, bool* out) {
  const std::string v = to_lower(trim(s));
  if (v == "true" || v == "1" || v == "yes") return *out = true, true;
  if (v == "false" || v == "0" || v == "no") return *out = false, true;
  return false;
}

}  // namespace

Status decode_metaimage(const unsigned char* data, size_t n, MappedFile* keep,
                        const std::string& path, const DecodeOptions& options, VolumeFile* out) {
  out->reset();
  const std::string ctx = path + ": metaimage";
  AIRTREE_FAIL_IF(n == 0, StatusCode::kInvalidInput, ctx + ": empty file");

  bool have_ndims = false, have_dims = false, have_type = false, have_spacing = false,
       have_file = false;
  int64_t ndims = 0, dims[3] = {0, 0, 0}, header_size = 0, compressed_size = -1;
  VoxelType type = VoxelType::kU8;
  double spacing[3] = {1, 1, 1}, element_size[3] = {0, 0, 0}, origin[3] = {0, 0, 0};
  double tm[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  bool have_element_size = false, msb = false, compressed = false;
  std::string data_file;
  size_t pos = 0;
  int line_no = 0;
  // Header lines "Key = Value"; ElementDataFile is the last one.
  while (!have_file) {
    AIRTREE_FAIL_IF(pos >= n, StatusCode::kInvalidInput,
                    ctx + ": header truncated: no ElementDataFile line");
    AIRTREE_FAIL_IF(pos >= kMaxHeaderBytes, StatusCode::kInvalidInput,
                    ctx + ": no ElementDataFile within the first " +
                        std::to_string(kMaxHeaderBytes) + " bytes");
    ++line_no;
    size_t end = 0;
    AIRTREE_TRY(next_header_line(data, n, pos, ctx, line_no, &end));
    const std::string line(reinterpret_cast<const char*>(data + pos), end - pos);
    pos = end < n ? end + 1 : n;
    const std::string t = trim(line);
    if (t.empty()) continue;
    const size_t eq = t.find('=');
    AIRTREE_FAIL_IF(eq == std::string::npos, StatusCode::kInvalidInput,
                    ctx + ": header line " + std::to_string(line_no) + " " + quote(t) +
                        " is not 'Key = Value'");
    const std::string key = trim(t.substr(0, eq)), value = trim(t.substr(eq + 1));
    const std::string bad = ctx + ": " + key + " = " + quote(value);
    if (iequals(key, "ObjectType")) {
      AIRTREE_FAIL_IF(!iequals(value, "Image"), StatusCode::kUnsupported,
                      bad + " (only Image is supported)");
    } else if (iequals(key, "NDims")) {
      AIRTREE_FAIL_IF(!parse_int64(value, &ndims), StatusCode::kInvalidInput, bad);
      AIRTREE_FAIL_IF(ndims != 3, StatusCode::kUnsupported, bad + " (only 3 is supported)");
      have_ndims = true;
    } else if (iequals(key, "DimSize")) {
      const auto tok = split_blanks(value);
      AIRTREE_FAIL_IF(tok.size() != 3, StatusCode::kInvalidInput, bad + " (3 sizes expected)");
      for (int a = 0; a < 3; ++a) {
        AIRTREE_FAIL_IF(!parse_int64(tok[size_t(a)], &dims[a]), StatusCode::kInvalidInput, bad);
        AIRTREE_FAIL_IF(dims[a] < 1, StatusCode::kInvalidInput,
                        ctx + ": DimSize[" + std::to_string(a) + "] = " + std::to_string(dims[a]));
      }
      have_dims = true;
    } else if (iequals(key, "ElementType")) {
      AIRTREE_FAIL_IF(!meta_type(value, &type), StatusCode::kUnsupported,
                      bad + " is not supported");
      have_type = true;
    } else if (iequals(key, "ElementSpacing")) {
      AIRTREE_FAIL_IF(!parse_doubles(value, 3, spacing), StatusCode::kInvalidInput, bad);
      have_spacing = true;
    } else if (iequals(key, "ElementSize")) {
      AIRTREE_FAIL_IF(!parse_doubles(value, 3, element_size), StatusCode::kInvalidInput, bad);
      have_element_size = true;
    } else if (iequals(key, "Offset") || iequals(key, "Origin") || iequals(key, "Position")) {
      AIRTREE_FAIL_IF(!parse_doubles(value, 3, origin), StatusCode::kInvalidInput, bad);
    } else if (iequals(key, "TransformMatrix") || iequals(key, "Rotation") ||
               iequals(key, "Orientation")) {
      AIRTREE_FAIL_IF(!parse_doubles(value, 9, tm), StatusCode::kInvalidInput, bad);
    } else if (iequals(key, "BinaryDataByteOrderMSB") || iequals(key, "ElementByteOrderMSB")) {
      AIRTREE_FAIL_IF(!parse_bool(value, &msb), StatusCode::kInvalidInput, bad);
    } else if (iequals(key, "BinaryData")) {
      bool binary = true;
      AIRTREE_FAIL_IF(!parse_bool(value, &binary), StatusCode::kInvalidInput, bad);
      AIRTREE_FAIL_IF(!binary, StatusCode::kUnsupported, bad + " (ASCII data is not supported)");
    } else if (iequals(key, "CompressedData")) {
      AIRTREE_FAIL_IF(!parse_bool(value, &compressed), StatusCode::kInvalidInput, bad);
    } else if (iequals(key, "CompressedDataSize")) {
      AIRTREE_FAIL_IF(!parse_int64(value, &compressed_size) || compressed_size < 0,
                      StatusCode::kInvalidInput, bad);
    } else if (iequals(key, "HeaderSize")) {
      AIRTREE_FAIL_IF(!parse_int64(value, &header_size) || header_size < -1,
                      StatusCode::kInvalidInput, bad);
    } else if (iequals(key, "ElementNumberOfChannels")) {
      int64_t channels = 0;
      AIRTREE_FAIL_IF(!parse_int64(value, &channels), StatusCode::kInvalidInput, bad);
      AIRTREE_FAIL_IF(channels != 1, StatusCode::kUnsupported,
                      bad + " (only 1 channel is supported)");
    } else if (iequals(key, "ElementDataFile")) {
      AIRTREE_FAIL_IF(value.empty(), StatusCode::kInvalidInput, bad);
      AIRTREE_FAIL_IF(iequals(value, "LIST") || value.find('%') != std::string::npos ||
                          split_blanks(value).size() > 1,
                      StatusCode::kUnsupported,
                      bad + " (slice lists and patterns are not supported)");
      data_file = value;
      have_file = true;
    }
  }
  AIRTREE_FAIL_IF(!have_ndims, StatusCode::kInvalidInput, ctx + ": NDims is missing");
  AIRTREE_FAIL_IF(!have_dims, StatusCode::kInvalidInput, ctx + ": DimSize is missing");
  AIRTREE_FAIL_IF(!have_type, StatusCode::kInvalidInput, ctx + ": ElementType is missing");
  if (!have_spacing && have_element_size)
    for (int a = 0; a < 3; ++a) spacing[a] = element_size[a];
  const char* spacing_name = have_spacing || !have_element_size ? "ElementSpacing" : "ElementSize";
  for (int a = 0; a < 3; ++a)
    AIRTREE_FAIL_IF(
        !(spacing[a] > 0), StatusCode::kInvalidInput,
        ctx + ": " + spacing_name + "[" + std::to_string(a) + "] = " + fmt_g(spacing[a]));

  uint64_t bytes = 0;
  AIRTREE_TRY(check_volume_size(dims, voxel_type_size(type), options.read, ctx, &bytes));
  VolumeGeometry g;
  for (int a = 0; a < 3; ++a) {
    g.dims[a] = dims[a];
    g.spacing[a] = spacing[a];
    g.origin[a] = origin[a];
    for (int r = 0; r < 3; ++r) g.direction[3 * r + a] = tm[3 * a + r];
  }
  AIRTREE_TRY(check_geometry(g, ctx + " (TransformMatrix)"));

  // Locate the data: the rest of this file for LOCAL, else the named file beside the header.
  const bool local = iequals(data_file, "LOCAL");
  MappedFile external;
  const unsigned char* src = data + pos;
  size_t src_size = n - pos;
  std::string data_ctx = ctx;
  if (!local) {
    AIRTREE_TRY(
        map_data_file(path, data_file, "ElementDataFile", ctx, options, true, &external, out));
    src = external.data();
    src_size = external.size();
    data_ctx = ctx + ": ElementDataFile " + quote(data_file);
    if (header_size > 0) {
      AIRTREE_FAIL_IF(uint64_t(header_size) > src_size, StatusCode::kInvalidInput,
                      data_ctx + ": HeaderSize = " + std::to_string(header_size) +
                          " is past the end of the file (" + std::to_string(src_size) + " bytes)");
      src += header_size;
      src_size -= size_t(header_size);
    }
  }
  if (compressed) {
    if (compressed_size >= 0) {
      AIRTREE_FAIL_IF(uint64_t(compressed_size) > src_size, StatusCode::kInvalidInput,
                      data_ctx + ": CompressedDataSize = " + std::to_string(compressed_size) +
                          " but only " + std::to_string(src_size) +
                          " bytes follow the header (truncated)");
      if (header_size == -1) src += src_size - size_t(compressed_size);
      src_size = size_t(compressed_size);
    } else {
      AIRTREE_FAIL_IF(header_size == -1, StatusCode::kInvalidInput,
                      ctx + ": HeaderSize = -1 with CompressedData needs CompressedDataSize");
    }
  } else if (header_size == -1) {
    AIRTREE_FAIL_IF(bytes > src_size, StatusCode::kInvalidInput,
                    data_ctx + ": data truncated: " + std::to_string(bytes) +
                        " bytes needed, file has " + std::to_string(src_size));
    src += src_size - size_t(bytes);
    src_size = size_t(bytes);
  }
  const unsigned char* base = nullptr;
  Status st = load_voxels(DataSource{src, src_size, compressed}, 0, bytes, bytes, true, data_ctx,
                          options.read, out, &base);
  if (!st.ok()) {
    out->reset();
    return st;
  }
  if (!compressed) {
    if (local && keep) out->add_mapping(std::move(*keep));
    if (!local) out->add_mapping(std::move(external));
  }
  out->set_contiguous(base, g, type, msb, 1.0, 0.0, "metaimage");
  return Status::Ok();
}

}  // namespace detail

Status read_metaimage(const std::string& path, const ReadOptions& options, VolumeFile* out) {
  return detail::read_mapped(path, path, "metaimage", options, detail::decode_metaimage, out);
}

}  // namespace airtree::io
