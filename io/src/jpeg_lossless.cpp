// JPEG Lossless process 14 decoder (T.81 Annex H, Huffman entropy coding). See jpeg_lossless.h.
#include "jpeg_lossless.h"

#include <algorithm>
#include <cstring>

namespace airtree::io::dicom_detail {
namespace {

constexpr int kLookupBits = 9;  // codes up to 9 bits long decode with one table lookup

// One Huffman table (T.81 C and F.2.2.3). Lossless difference categories are 0..16.
struct Huffman {
  bool defined = false;
  // lookup[peek of kLookupBits bits] = (code length << 8) | category, 0 when the code is longer.
  uint16_t lookup[1 << kLookupBits];
  int32_t maxcode[18];    // largest code of each length, -1 when none (maxcode[17] sentinel)
  int32_t valoffset[17];  // index in values of the first code of a length, minus that code
  uint8_t values[256];
};

struct Component {
  uint8_t id = 0;
};

class Decoder {
 public:
  Decoder(const unsigned char* src, size_t n, const std::string& context)
      : s_(src), n_(n), context_(context) {}

  Status fail(const std::string& what) const {
    return Status::Error(StatusCode::kInvalidInput, context_ + ": JPEG Lossless: " + what);
  }
  Status unsupported(const std::string& what) const {
    return Status::Error(StatusCode::kUnsupported, context_ + ": JPEG Lossless: " + what);
  }

  // Reads markers up to and including the SOS header (or up to SOF3 when frame_only).
  Status read_headers(bool frame_only) {
    if (n_ < 4 || s_[0] != 0xFF || s_[1] != 0xD8) return fail("no SOI marker (FFD8) at the start");
    size_t pos = 2;
    for (;;) {
      // B.1.1.2: any number of 0xFF fill bytes may precede a marker code.
      if (pos >= n_ || s_[pos] != 0xFF)
        return fail("expected a marker at offset " + std::to_string(pos) + " of " +
                    std::to_string(n_) + " bytes");
      while (pos < n_ && s_[pos] == 0xFF) ++pos;
      if (pos >= n_) return fail("truncated before the scan (offset " + std::to_string(pos) + ")");
      const uint8_t code = s_[pos++];
      if (code == 0xD8 || (code >= 0xD0 && code <= 0xD7) || code == 0x01) continue;  // no length
      if (code == 0xD9) return fail("EOI before any scan");
      if (n_ - pos < 2) return fail("truncated marker segment FF" + hex2(code));
      const size_t len = size_t(s_[pos]) << 8 | s_[pos + 1];
      if (len < 2 || len > n_ - pos)
        return fail("marker segment FF" + hex2(code) + " length " + std::to_string(len) +
                    " at offset " + std::to_string(pos) + " runs past the end (" +
                    std::to_string(n_) + " bytes)");
      const unsigned char* seg = s_ + pos + 2;
      const size_t seg_len = len - 2;
      pos += len;
      switch (code) {
        case 0xC3:
          AIRTREE_TRY(read_sof(seg, seg_len));
          if (frame_only) return Status::Ok();
          break;
        case 0xC4:
          AIRTREE_TRY(read_dht(seg, seg_len));
          break;
        case 0xDD:
          if (seg_len != 2) return fail("DRI segment length " + std::to_string(len));
          restart_interval_ = uint32_t(seg[0]) << 8 | seg[1];
          break;
        case 0xDA:
          if (!have_frame_) return fail("SOS before SOF3");
          AIRTREE_TRY(read_sos(seg, seg_len));
          scan_start_ = pos;
          return Status::Ok();
        case 0xDC:
          return unsupported("DNL marker (number of lines defined after the scan)");
        default:
          if (code >= 0xC0 && code <= 0xCF && code != 0xC4 && code != 0xC8 && code != 0xCC)
            return unsupported("frame type SOF" + std::to_string(code - 0xC0) + " (FF" +
                               hex2(code) + "); only SOF3, lossless Huffman (process 14), is read");
          break;  // APPn, COM, DQT, DAC, ...: skipped by length
      }
    }
  }

  Status read_sof(const unsigned char* p, size_t n) {
    if (have_frame_) return fail("second SOF marker");
    if (n < 6) return fail("SOF3 segment too short (" + std::to_string(n) + " bytes)");
    frame_.precision = p[0];
    frame_.height = uint32_t(p[1]) << 8 | p[2];
    frame_.width = uint32_t(p[3]) << 8 | p[4];
    frame_.components = p[5];
    if (frame_.precision < 2 || frame_.precision > 16)
      return fail("sample precision P = " + std::to_string(frame_.precision) + " (2..16)");
    if (frame_.height == 0) return unsupported("Y = 0 (line count given by DNL)");
    if (frame_.width == 0) return fail("X = 0 samples per line");
    if (frame_.components == 0) return fail("Nf = 0 components");
    if (n != 6 + 3 * size_t(frame_.components))
      return fail("SOF3 length " + std::to_string(n + 2) +
                  " does not match Nf = " + std::to_string(frame_.components));
    if (frame_.components != 1)
      return unsupported(std::to_string(frame_.components) + " components (only 1 is read)");
    component_.id = p[6];
    have_frame_ = true;
    return Status::Ok();
  }

  Status read_dht(const unsigned char* p, size_t n) {
    size_t at = 0;
    while (at < n) {
      if (n - at < 17) return fail("DHT segment truncated");
      const unsigned tc = p[at] >> 4, th = p[at] & 15;
      if (tc != 0 || th > 3)
        return fail("DHT table class " + std::to_string(tc) + " id " + std::to_string(th) +
                    " (lossless uses DC tables 0..3)");
      size_t total = 0;
      uint8_t bits[17] = {0};
      for (int l = 1; l <= 16; ++l) bits[l] = p[at + size_t(l)], total += bits[l];
      at += 17;
      if (total > 256 || total > n - at)
        return fail("DHT table " + std::to_string(th) + " declares " + std::to_string(total) +
                    " codes, segment has " + std::to_string(n - at) + " bytes left");
      Huffman& h = tables_[th];
      std::memcpy(h.values, p + at, total);
      for (size_t v = 0; v < total; ++v)
        if (h.values[v] > 16)
          return fail("DHT table " + std::to_string(th) + " value " + std::to_string(h.values[v]) +
                      " is not a difference category (0..16)");
      at += total;
      AIRTREE_TRY(build(th, bits, &h));
    }
    return Status::Ok();
  }

  // Canonical codes (C.2): codes of each length are consecutive; no code may be all ones, so
  // after the codes of length l the next code must still fit in l bits (T.81 C, libjpeg's check).
  Status build(unsigned th, const uint8_t bits[17], Huffman* h) {
    std::memset(h->lookup, 0, sizeof h->lookup);
    int32_t code = 0;
    int k = 0, declared = 0;
    for (int l = 1; l <= 16; ++l) {
      declared += bits[l];
      const auto overflow = [&]() {
        return fail("DHT table " + std::to_string(th) + " overflows: " + std::to_string(declared) +
                    " codes do not fit in lengths up to " + std::to_string(l) + " bits");
      };
      if (bits[l] == 0) {
        h->maxcode[l] = -1;
        h->valoffset[l] = 0;
      } else {
        h->valoffset[l] = k - code;
        for (int i = 0; i < bits[l]; ++i, ++k, ++code) {
          // Checked before the code indexes the lookup table.
          if (code >= (int32_t(1) << l)) return overflow();
          if (l <= kLookupBits) {
            const int shift = kLookupBits - l;
            for (int fill = 0; fill < (1 << shift); ++fill)
              h->lookup[(code << shift) | fill] = uint16_t(l << 8 | h->values[k]);
          }
        }
        h->maxcode[l] = code - 1;
      }
      if (code >= (int32_t(1) << l)) return overflow();
      code <<= 1;
    }
    h->maxcode[17] = 0x7FFFFFFF;
    h->defined = true;
    return Status::Ok();
  }

  Status read_sos(const unsigned char* p, size_t n) {
    if (n < 1) return fail("SOS segment empty");
    const unsigned ns = p[0];
    if (ns != 1) return unsupported("scan with " + std::to_string(ns) + " components");
    if (n != 6) return fail("SOS length " + std::to_string(n + 2) + " for one component");
    if (p[1] != component_.id)
      return fail("scan component " + std::to_string(p[1]) + " is not the frame's (" +
                  std::to_string(component_.id) + ")");
    table_ = p[2] >> 4;
    if (table_ > 3 || !tables_[table_].defined)
      return fail("scan uses Huffman table " + std::to_string(table_) + ", not defined");
    predictor_ = p[3];  // Ss
    const unsigned ah = p[5] >> 4;
    point_transform_ = p[5] & 15;  // Al
    if (predictor_ < 1 || predictor_ > 7)
      return fail("predictor selection value Ss = " + std::to_string(predictor_) + " (1..7)");
    if (ah != 0) return fail("Ah = " + std::to_string(ah) + " (must be 0)");
    if (point_transform_ >= frame_.precision)
      return fail("point transform Pt = " + std::to_string(point_transform_) + " with precision " +
                  std::to_string(frame_.precision));
    return Status::Ok();
  }

  // ---- entropy-coded segment (F.2.2.5 byte stuffing: FF 00 is a data FF; FF xx is a marker) ----

  void fill() {
    while (bits_ <= 56) {
      uint64_t b = 0;
      if (!marker_ && pos_ < n_) {
        b = s_[pos_];
        if (b == 0xFF) {
          if (pos_ + 1 < n_ && s_[pos_ + 1] == 0x00) {
            pos_ += 2;
          } else {
            marker_ = true;  // stays at the FF for the restart check
            b = 0;
            ++padded_;
          }
        } else {
          ++pos_;
        }
      } else {
        ++padded_;  // past the data: zeros, detected as truncation by truncated()
      }
      buf_ |= b << (56 - bits_);
      bits_ += 8;
    }
  }
  // True when bits were consumed from the zero padding past the real data.
  bool truncated() const { return uint64_t(padded_) * 8 > uint64_t(bits_); }

  // Decodes one difference (F.2.2.1 DECODE, F.2.2.3 with the lookup shortcut, H.1.2.2: category
  // 16 is the difference 32768 with no extra bits).
  bool decode_diff(const Huffman& h, int32_t* diff) {
    if (bits_ < 32) fill();
    unsigned len, cat;
    const uint16_t e = h.lookup[buf_ >> (64 - kLookupBits)];
    if (e != 0) {
      len = e >> 8;
      cat = e & 0xFF;
    } else {
      int32_t code = int32_t(buf_ >> (64 - kLookupBits));
      len = kLookupBits;
      while (code > h.maxcode[len]) {
        ++len;
        code = int32_t(buf_ >> (64 - len));
        if (len > 16) return false;
      }
      cat = h.values[(h.valoffset[len] + code) & 0xFF];
    }
    buf_ <<= len;
    bits_ -= int(len);
    if (cat == 0) {
      *diff = 0;
    } else if (cat == 16) {
      *diff = 32768;
    } else {
      const int32_t v = int32_t(buf_ >> (64 - cat));
      buf_ <<= cat;
      bits_ -= int(cat);
      // F.1.2.1.1 EXTEND: a leading 0 bit means a negative difference.
      *diff = v < (int32_t(1) << (cat - 1)) ? v - (int32_t(1) << cat) + 1 : v;
    }
    return true;
  }

  // Skips the rest of the entropy-coded segment and the expected RSTn marker (E.2.4).
  Status restart(unsigned expect) {
    buf_ = 0;
    bits_ = 0;
    padded_ = 0;
    marker_ = false;
    // The bit reader stopped at the first FF not followed by 00; whatever remains before it is
    // padding of the previous interval.
    while (pos_ < n_ && !(s_[pos_] == 0xFF && pos_ + 1 < n_ && s_[pos_ + 1] != 0x00)) ++pos_;
    while (pos_ < n_ && s_[pos_] == 0xFF) ++pos_;
    if (pos_ >= n_) return fail("truncated: expected RST" + std::to_string(expect) + " marker");
    if (s_[pos_] != 0xD0 + expect)
      return fail("expected RST" + std::to_string(expect) + " marker, found FF" + hex2(s_[pos_]) +
                  " at offset " + std::to_string(pos_));
    ++pos_;
    return Status::Ok();
  }

  template <int kPredictor>
  bool decode_run(uint16_t* cur, const uint16_t* prev, uint32_t from, uint32_t to, bool first_line,
                  const Huffman& h) {
    for (uint32_t x = from; x < to; ++x) {
      int32_t px;
      if (first_line) {
        px = cur[x - 1];
      } else if (x == 0) {
        px = prev[0];
      } else {
        const int32_t ra = cur[x - 1], rb = prev[x], rc = prev[x - 1];
        switch (kPredictor) {
          case 1:
            px = ra;
            break;
          case 2:
            px = rb;
            break;
          case 3:
            px = rc;
            break;
          case 4:
            px = ra + rb - rc;
            break;
          case 5:
            px = ra + ((rb - rc) >> 1);
            break;
          case 6:
            px = rb + ((ra - rc) >> 1);
            break;
          default:
            px = (ra + rb) >> 1;
            break;
        }
      }
      int32_t d;
      if (!decode_diff(h, &d)) return false;
      cur[x] = uint16_t((px + d) & 0xFFFF);  // H.1.2.1: modulo 2^16
    }
    return true;
  }

  Status decode(uint32_t width, uint32_t height, unsigned bps, unsigned char* dst, size_t dst_size,
                uint16_t* scratch) {
    AIRTREE_TRY(read_headers(false));
    if (frame_.width != width || frame_.height != height)
      return fail("frame is " + std::to_string(frame_.width) + "x" + std::to_string(frame_.height) +
                  ", the image is " + std::to_string(width) + "x" + std::to_string(height));
    if (frame_.precision > 8 * bps)
      return fail("sample precision " + std::to_string(frame_.precision) + " exceeds " +
                  std::to_string(8 * bps) + " bits allocated");
    if (dst_size != size_t(width) * height * bps) return fail("output buffer size mismatch");
    pos_ = scan_start_;
    const Huffman& h = tables_[table_];
    uint16_t* prev = scratch;
    uint16_t* cur = scratch + width;
    const int32_t initial = int32_t(1) << (frame_.precision - point_transform_ - 1);
    const uint64_t total = uint64_t(width) * height;
    uint64_t done = 0;  // samples decoded
    uint64_t next_restart = restart_interval_ ? restart_interval_ : total;
    unsigned rst = 0;
    bool fresh = true;           // the next sample starts the scan or a restart interval
    uint32_t interval_line = 0;  // line holding the first sample of the current interval
    for (uint32_t y = 0; y < height; ++y) {
      uint32_t x = 0;
      while (x < width) {
        if (done == next_restart) {  // done < total here: the loops stop at total
          AIRTREE_TRY(restart(rst));
          rst = (rst + 1) & 7;
          next_restart = done + restart_interval_;
          fresh = true;
        }
        const uint32_t seg_end = uint32_t(std::min<uint64_t>(width, x + (next_restart - done)));
        uint32_t from = x;
        if (fresh) {
          // H.1.2.1: the first sample of the scan and of each interval is predicted by
          // 2^(P-Pt-1); the rest of that line by Ra.
          int32_t d;
          if (!decode_diff(h, &d)) return fail("invalid Huffman code at line " + std::to_string(y));
          cur[x] = uint16_t((initial + d) & 0xFFFF);
          from = x + 1;
          fresh = false;
          interval_line = y;
        }
        bool ok = true;
        if (from < seg_end) {
          if (y == interval_line) {
            ok = decode_run<1>(cur, prev, from, seg_end, true, h);
          } else {
            switch (predictor_) {
              case 1:
                ok = decode_run<1>(cur, prev, from, seg_end, false, h);
                break;
              case 2:
                ok = decode_run<2>(cur, prev, from, seg_end, false, h);
                break;
              case 3:
                ok = decode_run<3>(cur, prev, from, seg_end, false, h);
                break;
              case 4:
                ok = decode_run<4>(cur, prev, from, seg_end, false, h);
                break;
              case 5:
                ok = decode_run<5>(cur, prev, from, seg_end, false, h);
                break;
              case 6:
                ok = decode_run<6>(cur, prev, from, seg_end, false, h);
                break;
              default:
                ok = decode_run<7>(cur, prev, from, seg_end, false, h);
                break;
            }
          }
        }
        if (!ok) return fail("invalid Huffman code at line " + std::to_string(y));
        if (truncated())
          return fail("entropy-coded data truncated at line " + std::to_string(y) + " of " +
                      std::to_string(height));
        done += seg_end - x;
        x = seg_end;
      }
      // Output: the reconstructed value shifted back by the point transform.
      if (bps == 2) {
        uint16_t* out = reinterpret_cast<uint16_t*>(dst) + size_t(y) * width;
        for (uint32_t i = 0; i < width; ++i) out[i] = uint16_t(cur[i] << point_transform_);
      } else {
        unsigned char* out = dst + size_t(y) * width;
        for (uint32_t i = 0; i < width; ++i) out[i] = uint8_t(cur[i] << point_transform_);
      }
      uint16_t* t = prev;
      prev = cur;
      cur = t;
    }
    return Status::Ok();
  }

  const JpegLosslessFrame& frame() const { return frame_; }

 private:
  static std::string hex2(unsigned v) {
    const char* d = "0123456789ABCDEF";
    return std::string{d[(v >> 4) & 15], d[v & 15]};
  }

  const unsigned char* s_;
  size_t n_;
  const std::string& context_;
  JpegLosslessFrame frame_;
  Component component_;
  bool have_frame_ = false;
  Huffman tables_[4];
  unsigned table_ = 0, predictor_ = 1, point_transform_ = 0;
  uint32_t restart_interval_ = 0;
  size_t scan_start_ = 0;
  // Bit reader state.
  size_t pos_ = 0;
  uint64_t buf_ = 0;
  int bits_ = 0;
  uint32_t padded_ = 0;
  bool marker_ = false;
};

}  // namespace

Status jpeg_lossless_frame(const unsigned char* src, size_t size, const std::string& context,
                           JpegLosslessFrame* out) {
  Decoder d(src, size, context);
  AIRTREE_TRY(d.read_headers(true));
  *out = d.frame();
  return Status::Ok();
}

Status jpeg_lossless_decode(const unsigned char* src, size_t size, uint32_t width, uint32_t height,
                            unsigned bytes_per_sample, unsigned char* dst, size_t dst_size,
                            uint16_t* scratch, const std::string& context) {
  if (bytes_per_sample != 1 && bytes_per_sample != 2)
    return Status::Error(StatusCode::kUnsupported,
                         context + ": JPEG Lossless: " + std::to_string(8 * bytes_per_sample) +
                             " bits allocated (8 or 16 supported)");
  Decoder d(src, size, context);
  return d.decode(width, height, bytes_per_sample, dst, dst_size, scratch);
}

}  // namespace airtree::io::dicom_detail
