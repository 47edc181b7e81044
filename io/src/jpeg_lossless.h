// airtree io — private: JPEG Lossless (ITU T.81 Annex H, process 14: Huffman coding, one
// component) for DICOM transfer syntaxes 1.2.840.10008.1.2.4.57 and .4.70 (PS3.5 §8.2.1, A.4.1).
//
// Written from T.81: markers (B.1), frame and scan headers (B.2.2, B.2.3), Huffman tables (B.2.4.2,
// C, F.2.2.3 decoding procedure, F.1.2.1.1 EXTEND), predictors and point transform (H.1.1,
// H.1.2.1), restart intervals (B.2.4.4, E.2.4, H.2). Supported: SOF3, one component, sample
// precision 2..16, predictors 1..7, point transform 0..P-1, any restart interval. Not supported
// (kUnsupported, named): other SOF types (DCT, arithmetic, hierarchical), several components, DNL.
//
// Safe on untrusted bytes: every marker length is checked against the input; the output size is
// fixed by the caller before decoding and the decoder never writes outside it; a stream that ends
// before the last sample is "truncated", not padded.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "airtree/status.h"

namespace airtree::io::dicom_detail {

struct JpegLosslessFrame {
  uint32_t width = 0, height = 0;  // X (samples per line), Y (lines)
  uint32_t precision = 0;          // P, bits per sample (2..16)
  uint32_t components = 0;         // Nf
};

// Reads the SOF3 frame header (no entropy decoding). Returns kOk, kInvalidInput (malformed),
// kUnsupported (not process 14, several components). context prefixes messages ("PATH: dicom:
// frame 3").
Status jpeg_lossless_frame(const unsigned char* src, size_t size, const std::string& context,
                           JpegLosslessFrame* out);

// Decodes one image into dst: width x height samples, row-major, each sample stored as
// bytes_per_sample (1 or 2) native-endian unsigned bytes; dst_size must be exactly
// width * height * bytes_per_sample and the stream's frame must have that width and height (and
// precision <= 8 * bytes_per_sample). Samples are the reconstructed values shifted left by the
// point transform (H.1.2.1), as in the original image. scratch must hold 2 * width uint16 values
// (two lines; the caller owns it so that a thread reuses it from slice to slice).
// Returns kOk, kInvalidInput, kUnsupported. Never reads outside [src, src+size) nor writes outside
// [dst, dst+dst_size).
Status jpeg_lossless_decode(const unsigned char* src, size_t size, uint32_t width, uint32_t height,
                            unsigned bytes_per_sample, unsigned char* dst, size_t dst_size,
                            uint16_t* scratch, const std::string& context);

}  // namespace airtree::io::dicom_detail
