// DICOM series reader: one Part 10 file per slice, each memory-mapped, the volume viewing every
// slice's Pixel Data in place (no copy of the pixels).
//
// Encoding from DICOM PS3.10 §7.1 (preamble, "DICM", file meta group 0002 always Explicit VR
// Little Endian) and PS3.5 §7.1 (element = tag, [VR], length, value; VRs OB OD OF OL OV OW SQ UC
// UN UR UT SV UV have a 2-byte reserved field and a 4-byte length), §7.5 (sequences and items,
// undefined lengths closed by delimitation items) and §6.2.2 (UN of undefined length holds Implicit
// VR Little Endian). Geometry from PS3.3 C.7.6.2 (Image Plane module): Image Orientation (Patient)
// gives the row and column direction cosines, Image Position (Patient) the centre of the first
// voxel, Pixel Spacing the row spacing then the column spacing; all in LPS.
//
// Known limits (viewing in place rules out per-voxel fix-ups):
//  - Bits Stored < Bits Allocated: the unused high bits are assumed to be a sign extension (signed)
//    or zero (unsigned), as CT scanners write them; they are not masked.
//  - MONOCHROME1 is accepted and not inverted: HU come from the rescale, not from the display sense.
//  - One rescale per volume: slices whose Rescale Slope/Intercept differ are refused (kUnsupported).
//  - Files without the 128-byte preamble and "DICM" are not read (a folder skips them).
#include <dirent.h>
#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <new>
#include <string>
#include <utility>
#include <vector>

#include "airtree/io/volume_file.h"
#include "dicom_parse.h"

namespace airtree::io {
namespace dicom_detail {
namespace {

constexpr uint16_t kItemGroup = 0xFFFE;
constexpr uint16_t kItem = 0xE000;
constexpr uint16_t kItemDelimitation = 0xE00D;
constexpr uint16_t kSequenceDelimitation = 0xE0DD;
constexpr uint32_t kUndefinedLength = 0xFFFFFFFFu;
// Real files nest sequences a few levels deep; the bound keeps hostile files from exhausting
// the stack.
constexpr int kMaxDepth = 32;
// Longest value accepted for a decimal/integer string attribute we parse (PS3.5: DS is at most 16
// bytes per value; 6 values of Image Orientation fit easily).
constexpr uint32_t kMaxNumberStringLength = 1024;

struct TransferSyntax {
  const char* uid;
  const char* name;
};

// PS3.6 Annex A, transfer syntaxes. Only the first two are read.
constexpr TransferSyntax kTransferSyntaxes[] = {
    {"1.2.840.10008.1.2", "Implicit VR Little Endian"},
    {"1.2.840.10008.1.2.1", "Explicit VR Little Endian"},
    {"1.2.840.10008.1.2.1.98", "Encapsulated Uncompressed Explicit VR Little Endian"},
    {"1.2.840.10008.1.2.1.99", "Deflated Explicit VR Little Endian"},
    {"1.2.840.10008.1.2.2", "Explicit VR Big Endian"},
    {"1.2.840.10008.1.2.4.50", "JPEG Baseline (Process 1)"},
    {"1.2.840.10008.1.2.4.51", "JPEG Extended (Process 2 & 4)"},
    {"1.2.840.10008.1.2.4.52", "JPEG Extended (Process 3 & 5)"},
    {"1.2.840.10008.1.2.4.53", "JPEG Spectral Selection, Non-Hierarchical (Process 6 & 8)"},
    {"1.2.840.10008.1.2.4.54", "JPEG Spectral Selection, Non-Hierarchical (Process 7 & 9)"},
    {"1.2.840.10008.1.2.4.55", "JPEG Full Progression, Non-Hierarchical (Process 10 & 12)"},
    {"1.2.840.10008.1.2.4.56", "JPEG Full Progression, Non-Hierarchical (Process 11 & 13)"},
    {"1.2.840.10008.1.2.4.57", "JPEG Lossless, Non-Hierarchical (Process 14)"},
    {"1.2.840.10008.1.2.4.58", "JPEG Lossless, Non-Hierarchical (Process 15)"},
    {"1.2.840.10008.1.2.4.70",
     "JPEG Lossless, Non-Hierarchical, First-Order Prediction (Process 14 [Selection Value 1])"},
    {"1.2.840.10008.1.2.4.80", "JPEG-LS Lossless Image Compression"},
    {"1.2.840.10008.1.2.4.81", "JPEG-LS Lossy (Near-Lossless) Image Compression"},
    {"1.2.840.10008.1.2.4.90", "JPEG 2000 Image Compression (Lossless Only)"},
    {"1.2.840.10008.1.2.4.91", "JPEG 2000 Image Compression"},
    {"1.2.840.10008.1.2.4.92", "JPEG 2000 Part 2 Multi-component Image Compression (Lossless Only)"},
    {"1.2.840.10008.1.2.4.93", "JPEG 2000 Part 2 Multi-component Image Compression"},
    {"1.2.840.10008.1.2.4.94", "JPIP Referenced"},
    {"1.2.840.10008.1.2.4.95", "JPIP Referenced Deflate"},
    {"1.2.840.10008.1.2.4.100", "MPEG2 Main Profile / Main Level"},
    {"1.2.840.10008.1.2.4.100.1", "Fragmentable MPEG2 Main Profile / Main Level"},
    {"1.2.840.10008.1.2.4.101", "MPEG2 Main Profile / High Level"},
    {"1.2.840.10008.1.2.4.101.1", "Fragmentable MPEG2 Main Profile / High Level"},
    {"1.2.840.10008.1.2.4.102", "MPEG-4 AVC/H.264 High Profile / Level 4.1"},
    {"1.2.840.10008.1.2.4.102.1", "Fragmentable MPEG-4 AVC/H.264 High Profile / Level 4.1"},
    {"1.2.840.10008.1.2.4.103", "MPEG-4 AVC/H.264 BD-compatible High Profile / Level 4.1"},
    {"1.2.840.10008.1.2.4.103.1",
     "Fragmentable MPEG-4 AVC/H.264 BD-compatible High Profile / Level 4.1"},
    {"1.2.840.10008.1.2.4.104", "MPEG-4 AVC/H.264 High Profile / Level 4.2 For 2D Video"},
    {"1.2.840.10008.1.2.4.104.1",
     "Fragmentable MPEG-4 AVC/H.264 High Profile / Level 4.2 For 2D Video"},
    {"1.2.840.10008.1.2.4.105", "MPEG-4 AVC/H.264 High Profile / Level 4.2 For 3D Video"},
    {"1.2.840.10008.1.2.4.105.1",
     "Fragmentable MPEG-4 AVC/H.264 High Profile / Level 4.2 For 3D Video"},
    {"1.2.840.10008.1.2.4.106", "MPEG-4 AVC/H.264 Stereo High Profile / Level 4.2"},
    {"1.2.840.10008.1.2.4.106.1", "Fragmentable MPEG-4 AVC/H.264 Stereo High Profile / Level 4.2"},
    {"1.2.840.10008.1.2.4.107", "HEVC/H.265 Main Profile / Level 5.1"},
    {"1.2.840.10008.1.2.4.108", "HEVC/H.265 Main 10 Profile / Level 5.1"},
    {"1.2.840.10008.1.2.4.110", "JPEG XL Lossless"},
    {"1.2.840.10008.1.2.4.111", "JPEG XL JPEG Recompression"},
    {"1.2.840.10008.1.2.4.112", "JPEG XL"},
    {"1.2.840.10008.1.2.4.201", "High-Throughput JPEG 2000 Image Compression (Lossless Only)"},
    {"1.2.840.10008.1.2.4.202",
     "High-Throughput JPEG 2000 with RPCL Options Image Compression (Lossless Only)"},
    {"1.2.840.10008.1.2.4.203", "High-Throughput JPEG 2000 Image Compression"},
    {"1.2.840.10008.1.2.4.204", "JPIP HTJ2K Referenced"},
    {"1.2.840.10008.1.2.4.205", "JPIP HTJ2K Referenced Deflate"},
    {"1.2.840.10008.1.2.5", "RLE Lossless"},
    {"1.2.840.10008.1.2.6.1", "RFC 2557 MIME encapsulation"},
    {"1.2.840.10008.1.2.6.2", "XML Encoding"},
    {"1.2.840.10008.1.2.7.1", "SMPTE ST 2110-20 Uncompressed Progressive Active Video"},
    {"1.2.840.10008.1.2.7.2", "SMPTE ST 2110-20 Uncompressed Interlaced Active Video"},
    {"1.2.840.10008.1.2.7.3", "SMPTE ST 2110-30 PCM Digital Audio"},
    {"1.2.840.10008.1.20", "Papyrus 3 Implicit VR Little Endian"},
};

constexpr const char* kImplicitLE = "1.2.840.10008.1.2";
constexpr const char* kExplicitLE = "1.2.840.10008.1.2.1";

std::string hex4(uint32_t v) {
  char b[8];
  std::snprintf(b, sizeof b, "%04X", unsigned(v & 0xFFFFu));
  return b;
}
std::string tag_text(uint16_t g, uint16_t e) { return "(" + hex4(g) + "," + hex4(e) + ")"; }
std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.6g", v);
  return b;
}

// A printable rendering of at most 64 bytes of an attribute value, for messages.
std::string printable(const std::string& s) {
  std::string r;
  for (char ch : s.substr(0, 64)) r += (ch >= 0x20 && ch < 0x7F) ? ch : '?';
  if (s.size() > 64) r += "...";
  return r;
}

bool is_long_vr(const char vr[2]) {
  static const char* const kLong[] = {"OB", "OD", "OF", "OL", "OV", "OW", "SQ",
                                      "UC", "UN", "UR", "UT", "SV", "UV"};
  for (const char* l : kLong)
    if (vr[0] == l[0] && vr[1] == l[1]) return true;
  return false;
}

struct Element {
  uint16_t group = 0, element = 0;
  char vr[2] = {0, 0};  // {0,0} for implicit VR and for item/delimiter tags
  uint32_t length = 0;
  size_t offset = 0;        // of the tag
  size_t value_offset = 0;  // of the value
};

class Parser {
 public:
  Parser(const unsigned char* d, size_t n, const std::string& path) : d_(d), n_(n), path_(path) {}

  uint16_t u16(size_t o) const { return uint16_t(d_[o] | (d_[o + 1] << 8)); }
  uint32_t u32(size_t o) const {
    return uint32_t(d_[o]) | (uint32_t(d_[o + 1]) << 8) | (uint32_t(d_[o + 2]) << 16) |
           (uint32_t(d_[o + 3]) << 24);
  }

  Status fail(const std::string& what) const {
    return Status::Error(StatusCode::kInvalidInput, path_ + ": dicom: " + what);
  }

  // Reads the element header at pos. Item and delimitation tags (FFFE,xxxx) never carry a VR
  // (PS3.5 §7.5), whatever the transfer syntax.
  Status read_header(size_t pos, bool explicit_vr, Element* e) const {
    if (n_ - pos < 8)
      return fail("truncated element header at offset " + std::to_string(pos) + " (" +
                  std::to_string(n_ - pos) + " bytes left)");
    e->offset = pos;
    e->group = u16(pos);
    e->element = u16(pos + 2);
    e->vr[0] = e->vr[1] = 0;
    if (e->group == kItemGroup || !explicit_vr) {
      e->length = u32(pos + 4);
      e->value_offset = pos + 8;
      return Status::Ok();
    }
    const char a = char(d_[pos + 4]), b = char(d_[pos + 5]);
    if (a < 'A' || a > 'Z' || b < 'A' || b > 'Z')
      return fail("invalid VR bytes 0x" + hex4(uint32_t(d_[pos + 4]) << 8 | d_[pos + 5]) +
                  " of element " + tag_text(e->group, e->element) + " at offset " +
                  std::to_string(pos));
    e->vr[0] = a;
    e->vr[1] = b;
    if (is_long_vr(e->vr)) {
      if (n_ - pos < 12)
        return fail("truncated element header of " + tag_text(e->group, e->element) +
                    " at offset " + std::to_string(pos));
      e->length = u32(pos + 8);
      e->value_offset = pos + 12;
    } else {
      e->length = u16(pos + 6);
      e->value_offset = pos + 8;
    }
    return Status::Ok();
  }

  // The offset just past the value of e (defined length: checked against the file size;
  // undefined length: the sequence or encapsulated value is walked to its delimiter).
  Status skip_value(const Element& e, bool explicit_vr, int depth, size_t* next) const {
    if (e.length != kUndefinedLength) {
      if (e.length > n_ - e.value_offset)
        return fail("element " + tag_text(e.group, e.element) + " length " +
                    std::to_string(e.length) + " at offset " + std::to_string(e.offset) +
                    " runs past the end of the file (" + std::to_string(n_) + " bytes)");
      *next = e.value_offset + e.length;
      return Status::Ok();
    }
    const bool sq = e.vr[0] == 'S' && e.vr[1] == 'Q';
    const bool un = e.vr[0] == 'U' && e.vr[1] == 'N';
    const bool ob_ow = e.vr[0] == 'O' && (e.vr[1] == 'B' || e.vr[1] == 'W');
    // Implicit VR: an undefined length can only be a sequence (or an encapsulated value, whose
    // fragments are items too).
    if (explicit_vr && !sq && !un && !ob_ow)
      return fail("undefined length for element " + tag_text(e.group, e.element) + " of VR " +
                  std::string(e.vr, 2) + " at offset " + std::to_string(e.offset));
    // PS3.5 §6.2.2: the items of a UN sequence of undefined length are Implicit VR Little Endian.
    return skip_sequence(e.value_offset, un ? false : explicit_vr, depth + 1, e, next);
  }

  // Walks items until the Sequence Delimitation Item; returns the offset after it.
  Status skip_sequence(size_t pos, bool explicit_vr, int depth, const Element& owner,
                       size_t* next) const {
    if (depth > kMaxDepth)
      return fail("sequences nested deeper than " + std::to_string(kMaxDepth) + " at offset " +
                  std::to_string(pos));
    for (;;) {
      // Invariant: pos <= n_, and every iteration advances pos by at least 8.
      if (n_ - pos < 8)
        return fail("sequence " + tag_text(owner.group, owner.element) + " at offset " +
                    std::to_string(owner.offset) + " is not closed before the end of the file");
      const uint16_t g = u16(pos), el = u16(pos + 2);
      const uint32_t len = u32(pos + 4);
      if (g == kItemGroup && el == kSequenceDelimitation) {
        *next = pos + 8;
        return Status::Ok();
      }
      if (g != kItemGroup || el != kItem)
        return fail("unexpected tag " + tag_text(g, el) + " at offset " + std::to_string(pos) +
                    " inside sequence " + tag_text(owner.group, owner.element));
      if (len != kUndefinedLength) {
        if (len > n_ - (pos + 8))
          return fail("item length " + std::to_string(len) + " at offset " + std::to_string(pos) +
                      " runs past the end of the file (" + std::to_string(n_) + " bytes)");
        pos += 8 + size_t(len);
      } else {
        AIRTREE_TRY(skip_item(pos + 8, explicit_vr, depth, &pos));
      }
    }
  }

  // Walks the elements of an item of undefined length; returns the offset after its
  // Item Delimitation Item.
  Status skip_item(size_t pos, bool explicit_vr, int depth, size_t* next) const {
    for (;;) {
      Element e;
      AIRTREE_TRY(read_header(pos, explicit_vr, &e));
      if (e.group == kItemGroup) {
        if (e.element == kItemDelimitation) {
          *next = pos + 8;
          return Status::Ok();
        }
        return fail("unexpected tag " + tag_text(e.group, e.element) + " at offset " +
                    std::to_string(pos) + " inside an item");
      }
      AIRTREE_TRY(skip_value(e, explicit_vr, depth, &pos));
    }
  }

  std::string string_value(const Element& e) const {
    std::string s(reinterpret_cast<const char*>(d_ + e.value_offset), e.length);
    // Values are padded to even length with a space (text) or NUL (UI).
    while (!s.empty() && (s.back() == ' ' || s.back() == '\0')) s.pop_back();
    size_t b = 0;
    while (b < s.size() && s[b] == ' ') ++b;
    return s.substr(b);
  }

  Status us_value(const Element& e, const char* name, uint32_t* v) const {
    if (e.vr[0] != 0 && !((e.vr[0] == 'U' && (e.vr[1] == 'S' || e.vr[1] == 'N')) ||
                          (e.vr[0] == 'S' && e.vr[1] == 'S') || (e.vr[0] == 'O' && e.vr[1] == 'W')))
      return fail(std::string(name) + " " + tag_text(e.group, e.element) + " has VR " +
                  std::string(e.vr, 2) + ", expected US");
    if (e.length < 2)
      return fail(std::string(name) + " " + tag_text(e.group, e.element) + " has length " +
                  std::to_string(e.length) + ", expected 2");
    *v = u16(e.value_offset);
    return Status::Ok();
  }

  // Backslash-separated decimal strings (DS, or IS): exactly count finite values.
  Status numbers(const Element& e, const char* name, int count, double* out) const {
    if (e.length > kMaxNumberStringLength)
      return fail(std::string(name) + " " + tag_text(e.group, e.element) + " value is " +
                  std::to_string(e.length) + " bytes long");
    const std::string s(reinterpret_cast<const char*>(d_ + e.value_offset), e.length);
    int got = 0;
    size_t start = 0;
    for (;;) {
      size_t end = s.find('\\', start);
      if (end == std::string::npos) end = s.size();
      size_t a = start, b = end;
      while (a < b && (s[a] == ' ' || s[a] == '\0')) ++a;
      while (b > a && (s[b - 1] == ' ' || s[b - 1] == '\0')) --b;
      if (a < b && s[a] == '+') ++a;  // DS allows a leading '+'; from_chars does not
      double v = 0;
      // from_chars: locale-independent, unlike strtod, so a host's locale cannot change parsing.
      const auto r = std::from_chars(s.data() + a, s.data() + b, v);
      if (a == b || r.ec != std::errc() || r.ptr != s.data() + b || !std::isfinite(v))
        return fail(std::string(name) + " " + tag_text(e.group, e.element) + " = \"" +
                    printable(s) + "\" is not " + std::to_string(count) + " finite numbers");
      if (got < count) out[got] = v;
      ++got;
      if (end == s.size()) break;
      start = end + 1;
    }
    if (got != count)
      return fail(std::string(name) + " " + tag_text(e.group, e.element) + " = \"" +
                  printable(s) + "\" has " + std::to_string(got) + " values, expected " +
                  std::to_string(count));
    return Status::Ok();
  }

  Status parse(DicomHeader* h) const {
    if (!has_dicm_magic(d_, n_))
      return fail("not a DICOM Part 10 file (no \"DICM\" after the 128-byte preamble)");
    // File meta information (PS3.10 §7.1): group 0002, always Explicit VR Little Endian.
    size_t pos = 132;
    bool have_ts = false;
    while (n_ - pos >= 8 && u16(pos) == 0x0002) {
      Element e;
      AIRTREE_TRY(read_header(pos, true, &e));
      if (e.length == kUndefinedLength)
        return fail("undefined length for file meta element " + tag_text(e.group, e.element));
      AIRTREE_TRY(skip_value(e, true, 0, &pos));
      if (e.element == 0x0010) {
        h->transfer_syntax = string_value(e);
        have_ts = true;
      }
    }
    if (!have_ts) return fail("missing Transfer Syntax UID (0002,0010) in the file meta information");
    if (h->transfer_syntax == kImplicitLE) {
      h->explicit_vr = false;
    } else if (h->transfer_syntax == kExplicitLE) {
      h->explicit_vr = true;
    } else {
      const char* name = transfer_syntax_name(h->transfer_syntax);
      return Status::Error(StatusCode::kUnsupported,
                           path_ + ": dicom: unsupported transfer syntax " +
                               (name ? name : "(unknown)") + " (" + printable(h->transfer_syntax) +
                               ")");
    }
    const bool ex = h->explicit_vr;
    // Data set: top-level elements until Pixel Data; everything after it is ignored.
    while (pos < n_) {
      Element e;
      AIRTREE_TRY(read_header(pos, ex, &e));
      if (e.group == kItemGroup)
        return fail("unexpected item tag " + tag_text(e.group, e.element) + " at offset " +
                    std::to_string(pos) + " outside a sequence");
      const uint32_t tag = (uint32_t(e.group) << 16) | e.element;
      if (tag == 0x7FE00010u) {
        if (e.length == kUndefinedLength)
          return fail("Pixel Data (7FE0,0010) is encapsulated (undefined length) in " +
                      std::string(ex ? "Explicit" : "Implicit") + " VR Little Endian");
        if (e.length > n_ - e.value_offset)
          return fail("truncated pixel data: Pixel Data (7FE0,0010) declares " +
                      std::to_string(e.length) + " bytes at offset " +
                      std::to_string(e.value_offset) + " but the file has " +
                      std::to_string(n_ - e.value_offset) + " bytes there");
        h->has_pixel_data = true;
        h->pixel_offset = e.value_offset;
        h->pixel_length = e.length;
        return Status::Ok();
      }
      size_t next = 0;
      AIRTREE_TRY(skip_value(e, ex, 0, &next));
      if (e.length != kUndefinedLength) AIRTREE_TRY(extract(e, tag, h));
      pos = next;
    }
    return Status::Ok();
  }

  Status extract(const Element& e, uint32_t tag, DicomHeader* h) const {
    double v[6];
    switch (tag) {
      case 0x00280010u: h->has_rows = true; return us_value(e, "Rows", &h->rows);
      case 0x00280011u: h->has_columns = true; return us_value(e, "Columns", &h->columns);
      case 0x00280100u:
        h->has_bits_allocated = true;
        return us_value(e, "Bits Allocated", &h->bits_allocated);
      case 0x00280101u:
        h->has_bits_stored = true;
        return us_value(e, "Bits Stored", &h->bits_stored);
      case 0x00280103u:
        h->has_pixel_representation = true;
        return us_value(e, "Pixel Representation", &h->pixel_representation);
      case 0x00280002u:
        h->has_samples_per_pixel = true;
        return us_value(e, "Samples per Pixel", &h->samples_per_pixel);
      case 0x00280004u: h->has_photometric = true; h->photometric = string_value(e); break;
      case 0x00280008u: {
        AIRTREE_TRY(numbers(e, "Number of Frames", 1, v));
        if (!(v[0] >= 0 && v[0] <= 1e9 && v[0] == std::floor(v[0])))
          return fail("Number of Frames (0028,0008) = " + num(v[0]) + " is not a frame count");
        h->has_frames = true;
        h->frames = int64_t(v[0]);
        break;
      }
      case 0x00280030u:
        AIRTREE_TRY(numbers(e, "Pixel Spacing", 2, h->pixel_spacing));
        h->has_pixel_spacing = true;
        break;
      case 0x00200032u:
        AIRTREE_TRY(numbers(e, "Image Position (Patient)", 3, h->position));
        h->has_position = true;
        break;
      case 0x00200037u:
        AIRTREE_TRY(numbers(e, "Image Orientation (Patient)", 6, h->orientation));
        h->has_orientation = true;
        break;
      case 0x00281053u:
        AIRTREE_TRY(numbers(e, "Rescale Slope", 1, &h->slope));
        h->has_slope = true;
        break;
      case 0x00281052u:
        AIRTREE_TRY(numbers(e, "Rescale Intercept", 1, &h->intercept));
        h->has_intercept = true;
        break;
      case 0x00180050u:
        // Slice Thickness is only a fallback for one-slice series; an empty or odd value is
        // ignored rather than fatal.
        if (e.length > 0 && numbers(e, "Slice Thickness", 1, v).ok()) {
          h->thickness = v[0];
          h->has_thickness = true;
        }
        break;
      case 0x00180088u:
        if (e.length > 0 && numbers(e, "Spacing Between Slices", 1, v).ok()) {
          h->spacing_between = v[0];
          h->has_spacing_between = true;
        }
        break;
      case 0x0020000Eu: h->series_uid = string_value(e); break;
      default: break;
    }
    return Status::Ok();
  }

 private:
  const unsigned char* d_;
  size_t n_;
  const std::string& path_;
};

}  // namespace

bool has_dicm_magic(const unsigned char* data, size_t size) noexcept {
  return data != nullptr && size >= 132 && std::memcmp(data + 128, "DICM", 4) == 0;
}

const char* transfer_syntax_name(const std::string& uid) noexcept {
  for (const TransferSyntax& t : kTransferSyntaxes)
    if (uid == t.uid) return t.name;
  return nullptr;
}

Status parse_dicom_header(const unsigned char* data, size_t size, const std::string& path,
                          DicomHeader* out) {
  *out = DicomHeader{};
  return Parser(data, size, path).parse(out);
}

Status validate_image(const DicomHeader& h, const std::string& path) {
  const std::string p = path + ": dicom: ";
  const auto invalid = [&](const std::string& what) {
    return Status::Error(StatusCode::kInvalidInput, p + what);
  };
  if (!h.has_pixel_data) return invalid("no Pixel Data (7FE0,0010): not an image");
  if (!h.has_rows) return invalid("missing Rows (0028,0010)");
  if (!h.has_columns) return invalid("missing Columns (0028,0011)");
  if (h.rows == 0) return invalid("Rows (0028,0010) = 0");
  if (h.columns == 0) return invalid("Columns (0028,0011) = 0");
  if (!h.has_bits_allocated) return invalid("missing Bits Allocated (0028,0100)");
  if (h.bits_allocated != 8 && h.bits_allocated != 16 && h.bits_allocated != 32)
    return Status::Error(StatusCode::kUnsupported,
                         p + "Bits Allocated (0028,0100) = " + std::to_string(h.bits_allocated) +
                             " (8, 16 or 32 supported)");
  if (h.has_bits_stored && (h.bits_stored == 0 || h.bits_stored > h.bits_allocated))
    return invalid("Bits Stored (0028,0101) = " + std::to_string(h.bits_stored) +
                   " with Bits Allocated " + std::to_string(h.bits_allocated));
  if (!h.has_pixel_representation) return invalid("missing Pixel Representation (0028,0103)");
  if (h.pixel_representation > 1)
    return invalid("Pixel Representation (0028,0103) = " + std::to_string(h.pixel_representation));
  if (h.samples_per_pixel != 1)
    return Status::Error(StatusCode::kUnsupported,
                         p + "Samples per Pixel (0028,0002) = " +
                             std::to_string(h.samples_per_pixel) + " (only 1 is supported)");
  if (h.has_photometric && h.photometric != "MONOCHROME1" && h.photometric != "MONOCHROME2")
    return Status::Error(StatusCode::kUnsupported,
                         p + "Photometric Interpretation (0028,0004) = \"" +
                             printable(h.photometric) + "\" (only MONOCHROME1/2 supported)");
  if (h.has_frames && h.frames != 1)
    return Status::Error(StatusCode::kUnsupported,
                         p + "Number of Frames (0028,0008) = " + std::to_string(h.frames) +
                             " (only single-frame files are supported)");
  if (!h.has_pixel_spacing) return invalid("missing Pixel Spacing (0028,0030)");
  if (!(h.pixel_spacing[0] > 0) || !(h.pixel_spacing[1] > 0))
    return invalid("Pixel Spacing (0028,0030) = " + num(h.pixel_spacing[0]) + "\\" +
                   num(h.pixel_spacing[1]) + " is not positive");
  if (!h.has_position) return invalid("missing Image Position (Patient) (0020,0032)");
  if (!h.has_orientation) return invalid("missing Image Orientation (Patient) (0020,0037)");
  const double* o = h.orientation;
  const double nr = std::sqrt(o[0] * o[0] + o[1] * o[1] + o[2] * o[2]);
  const double nc = std::sqrt(o[3] * o[3] + o[4] * o[4] + o[5] * o[5]);
  const double dot = o[0] * o[3] + o[1] * o[4] + o[2] * o[5];
  // Cosines are written with ~6 decimals; 1e-3 allows rounding but rejects nonsense.
  if (std::fabs(nr - 1) > 1e-3 || std::fabs(nc - 1) > 1e-3 || std::fabs(dot) > 1e-3)
    return invalid("Image Orientation (Patient) (0020,0037) = " + num(o[0]) + "\\" + num(o[1]) +
                   "\\" + num(o[2]) + "\\" + num(o[3]) + "\\" + num(o[4]) + "\\" + num(o[5]) +
                   " is not two orthogonal unit vectors");
  if (h.slope == 0) return invalid("Rescale Slope (0028,1053) = 0");
  const uint64_t need = uint64_t(h.rows) * uint64_t(h.columns) * uint64_t(h.bits_allocated / 8);
  if (h.pixel_length < need)
    return invalid("Pixel Data (7FE0,0010) has " + std::to_string(h.pixel_length) +
                   " bytes, Rows x Columns x Bits Allocated/8 = " + std::to_string(h.rows) + "x" +
                   std::to_string(h.columns) + "x" + std::to_string(h.bits_allocated / 8) +
                   " needs " + std::to_string(need));
  return Status::Ok();
}

}  // namespace dicom_detail

namespace {

using dicom_detail::DicomHeader;

struct SliceFile {
  std::string path;
  MappedFile map;
  DicomHeader h;
  double z = 0;  // Image Position projected on the slice normal
};

std::string base_name(const std::string& p) {
  const size_t s = p.find_last_of('/');
  return s == std::string::npos ? p : p.substr(s + 1);
}
std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.6g", v);
  return b;
}
bool close_rel(double a, double b, double rel) {
  return std::fabs(a - b) <= rel * std::max({1.0, std::fabs(a), std::fabs(b)});
}

Status map_and_parse(const std::string& path, SliceFile* s) {
  s->path = path;
  AIRTREE_TRY(MappedFile::map_file(path, &s->map));
  return dicom_detail::parse_dicom_header(s->map.data(), s->map.size(), path, &s->h);
}

// Builds the volume from parsed slices (all already validated one by one). where names the series
// in series-level messages: the folder, or empty for a list of files (the offending file is named).
Status assemble(std::vector<SliceFile>* slices_in, const std::string& where,
                const ReadOptions& options, VolumeFile* out) {
  std::vector<SliceFile>& s = *slices_in;
  const auto at = [&](const SliceFile& f) { return where.empty() ? f.path : where; };
  const auto fail = [&](StatusCode c, const SliceFile& f, const std::string& what) {
    return Status::Error(c, at(f) + ": dicom: " + what);
  };
  const SliceFile& first = s[0];
  const DicomHeader& h0 = first.h;

  // One series: a folder holding two is an error that says what it holds.
  {
    std::vector<std::pair<std::string, size_t>> series;
    for (const SliceFile& f : s) {
      auto it = std::find_if(series.begin(), series.end(),
                             [&](const auto& p) { return p.first == f.h.series_uid; });
      if (it == series.end()) series.emplace_back(f.h.series_uid, 1);
      else ++it->second;
    }
    if (series.size() > 1) {
      std::string list;
      for (size_t i = 0; i < series.size() && i < 4; ++i)
        list += (i ? ", " : "") + (series[i].first.empty() ? "(none)" : series[i].first) + ": " +
                std::to_string(series[i].second) + " files";
      if (series.size() > 4) list += ", ...";
      const SliceFile& other = *std::find_if(s.begin(), s.end(), [&](const SliceFile& f) {
        return f.h.series_uid != h0.series_uid;
      });
      return fail(StatusCode::kInvalidInput, other,
                  std::to_string(series.size()) + " series among " + std::to_string(s.size()) +
                      " files (Series Instance UID " + list + "); give the files of one series");
    }
  }
  for (const SliceFile& f : s) {
    const DicomHeader& h = f.h;
    const std::string vs = " (" + base_name(first.path) + " has ";
    if (h.rows != h0.rows || h.columns != h0.columns)
      return Status::Error(StatusCode::kInvalidInput,
                           f.path + ": dicom: slice size " + std::to_string(h.columns) + "x" +
                               std::to_string(h.rows) + " differs from the series" + vs +
                               std::to_string(h0.columns) + "x" + std::to_string(h0.rows) + ")");
    if (h.bits_allocated != h0.bits_allocated || h.pixel_representation != h0.pixel_representation ||
        (h.has_bits_stored ? h.bits_stored : h.bits_allocated) !=
            (h0.has_bits_stored ? h0.bits_stored : h0.bits_allocated))
      return Status::Error(StatusCode::kInvalidInput,
                           f.path + ": dicom: Bits Allocated/Stored/Pixel Representation " +
                               std::to_string(h.bits_allocated) + "/" +
                               std::to_string(h.bits_stored) + "/" +
                               std::to_string(h.pixel_representation) + " differ from the series" +
                               vs + std::to_string(h0.bits_allocated) + "/" +
                               std::to_string(h0.bits_stored) + "/" +
                               std::to_string(h0.pixel_representation) + ")");
    for (int c = 0; c < 6; ++c)
      if (std::fabs(h.orientation[c] - h0.orientation[c]) > 1e-3)
        return Status::Error(StatusCode::kInvalidInput,
                             f.path + ": dicom: Image Orientation (Patient) differs from the series" +
                                 vs + "another orientation; cosine " + std::to_string(c) + ": " +
                                 num(h.orientation[c]) + " vs " + num(h0.orientation[c]) + ")");
    if (!close_rel(h.pixel_spacing[0], h0.pixel_spacing[0], 1e-4) ||
        !close_rel(h.pixel_spacing[1], h0.pixel_spacing[1], 1e-4))
      return Status::Error(StatusCode::kInvalidInput,
                           f.path + ": dicom: Pixel Spacing " + num(h.pixel_spacing[0]) + "\\" +
                               num(h.pixel_spacing[1]) + " differs from the series" + vs +
                               num(h0.pixel_spacing[0]) + "\\" + num(h0.pixel_spacing[1]) + ")");
    // The view has one rescale for the whole volume (VolumeView::slope/intercept).
    if (!close_rel(h.slope, h0.slope, 1e-9) || !close_rel(h.intercept, h0.intercept, 1e-9))
      return Status::Error(StatusCode::kUnsupported,
                           f.path + ": dicom: Rescale Slope/Intercept " + num(h.slope) + "/" +
                               num(h.intercept) + " differs from the series" + vs +
                               num(h0.slope) + "/" + num(h0.intercept) +
                               "); per-slice rescale is not supported");
  }
  const uint64_t voxels = uint64_t(h0.rows) * h0.columns * uint64_t(s.size());
  if (voxels > options.max_voxels)
    return fail(StatusCode::kLimitExceeded, first,
                std::to_string(h0.columns) + "x" + std::to_string(h0.rows) + "x" +
                    std::to_string(s.size()) + " = " + std::to_string(voxels) +
                    " voxels exceeds the limit of " + std::to_string(options.max_voxels));

  // Direction cosines, normalised (validate_image bounded their error to 1e-3).
  double r[3], c[3], n[3];
  {
    const double* o = h0.orientation;
    const double nr = std::sqrt(o[0] * o[0] + o[1] * o[1] + o[2] * o[2]);
    const double nc = std::sqrt(o[3] * o[3] + o[4] * o[4] + o[5] * o[5]);
    for (int a = 0; a < 3; ++a) r[a] = o[a] / nr, c[a] = o[3 + a] / nc;
    n[0] = r[1] * c[2] - r[2] * c[1];
    n[1] = r[2] * c[0] - r[0] * c[2];
    n[2] = r[0] * c[1] - r[1] * c[0];
    const double nn = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    for (double& v : n) v /= nn;
  }
  for (SliceFile& f : s) f.z = f.h.position[0] * n[0] + f.h.position[1] * n[1] + f.h.position[2] * n[2];
  std::stable_sort(s.begin(), s.end(), [](const SliceFile& a, const SliceFile& b) { return a.z < b.z; });

  double k_axis[3] = {n[0], n[1], n[2]};
  double k_spacing = 1.0;
  const size_t count = s.size();
  if (count == 1) {
    // No second position: the slab thickness is the only hint of the slice spacing.
    if (h0.has_spacing_between && h0.spacing_between > 0) k_spacing = h0.spacing_between;
    else if (h0.has_thickness && h0.thickness > 0) k_spacing = h0.thickness;
  } else {
    constexpr double kDuplicateTolerance = 0.01;  // mm
    std::vector<double> steps(count - 1);
    for (size_t k = 0; k + 1 < count; ++k) {
      steps[k] = s[k + 1].z - s[k].z;
      if (steps[k] < kDuplicateTolerance)
        return Status::Error(StatusCode::kInvalidInput,
                             s[k + 1].path + ": dicom: duplicate slice position z=" +
                                 num(s[k + 1].z) + " (same as " + base_name(s[k].path) + ")");
    }
    std::vector<double> sorted = steps;
    std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
    const double m = sorted[sorted.size() / 2];
    // Positions are written with a few decimals: 1% of a step, at least 0.01 mm.
    const double tol = std::max(0.01, 0.01 * m);
    for (size_t k = 0; k + 1 < count; ++k) {
      const double d = steps[k];
      if (std::fabs(d - m) <= tol) continue;
      const double q = std::round(d / m);
      const std::string between = "between z=" + num(s[k].z) + " and z=" + num(s[k + 1].z) + " (" +
                                  base_name(s[k].path) + ", " + base_name(s[k + 1].path) + ")";
      if (q >= 2 && std::fabs(d - q * m) <= tol * q)
        return fail(StatusCode::kInvalidInput, s[k + 1],
                    "missing slice " + between + ": gap " + num(d) + " mm is " + num(q) +
                        " steps of " + num(m) + " mm");
      return fail(StatusCode::kInvalidInput, s[k + 1],
                  "non-uniform slice spacing: step " + num(d) + " mm " + between +
                      ", median step " + num(m) + " mm");
    }
    // k axis: along increasing position (equals the normal unless the gantry was tilted).
    const double* p0 = s.front().h.position;
    const double* p1 = s.back().h.position;
    double len = 0;
    for (int a = 0; a < 3; ++a) k_axis[a] = p1[a] - p0[a], len += k_axis[a] * k_axis[a];
    len = std::sqrt(len);
    for (double& v : k_axis) v /= len;
    const double cos_tilt = k_axis[0] * n[0] + k_axis[1] * n[1] + k_axis[2] * n[2];
    if (!(cos_tilt > 0.5))
      return fail(StatusCode::kUnsupported, s.back(),
                  "slice positions run at " + num(std::acos(std::min(1.0, cos_tilt)) * 57.29578) +
                      " degrees to the slice normal");
    k_spacing = m / cos_tilt;
    // Every position must lie on the line through the first and last (no shifted slice).
    const double line_tol = std::max(0.05, 0.01 * m);
    for (const SliceFile& f : s) {
      double d[3], along = 0, off = 0;
      for (int a = 0; a < 3; ++a) d[a] = f.h.position[a] - p0[a], along += d[a] * k_axis[a];
      for (int a = 0; a < 3; ++a) off += (d[a] - along * k_axis[a]) * (d[a] - along * k_axis[a]);
      if (std::sqrt(off) > line_tol)
        return Status::Error(StatusCode::kInvalidInput,
                             f.path + ": dicom: Image Position (Patient) is " +
                                 num(std::sqrt(off)) +
                                 " mm off the line through the first and last slice");
    }
  }

  VolumeGeometry g;
  g.dims[0] = h0.columns;
  g.dims[1] = h0.rows;
  g.dims[2] = int64_t(count);
  g.spacing[0] = h0.pixel_spacing[1];  // column spacing: between adjacent columns, along i
  g.spacing[1] = h0.pixel_spacing[0];  // row spacing: between adjacent rows, along j
  g.spacing[2] = k_spacing;
  for (int a = 0; a < 3; ++a) {
    g.origin[a] = s[0].h.position[a];
    g.direction[3 * a + 0] = r[a];
    g.direction[3 * a + 1] = c[a];
    g.direction[3 * a + 2] = k_axis[a];
  }
  VoxelType type = VoxelType::kU16;
  const bool sign = h0.pixel_representation == 1;
  switch (h0.bits_allocated) {
    case 8: type = sign ? VoxelType::kI8 : VoxelType::kU8; break;
    case 16: type = sign ? VoxelType::kI16 : VoxelType::kU16; break;
    default: type = sign ? VoxelType::kI32 : VoxelType::kU32; break;
  }
  std::vector<const unsigned char*> ptrs(count);
  for (size_t k = 0; k < count; ++k) ptrs[k] = s[k].map.data() + s[k].h.pixel_offset;
  out->reset();
  for (SliceFile& f : s) out->add_mapping(std::move(f.map));  // moving keeps the addresses
  out->set_slices(std::move(ptrs), g, type, false, h0.slope, h0.intercept, "dicom");
  return Status::Ok();
}

Status read_files_impl(const std::vector<std::string>& files, const ReadOptions& options,
                       VolumeFile* out) {
  AIRTREE_FAIL_IF(files.empty(), StatusCode::kInvalidArgument, "dicom: no files given");
  std::vector<SliceFile> s(files.size());
  for (size_t i = 0; i < files.size(); ++i) {
    AIRTREE_TRY(map_and_parse(files[i], &s[i]));
    AIRTREE_TRY(dicom_detail::validate_image(s[i].h, files[i]));
  }
  return assemble(&s, std::string(), options, out);
}

Status read_folder_impl(const std::string& folder, const ReadOptions& options, VolumeFile* out) {
  DIR* dir = ::opendir(folder.c_str());
  if (!dir)
    return Status::Error(StatusCode::kIoError,
                         folder + ": dicom: cannot open folder: " + std::strerror(errno));
  std::vector<std::string> names;
  while (dirent* e = ::readdir(dir)) {
    const std::string name = e->d_name;
    if (name != "." && name != "..") names.push_back(name);
  }
  ::closedir(dir);
  std::sort(names.begin(), names.end());  // deterministic order, hence messages
  std::vector<SliceFile> s;
  size_t regular = 0, not_dicom = 0, no_pixels = 0;
  const std::string prefix = (!folder.empty() && folder.back() == '/') ? folder : folder + "/";
  for (const std::string& name : names) {
    const std::string path = prefix + name;
    struct stat st;
    if (::stat(path.c_str(), &st) != 0 || !S_ISREG(st.st_mode)) continue;
    ++regular;
    SliceFile f;
    f.path = path;
    AIRTREE_TRY(MappedFile::map_file(path, &f.map));
    if (!dicom_detail::has_dicm_magic(f.map.data(), f.map.size())) {
      ++not_dicom;
      continue;
    }
    AIRTREE_TRY(dicom_detail::parse_dicom_header(f.map.data(), f.map.size(), path, &f.h));
    if (!f.h.has_pixel_data) {  // DICOMDIR, reports, presentation states: not slices
      ++no_pixels;
      continue;
    }
    AIRTREE_TRY(dicom_detail::validate_image(f.h, path));
    s.push_back(std::move(f));
  }
  if (s.empty())
    return Status::Error(StatusCode::kInvalidInput,
                         folder + ": dicom: no DICOM image files in the folder (" +
                             std::to_string(regular) + " files, " + std::to_string(not_dicom) +
                             " without DICM magic, " + std::to_string(no_pixels) +
                             " DICOM without Pixel Data)");
  return assemble(&s, folder, options, out);
}

template <typename F>
Status guarded(VolumeFile* out, const std::string& what, F&& f) {
  try {
    Status st = f();
    if (!st.ok()) out->reset();
    return st;
  } catch (const std::bad_alloc&) {
    out->reset();
    return Status::Error(StatusCode::kLimitExceeded, what + ": dicom: out of memory");
  } catch (const std::exception& e) {
    out->reset();
    return Status::Error(StatusCode::kInternal, what + ": dicom: " + e.what());
  }
}

}  // namespace

Status read_dicom_folder(const std::string& folder, const ReadOptions& options, VolumeFile* out) {
  return guarded(out, folder, [&] { return read_folder_impl(folder, options, out); });
}

Status read_dicom_files(const std::vector<std::string>& files, const ReadOptions& options,
                        VolumeFile* out) {
  return guarded(out, files.empty() ? std::string("(no files)") : files[0],
                 [&] { return read_files_impl(files, options, out); });
}

}  // namespace airtree::io
