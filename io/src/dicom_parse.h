// airtree io — private: parsing the header of one DICOM file held in memory.
//
// Written from DICOM PS3.10 §7 (file meta information: 128-byte preamble, "DICM", group 0002 in
// Explicit VR Little Endian) and PS3.5 §7 (data element encoding, sequences, items and
// delimiters, undefined lengths), §A.4 (encapsulated pixel data: Basic Offset Table and
// fragments), §A.5 (Deflated Explicit VR Little Endian: the data set after the file meta
// information is one raw deflate stream), §7.3 (Explicit VR Big Endian). Also read: files without
// the preamble (file meta at offset 0, or a bare data set in Implicit or Explicit VR Little
// Endian), the functional groups of multi-frame Enhanced CT (PS3.3 C.7.6.16: Shared and Per-frame
// Functional Groups, with Plane Position, Plane Orientation, Pixel Measures and Pixel Value
// Transformation), and the Referenced File IDs of a DICOMDIR (PS3.3 F.3). Every other element,
// including nested sequences, is skipped by its length.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "airtree/status.h"

namespace airtree::io::dicom_detail {

// How the pixels of a file are stored, from its transfer syntax.
enum class PixelEncoding {
  kNative,        // uncompressed, in the data set's byte order
  kEncapsulated,  // uncompressed frames in fragments (1.2.840.10008.1.2.1.98)
  kJpegLossless,  // 1.2.840.10008.1.2.4.57 and .4.70
  kRle,           // 1.2.840.10008.1.2.5
  kUnsupported,   // any other encapsulated syntax (JPEG lossy, JPEG-LS, JPEG 2000, video, ...)
};

// Image Plane and rescale attributes, found at the top level of the data set or inside the
// functional groups of a multi-frame image. has_* tells whether the attribute was present there.
struct PlaneAttributes {
  bool has_pixel_spacing = false, has_position = false, has_orientation = false, has_slope = false,
       has_intercept = false, has_thickness = false;
  double pixel_spacing[2] = {0, 0};  // row spacing (between rows), column spacing (between columns)
  double position[3] = {0, 0, 0};    // Image Position (Patient), LPS mm
  double orientation[6] = {0, 0, 0, 0, 0, 0};
  double slope = 1.0, intercept = 0.0;
  double thickness = 0.0;
};

// One item of encapsulated Pixel Data: where its value lies in the parsed buffer.
struct Fragment {
  uint64_t offset = 0;  // of the value (after the 8-byte item header)
  uint32_t length = 0;
  uint64_t item_offset = 0;  // of the item header, for the Basic Offset Table
};

// The attributes of one file that a volume needs. has_* tells whether the element was present
// at the top level of the data set (values inside sequences other than the functional groups
// are ignored).
struct DicomHeader {
  std::string transfer_syntax;  // (0002,0010), trimmed; the implied one when there is no meta
  bool explicit_vr = true;
  bool big_endian = false;
  bool deflated = false;     // offsets below are inside the inflated data set
  bool has_meta = true;      // file meta information present
  bool has_preamble = true;  // 128-byte preamble and "DICM" present
  PixelEncoding pixel_encoding = PixelEncoding::kNative;
  bool has_rows = false, has_columns = false, has_bits_allocated = false, has_bits_stored = false,
       has_pixel_representation = false, has_samples_per_pixel = false, has_photometric = false,
       has_frames = false, has_spacing_between = false, has_pixel_data = false, has_tilt = false;
  uint32_t rows = 0, columns = 0, bits_allocated = 0, bits_stored = 0, pixel_representation = 0,
           samples_per_pixel = 1;
  int64_t frames = 1;
  std::string photometric;
  std::string series_uid, sop_class_uid, modality, image_type, series_description, manufacturer;
  PlaneAttributes plane;                   // top level
  PlaneAttributes shared;                  // Shared Functional Groups Sequence (5200,9229)
  std::vector<PlaneAttributes> per_frame;  // Per-frame Functional Groups Sequence (5200,9230)
  double spacing_between = 0.0;
  double tilt = 0.0;                   // Gantry/Detector Tilt (0018,1120), degrees
  char pixel_vr[2] = {0, 0};           // VR of Pixel Data in explicit VR ({0,0} implicit)
  uint64_t pixel_offset = 0;           // byte offset of the Pixel Data value (native)
  uint64_t pixel_length = 0;           // its declared value length (native)
  bool encapsulated = false;           // Pixel Data of undefined length: offset table and fragments
  std::vector<uint32_t> offset_table;  // Basic Offset Table (may be empty)
  std::vector<Fragment> fragments;
  bool is_dicomdir = false;                   // Media Storage Directory (1.2.840.10008.1.3.10)
  std::vector<std::string> referenced_files;  // DICOMDIR: Referenced File IDs, '/'-joined
};

// True when the bytes look like a DICOM file: "DICM" after a 128-byte preamble, or (no preamble)
// a file meta group or a data set whose first element is in group 0008.
bool looks_like_dicom(const unsigned char* data, size_t size) noexcept;
bool has_dicm_magic(const unsigned char* data, size_t size) noexcept;

// Standard name of a transfer syntax UID (PS3.6 Annex A), or nullptr when the UID is not known.
const char* transfer_syntax_name(const std::string& uid) noexcept;

// Parses the file meta information and the data set up to and including Pixel Data (for
// encapsulated data: its offset table and fragment list). Safe on untrusted bytes: every read is
// bounds-checked, nesting is limited, and each step advances. For a Deflated data set the stream
// is inflated into *inflated (at most max_inflated bytes, else kLimitExceeded) and every offset in
// the header refers to *inflated; otherwise *inflated is left empty and offsets refer to data.
// path is used only in messages ("PATH: dicom: ...").
// Returns kOk, kInvalidInput (malformed), kUnsupported (transfer syntax unknown, with its UID),
// kLimitExceeded.
Status parse_dicom_header(const unsigned char* data, size_t size, const std::string& path,
                          uint64_t max_inflated, std::vector<unsigned char>* inflated,
                          DicomHeader* out);

// Checks that a parsed header describes monochrome frames this reader can decode: Rows, Columns,
// Bits, Pixel Representation present and in range, Samples per Pixel 1, Photometric MONOCHROME1/2,
// a supported pixel encoding, geometry for every frame, rescale finite and non-zero, and Pixel
// Data long enough for Number of Frames x Rows x Columns (native) or fragments for every frame
// (encapsulated). Returns kOk, kInvalidInput or kUnsupported.
Status validate_image(const DicomHeader& h, const std::string& path);

// The plane attributes of frame f (0-based): per-frame functional group, else shared, else top
// level, attribute by attribute.
PlaneAttributes frame_plane(const DicomHeader& h, int64_t f);

// For every frame of an encapsulated Pixel Data, the fragments [first, end) holding it (PS3.5
// A.4: from the Basic Offset Table when present, one fragment per frame when the counts agree,
// else a new frame at each fragment starting with a JPEG SOI marker). base is the parsed buffer
// (to look at fragment starts). Returns kOk or kInvalidInput naming the mismatch.
struct FragmentRange {
  size_t first = 0, end = 0;
};
Status frame_fragments(const DicomHeader& h, const unsigned char* base,
                       std::vector<FragmentRange>* out, const std::string& path);

std::string printable(const std::string& s);
std::string num(double v);

}  // namespace airtree::io::dicom_detail
