// NIfTI-1 reader: .nii, .nii.gz (gzip detected by magic), .hdr/.img pairs, both byte orders.
//
// Geometry (NIfTI-1 header comments, methods 2 and 3): the sform when sform_code > 0, else the
// qform when qform_code > 0, else pixdim alone. NIfTI world space is RAS; airtree's is LPS, so
// rows x and y of the affine are negated. A 4D file (dim[4..7] > 1) is read as its first volume.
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

constexpr size_t kHeaderSize = 348;

std::string num(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

struct RawHeader {
  const unsigned char* p;
  bool swap;
  int32_t i32(size_t off) const {
    unsigned char b[4];
    std::memcpy(b, p + off, 4);
    if (swap) std::swap(b[0], b[3]), std::swap(b[1], b[2]);
    int32_t v;
    std::memcpy(&v, b, 4);
    return v;
  }
  int16_t i16(size_t off) const {
    unsigned char b[2];
    std::memcpy(b, p + off, 2);
    if (swap) std::swap(b[0], b[1]);
    int16_t v;
    std::memcpy(&v, b, 2);
    return v;
  }
  double f32(size_t off) const {
    const int32_t bits = i32(off);
    float v;
    std::memcpy(&v, &bits, 4);
    return double(v);
  }
};

bool nifti_type(int code, VoxelType* t) {
  switch (code) {
    case 2:
      *t = VoxelType::kU8;
      return true;
    case 4:
      *t = VoxelType::kI16;
      return true;
    case 8:
      *t = VoxelType::kI32;
      return true;
    case 16:
      *t = VoxelType::kF32;
      return true;
    case 64:
      *t = VoxelType::kF64;
      return true;
    case 256:
      *t = VoxelType::kI8;
      return true;
    case 512:
      *t = VoxelType::kU16;
      return true;
    case 768:
      *t = VoxelType::kU32;
      return true;
    default:
      return false;
  }
}

// The data file of a .hdr: the same name with .img (keeping the case of the extension).
std::string image_path_for(const std::string& hdr) {
  if (ends_with_ci(hdr, ".hdr")) {
    const bool upper = hdr[hdr.size() - 1] == 'R';
    return hdr.substr(0, hdr.size() - 4) + (upper ? ".IMG" : ".img");
  }
  return hdr + ".img";
}

}  // namespace

Status decode_nifti(const unsigned char* data, size_t n, MappedFile* keep, const std::string& path,
                    const DecodeOptions& options, VolumeFile* out) {
  out->reset();
  const std::string ctx = path + ": nifti";
  const bool gz = is_gzip(data, n);
  unsigned char inflated_header[kHeaderSize];
  const unsigned char* hp = data;
  if (gz) {
    Inflater inf(data, n, ctx);
    Status st = inf.read(inflated_header, kHeaderSize);
    if (!st.ok() && st.detail.find("corrupt") != std::string::npos) return st;
    if (!st.ok())
      return Status::Error(StatusCode::kInvalidInput,
                           ctx + ": header truncated: compressed stream holds " +
                               std::to_string(inf.produced()) + " of " +
                               std::to_string(kHeaderSize) + " bytes");
    hp = inflated_header;
  } else {
    AIRTREE_FAIL_IF(n < kHeaderSize, StatusCode::kInvalidInput,
                    ctx + ": header truncated: file has " + std::to_string(n) + " of " +
                        std::to_string(kHeaderSize) + " bytes");
  }

  RawHeader h{hp, false};
  int32_t sizeof_hdr = h.i32(0);
  if (sizeof_hdr != 348) {
    h.swap = true;
    sizeof_hdr = h.i32(0);
  }
  if (sizeof_hdr != 348) {
    h.swap = false;
    const int32_t le = h.i32(0);
    const bool v2 = le == 540 || RawHeader{hp, true}.i32(0) == 540;
    AIRTREE_FAIL_IF(v2, StatusCode::kUnsupported,
                    ctx + ": NIfTI-2 (sizeof_hdr = 540) is not supported");
    return Status::Error(StatusCode::kInvalidInput,
                         ctx + ": sizeof_hdr = " + std::to_string(le) + " (expected 348)");
  }
  const bool big_endian =
      h.swap ? !(__BYTE_ORDER__ == __ORDER_BIG_ENDIAN__) : (__BYTE_ORDER__ == __ORDER_BIG_ENDIAN__);

  const unsigned char* magic = hp + 344;
  const bool single = std::memcmp(magic, "n+1\0", 4) == 0;
  const bool pair = std::memcmp(magic, "ni1\0", 4) == 0;
  AIRTREE_FAIL_IF(!single && !pair, StatusCode::kInvalidInput,
                  ctx + ": magic " + quote(std::string(reinterpret_cast<const char*>(magic), 3)) +
                      " is not 'n+1' or 'ni1' (Analyze 7.5 is not supported)");

  // dim[0] is the rank; axes beyond it are 1. Axes 4..7 select the volume: only the first is read.
  const int dim0 = h.i16(40);
  AIRTREE_FAIL_IF(dim0 < 1 || dim0 > 7, StatusCode::kInvalidInput,
                  ctx + ": dim[0] = " + std::to_string(dim0));
  int64_t dims[3] = {1, 1, 1};
  uint64_t volume_count = 1;
  for (int d = 1; d <= dim0; ++d) {
    const int v = h.i16(40 + 2 * d);
    if (v < 1)
      return Status::Error(StatusCode::kInvalidInput,
                           ctx + ": dim[" + std::to_string(d) + "] = " + std::to_string(v));
    if (d <= 3)
      dims[d - 1] = v;
    else
      volume_count *= uint64_t(v);  // at most 4 factors below 2^15: no overflow
  }

  const int datatype = h.i16(70);
  VoxelType type;
  AIRTREE_FAIL_IF(!nifti_type(datatype, &type), StatusCode::kUnsupported,
                  ctx + ": datatype = " + std::to_string(datatype) + " is not supported");
  uint64_t volume_bytes = 0;
  AIRTREE_TRY(check_volume_size(dims, voxel_type_size(type), options.read, ctx, &volume_bytes));
  uint64_t total_bytes = 0;
  AIRTREE_FAIL_IF(mul_overflows(volume_bytes, volume_count, &total_bytes),
                  StatusCode::kInvalidInput,
                  ctx + ": data size of " + std::to_string(volume_count) + " volumes overflows");

  const double vox_offset_f = h.f32(108);
  AIRTREE_FAIL_IF(!std::isfinite(vox_offset_f) || vox_offset_f < 0 || vox_offset_f > 1e15 ||
                      vox_offset_f != std::floor(vox_offset_f),
                  StatusCode::kInvalidInput, ctx + ": vox_offset = " + num(vox_offset_f));
  uint64_t vox_offset = uint64_t(vox_offset_f);
  // A single file whose vox_offset is 0 is read at 352, the end of header + extension flag.
  if (single && vox_offset == 0) vox_offset = 352;
  AIRTREE_FAIL_IF(single && vox_offset < kHeaderSize, StatusCode::kInvalidInput,
                  ctx + ": vox_offset = " + num(vox_offset_f) + " lies inside the header");

  double slope = 1.0, intercept = 0.0;
  const double scl_slope = h.f32(112), scl_inter = h.f32(116);
  if (std::isfinite(scl_slope) && scl_slope != 0.0) {
    slope = scl_slope;
    intercept = std::isfinite(scl_inter) ? scl_inter : 0.0;
  }

  VolumeGeometry g;
  for (int a = 0; a < 3; ++a) g.dims[a] = dims[a];
  const int qform_code = h.i16(252), sform_code = h.i16(254);
  double cols[3][3] = {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}};  // RAS columns
  double origin[3] = {0, 0, 0};
  std::string method;
  if (sform_code > 0) {
    method = "sform";
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) cols[c][r] = h.f32(280 + 16 * r + 4 * c);
      origin[r] = h.f32(280 + 16 * r + 12);
    }
  } else {
    double pix[3];
    for (int a = 0; a < 3; ++a) {
      pix[a] = h.f32(80 + 4 * a);
      AIRTREE_FAIL_IF(!std::isfinite(pix[a]) || !(pix[a] > 0), StatusCode::kInvalidInput,
                      ctx + ": pixdim[" + std::to_string(a + 1) + "] = " + num(pix[a]));
    }
    if (qform_code > 0) {
      method = "qform";
      double b = h.f32(256), c = h.f32(260), d = h.f32(264);
      for (int i = 0; i < 3; ++i) origin[i] = h.f32(268 + 4 * i);
      AIRTREE_FAIL_IF(!std::isfinite(b) || !std::isfinite(c) || !std::isfinite(d) ||
                          std::fabs(b) > 1.01 || std::fabs(c) > 1.01 || std::fabs(d) > 1.01,
                      StatusCode::kInvalidInput,
                      ctx + ": quatern_b/c/d = " + num(b) + " " + num(c) + " " + num(d));
      // nifti1_io.c quatern_to_mat44: a is implied; a ~ 0 means a 180 degree rotation.
      double a = 1.0 - (b * b + c * c + d * d);
      if (a < 1e-7) {
        const double s = std::sqrt(b * b + c * c + d * d);
        a = 0;
        if (s > 0) b /= s, c /= s, d /= s;
      } else {
        a = std::sqrt(a);
      }
      const double qfac = h.f32(76) < 0 ? -1.0 : 1.0;
      const double R[3][3] = {
          {a * a + b * b - c * c - d * d, 2 * (b * c - a * d), 2 * (b * d + a * c)},
          {2 * (b * c + a * d), a * a + c * c - b * b - d * d, 2 * (c * d - a * b)},
          {2 * (b * d - a * c), 2 * (c * d + a * b), a * a + d * d - c * c - b * b}};
      const double scale[3] = {pix[0], pix[1], pix[2] * qfac};
      for (int col = 0; col < 3; ++col)
        for (int r = 0; r < 3; ++r) cols[col][r] = R[r][col] * scale[col];
    } else {
      method = "pixdim";  // NIfTI method 1: no orientation, i along +x (R), j along +y (A)
      for (int a = 0; a < 3; ++a) cols[a][a] = pix[a];
    }
  }
  for (int c = 0; c < 3; ++c) {
    cols[c][0] = -cols[c][0];  // RAS -> LPS
    cols[c][1] = -cols[c][1];
  }
  origin[0] = -origin[0];
  origin[1] = -origin[1];
  geometry_from_columns(cols, origin, &g);
  AIRTREE_TRY(check_geometry(g, ctx + " (" + method + ")"));

  DataSource src;
  MappedFile image_file;
  std::string data_ctx = ctx;
  if (single) {
    src = DataSource{data, n, gz};
  } else {
    const std::string img = image_path_for(path);
    const size_t slash = img.rfind('/');
    AIRTREE_TRY(map_data_file(path, slash == std::string::npos ? img : img.substr(slash + 1),
                              "image file", ctx, options, false, &image_file, out));
    src = DataSource{image_file.data(), image_file.size(),
                     is_gzip(image_file.data(), image_file.size())};
    data_ctx = img + ": nifti";
  }
  uint64_t stream_end = 0;
  AIRTREE_FAIL_IF(add_overflows(vox_offset, total_bytes, &stream_end), StatusCode::kInvalidInput,
                  ctx + ": vox_offset + data size overflows");
  if (!src.compressed) {
    AIRTREE_FAIL_IF(vox_offset > src.size, StatusCode::kInvalidInput,
                    data_ctx + ": vox_offset = " + std::to_string(vox_offset) +
                        " is past the end of the file (" + std::to_string(src.size) + " bytes)");
    AIRTREE_FAIL_IF(stream_end > src.size, StatusCode::kInvalidInput,
                    data_ctx + ": data truncated: " + std::to_string(total_bytes) +
                        " bytes needed at offset " + std::to_string(vox_offset) + ", file has " +
                        std::to_string(src.size));
  }
  const unsigned char* base = nullptr;
  Status st = load_voxels(src, vox_offset, volume_bytes, stream_end, true, data_ctx, options.read,
                          out, &base);
  if (!st.ok()) {
    out->reset();
    return st;
  }
  if (!src.compressed) {
    if (single && keep) out->add_mapping(std::move(*keep));
    if (!single) out->add_mapping(std::move(image_file));
  }
  out->set_contiguous(base, g, type, big_endian, slope, intercept, "nifti");
  return Status::Ok();
}

}  // namespace detail

Status read_nifti(const std::string& path, const ReadOptions& options, VolumeFile* out) {
  // An .img of a pair is opened through its header.
  std::string header = path;
  if (detail::ends_with_ci(path, ".img"))
    header = path.substr(0, path.size() - 4) + (path.back() == 'G' ? ".HDR" : ".hdr");
  return detail::read_mapped(header, path, "nifti", options, detail::decode_nifti, out);
}

}  // namespace airtree::io
