// open_volume: dispatch by extension, by directory (DICOM series) or, for an unknown extension,
// by sniffing the first bytes.
#include <sys/stat.h>

#include <cstring>
#include <new>
#include <string>

#include "airtree/io/boundary.h"
#include "airtree/io/volume_file.h"
#include "inflate.h"
#include "readers_internal.h"
#include "text_header.h"

namespace airtree::io {

namespace {

enum class Kind { kUnknown, kNifti, kMetaImage, kNrrd, kDicom };

Kind kind_by_extension(const std::string& p) {
  using detail::ends_with_ci;
  if (ends_with_ci(p, ".nii") || ends_with_ci(p, ".nii.gz") || ends_with_ci(p, ".hdr") ||
      ends_with_ci(p, ".img"))
    return Kind::kNifti;
  if (ends_with_ci(p, ".mha") || ends_with_ci(p, ".mhd")) return Kind::kMetaImage;
  if (ends_with_ci(p, ".nrrd") || ends_with_ci(p, ".nhdr")) return Kind::kNrrd;
  if (ends_with_ci(p, ".dcm")) return Kind::kDicom;
  return Kind::kUnknown;
}

bool looks_like_nifti_header(const unsigned char* h, size_t n) {
  if (n < 348) return false;
  const bool le = h[0] == 0x5c && h[1] == 0x01 && h[2] == 0 && h[3] == 0;  // 348
  const bool be = h[0] == 0 && h[1] == 0 && h[2] == 0x01 && h[3] == 0x5c;
  return (le || be) &&
         (std::memcmp(h + 344, "n+1\0", 4) == 0 || std::memcmp(h + 344, "ni1\0", 4) == 0);
}

Kind sniff(const unsigned char* p, size_t n) {
  if (n >= 4 && std::memcmp(p, "NRRD", 4) == 0) return Kind::kNrrd;
  if (n >= 132 && std::memcmp(p + 128, "DICM", 4) == 0) return Kind::kDicom;
  if (looks_like_nifti_header(p, n)) return Kind::kNifti;
  if (detail::is_gzip(p, n)) {
    unsigned char h[348];
    detail::Inflater inf(p, n, "");
    if (inf.read(h, sizeof h).ok() && looks_like_nifti_header(h, sizeof h)) return Kind::kNifti;
    return Kind::kUnknown;
  }
  // MetaImage: a text header starting with one of its keys.
  static const char* const kMetaKeys[] = {"ObjectType", "NDims", "Comment", "ObjectSubType",
                                          "DimSize"};
  for (const char* k : kMetaKeys) {
    const size_t len = std::strlen(k);
    if (n >= len && std::memcmp(p, k, len) == 0) return Kind::kMetaImage;
  }
  return Kind::kUnknown;
}

}  // namespace

Status open_volume(const std::string& path, const ReadOptions& options, VolumeFile* out) {
  out->reset();
  return guarded(
      path,
      [&]() -> Status {
        struct stat st;
        Status s;
        Kind kind = Kind::kUnknown;
        if (::stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode)) {
          s = read_dicom_folder(path, options, out);
        } else {
          kind = kind_by_extension(path);
          if (kind == Kind::kUnknown) {
            MappedFile file;
            AIRTREE_TRY(MappedFile::map_file(path, &file));
            kind = sniff(file.data(), file.size());
          }
          switch (kind) {
            case Kind::kNifti:
              s = read_nifti(path, options, out);
              break;
            case Kind::kMetaImage:
              s = read_metaimage(path, options, out);
              break;
            case Kind::kNrrd:
              s = read_nrrd(path, options, out);
              break;
            case Kind::kDicom:
              s = read_dicom_files({path}, options, out);
              break;
            case Kind::kUnknown:
              return Status::Error(StatusCode::kUnsupported,
                                   path +
                                       ": unknown format (not NIfTI, MetaImage, NRRD or DICOM by "
                                       "extension or content)");
          }
        }
        AIRTREE_TRY(s);
        // The DICOM reader computes its own geometry: the same plausibility ranges apply to it.
        return detail::check_geometry(out->view().geometry, path + ": " + out->format());
      },
      [&] { out->reset(); });
}

}  // namespace airtree::io
