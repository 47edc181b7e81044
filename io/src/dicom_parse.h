// airtree io — private: parsing the header of one DICOM Part 10 file held in memory.
//
// Written from DICOM PS3.10 §7 (file meta information: 128-byte preamble, "DICM", group 0002 in
// Explicit VR Little Endian) and PS3.5 §7 (data element encoding, sequences, items and
// delimiters, undefined lengths). Only the attributes a CT volume needs are extracted; every other
// element, including nested sequences and encapsulated values, is skipped by its length.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "airtree/status.h"

namespace airtree::io::dicom_detail {

// The attributes of one image file that a volume needs. has_* tells whether the element was
// present at the top level of the data set (values inside sequences are ignored).
struct DicomHeader {
  std::string transfer_syntax;  // (0002,0010), trimmed
  bool explicit_vr = true;
  bool has_rows = false, has_columns = false, has_bits_allocated = false, has_bits_stored = false,
       has_pixel_representation = false, has_samples_per_pixel = false, has_photometric = false,
       has_frames = false, has_pixel_spacing = false, has_position = false,
       has_orientation = false, has_slope = false, has_intercept = false, has_thickness = false,
       has_spacing_between = false, has_pixel_data = false;
  uint32_t rows = 0, columns = 0, bits_allocated = 0, bits_stored = 0, pixel_representation = 0,
           samples_per_pixel = 1;
  int64_t frames = 1;
  std::string photometric;
  std::string series_uid;
  double pixel_spacing[2] = {0, 0};  // row spacing (between rows), column spacing (between columns)
  double position[3] = {0, 0, 0};    // Image Position (Patient), LPS mm
  double orientation[6] = {0, 0, 0, 0, 0, 0};
  double slope = 1.0, intercept = 0.0;
  double thickness = 0.0, spacing_between = 0.0;
  uint64_t pixel_offset = 0;  // byte offset of the Pixel Data value inside the file
  uint64_t pixel_length = 0;  // its declared value length
};

// True when the file is at least 132 bytes long and has "DICM" at offset 128.
bool has_dicm_magic(const unsigned char* data, size_t size) noexcept;

// Standard name of a transfer syntax UID (PS3.6 Annex A), or nullptr when the UID is not known.
const char* transfer_syntax_name(const std::string& uid) noexcept;

// Parses the file meta information and the data set up to Pixel Data. Safe on untrusted bytes:
// every read is bounds-checked, nesting is limited, and each step advances. Checks only the
// encoding (magic, transfer syntax, element headers and lengths, value syntax of the extracted
// attributes) and that a Pixel Data value lies inside the file; validate_image() checks the rest.
// path is used only in messages ("PATH: dicom: ...").
// Returns kOk, kInvalidInput (malformed), kUnsupported (transfer syntax, with its name and UID).
Status parse_dicom_header(const unsigned char* data, size_t size, const std::string& path,
                          DicomHeader* out);

// Checks that a parsed header describes one uncompressed monochrome frame that can be viewed in
// place: Rows/Columns/Bits/Pixel Representation present and in range, Samples per Pixel 1,
// Photometric MONOCHROME1/2, Number of Frames 1, geometry present and sane, rescale finite, and
// Pixel Data long enough. Returns kOk, kInvalidInput or kUnsupported.
Status validate_image(const DicomHeader& h, const std::string& path);

}  // namespace airtree::io::dicom_detail
