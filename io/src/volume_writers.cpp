// NIfTI-1 and MetaImage writers. Files are written to a temporary in the destination folder and
// renamed into place, so a reader never sees a partial file.
#include "airtree/io/volume_writers.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <new>
#include <string>
#include <utility>
#include <vector>

#include "airtree/io/atomic_file.h"
#include "airtree/io/boundary.h"
#include "text_header.h"

namespace airtree::io {
namespace {

using detail::ends_with_ci;

// Streams bytes to an AtomicFile, optionally through deflate (gzip or zlib framing).
class Sink {
 public:
  enum class Mode { kRaw, kGzip, kZlib };
  Sink(AtomicFile* f, Mode m, std::string path) : f_(f), mode_(m), path_(std::move(path)) {}
  ~Sink() {
    if (init_) deflateEnd(&zs_);
  }
  Status start() {
    if (mode_ == Mode::kRaw) return Status::Ok();
    const int bits = mode_ == Mode::kGzip ? 15 + 16 : 15;
    if (deflateInit2(&zs_, 6, Z_DEFLATED, bits, 8, Z_DEFAULT_STRATEGY) != Z_OK)
      return Status::Error(StatusCode::kInternal, path_ + ": deflate initialisation failed");
    init_ = true;
    return Status::Ok();
  }
  Status write(const void* p, size_t n) {
    if (mode_ == Mode::kRaw) return f_->write(p, n);
    const unsigned char* c = static_cast<const unsigned char*>(p);
    while (n > 0) {
      const size_t step = n < (size_t(1) << 30) ? n : (size_t(1) << 30);
      AIRTREE_TRY(pump(c, step, Z_NO_FLUSH));
      c += step;
      n -= step;
    }
    return Status::Ok();
  }
  Status finish() { return mode_ == Mode::kRaw ? Status::Ok() : pump(nullptr, 0, Z_FINISH); }

 private:
  Status pump(const unsigned char* p, size_t n, int flush) {
    zs_.next_in = const_cast<Bytef*>(p);
    zs_.avail_in = uInt(n);
    unsigned char buf[65536];
    for (;;) {
      zs_.next_out = buf;
      zs_.avail_out = sizeof buf;
      const int rc = deflate(&zs_, flush);
      if (rc == Z_STREAM_ERROR)
        return Status::Error(StatusCode::kInternal, path_ + ": deflate failed");
      AIRTREE_TRY(f_->write(buf, sizeof buf - zs_.avail_out));
      if (flush == Z_FINISH ? rc == Z_STREAM_END : (zs_.avail_in == 0 && zs_.avail_out != 0)) break;
    }
    return Status::Ok();
  }
  AtomicFile* f_;
  Mode mode_;
  std::string path_;
  z_stream zs_{};
  bool init_ = false;
};

Status check_input(const std::string& path, const VolumeGeometry& g, const void* voxels,
                   uint64_t* bytes, VoxelType type) {
  AIRTREE_FAIL_IF(voxels == nullptr, StatusCode::kInvalidArgument, path + ": voxels is null");
  uint64_t count = 1;
  for (int a = 0; a < 3; ++a) {
    AIRTREE_FAIL_IF(g.dims[a] < 1, StatusCode::kInvalidArgument,
                    path + ": dims[" + std::to_string(a) + "] < 1");
    AIRTREE_FAIL_IF(!std::isfinite(g.spacing[a]) || !(g.spacing[a] > 0),
                    StatusCode::kInvalidArgument,
                    path + ": spacing[" + std::to_string(a) + "] is not finite and positive");
    AIRTREE_FAIL_IF(!std::isfinite(g.origin[a]), StatusCode::kInvalidArgument,
                    path + ": origin is not finite");
    AIRTREE_FAIL_IF(detail::mul_overflows(count, uint64_t(g.dims[a]), &count),
                    StatusCode::kInvalidArgument, path + ": dims overflow");
  }
  for (double d : g.direction)
    AIRTREE_FAIL_IF(!std::isfinite(d), StatusCode::kInvalidArgument,
                    path + ": direction is not finite");
  AIRTREE_FAIL_IF(detail::mul_overflows(count, uint64_t(voxel_type_size(type)), bytes) ||
                      *bytes > uint64_t(PTRDIFF_MAX),
                  StatusCode::kInvalidArgument, path + ": data size overflows");
  return Status::Ok();
}

// Voxels are given little endian; on a big-endian host they would need swapping (not supported).
static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "writers assume a little-endian host");

std::string fmt(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

int nifti_code(VoxelType t) {
  switch (t) {
    case VoxelType::kU8:
      return 2;
    case VoxelType::kI16:
      return 4;
    case VoxelType::kI32:
      return 8;
    case VoxelType::kF32:
      return 16;
    case VoxelType::kF64:
      return 64;
    case VoxelType::kI8:
      return 256;
    case VoxelType::kU16:
      return 512;
    case VoxelType::kU32:
      return 768;
  }
  return 0;
}

const char* meta_type(VoxelType t) {
  switch (t) {
    case VoxelType::kU8:
      return "MET_UCHAR";
    case VoxelType::kI8:
      return "MET_CHAR";
    case VoxelType::kU16:
      return "MET_USHORT";
    case VoxelType::kI16:
      return "MET_SHORT";
    case VoxelType::kU32:
      return "MET_UINT";
    case VoxelType::kI32:
      return "MET_INT";
    case VoxelType::kF32:
      return "MET_FLOAT";
    case VoxelType::kF64:
      return "MET_DOUBLE";
  }
  return "MET_UCHAR";
}

template <typename T>
void put(unsigned char* h, size_t off, T v) {
  std::memcpy(h + off, &v, sizeof v);
}

// nifti1_io.c mat44_to_quatern, for a rotation R (row-major) given with qfac already removed.
void rotation_to_quaternion(const double R[3][3], double* qb, double* qc, double* qd) {
  const double r11 = R[0][0], r12 = R[0][1], r13 = R[0][2], r21 = R[1][0], r22 = R[1][1],
               r23 = R[1][2], r31 = R[2][0], r32 = R[2][1], r33 = R[2][2];
  double a = r11 + r22 + r33 + 1.0, b, c, d;
  if (a > 0.5) {
    a = 0.5 * std::sqrt(a);
    b = 0.25 * (r32 - r23) / a;
    c = 0.25 * (r13 - r31) / a;
    d = 0.25 * (r21 - r12) / a;
  } else {
    const double xd = 1.0 + r11 - (r22 + r33), yd = 1.0 + r22 - (r11 + r33);
    if (xd > 1.0) {
      b = 0.5 * std::sqrt(xd);
      c = 0.25 * (r12 + r21) / b;
      d = 0.25 * (r13 + r31) / b;
      a = 0.25 * (r32 - r23) / b;
    } else if (yd > 1.0) {
      c = 0.5 * std::sqrt(yd);
      b = 0.25 * (r12 + r21) / c;
      d = 0.25 * (r23 + r32) / c;
      a = 0.25 * (r13 - r31) / c;
    } else {
      d = 0.5 * std::sqrt(1.0 + r33 - (r11 + r22));
      b = 0.25 * (r13 + r31) / d;
      c = 0.25 * (r23 + r32) / d;
      a = 0.25 * (r21 - r12) / d;
    }
    if (a < 0.0) b = -b, c = -c, d = -d;
  }
  *qb = b, *qc = c, *qd = d;
}

Status write_voxels(Sink* sink, const void* voxels, uint64_t bytes) {
  return sink->write(voxels, size_t(bytes));
}

}  // namespace

Status write_nifti(const std::string& path, const VolumeGeometry& g, VoxelType type,
                   const void* voxels, double slope, double intercept) {
  return guarded(path + ": nifti", [&]() -> Status {
    const bool gz = ends_with_ci(path, ".nii.gz");
    AIRTREE_FAIL_IF(!gz && !ends_with_ci(path, ".nii"), StatusCode::kInvalidArgument,
                    path + ": write_nifti needs a .nii or .nii.gz path");
    uint64_t bytes = 0;
    AIRTREE_TRY(check_input(path, g, voxels, &bytes, type));
    for (int a = 0; a < 3; ++a)
      AIRTREE_FAIL_IF(g.dims[a] > 32767, StatusCode::kInvalidArgument,
                      path + ": NIfTI-1 dims are at most 32767");
    AIRTREE_FAIL_IF(!std::isfinite(slope) || slope == 0 || !std::isfinite(intercept),
                    StatusCode::kInvalidArgument,
                    path + ": slope must be finite and non-zero, intercept finite");

    unsigned char h[352] = {};
    put<int32_t>(h, 0, 348);
    const int16_t dim[8] = {3, int16_t(g.dims[0]), int16_t(g.dims[1]), int16_t(g.dims[2]), 1, 1, 1,
                            1};
    for (int i = 0; i < 8; ++i) put<int16_t>(h, 40 + 2 * size_t(i), dim[i]);
    put<int16_t>(h, 70, int16_t(nifti_code(type)));
    put<int16_t>(h, 72, int16_t(8 * voxel_type_size(type)));
    // RAS affine columns: LPS columns with x and y negated.
    double ras[3][3];  // ras[r][c]
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) ras[r][c] = g.direction[3 * r + c] * (r < 2 ? -1.0 : 1.0);
    const double det = ras[0][0] * (ras[1][1] * ras[2][2] - ras[1][2] * ras[2][1]) -
                       ras[0][1] * (ras[1][0] * ras[2][2] - ras[1][2] * ras[2][0]) +
                       ras[0][2] * (ras[1][0] * ras[2][1] - ras[1][1] * ras[2][0]);
    const double qfac = det < 0 ? -1.0 : 1.0;
    float pixdim[8] = {
        float(qfac), float(g.spacing[0]), float(g.spacing[1]), float(g.spacing[2]), 1, 1, 1, 1};
    for (int i = 0; i < 8; ++i) put<float>(h, 76 + 4 * size_t(i), pixdim[i]);
    put<float>(h, 108, 352.0f);
    put<float>(h, 112, float(slope));
    put<float>(h, 116, float(intercept));
    h[123] = 2;  // xyzt_units: mm
    put<int16_t>(h, 252, 1);
    put<int16_t>(h, 254, 1);
    double R[3][3];
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) R[r][c] = ras[r][c] * (c == 2 ? qfac : 1.0);
    double qb, qc, qd;
    rotation_to_quaternion(R, &qb, &qc, &qd);
    put<float>(h, 256, float(qb));
    put<float>(h, 260, float(qc));
    put<float>(h, 264, float(qd));
    const double ras_origin[3] = {-g.origin[0], -g.origin[1], g.origin[2]};
    for (int r = 0; r < 3; ++r) {
      put<float>(h, 268 + 4 * size_t(r), float(ras_origin[r]));
      for (int c = 0; c < 3; ++c)
        put<float>(h, 280 + 16 * size_t(r) + 4 * size_t(c), float(ras[r][c] * g.spacing[c]));
      put<float>(h, 280 + 16 * size_t(r) + 12, float(ras_origin[r]));
    }
    std::memcpy(h + 148, "airtree", 7);
    std::memcpy(h + 344, "n+1\0", 4);

    AtomicFile f;
    AIRTREE_TRY(f.open(path, "nifti"));
    Sink sink(&f, gz ? Sink::Mode::kGzip : Sink::Mode::kRaw, path);
    AIRTREE_TRY(sink.start());
    AIRTREE_TRY(sink.write(h, sizeof h));
    AIRTREE_TRY(write_voxels(&sink, voxels, bytes));
    AIRTREE_TRY(sink.finish());
    return f.commit();
  });
}

Status write_metaimage(const std::string& path, const VolumeGeometry& g, VoxelType type,
                       const void* voxels, bool compress) {
  return guarded(path + ": metaimage", [&]() -> Status {
    const bool mha = ends_with_ci(path, ".mha");
    AIRTREE_FAIL_IF(!mha && !ends_with_ci(path, ".mhd"), StatusCode::kInvalidArgument,
                    path + ": write_metaimage needs a .mha or .mhd path");
    uint64_t bytes = 0;
    AIRTREE_TRY(check_input(path, g, voxels, &bytes, type));
    const Sink::Mode mode = compress ? Sink::Mode::kZlib : Sink::Mode::kRaw;

    std::string data_name = "LOCAL", data_path;
    if (!mha) {
      const size_t slash = path.rfind('/');
      const std::string base = path.substr(slash == std::string::npos ? 0 : slash + 1);
      data_name = base.substr(0, base.size() - 4) + (compress ? ".zraw" : ".raw");
      data_path = path.substr(0, path.size() - 4) + (compress ? ".zraw" : ".raw");
    }
    AtomicFile data_file;  // used for .mhd only
    uint64_t compressed_size = 0;
    if (!mha) {
      AIRTREE_TRY(data_file.open(data_path, "metaimage"));
      Sink sink(&data_file, mode, data_path);
      AIRTREE_TRY(sink.start());
      AIRTREE_TRY(write_voxels(&sink, voxels, bytes));
      AIRTREE_TRY(sink.finish());
      compressed_size = data_file.written();
      AIRTREE_TRY(data_file.finish());
    }

    std::string hdr =
        "ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = False\n";
    hdr += std::string("CompressedData = ") + (compress ? "True" : "False") + "\n";
    size_t size_field_at = 0;
    const size_t kSizeWidth = 20;
    if (compress) {
      hdr += "CompressedDataSize = ";
      size_field_at = hdr.size();
      // For .mha the size is known only after the data: a fixed-width field patched afterwards.
      std::string v = mha ? std::string() : std::to_string(compressed_size);
      v.resize(kSizeWidth, ' ');
      hdr += v + "\n";
    }
    hdr += "TransformMatrix =";
    for (int a = 0; a < 3; ++a)
      for (int r = 0; r < 3; ++r) hdr += " " + fmt(g.direction[3 * r + a]);
    hdr += "\nOffset = " + fmt(g.origin[0]) + " " + fmt(g.origin[1]) + " " + fmt(g.origin[2]);
    hdr += "\nCenterOfRotation = 0 0 0\nElementSpacing = " + fmt(g.spacing[0]) + " " +
           fmt(g.spacing[1]) + " " + fmt(g.spacing[2]);
    hdr += "\nDimSize = " + std::to_string(g.dims[0]) + " " + std::to_string(g.dims[1]) + " " +
           std::to_string(g.dims[2]);
    hdr += std::string("\nElementType = ") + meta_type(type) + "\nElementDataFile = " + data_name +
           "\n";

    AtomicFile f;
    AIRTREE_TRY(f.open(path, "metaimage"));
    AIRTREE_TRY(f.write(hdr.data(), hdr.size()));
    if (mha) {
      Sink sink(&f, mode, path);
      AIRTREE_TRY(sink.start());
      AIRTREE_TRY(write_voxels(&sink, voxels, bytes));
      AIRTREE_TRY(sink.finish());
      if (compress) {
        const std::string v = std::to_string(f.written() - hdr.size());
        AIRTREE_TRY(f.pwrite(v.data(), v.size(), size_field_at));
      }
    }
    AIRTREE_TRY(f.finish());
    if (!mha) {
      AIRTREE_TRY(data_file.commit());
      Status st = f.commit();
      if (!st.ok()) ::unlink(data_path.c_str());
      return st;
    }
    return f.commit();
  });
}

// fmt without negative zeros (NRRD readers accept "-0", people reading headers stumble on it).
std::string fmt0(double v) { return fmt(v == 0 ? 0.0 : v); }

Status write_nrrd(const std::string& path, const VolumeGeometry& g, VoxelType type,
                  const void* voxels,
                  const std::vector<std::pair<std::string, std::string>>& key_values) {
  return guarded(path + ": nrrd", [&]() -> Status {
    AIRTREE_FAIL_IF(!ends_with_ci(path, ".nrrd"), StatusCode::kInvalidArgument,
                    path + ": write_nrrd needs a .nrrd path");
    uint64_t bytes = 0;
    AIRTREE_TRY(check_input(path, g, voxels, &bytes, type));
    static const char* const kTypes[] = {"uint8",  "int8",  "uint16", "int16",
                                         "uint32", "int32", "float",  "double"};
    std::string hdr = "NRRD0004\n# written by airtree\ntype: ";
    hdr += kTypes[int(type)];
    hdr += "\ndimension: 3\nspace: left-posterior-superior\nsizes: " + std::to_string(g.dims[0]) +
           " " + std::to_string(g.dims[1]) + " " + std::to_string(g.dims[2]) +
           "\nspace directions:";
    // Column c of direction * spacing[c]: the world step of index axis c.
    for (int c = 0; c < 3; ++c)
      hdr += " (" + fmt0(g.direction[c] * g.spacing[c]) + "," +
             fmt0(g.direction[3 + c] * g.spacing[c]) + "," +
             fmt0(g.direction[6 + c] * g.spacing[c]) + ")";
    hdr += "\nkinds: domain domain domain\nendian: little\nencoding: gzip\nspace origin: (" +
           fmt0(g.origin[0]) + "," + fmt0(g.origin[1]) + "," + fmt0(g.origin[2]) + ")\n";
    for (const auto& kv : key_values) {
      // A key may not hold ":=", a value no newline (NRRD key/value lines).
      AIRTREE_FAIL_IF(
          kv.first.empty() || kv.first.find(":=") != std::string::npos ||
              kv.first.find('\n') != std::string::npos || kv.second.find('\n') != std::string::npos,
          StatusCode::kInvalidArgument, path + ": nrrd: bad key/value '" + kv.first + "'");
      hdr += kv.first + ":=" + kv.second + "\n";
    }
    hdr += "\n";
    AtomicFile f;
    AIRTREE_TRY(f.open(path, "nrrd"));
    AIRTREE_TRY(f.write(hdr.data(), hdr.size()));
    Sink sink(&f, Sink::Mode::kGzip, path);
    AIRTREE_TRY(sink.start());
    AIRTREE_TRY(write_voxels(&sink, voxels, bytes));
    AIRTREE_TRY(sink.finish());
    return f.commit();
  });
}

Status write_segmentation_nrrd(const std::string& path, const VolumeGeometry& g,
                               const uint8_t* mask, const std::string& segment_name,
                               const double color[3]) {
  if (mask == nullptr)
    return Status::Error(StatusCode::kInvalidArgument, path + ": nrrd: null mask");
  // The segment's extent (Slicer warns without it): the bounding box of the non-zero voxels.
  int64_t lo[3] = {g.dims[0], g.dims[1], g.dims[2]}, hi[3] = {-1, -1, -1};
  size_t v = 0;
  for (int64_t k = 0; k < g.dims[2]; ++k)
    for (int64_t j = 0; j < g.dims[1]; ++j)
      for (int64_t i = 0; i < g.dims[0]; ++i, ++v)
        if (mask[v]) {
          const int64_t p[3] = {i, j, k};
          for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], p[a]), hi[a] = std::max(hi[a], p[a]);
        }
  std::string extent;
  for (int a = 0; a < 3; ++a)
    extent += (a ? " " : "") + std::to_string(hi[a] < 0 ? 0 : lo[a]) + " " + std::to_string(hi[a]);
  char color_text[64];
  std::snprintf(color_text, sizeof color_text, "%.4g %.4g %.4g", color[0], color[1], color[2]);
  const std::vector<std::pair<std::string, std::string>> kv = {
      {"Segmentation_MasterRepresentation", "Binary labelmap"},
      {"Segmentation_ContainedRepresentationNames", "Binary labelmap|Closed surface|"},
      {"Segmentation_ReferenceImageExtentOffset", "0 0 0"},
      {"Segment0_ID", "Segment_1"},
      {"Segment0_Name", segment_name},
      {"Segment0_NameAutoGenerated", "0"},
      {"Segment0_Color", color_text},
      {"Segment0_ColorAutoGenerated", "0"},
      {"Segment0_LabelValue", "1"},
      {"Segment0_Layer", "0"},
      {"Segment0_Extent", extent},
      {"Segment0_Tags",
       "TerminologyEntry:Segmentation category and type - 3D Slicer General Anatomy "
       "list~SCT^123037004^Anatomical Structure~SCT^44567001^Tracheobronchial tree~^^~Anatomic "
       "codes - DICOM master list~^^~^^|"},
  };
  return write_nrrd(path, g, VoxelType::kU8, mask, kv);
}

}  // namespace airtree::io
