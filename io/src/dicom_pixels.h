// airtree io — private: the pixels of a DICOM series that cannot be viewed in place (compressed,
// Big Endian, Deflated, encapsulated), decoded into one buffer holding the whole volume.
//
// Work is split by slice over a few threads; each thread owns one scratch area (a compressed
// frame assembled from its fragments, two JPEG lines, or one inflated file for Deflated data), so
// memory stays at the volume plus about one slice per thread. Every decoder checks its input
// against the frame size before writing (jpeg_lossless.h, dicom_rle.h).
#pragma once

#include <cstddef>
#include <vector>

#include "airtree/io/volume_file.h"
#include "airtree/status.h"
#include "dicom_series.h"

namespace airtree::io::dicom_detail {

// True when the file's frames can be viewed in the mapped file as they are (uncompressed, Little
// Endian, not deflated).
bool viewable_in_place(const DicomHeader& h);

// Decodes every frame (in volume order) into dst + k * slice_bytes. The first failing slice (in
// volume order) gives the status; its message names the file (and frame). Single-frame files are
// unmapped as soon as they are decoded.
Status decode_frames(std::vector<DicomFile>* files, const std::vector<DicomFrame>& frames,
                     size_t slice_bytes, unsigned char* dst, const ReadOptions& options);

// Decodes one frame of one file into dst (slice_bytes long). scratch is reused between calls;
// inflated holds the inflated data set of a Deflated file (filled on first use, keyed by
// *inflated_file). Exposed for the fuzz targets and tests.
struct DecodeScratch {
  std::vector<unsigned char> frame;
  std::vector<uint16_t> lines;
  std::vector<unsigned char> inflated;
  DicomHeader inflated_header;
  size_t inflated_file = size_t(-1);
};
Status decode_frame(const DicomFile& file, size_t file_index, int64_t index, unsigned char* dst,
                    size_t slice_bytes, const ReadOptions& options, DecodeScratch* scratch);

std::string frame_name(const DicomFile& f, int64_t index);

}  // namespace airtree::io::dicom_detail
