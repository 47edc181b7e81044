// DICOM element parsing: file meta information, data set (Implicit/Explicit VR Little Endian,
// Explicit VR Big Endian, Deflated), encapsulated Pixel Data, functional groups, DICOMDIR records.
// See dicom_parse.h for the standard sections followed.
#include "dicom_parse.h"

#include <zlib.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>

namespace airtree::io::dicom_detail {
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
    {"1.2.840.10008.1.2.4.92",
     "JPEG 2000 Part 2 Multi-component Image Compression (Lossless Only)"},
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
constexpr const char* kEncapsulatedLE = "1.2.840.10008.1.2.1.98";
constexpr const char* kDeflatedLE = "1.2.840.10008.1.2.1.99";
constexpr const char* kExplicitBE = "1.2.840.10008.1.2.2";
constexpr const char* kJpegLossless = "1.2.840.10008.1.2.4.57";
constexpr const char* kJpegLosslessSV1 = "1.2.840.10008.1.2.4.70";
constexpr const char* kRle = "1.2.840.10008.1.2.5";
constexpr const char* kDicomdirClass = "1.2.840.10008.1.3.10";

std::string hex4(uint32_t v) {
  char b[8];
  std::snprintf(b, sizeof b, "%04X", unsigned(v & 0xFFFFu));
  return b;
}
std::string tag_text(uint16_t g, uint16_t e) { return "(" + hex4(g) + "," + hex4(e) + ")"; }

bool is_long_vr(const char vr[2]) {
  static const char* const kLong[] = {"OB", "OD", "OF", "OL", "OV", "OW", "SQ",
                                      "UC", "UN", "UR", "UT", "SV", "UV"};
  for (const char* l : kLong)
    if (vr[0] == l[0] && vr[1] == l[1]) return true;
  return false;
}
bool upper(unsigned char c) { return c >= 'A' && c <= 'Z'; }
uint16_t le16(const unsigned char* p) { return uint16_t(p[0] | (p[1] << 8)); }

// Encoding of the elements being read: VR explicit or not, byte order.
struct Syntax {
  bool ex = true;
  bool be = false;
};

struct Element {
  uint16_t group = 0, element = 0;
  char vr[2] = {0, 0};  // {0,0} for implicit VR and for item/delimiter tags
  uint32_t length = 0;
  size_t offset = 0;        // of the tag
  size_t value_offset = 0;  // of the value
};

// What a sequence's items hold, for the few sequences whose content we read.
enum class Ctx {
  kNone,
  kSharedGroups,     // (5200,9229): one item, a functional group
  kPerFrameGroups,   // (5200,9230): one item per frame, each a functional group
  kFunctionalGroup,  // inside a functional group item: the macros below are read
  kPlane,            // Plane Position / Orientation, Pixel Measures, Pixel Value Transformation
  kDirectory,        // (0004,1220) Directory Record Sequence items
};

class Parser {
 public:
  Parser(const unsigned char* d, size_t n, const std::string& path) : d_(d), n_(n), path_(path) {}

  uint16_t u16(size_t o, bool be) const {
    return be ? uint16_t(d_[o] << 8 | d_[o + 1]) : uint16_t(d_[o] | (d_[o + 1] << 8));
  }
  uint32_t u32(size_t o, bool be) const {
    return be ? (uint32_t(d_[o]) << 24 | uint32_t(d_[o + 1]) << 16 | uint32_t(d_[o + 2]) << 8 |
                 d_[o + 3])
              : (uint32_t(d_[o]) | (uint32_t(d_[o + 1]) << 8) | (uint32_t(d_[o + 2]) << 16) |
                 (uint32_t(d_[o + 3]) << 24));
  }

  Status fail(const std::string& what) const {
    return Status::Error(StatusCode::kInvalidInput, path_ + ": dicom: " + what);
  }

  // Reads the element header at pos. Item and delimitation tags (FFFE,xxxx) never carry a VR
  // (PS3.5 §7.5), whatever the transfer syntax.
  Status read_header(size_t pos, Syntax sx, Element* e) const {
    if (pos > n_ || n_ - pos < 8)
      return fail("truncated element header at offset " + std::to_string(pos) + " (" +
                  std::to_string(pos > n_ ? 0 : n_ - pos) + " bytes left)");
    e->offset = pos;
    e->group = u16(pos, sx.be);
    e->element = u16(pos + 2, sx.be);
    e->vr[0] = e->vr[1] = 0;
    if (e->group == kItemGroup || !sx.ex) {
      e->length = u32(pos + 4, sx.be);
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
      e->length = u32(pos + 8, sx.be);
      e->value_offset = pos + 12;
    } else {
      e->length = u16(pos + 6, sx.be);
      e->value_offset = pos + 8;
    }
    return Status::Ok();
  }

  // The offset just past the value of e (defined length: checked against the file size;
  // undefined length: the sequence or encapsulated value is walked to its delimiter).
  Status skip_value(const Element& e, Syntax sx, int depth, size_t* next) const {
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
    if (sx.ex && !sq && !un && !ob_ow)
      return fail("undefined length for element " + tag_text(e.group, e.element) + " of VR " +
                  std::string(e.vr, 2) + " at offset " + std::to_string(e.offset));
    // PS3.5 §6.2.2: the items of a UN sequence of undefined length are Implicit VR Little Endian.
    return walk_sequence(e, un ? Syntax{false, false} : sx, depth + 1, Ctx::kNone, nullptr, nullptr,
                         next);
  }

  // Walks the items of sequence e until its end (defined length) or its Sequence Delimitation
  // Item; returns the offset after it. Items are read in context ctx (kNone: skipped).
  Status walk_sequence(const Element& owner, Syntax sx, int depth, Ctx ctx, PlaneAttributes* sink,
                       DicomHeader* h, size_t* next) const {
    if (depth > kMaxDepth)
      return fail("sequences nested deeper than " + std::to_string(kMaxDepth) + " at offset " +
                  std::to_string(owner.value_offset));
    const bool defined = owner.length != kUndefinedLength;
    size_t pos = owner.value_offset;
    if (defined && owner.length > n_ - pos)
      return fail("element " + tag_text(owner.group, owner.element) + " length " +
                  std::to_string(owner.length) + " at offset " + std::to_string(owner.offset) +
                  " runs past the end of the file (" + std::to_string(n_) + " bytes)");
    const size_t end = defined ? pos + owner.length : n_;
    const Ctx item_ctx =
        (ctx == Ctx::kSharedGroups || ctx == Ctx::kPerFrameGroups) ? Ctx::kFunctionalGroup : ctx;
    for (;;) {
      // Invariant: pos <= end, and every iteration advances pos by at least 8.
      if (defined && pos == end) {
        *next = end;
        return Status::Ok();
      }
      // pos > end: an undefined-length item ran past the end of its defined-length sequence.
      if (pos > end || end - pos < 8)
        return fail("sequence " + tag_text(owner.group, owner.element) + " at offset " +
                    std::to_string(owner.offset) + " is not closed before the end of the " +
                    (defined ? "sequence" : "file"));
      const uint16_t g = u16(pos, sx.be), el = u16(pos + 2, sx.be);
      const uint32_t len = u32(pos + 4, sx.be);
      if (g == kItemGroup && el == kSequenceDelimitation) {
        *next = pos + 8;
        return Status::Ok();
      }
      if (g != kItemGroup || el != kItem)
        return fail("unexpected tag " + tag_text(g, el) + " at offset " + std::to_string(pos) +
                    " inside sequence " + tag_text(owner.group, owner.element));
      PlaneAttributes* item_sink = sink;
      if (ctx == Ctx::kPerFrameGroups) {
        // Number of Frames (0028,0008) precedes this sequence (tags ascend): it bounds the items.
        if (h->per_frame.size() >= uint64_t(std::max<int64_t>(1, h->frames)))
          return fail(
              "Per-frame Functional Groups Sequence (5200,9230) has more items than "
              "Number of Frames (" +
              std::to_string(h->frames) + ")");
        h->per_frame.emplace_back();
        item_sink = &h->per_frame.back();
      }
      if (len != kUndefinedLength) {
        if (len > end - (pos + 8))
          return fail("item length " + std::to_string(len) + " at offset " + std::to_string(pos) +
                      " runs past the end of the " + (defined ? "sequence" : "file") + " (" +
                      std::to_string(n_) + " bytes)");
        if (item_ctx == Ctx::kNone) {
          pos += 8 + size_t(len);
        } else {
          AIRTREE_TRY(
              walk_item(pos + 8, pos + 8 + len, true, sx, depth, item_ctx, item_sink, h, &pos));
        }
      } else {
        AIRTREE_TRY(walk_item(pos + 8, end, false, sx, depth, item_ctx, item_sink, h, &pos));
      }
    }
  }

  // Walks the elements of an item: up to end (defined length) or its Item Delimitation Item.
  Status walk_item(size_t pos, size_t end, bool defined, Syntax sx, int depth, Ctx ctx,
                   PlaneAttributes* sink, DicomHeader* h, size_t* next) const {
    for (;;) {
      if (defined && pos == end) {
        *next = end;
        return Status::Ok();
      }
      if (defined && end - pos < 8)
        return fail("truncated element header at offset " + std::to_string(pos) +
                    " inside an item");
      Element e;
      AIRTREE_TRY(read_header(pos, sx, &e));
      if (e.group == kItemGroup) {
        if (e.element == kItemDelimitation && !defined) {
          *next = pos + 8;
          return Status::Ok();
        }
        return fail("unexpected tag " + tag_text(e.group, e.element) + " at offset " +
                    std::to_string(pos) + " inside an item");
      }
      const uint32_t tag = (uint32_t(e.group) << 16) | e.element;
      const Ctx sub = child_context(ctx, tag);
      size_t after = 0;
      if (sub != Ctx::kNone && is_sequence(e, sx)) {
        AIRTREE_TRY(walk_sequence(e, sx, depth + 1, sub, sink, h, &after));
      } else {
        AIRTREE_TRY(skip_value(e, sx, depth, &after));
        if (e.length != kUndefinedLength) {
          if (ctx == Ctx::kPlane && sink) AIRTREE_TRY(extract_plane(e, tag, sx, sink));
          if (ctx == Ctx::kDirectory && tag == 0x00041500u && h)
            AIRTREE_TRY(add_referenced_file(e, h));
        }
      }
      if (defined && after > end)
        return fail("element " + tag_text(e.group, e.element) + " at offset " +
                    std::to_string(pos) + " runs past the end of its item");
      pos = after;
    }
  }

  static bool is_sequence(const Element& e, Syntax sx) {
    return !sx.ex || (e.vr[0] == 'S' && e.vr[1] == 'Q');
  }

  static Ctx child_context(Ctx ctx, uint32_t tag) {
    if (ctx != Ctx::kFunctionalGroup) return Ctx::kNone;
    switch (tag) {
      case 0x00209113u:  // Plane Position Sequence
      case 0x00209116u:  // Plane Orientation Sequence
      case 0x00289110u:  // Pixel Measures Sequence
      case 0x00289145u:  // Pixel Value Transformation Sequence
        return Ctx::kPlane;
      default:
        return Ctx::kNone;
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

  // DICOMDIR Referenced File ID: path components (CS, backslash-separated) relative to the
  // DICOMDIR's folder. A component that could leave the folder is refused.
  Status add_referenced_file(const Element& e, DicomHeader* h) const {
    const std::string v = string_value(e);
    std::string path;
    size_t start = 0;
    for (;;) {
      size_t end = v.find('\\', start);
      if (end == std::string::npos) end = v.size();
      std::string c = v.substr(start, end - start);
      while (!c.empty() && c.back() == ' ') c.pop_back();
      if (c.empty() || c == "." || c == ".." || c.find('/') != std::string::npos ||
          c.find('\0') != std::string::npos)
        return fail("Referenced File ID (0004,1500) = \"" + printable(v) +
                    "\" is not a relative path");
      path += (path.empty() ? "" : "/") + c;
      if (end == v.size()) break;
      start = end + 1;
    }
    h->referenced_files.push_back(path);
    return Status::Ok();
  }

  Status us_value(const Element& e, Syntax sx, const char* name, uint32_t* v) const {
    if (e.vr[0] != 0 && !((e.vr[0] == 'U' && (e.vr[1] == 'S' || e.vr[1] == 'N')) ||
                          (e.vr[0] == 'S' && e.vr[1] == 'S') || (e.vr[0] == 'O' && e.vr[1] == 'W')))
      return fail(std::string(name) + " " + tag_text(e.group, e.element) + " has VR " +
                  std::string(e.vr, 2) + ", expected US");
    if (e.length < 2)
      return fail(std::string(name) + " " + tag_text(e.group, e.element) + " has length " +
                  std::to_string(e.length) + ", expected 2");
    *v = u16(e.value_offset, sx.be);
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
      return fail(std::string(name) + " " + tag_text(e.group, e.element) + " = \"" + printable(s) +
                  "\" has " + std::to_string(got) + " values, expected " + std::to_string(count));
    return Status::Ok();
  }

  // Parses the file meta information (if any) and the data set. May inflate (Deflated).
  Status parse(uint64_t max_inflated, std::vector<unsigned char>* inflated, DicomHeader* h) const {
    size_t pos = 0;
    if (has_dicm_magic(d_, n_)) {
      pos = 132;
    } else if (n_ >= 8 && le16(d_) == 0x0002 && upper(d_[4]) && upper(d_[5])) {
      h->has_preamble = false;  // file meta information at offset 0
    } else if (looks_like_dicom(d_, n_)) {
      // A bare data set (no preamble, no file meta): Implicit VR Little Endian unless the first
      // element carries a VR.
      h->has_preamble = h->has_meta = false;
      const bool ex = upper(d_[4]) && upper(d_[5]);
      h->transfer_syntax = ex ? kExplicitLE : kImplicitLE;
      h->explicit_vr = ex;
      return parse_dataset(0, Syntax{ex, false}, h);
    } else {
      return fail("not a DICOM Part 10 file (no \"DICM\" after the 128-byte preamble)");
    }
    // File meta information (PS3.10 §7.1): group 0002, always Explicit VR Little Endian.
    bool have_ts = false;
    while (n_ - pos >= 8 && le16(d_ + pos) == 0x0002) {
      Element e;
      AIRTREE_TRY(read_header(pos, Syntax{}, &e));
      if (e.length == kUndefinedLength)
        return fail("undefined length for file meta element " + tag_text(e.group, e.element));
      AIRTREE_TRY(skip_value(e, Syntax{}, 0, &pos));
      if (e.element == 0x0010) {
        h->transfer_syntax = string_value(e);
        have_ts = true;
      }
      if (e.element == 0x0002 && string_value(e) == kDicomdirClass) h->is_dicomdir = true;
    }
    if (!have_ts)
      return fail("missing Transfer Syntax UID (0002,0010) in the file meta information");
    const std::string& ts = h->transfer_syntax;
    Syntax sx;
    if (ts == kImplicitLE) {
      sx.ex = false;
    } else if (ts == kExplicitLE) {
    } else if (ts == kExplicitBE) {
      sx.be = true;
    } else if (ts == kDeflatedLE) {
      h->deflated = true;
    } else if (ts == kEncapsulatedLE) {
      h->pixel_encoding = PixelEncoding::kEncapsulated;
    } else if (ts == kJpegLossless || ts == kJpegLosslessSV1) {
      h->pixel_encoding = PixelEncoding::kJpegLossless;
    } else if (ts == kRle) {
      h->pixel_encoding = PixelEncoding::kRle;
    } else if (transfer_syntax_name(ts) != nullptr && (ts.rfind("1.2.840.10008.1.2.4.", 0) == 0 ||
                                                       ts.rfind("1.2.840.10008.1.2.5", 0) == 0)) {
      // Every other registered compressed syntax: Explicit VR Little Endian data set with
      // encapsulated pixels. The header is read (series, description); validate_image refuses.
      h->pixel_encoding = PixelEncoding::kUnsupported;
    } else {
      const char* name = transfer_syntax_name(ts);
      return Status::Error(StatusCode::kUnsupported,
                           path_ + ": dicom: unsupported transfer syntax " +
                               (name ? name : "(unknown)") + " (" + printable(ts) + ")");
    }
    h->explicit_vr = sx.ex;
    h->big_endian = sx.be;
    if (!h->deflated) return parse_dataset(pos, sx, h);
    AIRTREE_TRY(inflate_dataset(pos, max_inflated, inflated));
    return Parser(inflated->data(), inflated->size(), path_).parse_dataset(0, sx, h);
  }

  // PS3.5 A.5: the data set is a raw deflate stream (RFC 1951). Some writers add a zlib header;
  // that form is accepted too.
  Status inflate_dataset(size_t pos, uint64_t max_bytes, std::vector<unsigned char>* out) const {
    for (const int window : {-15, 15 + 32}) {
      out->clear();
      z_stream zs{};
      if (inflateInit2(&zs, window) != Z_OK) return fail("zlib initialisation failed");
      zs.next_in = const_cast<unsigned char*>(d_ + pos);
      size_t in_left = n_ - pos;
      size_t cap =
          std::min<uint64_t>(max_bytes, std::max<uint64_t>(1 << 16, 4 * uint64_t(in_left)));
      int rc = Z_OK;
      for (;;) {
        if (out->size() == cap) {
          if (cap >= max_bytes) {
            inflateEnd(&zs);
            return Status::Error(StatusCode::kLimitExceeded,
                                 path_ + ": dicom: deflated data set inflates beyond " +
                                     std::to_string(max_bytes) + " bytes");
          }
          cap = size_t(std::min<uint64_t>(max_bytes, 2 * uint64_t(cap)));
        }
        const size_t have = out->size();
        out->resize(cap);
        zs.next_out = out->data() + have;
        zs.avail_out = uInt(std::min<size_t>(cap - have, 1u << 30));
        if (zs.avail_in == 0) {
          zs.avail_in = uInt(std::min<size_t>(in_left, 1u << 30));
          in_left -= zs.avail_in;
        }
        rc = inflate(&zs, Z_NO_FLUSH);
        out->resize(size_t(zs.next_out - out->data()));
        if (rc == Z_STREAM_END) break;
        if (rc == Z_BUF_ERROR && zs.avail_in == 0 && in_left == 0) break;  // input ends early
        if (rc != Z_OK && rc != Z_BUF_ERROR) break;
      }
      inflateEnd(&zs);
      if (rc == Z_STREAM_END) return Status::Ok();
      if (rc == Z_BUF_ERROR)
        return fail("deflated data set truncated after " + std::to_string(out->size()) + " bytes");
      if (window != -15) return fail("deflated data set is not a deflate stream (zlib error)");
    }
    return fail("deflated data set is not a deflate stream");
  }

  Status parse_dataset(size_t pos, Syntax sx, DicomHeader* h) const {
    // Data set: top-level elements until Pixel Data; everything after it is ignored.
    while (pos < n_) {
      Element e;
      AIRTREE_TRY(read_header(pos, sx, &e));
      if (e.group == kItemGroup)
        return fail("unexpected item tag " + tag_text(e.group, e.element) + " at offset " +
                    std::to_string(pos) + " outside a sequence");
      const uint32_t tag = (uint32_t(e.group) << 16) | e.element;
      if (tag == 0x7FE00010u) return pixel_data(e, sx, h);
      size_t next = 0;
      Ctx ctx = Ctx::kNone;
      if (tag == 0x52009229u) ctx = Ctx::kSharedGroups;
      if (tag == 0x52009230u) ctx = Ctx::kPerFrameGroups;
      if (tag == 0x00041220u) ctx = Ctx::kDirectory;
      if (ctx != Ctx::kNone && is_sequence(e, sx)) {
        if (ctx == Ctx::kPerFrameGroups) h->per_frame.clear();
        AIRTREE_TRY(walk_sequence(e, sx, 1, ctx, &h->shared, h, &next));
      } else {
        AIRTREE_TRY(skip_value(e, sx, 0, &next));
        if (e.length != kUndefinedLength) AIRTREE_TRY(extract(e, tag, sx, h));
      }
      pos = next;
    }
    return Status::Ok();
  }

  Status pixel_data(const Element& e, Syntax sx, DicomHeader* h) const {
    h->pixel_vr[0] = e.vr[0];
    h->pixel_vr[1] = e.vr[1];
    const bool native = h->pixel_encoding == PixelEncoding::kNative;
    const char* ts_name = transfer_syntax_name(h->transfer_syntax);
    const std::string ts = ts_name ? ts_name : h->transfer_syntax;
    if (e.length != kUndefinedLength) {
      if (!native)
        return fail("Pixel Data (7FE0,0010) has a defined length in " + ts +
                    "; compressed pixel data must be encapsulated");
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
    if (native) return fail("Pixel Data (7FE0,0010) is encapsulated (undefined length) in " + ts);
    // PS3.5 A.4: items (Basic Offset Table first, possibly empty), then the fragments, then a
    // Sequence Delimitation Item. Item tags are little endian: encapsulation exists only in
    // Little Endian transfer syntaxes.
    size_t pos = e.value_offset;
    bool first = true;
    for (;;) {
      if (n_ - pos < 8)
        return fail("encapsulated Pixel Data at offset " + std::to_string(e.offset) +
                    " is not closed before the end of the file (" + std::to_string(n_) + " bytes)");
      const uint16_t g = u16(pos, sx.be), el = u16(pos + 2, sx.be);
      const uint32_t len = u32(pos + 4, sx.be);
      if (g == kItemGroup && el == kSequenceDelimitation) break;
      if (g != kItemGroup || el != kItem)
        return fail("unexpected tag " + tag_text(g, el) + " at offset " + std::to_string(pos) +
                    " in encapsulated Pixel Data");
      if (len == kUndefinedLength || len > n_ - (pos + 8))
        return fail("fragment length " + std::to_string(len) + " at offset " + std::to_string(pos) +
                    " runs past the end of the file (" + std::to_string(n_) + " bytes)");
      if (first) {
        if (len % 4 != 0)
          return fail("Basic Offset Table length " + std::to_string(len) +
                      " is not a multiple of 4");
        for (size_t k = 0; k < len / 4; ++k) h->offset_table.push_back(u32(pos + 8 + 4 * k, false));
        first = false;
      } else {
        Fragment f;
        f.item_offset = pos;
        f.offset = pos + 8;
        f.length = len;
        h->fragments.push_back(f);
      }
      pos += 8 + size_t(len);
    }
    h->has_pixel_data = true;
    h->encapsulated = true;
    h->pixel_offset = e.value_offset;
    return Status::Ok();
  }

  Status extract_plane(const Element& e, uint32_t tag, Syntax, PlaneAttributes* p) const {
    double v[1];
    switch (tag) {
      case 0x00280030u:
        AIRTREE_TRY(numbers(e, "Pixel Spacing", 2, p->pixel_spacing));
        p->has_pixel_spacing = true;
        break;
      case 0x00200032u:
        AIRTREE_TRY(numbers(e, "Image Position (Patient)", 3, p->position));
        p->has_position = true;
        break;
      case 0x00200037u:
        AIRTREE_TRY(numbers(e, "Image Orientation (Patient)", 6, p->orientation));
        p->has_orientation = true;
        break;
      case 0x00281053u:
        AIRTREE_TRY(numbers(e, "Rescale Slope", 1, &p->slope));
        p->has_slope = true;
        break;
      case 0x00281052u:
        AIRTREE_TRY(numbers(e, "Rescale Intercept", 1, &p->intercept));
        p->has_intercept = true;
        break;
      case 0x00180050u:
        // Slice Thickness is only a fallback for one-slice series; an empty or odd value is
        // ignored rather than fatal.
        if (e.length > 0 && numbers(e, "Slice Thickness", 1, v).ok()) {
          p->thickness = v[0];
          p->has_thickness = true;
        }
        break;
      default:
        break;
    }
    return Status::Ok();
  }

  Status extract(const Element& e, uint32_t tag, Syntax sx, DicomHeader* h) const {
    double v[6];
    switch (tag) {
      case 0x00280010u:
        h->has_rows = true;
        return us_value(e, sx, "Rows", &h->rows);
      case 0x00280011u:
        h->has_columns = true;
        return us_value(e, sx, "Columns", &h->columns);
      case 0x00280100u:
        h->has_bits_allocated = true;
        return us_value(e, sx, "Bits Allocated", &h->bits_allocated);
      case 0x00280101u:
        h->has_bits_stored = true;
        return us_value(e, sx, "Bits Stored", &h->bits_stored);
      case 0x00280103u:
        h->has_pixel_representation = true;
        return us_value(e, sx, "Pixel Representation", &h->pixel_representation);
      case 0x00280002u:
        h->has_samples_per_pixel = true;
        return us_value(e, sx, "Samples per Pixel", &h->samples_per_pixel);
      case 0x00280004u:
        h->has_photometric = true;
        h->photometric = string_value(e);
        break;
      case 0x00280008u: {
        AIRTREE_TRY(numbers(e, "Number of Frames", 1, v));
        if (!(v[0] >= 0 && v[0] <= 1e9 && v[0] == std::floor(v[0])))
          return fail("Number of Frames (0028,0008) = " + num(v[0]) + " is not a frame count");
        h->has_frames = true;
        h->frames = int64_t(v[0]);
        break;
      }
      case 0x00180088u:
        if (e.length > 0 && numbers(e, "Spacing Between Slices", 1, v).ok()) {
          h->spacing_between = v[0];
          h->has_spacing_between = true;
        }
        break;
      case 0x00181120u:
        if (e.length > 0 && numbers(e, "Gantry/Detector Tilt", 1, v).ok()) {
          h->tilt = v[0];
          h->has_tilt = true;
        }
        break;
      case 0x0020000Eu:
        h->series_uid = string_value(e);
        break;
      case 0x00080016u:
        h->sop_class_uid = string_value(e);
        break;
      case 0x00080060u:
        h->modality = string_value(e);
        break;
      case 0x00080008u:
        h->image_type = string_value(e);
        break;
      case 0x0008103Eu:
        h->series_description = string_value(e);
        break;
      case 0x00080070u:
        h->manufacturer = string_value(e);
        break;
      default:
        return extract_plane(e, tag, sx, &h->plane);
    }
    return Status::Ok();
  }

 private:
  const unsigned char* d_;
  size_t n_;
  const std::string& path_;
};

}  // namespace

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

bool has_dicm_magic(const unsigned char* data, size_t size) noexcept {
  return data != nullptr && size >= 132 && std::memcmp(data + 128, "DICM", 4) == 0;
}

bool looks_like_dicom(const unsigned char* d, size_t n) noexcept {
  if (has_dicm_magic(d, n)) return true;
  if (d == nullptr || n < 8) return false;
  const uint16_t g = le16(d), el = le16(d + 2);
  if (g == 0x0002) return upper(d[4]) && upper(d[5]);  // file meta without the preamble
  // A bare data set starts with group 0008 (Specific Character Set, Image Type, SOP Class...).
  return g == 0x0008 && el <= 0x0020;
}

const char* transfer_syntax_name(const std::string& uid) noexcept {
  for (const TransferSyntax& t : kTransferSyntaxes)
    if (uid == t.uid) return t.name;
  return nullptr;
}

Status parse_dicom_header(const unsigned char* data, size_t size, const std::string& path,
                          uint64_t max_inflated, std::vector<unsigned char>* inflated,
                          DicomHeader* out) {
  *out = DicomHeader{};
  inflated->clear();
  if (data == nullptr) size = 0;
  static const unsigned char kEmpty[1] = {0};
  return Parser(data ? data : kEmpty, size, path).parse(max_inflated, inflated, out);
}

PlaneAttributes frame_plane(const DicomHeader& h, int64_t f) {
  PlaneAttributes p = h.plane;
  const auto merge = [&p](const PlaneAttributes& g) {
    if (g.has_pixel_spacing) std::copy(g.pixel_spacing, g.pixel_spacing + 2, p.pixel_spacing);
    if (g.has_position) std::copy(g.position, g.position + 3, p.position);
    if (g.has_orientation) std::copy(g.orientation, g.orientation + 6, p.orientation);
    if (g.has_slope) p.slope = g.slope;
    if (g.has_intercept) p.intercept = g.intercept;
    if (g.has_thickness) p.thickness = g.thickness;
    p.has_pixel_spacing |= g.has_pixel_spacing;
    p.has_position |= g.has_position;
    p.has_orientation |= g.has_orientation;
    p.has_slope |= g.has_slope;
    p.has_intercept |= g.has_intercept;
    p.has_thickness |= g.has_thickness;
  };
  merge(h.shared);
  if (f >= 0 && size_t(f) < h.per_frame.size()) merge(h.per_frame[size_t(f)]);
  return p;
}

Status frame_fragments(const DicomHeader& h, const unsigned char* base,
                       std::vector<FragmentRange>* out, const std::string& path) {
  const auto fail = [&](const std::string& what) {
    return Status::Error(StatusCode::kInvalidInput, path + ": dicom: " + what);
  };
  out->clear();
  const size_t nf = h.fragments.size();
  const int64_t frames = h.frames;
  if (nf == 0) return fail("encapsulated Pixel Data has no fragments");
  if (frames < 1) return fail("Number of Frames (0028,0008) = " + std::to_string(frames));
  if (uint64_t(frames) > nf)
    return fail("Number of Frames (0028,0008) = " + std::to_string(frames) + " but only " +
                std::to_string(nf) + " fragments in the Pixel Data");
  out->reserve(size_t(frames));
  if (frames == 1) {
    out->push_back({0, nf});
    return Status::Ok();
  }
  if (!h.offset_table.empty()) {
    // PS3.5 A.4: offsets from the first byte of the first fragment's item header.
    if (h.offset_table.size() != uint64_t(frames))
      return fail("Basic Offset Table has " + std::to_string(h.offset_table.size()) +
                  " entries for " + std::to_string(frames) + " frames");
    size_t at = 0;
    for (int64_t f = 0; f < frames; ++f) {
      const uint64_t target = h.fragments[0].item_offset + h.offset_table[size_t(f)];
      while (at < nf && h.fragments[at].item_offset < target) ++at;
      if (at == nf || h.fragments[at].item_offset != target || (f > 0 && at <= out->back().first))
        return fail("Basic Offset Table entry " + std::to_string(f) + " = " +
                    std::to_string(h.offset_table[size_t(f)]) + " does not start a fragment");
      if (f > 0) out->back().end = at;
      out->push_back({at, nf});
    }
    return Status::Ok();
  }
  if (nf == uint64_t(frames)) {
    for (size_t f = 0; f < nf; ++f) out->push_back({f, f + 1});
    return Status::Ok();
  }
  // No offset table and more fragments than frames: a JPEG frame starts with SOI (FFD8).
  if (h.pixel_encoding != PixelEncoding::kJpegLossless)
    return fail(std::to_string(nf) + " fragments for " + std::to_string(frames) +
                " frames without a Basic Offset Table");
  for (size_t i = 0; i < nf; ++i) {
    const Fragment& fr = h.fragments[i];
    const bool soi = fr.length >= 2 && base[fr.offset] == 0xFF && base[fr.offset + 1] == 0xD8;
    if (i == 0 && !soi) return fail("first fragment does not start with a JPEG SOI marker");
    if (soi) {
      if (out->size() == size_t(frames))
        return fail("more JPEG images than Number of Frames (" + std::to_string(frames) + ")");
      if (!out->empty()) out->back().end = i;
      out->push_back({i, nf});
    }
  }
  if (out->size() != size_t(frames))
    return fail(std::to_string(out->size()) +
                " JPEG images in the fragments for Number of Frames " + std::to_string(frames));
  return Status::Ok();
}

Status validate_image(const DicomHeader& h, const std::string& path) {
  const std::string p = path + ": dicom: ";
  const auto invalid = [&](const std::string& what) {
    return Status::Error(StatusCode::kInvalidInput, p + what);
  };
  if (!h.has_pixel_data) return invalid("no Pixel Data (7FE0,0010): not an image");
  if (h.pixel_encoding == PixelEncoding::kUnsupported) {
    const char* name = transfer_syntax_name(h.transfer_syntax);
    const bool optional = h.transfer_syntax.rfind("1.2.840.10008.1.2.4.8", 0) == 0 ||
                          h.transfer_syntax.rfind("1.2.840.10008.1.2.4.9", 0) == 0 ||
                          h.transfer_syntax.rfind("1.2.840.10008.1.2.4.20", 0) == 0;
    return Status::Error(StatusCode::kUnsupported,
                         p + "unsupported transfer syntax " + (name ? name : "(unknown)") + " (" +
                             printable(h.transfer_syntax) + ")" +
                             (optional ? "; airtree has no JPEG-LS/JPEG 2000 decoder (see "
                                         "docs/dicom.md): decompress first, e.g. gdcmconv --raw"
                                       : ""));
  }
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
    return Status::Error(StatusCode::kUnsupported, p + "Samples per Pixel (0028,0002) = " +
                                                       std::to_string(h.samples_per_pixel) +
                                                       " (only 1 is supported)");
  if (h.has_photometric && h.photometric != "MONOCHROME1" && h.photometric != "MONOCHROME2")
    return Status::Error(StatusCode::kUnsupported,
                         p + "Photometric Interpretation (0028,0004) = \"" +
                             printable(h.photometric) + "\" (only MONOCHROME1/2 supported)");
  if (h.pixel_encoding == PixelEncoding::kJpegLossless && h.bits_allocated == 32)
    return Status::Error(StatusCode::kUnsupported,
                         p + "JPEG Lossless with Bits Allocated (0028,0100) = 32");
  if (h.frames < 1) return invalid("Number of Frames (0028,0008) = " + std::to_string(h.frames));
  if (!h.per_frame.empty() && h.per_frame.size() != uint64_t(h.frames))
    return invalid("Per-frame Functional Groups Sequence (5200,9230) has " +
                   std::to_string(h.per_frame.size()) + " items for Number of Frames " +
                   std::to_string(h.frames));
  const size_t checked = std::max<size_t>(1, h.per_frame.size());
  for (size_t f = 0; f < checked; ++f) {
    const PlaneAttributes a = frame_plane(h, int64_t(f));
    const std::string where = h.frames > 1 ? " (frame " + std::to_string(f + 1) + ")" : "";
    if (!a.has_pixel_spacing) return invalid("missing Pixel Spacing (0028,0030)" + where);
    if (!(a.pixel_spacing[0] > 0) || !(a.pixel_spacing[1] > 0))
      return invalid("Pixel Spacing (0028,0030) = " + num(a.pixel_spacing[0]) + "\\" +
                     num(a.pixel_spacing[1]) + " is not positive" + where);
    if (!a.has_position) return invalid("missing Image Position (Patient) (0020,0032)" + where);
    if (!a.has_orientation)
      return invalid("missing Image Orientation (Patient) (0020,0037)" + where);
    const double* o = a.orientation;
    const double nr = std::sqrt(o[0] * o[0] + o[1] * o[1] + o[2] * o[2]);
    const double nc = std::sqrt(o[3] * o[3] + o[4] * o[4] + o[5] * o[5]);
    const double dot = o[0] * o[3] + o[1] * o[4] + o[2] * o[5];
    // Cosines are written with ~6 decimals; 1e-3 allows rounding but rejects nonsense.
    if (std::fabs(nr - 1) > 1e-3 || std::fabs(nc - 1) > 1e-3 || std::fabs(dot) > 1e-3)
      return invalid("Image Orientation (Patient) (0020,0037) = " + num(o[0]) + "\\" + num(o[1]) +
                     "\\" + num(o[2]) + "\\" + num(o[3]) + "\\" + num(o[4]) + "\\" + num(o[5]) +
                     " is not two orthogonal unit vectors" + where);
    if (a.slope == 0) return invalid("Rescale Slope (0028,1053) = 0" + where);
  }
  if (h.encapsulated) {
    // Fragments are mapped to frames by frame_fragments, which needs the bytes.
    return Status::Ok();
  }
  // Native: Number of Frames x Rows x Columns x bytes, each factor bounded (frames <= 1e9,
  // rows and columns < 2^16, bytes <= 4), so the product fits in 64 bits.
  const uint64_t frame_bytes =
      uint64_t(h.rows) * uint64_t(h.columns) * uint64_t(h.bits_allocated / 8);
  const uint64_t need = frame_bytes * uint64_t(h.frames);
  if (h.pixel_length < need) {
    if (h.frames == 1)
      return invalid("Pixel Data (7FE0,0010) has " + std::to_string(h.pixel_length) +
                     " bytes, Rows x Columns x Bits Allocated/8 = " + std::to_string(h.rows) + "x" +
                     std::to_string(h.columns) + "x" + std::to_string(h.bits_allocated / 8) +
                     " needs " + std::to_string(need));
    return invalid("Pixel Data (7FE0,0010) has " + std::to_string(h.pixel_length) +
                   " bytes, Number of Frames x Rows x Columns x Bits Allocated/8 = " +
                   std::to_string(h.frames) + "x" + std::to_string(h.rows) + "x" +
                   std::to_string(h.columns) + "x" + std::to_string(h.bits_allocated / 8) +
                   " needs " + std::to_string(need));
  }
  return Status::Ok();
}

}  // namespace airtree::io::dicom_detail
