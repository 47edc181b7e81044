// NRRD reader (teem's format, NRRD0001..NRRD0005): attached .nrrd and detached .nhdr headers,
// encodings raw and gzip. World space from `space` (LPS, RAS, LAS are converted to LPS),
// `space directions` (column c = world vector of index axis c) and `space origin`; without them,
// `spacings` on an identity direction.
//
// Skips: `line skip` counts lines of the data file before anything else; `byte skip` counts bytes
// after that, of the raw file for raw encoding (-1: the data are the last bytes of the file) and
// of the inflated stream for gzip (as teem does; -1 is not allowed there).
#include <cmath>
#include <cstring>
#include <new>
#include <string>
#include <utility>
#include <vector>

#include "airtree/io/volume_file.h"
#include "data_file.h"
#include "inflate.h"
#include "readers_internal.h"
#include "text_header.h"

namespace airtree::io {
namespace detail {
namespace {

constexpr size_t kMaxHeaderBytes = size_t(1) << 20;

bool nrrd_type(const std::string& s0, VoxelType* t) {
  // All aliases of the NRRD specification for the eight supported types.
  const std::string s = to_lower(trim(s0));
  static const struct {
    const char* name;
    VoxelType type;
  } kTypes[] = {
      {"signed char", VoxelType::kI8},
      {"int8", VoxelType::kI8},
      {"int8_t", VoxelType::kI8},
      {"uchar", VoxelType::kU8},
      {"unsigned char", VoxelType::kU8},
      {"uint8", VoxelType::kU8},
      {"uint8_t", VoxelType::kU8},
      {"short", VoxelType::kI16},
      {"short int", VoxelType::kI16},
      {"signed short", VoxelType::kI16},
      {"signed short int", VoxelType::kI16},
      {"int16", VoxelType::kI16},
      {"int16_t", VoxelType::kI16},
      {"ushort", VoxelType::kU16},
      {"unsigned short", VoxelType::kU16},
      {"unsigned short int", VoxelType::kU16},
      {"uint16", VoxelType::kU16},
      {"uint16_t", VoxelType::kU16},
      {"int", VoxelType::kI32},
      {"signed int", VoxelType::kI32},
      {"int32", VoxelType::kI32},
      {"int32_t", VoxelType::kI32},
      {"uint", VoxelType::kU32},
      {"unsigned int", VoxelType::kU32},
      {"uint32", VoxelType::kU32},
      {"uint32_t", VoxelType::kU32},
      {"float", VoxelType::kF32},
      {"double", VoxelType::kF64},
  };
  for (const auto& e : kTypes)
    if (s == e.name) {
      *t = e.type;
      return true;
    }
  return false;
}

// Splits "(1,0,0) (0, 1, 0) none" into parenthesised groups and bare words.
std::vector<std::string> split_vectors(const std::string& s) {
  std::vector<std::string> out;
  size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && (s[i] == ' ' || s[i] == '\t')) ++i;
    if (i >= s.size()) break;
    size_t j = i;
    if (s[i] == '(') {
      while (j < s.size() && s[j] != ')') ++j;
      if (j < s.size()) ++j;
    } else {
      while (j < s.size() && s[j] != ' ' && s[j] != '\t') ++j;
    }
    out.push_back(s.substr(i, j - i));
    i = j;
  }
  return out;
}

bool parse_vector(const std::string& tok, double v[3]) {
  if (tok.size() < 2 || tok.front() != '(' || tok.back() != ')') return false;
  std::string inner = tok.substr(1, tok.size() - 2);
  for (char& c : inner)
    if (c == ',') c = ' ';
  return parse_doubles(inner, 3, v);
}

}  // namespace

Status decode_nrrd(const unsigned char* data, size_t n, MappedFile* keep, const std::string& path,
                   const DecodeOptions& options, VolumeFile* out) {
  out->reset();
  const std::string ctx = path + ": nrrd";
  AIRTREE_FAIL_IF(n < 8 || std::memcmp(data, "NRRD000", 7) != 0 || data[7] < '1' || data[7] > '5',
                  StatusCode::kInvalidInput,
                  ctx + ": bad magic " +
                      quote(std::string(reinterpret_cast<const char*>(data), n < 8 ? n : 8)) +
                      " (expected NRRD0001..NRRD0005)");

  bool have_type = false, have_dimension = false, have_sizes = false, have_endian = false,
       big = false;
  bool have_dirs = false, have_origin = false, have_spacings = false, gzip = false;
  VoxelType type = VoxelType::kU8;
  int64_t sizes[3] = {0, 0, 0}, byte_skip = 0, line_skip = 0;
  double dirs[3][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}, origin[3] = {0, 0, 0},
         spacings[3] = {1, 1, 1};
  double sign[3] = {1, 1, 1};
  bool have_space = false;
  std::string data_file, encoding = "raw";
  size_t pos = 0;
  bool first = true, blank_seen = false;
  int64_t line_no = 0;
  while (pos < n) {
    AIRTREE_FAIL_IF(pos >= kMaxHeaderBytes, StatusCode::kInvalidInput,
                    ctx + ": header longer than " + std::to_string(kMaxHeaderBytes) + " bytes");
    ++line_no;
    size_t end = 0;
    AIRTREE_TRY(next_header_line(data, n, pos, ctx, line_no, &end));
    std::string line(reinterpret_cast<const char*>(data + pos), end - pos);
    pos = end < n ? end + 1 : n;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (first) {
      first = false;
      continue;  // the magic, checked above
    }
    if (line.empty()) {
      blank_seen = true;
      break;
    }
    if (line[0] == '#') continue;
    const size_t kv = line.find(":=");
    const size_t colon = line.find(": ");
    if (kv != std::string::npos && (colon == std::string::npos || kv < colon))
      continue;  // key/value pair
    AIRTREE_FAIL_IF(colon == std::string::npos, StatusCode::kInvalidInput,
                    ctx + ": header line " + quote(line) + " is not 'field: value'");
    const std::string field = to_lower(trim(line.substr(0, colon)));
    const std::string value = trim(line.substr(colon + 2));
    const std::string bad = ctx + ": " + field + ": " + quote(value);
    if (field == "type") {
      AIRTREE_FAIL_IF(!nrrd_type(value, &type), StatusCode::kUnsupported,
                      bad + " is not a supported type");
      have_type = true;
    } else if (field == "dimension") {
      int64_t d = 0;
      AIRTREE_FAIL_IF(!parse_int64(value, &d), StatusCode::kInvalidInput, bad);
      AIRTREE_FAIL_IF(d != 3, StatusCode::kUnsupported, bad + " (only 3 is supported)");
      have_dimension = true;
    } else if (field == "sizes") {
      const auto tok = split_blanks(value);
      AIRTREE_FAIL_IF(tok.size() != 3, StatusCode::kInvalidInput, bad + " (3 sizes expected)");
      for (int a = 0; a < 3; ++a) {
        AIRTREE_FAIL_IF(!parse_int64(tok[size_t(a)], &sizes[a]), StatusCode::kInvalidInput, bad);
        AIRTREE_FAIL_IF(sizes[a] < 1, StatusCode::kInvalidInput,
                        ctx + ": sizes[" + std::to_string(a) + "] = " + std::to_string(sizes[a]));
      }
      have_sizes = true;
    } else if (field == "encoding") {
      encoding = to_lower(value);
      if (encoding == "gz") encoding = "gzip";
      AIRTREE_FAIL_IF(encoding != "raw" && encoding != "gzip", StatusCode::kUnsupported,
                      ctx + ": encoding " + quote(value) + " is not supported (raw and gzip are)");
      gzip = encoding == "gzip";
    } else if (field == "endian") {
      const std::string e = to_lower(value);
      AIRTREE_FAIL_IF(e != "little" && e != "big", StatusCode::kInvalidInput, bad);
      big = e == "big";
      have_endian = true;
    } else if (field == "space") {
      const std::string s = to_lower(value);
      if (s == "left-posterior-superior" || s == "lps") {
        sign[0] = 1, sign[1] = 1;
      } else if (s == "right-anterior-superior" || s == "ras") {
        sign[0] = -1, sign[1] = -1;
      } else if (s == "left-anterior-superior" || s == "las") {
        sign[0] = 1, sign[1] = -1;
      } else {
        return Status::Error(StatusCode::kUnsupported,
                             bad + " is not supported (LPS, RAS and LAS are)");
      }
      have_space = true;
    } else if (field == "space dimension") {
      return Status::Error(StatusCode::kUnsupported, bad + ": an unnamed space is not supported");
    } else if (field == "space directions") {
      const auto tok = split_vectors(value);
      AIRTREE_FAIL_IF(tok.size() != 3, StatusCode::kInvalidInput, bad + " (3 vectors expected)");
      for (int a = 0; a < 3; ++a)
        AIRTREE_FAIL_IF(
            !parse_vector(tok[size_t(a)], dirs[a]), StatusCode::kInvalidInput,
            ctx + ": space directions[" + std::to_string(a) + "] = " + quote(tok[size_t(a)]));
      have_dirs = true;
    } else if (field == "space origin") {
      AIRTREE_FAIL_IF(!parse_vector(value, origin), StatusCode::kInvalidInput, bad);
      have_origin = true;
    } else if (field == "spacings") {
      const auto tok = split_blanks(value);
      AIRTREE_FAIL_IF(tok.size() != 3, StatusCode::kInvalidInput, bad + " (3 spacings expected)");
      for (int a = 0; a < 3; ++a)
        AIRTREE_FAIL_IF(!parse_double(tok[size_t(a)], &spacings[a]) || !(spacings[a] > 0),
                        StatusCode::kInvalidInput,
                        ctx + ": spacings[" + std::to_string(a) + "] = " + quote(tok[size_t(a)]));
      have_spacings = true;
    } else if (field == "byte skip") {
      AIRTREE_FAIL_IF(!parse_int64(value, &byte_skip) || byte_skip < -1, StatusCode::kInvalidInput,
                      bad);
    } else if (field == "line skip") {
      AIRTREE_FAIL_IF(!parse_int64(value, &line_skip) || line_skip < 0, StatusCode::kInvalidInput,
                      bad);
    } else if (field == "data file" || field == "datafile") {
      AIRTREE_FAIL_IF(value.empty(), StatusCode::kInvalidInput, bad);
      AIRTREE_FAIL_IF(
          value.find('%') != std::string::npos || to_lower(value).compare(0, 4, "list") == 0 ||
              split_blanks(value).size() > 1,
          StatusCode::kUnsupported, bad + " (file lists and patterns are not supported)");
      data_file = value;
    }
  }
  AIRTREE_FAIL_IF(!have_type, StatusCode::kInvalidInput, ctx + ": type is missing");
  AIRTREE_FAIL_IF(!have_dimension, StatusCode::kInvalidInput, ctx + ": dimension is missing");
  AIRTREE_FAIL_IF(!have_sizes, StatusCode::kInvalidInput, ctx + ": sizes is missing");
  AIRTREE_FAIL_IF(!have_endian && voxel_type_size(type) > 1, StatusCode::kInvalidInput,
                  ctx + ": endian is missing");
  AIRTREE_FAIL_IF((have_dirs || have_origin) && !have_space, StatusCode::kInvalidInput,
                  ctx + ": space directions/origin without space");
  AIRTREE_FAIL_IF(data_file.empty() && !blank_seen, StatusCode::kInvalidInput,
                  ctx + ": header truncated: no blank line before the data and no data file");
  AIRTREE_FAIL_IF(gzip && byte_skip == -1, StatusCode::kInvalidInput,
                  ctx + ": byte skip: -1 is not allowed with gzip");

  uint64_t bytes = 0;
  AIRTREE_TRY(check_volume_size(sizes, voxel_type_size(type), options.read, ctx, &bytes));
  VolumeGeometry g;
  double cols[3][3];
  for (int c = 0; c < 3; ++c) {
    g.dims[c] = sizes[c];
    for (int r = 0; r < 3; ++r)
      cols[c][r] = (have_dirs ? dirs[c][r] : (r == c ? spacings[c] : 0.0)) * sign[r];
    origin[c] *= sign[c];
  }
  (void)have_spacings;
  geometry_from_columns(cols, origin, &g);
  AIRTREE_TRY(check_geometry(g, ctx + (have_dirs ? " (space directions)" : " (spacings)")));

  const bool attached = data_file.empty();
  MappedFile external;
  const unsigned char* src = data + pos;
  size_t src_size = attached ? n - pos : 0;
  std::string data_ctx = ctx;
  if (!attached) {
    AIRTREE_TRY(map_data_file(path, data_file, "data file", ctx, options, true, &external, out));
    src = external.data();
    src_size = external.size();
    data_ctx = ctx + ": data file " + quote(data_file);
  }
  for (int64_t l = 0; l < line_skip; ++l) {
    const void* nl = src_size ? std::memchr(src, '\n', src_size) : nullptr;
    AIRTREE_FAIL_IF(
        !nl, StatusCode::kInvalidInput,
        data_ctx + ": line skip: " + std::to_string(line_skip) + " is past the end of the data");
    const size_t step = size_t(static_cast<const unsigned char*>(nl) - src) + 1;
    src += step;
    src_size -= step;
  }
  uint64_t offset = 0;
  if (!gzip) {
    if (byte_skip == -1) {
      AIRTREE_FAIL_IF(bytes > src_size, StatusCode::kInvalidInput,
                      data_ctx + ": data truncated: " + std::to_string(bytes) + " bytes needed, " +
                          std::to_string(src_size) + " available");
      offset = src_size - bytes;
    } else {
      AIRTREE_FAIL_IF(
          uint64_t(byte_skip) > src_size, StatusCode::kInvalidInput,
          data_ctx + ": byte skip: " + std::to_string(byte_skip) + " is past the end of the data");
      offset = uint64_t(byte_skip);
    }
  } else {
    offset = uint64_t(byte_skip);
  }
  const unsigned char* base = nullptr;
  Status st = load_voxels(DataSource{src, src_size, gzip}, offset, bytes, offset + bytes, true,
                          data_ctx, options.read, out, &base);
  if (!st.ok()) {
    out->reset();
    return st;
  }
  if (!gzip) {
    if (attached && keep) out->add_mapping(std::move(*keep));
    if (!attached) out->add_mapping(std::move(external));
  }
  out->set_contiguous(base, g, type, big && voxel_type_size(type) > 1, 1.0, 0.0, "nrrd");
  return Status::Ok();
}

}  // namespace detail

Status read_nrrd(const std::string& path, const ReadOptions& options, VolumeFile* out) {
  return detail::read_mapped(path, path, "nrrd", options, detail::decode_nrrd, out);
}

}  // namespace airtree::io
