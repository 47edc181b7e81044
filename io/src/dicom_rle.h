// airtree io — private: DICOM RLE Lossless (transfer syntax 1.2.840.10008.1.2.5), PS3.5 Annex G.
//
// One frame = a 64-byte header (segment count, then 15 segment offsets, little endian) and one
// PackBits segment per byte plane, most significant byte first (G.2, G.3.1): a 16-bit sample has
// two segments, a 32-bit one four. Segments may end on an odd length and are padded to even by
// one byte (G.4), which the decoder accepts and ignores.
//
// Safe on untrusted bytes: offsets are checked against the fragment, each segment must decode to
// exactly rows x columns bytes (a run that would write past the frame is an error, named), and
// the decoder never reads outside [src, src+size) nor writes outside the frame.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "airtree/status.h"

namespace airtree::io::dicom_detail {

// Decodes one frame of one-sample pixels into dst (rows * columns * bytes_per_sample bytes,
// native little-endian samples; bytes_per_sample 1, 2 or 4). context prefixes messages.
// Returns kOk, kInvalidInput, kUnsupported (segment count for several samples per pixel).
Status rle_decode_frame(const unsigned char* src, size_t size, uint32_t rows, uint32_t columns,
                        unsigned bytes_per_sample, unsigned char* dst, size_t dst_size,
                        const std::string& context);

}  // namespace airtree::io::dicom_detail
