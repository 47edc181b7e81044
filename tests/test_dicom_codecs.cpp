// The DICOM pixel decoders alone (white-box: io/src headers): JPEG Lossless against an encoder
// written here from T.81 (every predictor, precisions 2..16, point transform, restart intervals
// ending mid-line, one-sample-wide and one-line-high images), RLE against a PackBits encoder
// written here from PS3.5 Annex G, and the hostile streams each must refuse with a message.
// Real encoders (dcmtk, pydicom, GDCM) are the oracles in test_dicom_oracles.cpp.
#include <doctest/doctest.h>

#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "../io/src/dicom_rle.h"
#include "../io/src/jpeg_lossless.h"

using airtree::Status;
using airtree::StatusCode;
namespace dd = airtree::io::dicom_detail;

namespace {

struct Lcg {
  uint64_t s;
  uint32_t next() {
    s = s * 6364136223846793005ull + 1442695040888963407ull;
    return uint32_t(s >> 33);
  }
};

// ---- a JPEG Lossless encoder (T.81 H.1, Huffman table: the 17 categories as 5-bit codes) ----

struct BitWriter {
  std::vector<uint8_t> out;
  uint32_t acc = 0;
  int n = 0;
  void emit(uint8_t b) {
    out.push_back(b);
    if (b == 0xFF) out.push_back(0);  // F.1.2.3 byte stuffing
  }
  void put(uint32_t v, int len) {
    for (int i = len - 1; i >= 0; --i) {
      acc = (acc << 1) | ((v >> i) & 1);
      if (++n == 8) emit(uint8_t(acc)), acc = 0, n = 0;
    }
  }
  void flush() {
    while (n) put(1, 1);  // pad with 1 bits
  }
};

struct JpegSpec {
  uint32_t w = 5, h = 4, precision = 16, predictor = 1, pt = 0, restart = 0;
};

void marker(std::vector<uint8_t>* o, uint8_t code, const std::vector<uint8_t>& payload) {
  o->push_back(0xFF), o->push_back(code);
  const size_t len = payload.size() + 2;
  o->push_back(uint8_t(len >> 8)), o->push_back(uint8_t(len));
  o->insert(o->end(), payload.begin(), payload.end());
}

std::vector<uint8_t> dht_17_codes_of_5_bits() {
  std::vector<uint8_t> p = {0x00};
  for (int l = 1; l <= 16; ++l) p.push_back(l == 5 ? 17 : 0);
  for (uint8_t v = 0; v <= 16; ++v) p.push_back(v);
  return p;
}

std::vector<uint8_t> encode(const std::vector<uint16_t>& img, const JpegSpec& s) {
  std::vector<uint8_t> o = {0xFF, 0xD8};
  marker(&o, 0xC4, dht_17_codes_of_5_bits());
  marker(&o, 0xC3,
         {uint8_t(s.precision), uint8_t(s.h >> 8), uint8_t(s.h), uint8_t(s.w >> 8), uint8_t(s.w), 1,
          1, 0x11, 0});
  if (s.restart) marker(&o, 0xDD, {uint8_t(s.restart >> 8), uint8_t(s.restart)});
  marker(&o, 0xDA, {1, 1, 0x00, uint8_t(s.predictor), 0, uint8_t(s.pt)});
  BitWriter bw;
  std::vector<int32_t> v(img.size());
  for (size_t i = 0; i < img.size(); ++i) v[i] = img[i] >> s.pt;
  uint32_t interval_line = 0;
  unsigned rst = 0;
  for (uint32_t y = 0; y < s.h; ++y)
    for (uint32_t x = 0; x < s.w; ++x) {
      const size_t i = size_t(y) * s.w + x;
      const bool start = i == 0 || (s.restart && i % s.restart == 0);
      if (start && i != 0) {
        bw.flush();
        std::vector<uint8_t>& out = bw.out;
        out.push_back(0xFF), out.push_back(uint8_t(0xD0 + rst));
        rst = (rst + 1) & 7;
      }
      if (start) interval_line = y;
      int32_t px;
      if (start) {
        px = 1 << (s.precision - s.pt - 1);
      } else if (y == interval_line) {
        px = v[i - 1];
      } else if (x == 0) {
        px = v[i - s.w];
      } else {
        const int32_t ra = v[i - 1], rb = v[i - s.w], rc = v[i - s.w - 1];
        switch (s.predictor) {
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
      int32_t d = (v[i] - px) & 0xFFFF;
      if (d >= 32768) d -= 65536;
      if (d == -32768) {
        bw.put(16, 5);  // category 16: the difference 32768, no extra bits
        continue;
      }
      const int32_t a = d < 0 ? -d : d;
      int cat = 0;
      while ((1 << cat) <= a) ++cat;
      bw.put(uint32_t(cat), 5);
      if (cat) bw.put(uint32_t(d > 0 ? d : d + (1 << cat) - 1), cat);
    }
  bw.flush();
  o.insert(o.end(), bw.out.begin(), bw.out.end());
  o.push_back(0xFF), o.push_back(0xD9);
  return o;
}

std::vector<uint16_t> random_image(const JpegSpec& s, uint64_t seed) {
  Lcg g{seed};
  std::vector<uint16_t> img(size_t(s.w) * s.h);
  const uint32_t mask = (1u << s.precision) - 1;
  // Smooth plus noise, so that differences span small and large categories.
  for (size_t i = 0; i < img.size(); ++i)
    img[i] = uint16_t(((i % 3 == 0) ? g.next() : (i * 37 + (g.next() & 7))) & mask);
  return img;
}

Status decode(const std::vector<uint8_t>& stream, uint32_t w, uint32_t h, unsigned bps,
              std::vector<uint8_t>* out) {
  out->assign(size_t(w) * h * bps, 0xCD);
  std::vector<uint16_t> scratch(2 * size_t(w));
  return dd::jpeg_lossless_decode(stream.data(), stream.size(), w, h, bps, out->data(), out->size(),
                                  scratch.data(), "f");
}

bool same(const std::vector<uint16_t>& img, const std::vector<uint8_t>& out, unsigned bps,
          unsigned pt) {
  for (size_t i = 0; i < img.size(); ++i) {
    const uint32_t want = uint32_t(img[i] >> pt << pt);
    uint32_t got = out[i * bps];
    if (bps == 2) std::memcpy(&got, &out[i * 2], 2), got &= 0xFFFF;
    if (got != want) return false;
  }
  return true;
}

// ---- a PackBits encoder for RLE segments (PS3.5 G.3.1): literal runs of up to 128 bytes,
//      replicate runs for three or more equal bytes ----
std::vector<uint8_t> packbits(const std::vector<uint8_t>& in) {
  std::vector<uint8_t> o;
  size_t i = 0;
  while (i < in.size()) {
    size_t r = 1;
    while (i + r < in.size() && r < 128 && in[i + r] == in[i]) ++r;
    if (r >= 3) {
      o.push_back(uint8_t(int8_t(1 - int(r))));
      o.push_back(in[i]);
      i += r;
      continue;
    }
    size_t l = 0;
    while (i + l < in.size() && l < 128) {
      if (i + l + 2 < in.size() && in[i + l] == in[i + l + 1] && in[i + l] == in[i + l + 2]) break;
      ++l;
    }
    o.push_back(uint8_t(l - 1));
    o.insert(o.end(), in.begin() + long(i), in.begin() + long(i + l));
    i += l;
  }
  return o;
}

std::vector<uint8_t> rle_frame(const std::vector<uint8_t>& samples_le, unsigned bps, bool pad) {
  const size_t n = samples_le.size() / bps;
  std::vector<std::vector<uint8_t>> seg(bps);
  for (unsigned s = 0; s < bps; ++s) {
    std::vector<uint8_t> plane(n);
    for (size_t i = 0; i < n; ++i) plane[i] = samples_le[i * bps + (bps - 1 - s)];
    seg[s] = packbits(plane);
    if (pad && seg[s].size() % 2) seg[s].push_back(0);
  }
  std::vector<uint8_t> o(64, 0);
  o[0] = uint8_t(bps);
  uint32_t at = 64;
  for (unsigned s = 0; s < bps; ++s) {
    for (int b = 0; b < 4; ++b) o[4 + 4 * s + unsigned(b)] = uint8_t(at >> (8 * b));
    at += uint32_t(seg[s].size());
  }
  for (auto& s : seg) o.insert(o.end(), s.begin(), s.end());
  return o;
}

bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

}  // namespace

TEST_CASE(
    "JPEG Lossless decodes every predictor, precision, point transform and restart interval") {
  const uint32_t sizes[][2] = {{1, 1}, {1, 9}, {9, 1}, {17, 5}, {64, 3}};
  int cases = 0;
  uint64_t seed = 100;
  for (const auto& wh : sizes)
    for (uint32_t p : {2u, 8u, 12u, 16u})
      for (uint32_t pred = 1; pred <= 7; ++pred)
        for (uint32_t pt : {0u, 1u})
          for (uint32_t restart : {0u, 1u, 7u, wh[0]}) {
            JpegSpec s;
            s.w = wh[0], s.h = wh[1], s.precision = p, s.predictor = pred, s.pt = pt;
            s.restart = restart;
            if (pt >= p) continue;
            const std::vector<uint16_t> img = random_image(s, ++seed);
            const std::vector<uint8_t> stream = encode(img, s);
            const unsigned bps = p > 8 ? 2 : 1;
            std::vector<uint8_t> out;
            const Status st = decode(stream, s.w, s.h, bps, &out);
            CAPTURE(s.w);
            CAPTURE(s.h);
            CAPTURE(p);
            CAPTURE(pred);
            CAPTURE(pt);
            CAPTURE(restart);
            REQUIRE_MESSAGE(st.ok(), st.detail);
            CHECK(same(img, out, bps, pt));
            ++cases;
          }
  CHECK(cases > 1000);
  // The frame header alone.
  JpegSpec s;
  s.w = 300, s.h = 2, s.precision = 12;
  const std::vector<uint8_t> stream = encode(random_image(s, 1), s);
  dd::JpegLosslessFrame f;
  REQUIRE(dd::jpeg_lossless_frame(stream.data(), stream.size(), "f", &f).ok());
  CHECK(f.width == 300);
  CHECK(f.height == 2);
  CHECK(f.precision == 12);
  CHECK(f.components == 1);
}

TEST_CASE("JPEG Lossless decodes the difference 32768 (category 16)") {
  JpegSpec s;
  s.w = 4, s.h = 1, s.precision = 16;
  // Initial prediction 32768; 0 - 32768 = -32768, coded as category 16.
  const std::vector<uint16_t> img = {0, 32768, 0, 65535};
  std::vector<uint8_t> out;
  REQUIRE(decode(encode(img, s), 4, 1, 2, &out).ok());
  CHECK(same(img, out, 2, 0));
}

TEST_CASE("hostile JPEG Lossless streams are refused with the reason") {
  JpegSpec s;
  s.w = 8, s.h = 6, s.precision = 12, s.predictor = 6, s.restart = 8;
  const std::vector<uint16_t> img = random_image(s, 7);
  const std::vector<uint8_t> good = encode(img, s);
  std::vector<uint8_t> out;
  REQUIRE(decode(good, 8, 6, 2, &out).ok());
  const auto find = [&](const std::vector<uint8_t>& b, uint8_t code) {
    for (size_t i = 0; i + 1 < b.size(); ++i)
      if (b[i] == 0xFF && b[i + 1] == code) return i;
    return size_t(0);
  };
  {  // A Huffman table whose codes overflow their lengths: three 1-bit codes.
    std::vector<uint8_t> b = good;
    const size_t dht = find(b, 0xC4);
    b[dht + 4 + 5] = 0, b[dht + 4 + 1] = 3;  // BITS[1] = 3, BITS[5] = 0
    // Keep the value count (17) consistent: BITS[2] = 14 more codes.
    b[dht + 4 + 2] = 14;
    const Status st = decode(b, 8, 6, 2, &out);
    CHECK(st.code == StatusCode::kInvalidInput);
    CHECK(st.detail ==
          "f: JPEG Lossless: DHT table 0 overflows: 3 codes do not fit in lengths up "
          "to 1 bits");
  }
  {  // All-ones codes are forbidden too: two 1-bit codes.
    std::vector<uint8_t> b = good;
    const size_t dht = find(b, 0xC4);
    b[dht + 4 + 5] = 0, b[dht + 4 + 1] = 2, b[dht + 4 + 16] = 15;
    const Status st = decode(b, 8, 6, 2, &out);
    CHECK(contains(st.detail, "DHT table 0 overflows"));
  }
  {  // A table declaring more values than its segment holds.
    std::vector<uint8_t> b = good;
    b[find(b, 0xC4) + 4 + 5] = 200;
    const Status st = decode(b, 8, 6, 2, &out);
    CHECK(st.detail ==
          "f: JPEG Lossless: DHT table 0 declares 200 codes, segment has 17 bytes left");
  }
  {  // Entropy-coded data cut short.
    std::vector<uint8_t> b(good.begin(), good.begin() + long(find(good, 0xDA) + 14));
    const Status st = decode(b, 8, 6, 2, &out);
    CHECK(st.code == StatusCode::kInvalidInput);
    CHECK(contains(st.detail, "f: JPEG Lossless: "));
    CHECK((contains(st.detail, "truncated") || contains(st.detail, "RST")));
  }
  {  // A restart marker out of sequence.
    std::vector<uint8_t> b = good;
    b[find(b, 0xD0) + 1] = 0xD3;
    const Status st = decode(b, 8, 6, 2, &out);
    CHECK(contains(st.detail, "expected RST0 marker, found FFD3"));
  }
  {  // The frame is not the image DICOM describes (it would write outside the slice).
    const Status st = decode(good, 9, 6, 2, &out);
    CHECK(st.detail == "f: JPEG Lossless: frame is 8x6, the image is 9x6");
    const Status st2 = decode(good, 8, 6, 1, &out);
    CHECK(st2.detail == "f: JPEG Lossless: sample precision 12 exceeds 8 bits allocated");
  }
  {  // A predictor outside 1..7, a point transform >= precision, a lossy frame type.
    std::vector<uint8_t> b = good;
    const size_t sos = find(b, 0xDA);
    b[sos + 7] = 0;
    CHECK(decode(b, 8, 6, 2, &out).detail ==
          "f: JPEG Lossless: predictor selection value Ss = 0 (1..7)");
    b = good;
    b[sos + 9] = 12;
    CHECK(decode(b, 8, 6, 2, &out).detail ==
          "f: JPEG Lossless: point transform Pt = 12 with precision 12");
    b = good;
    b[find(b, 0xC3) + 1] = 0xC0;
    const Status st = decode(b, 8, 6, 2, &out);
    CHECK(st.code == StatusCode::kUnsupported);
    CHECK(contains(st.detail, "frame type SOF0 (FFC0); only SOF3"));
  }
  {  // A marker length past the end, and no SOI at all.
    std::vector<uint8_t> b(good.begin(), good.begin() + 30);
    CHECK(contains(decode(b, 8, 6, 2, &out).detail, "runs past the end"));
    const std::vector<uint8_t> junk = {0x00, 0x01, 0x02, 0x03};
    CHECK(decode(junk, 8, 6, 2, &out).detail ==
          "f: JPEG Lossless: no SOI marker (FFD8) at the start");
  }
}

TEST_CASE("RLE decodes 8, 16 and 32-bit frames, with and without segment padding") {
  uint64_t seed = 5;
  for (unsigned bps : {1u, 2u, 4u})
    for (bool pad : {false, true})
      for (uint32_t rows : {1u, 3u, 7u}) {
        const uint32_t cols = 5;
        Lcg g{++seed};
        std::vector<uint8_t> px(size_t(rows) * cols * bps);
        for (size_t i = 0; i < px.size(); ++i) px[i] = uint8_t(i % 7 < 4 ? 9 : g.next());
        const std::vector<uint8_t> frame = rle_frame(px, bps, pad);
        std::vector<uint8_t> out(px.size(), 0xCD);
        const Status st = dd::rle_decode_frame(frame.data(), frame.size(), rows, cols, bps,
                                               out.data(), out.size(), "f");
        CAPTURE(bps);
        CAPTURE(pad);
        CAPTURE(rows);
        REQUIRE_MESSAGE(st.ok(), st.detail);
        CHECK(out == px);
      }
}

TEST_CASE("hostile RLE frames are refused with the segment named") {
  std::vector<uint8_t> px(4 * 4 * 2);
  for (size_t i = 0; i < px.size(); ++i) px[i] = uint8_t(i * 3);
  const std::vector<uint8_t> good = rle_frame(px, 2, false);
  std::vector<uint8_t> out(px.size());
  const auto run = [&](const std::vector<uint8_t>& f) {
    return dd::rle_decode_frame(f.data(), f.size(), 4, 4, 2, out.data(), out.size(), "f");
  };
  REQUIRE(run(good).ok());
  {  // A segment longer than the frame: a replicate run of 128 into a 16-byte plane.
    std::vector<uint8_t> f(64, 0);
    f[0] = 2, f[4] = 64, f[8] = 66;
    f.push_back(uint8_t(int8_t(-127))), f.push_back(7);
    f.push_back(uint8_t(int8_t(-15))), f.push_back(1);
    const Status st = run(f);
    CHECK(st.code == StatusCode::kInvalidInput);
    CHECK(st.detail ==
          "f: RLE: segment 1 decodes to more than 16 bytes (4x4): a run of 128 at byte 0");
  }
  {  // A segment that ends early.
    std::vector<uint8_t> f(64, 0);
    f[0] = 2, f[4] = 64, f[8] = 66;
    f.push_back(uint8_t(int8_t(-14))), f.push_back(7);  // 15 bytes
    f.push_back(uint8_t(int8_t(-15))), f.push_back(1);
    CHECK(run(f).detail == "f: RLE: segment 1 decodes to 15 bytes, the frame needs 16 (4x4)");
  }
  {  // Offsets outside the fragment, a wrong segment count, a literal past the segment end.
    std::vector<uint8_t> f = good;
    f[8] = 0xFF, f[9] = 0xFF;
    CHECK(contains(run(f).detail, "f: RLE: segment 1 offsets 64..65535 outside the"));
    f = good;
    f[0] = 1;
    CHECK(run(f).detail == "f: RLE: header declares 1 segments, 16-bit samples need 2");
    f = good;
    f[0] = 6;
    CHECK(run(f).code == StatusCode::kUnsupported);
    f = good;
    f.resize(64 + 3);
    f[8] = 66, f[9] = 0;
    f[64] = 100;  // a literal of 101 bytes in a 2-byte segment
    CHECK(run(f).detail == "f: RLE: segment 1 literal run of 101 bytes runs past the segment end");
    const std::vector<uint8_t> tiny(10, 0);
    CHECK(run(tiny).detail == "f: RLE: fragment of 10 bytes has no 64-byte header");
  }
}
