// Private: in-memory entry points of the NIfTI, MetaImage and NRRD readers, shared by the file
// readers (read_nifti & co., which map the file and call these) and by the fuzz targets, so that
// a fuzzer reaches the whole parser, including inflation.
#pragma once

#include <cstddef>
#include <string>

#include "airtree/io/mapped_file.h"
#include "airtree/io/volume_file.h"
#include "airtree/status.h"

namespace airtree::io::detail {

struct DecodeOptions {
  ReadOptions read;
  // When false, a header that refers to another file (NIfTI .hdr/.img, MetaImage
  // ElementDataFile, NRRD data file) is refused: the fuzzers must not open files.
  bool allow_external_files = true;
};

// Decodes a whole file held in [data, data+n). `path` names the file in messages and anchors
// relative data-file names. When the voxels are viewed in place, `keep` (if not null) is moved
// into out so that data stays mapped; with keep == nullptr the caller guarantees that data
// outlives out. On failure out is reset.
Status decode_nifti(const unsigned char* data, size_t n, MappedFile* keep, const std::string& path,
                    const DecodeOptions& options, VolumeFile* out);
Status decode_metaimage(const unsigned char* data, size_t n, MappedFile* keep,
                        const std::string& path, const DecodeOptions& options, VolumeFile* out);
Status decode_nrrd(const unsigned char* data, size_t n, MappedFile* keep, const std::string& path,
                   const DecodeOptions& options, VolumeFile* out);

// Checks dims (each >= 1), the voxel-count limit and the byte size; names `format` in messages.
Status check_volume_size(const int64_t dims[3], size_t voxel_size, const ReadOptions& options,
                         const std::string& context, uint64_t* bytes);
// Physically plausible geometry (ISSUE 16 item 8; every reader, and open_volume for DICOM):
// spacing in [kMinSpacingMm, kMaxSpacingMm], |origin| <= kMaxAbsOriginMm, all finite; direction
// finite, not singular, columns of unit length and pairwise orthogonal within kDirectionTolerance.
constexpr double kMinSpacingMm = 1e-3;   // a micrometre: finer than any CT (micro-CT ~5 um)
constexpr double kMaxSpacingMm = 100.0;  // 10 cm per voxel: coarser than any scan of a chest
constexpr double kMaxAbsOriginMm = 1e6;  // a kilometre from the scanner's origin
constexpr double kDirectionTolerance = 1e-2;
Status check_geometry(const struct airtree::VolumeGeometry& g, const std::string& context);

}  // namespace airtree::io::detail

namespace airtree::io::detail {

// Maps a file; failures read "PATH: FORMAT: cannot open: <errno text>".
Status map_input(const std::string& path, const char* format, MappedFile* out);
// A whole-file reader: resets out, maps map_path and decodes it with `decode` (one of the
// decode_* above, which keeps the mapping when it views the voxels in place); running out of
// memory gives kLimitExceeded "MESSAGE_PATH: FORMAT: out of memory".
using Decoder = Status (*)(const unsigned char*, size_t, MappedFile*, const std::string&,
                           const DecodeOptions&, VolumeFile*);
Status read_mapped(const std::string& map_path, const std::string& message_path, const char* format,
                   const ReadOptions& options, Decoder decode, VolumeFile* out);
// Geometry from an index-to-LPS affine given as columns m[c][r] (column c = world vector of
// index axis c): spacing = column norms, direction = normalised columns. A zero column gives
// spacing 0, which check_geometry rejects.
void geometry_from_columns(const double columns[3][3], const double origin[3], VolumeGeometry* g);

}  // namespace airtree::io::detail
