// Helpers for the reader tests: build files byte by byte (independently of airtree's writers),
// gzip/zlib them, write them to temporary files, and sum a volume through its view.
#pragma once

#include <zlib.h>

#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "airtree/io/volume_file.h"

namespace io_test {

using Bytes = std::vector<unsigned char>;

inline void write_file(const std::string& path, const Bytes& b) {
  FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) return;
  if (!b.empty()) std::fwrite(b.data(), 1, b.size(), f);
  std::fclose(f);
}
inline void write_text(const std::string& path, const std::string& s) {
  write_file(path, Bytes(s.begin(), s.end()));
}
inline Bytes read_file(const std::string& path) {
  Bytes b;
  FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return b;
  unsigned char buf[65536];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) b.insert(b.end(), buf, buf + n);
  std::fclose(f);
  return b;
}
inline bool file_exists(const std::string& path) {
  FILE* f = std::fopen(path.c_str(), "rb");
  if (f) std::fclose(f);
  return f != nullptr;
}

// window_bits 15 + 16 = gzip, 15 = zlib.
inline Bytes deflate_bytes(const Bytes& in, int window_bits) {
  z_stream zs{};
  deflateInit2(&zs, 6, Z_DEFLATED, window_bits, 8, Z_DEFAULT_STRATEGY);
  Bytes out(deflateBound(&zs, uLong(in.size())) + 64);
  zs.next_in = const_cast<Bytef*>(in.data());
  zs.avail_in = uInt(in.size());
  zs.next_out = out.data();
  zs.avail_out = uInt(out.size());
  deflate(&zs, Z_FINISH);
  out.resize(zs.total_out);
  deflateEnd(&zs);
  return out;
}
inline Bytes gzip_bytes(const Bytes& in) { return deflate_bytes(in, 15 + 16); }
inline Bytes zlib_bytes(const Bytes& in) { return deflate_bytes(in, 15); }

inline Bytes concat(Bytes a, const Bytes& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}
inline Bytes text_bytes(const std::string& s) { return Bytes(s.begin(), s.end()); }

// A NIfTI-1 header built field by field at the offsets of nifti1.h, in either byte order.
struct NiftiHeader {
  Bytes h = Bytes(352, 0);
  bool big = false;
  void put(size_t off, const void* v, size_t n) {
    unsigned char b[8];
    std::memcpy(b, v, n);
    for (size_t i = 0; i < n; ++i) h[off + i] = big ? b[n - 1 - i] : b[i];
  }
  void i16(size_t off, int16_t v) { put(off, &v, 2); }
  void i32(size_t off, int32_t v) { put(off, &v, 4); }
  void f32(size_t off, float v) { put(off, &v, 4); }
  void dims(int d0, int d1, int d2, int d3, int d4 = 1) {
    i16(40, int16_t(d4 > 1 ? 4 : d0));
    i16(42, int16_t(d1));
    i16(44, int16_t(d2));
    i16(46, int16_t(d3));
    i16(48, int16_t(d4));
    for (size_t k = 5; k <= 7; ++k) i16(40 + 2 * k, 1);
  }
  // A valid little- or big-endian single-file header: pixdim 1, vox_offset 352, no transform.
  static NiftiHeader basic(int nx, int ny, int nz, int datatype, int bitpix,
                           bool big_endian = false) {
    NiftiHeader n;
    n.big = big_endian;
    n.i32(0, 348);
    n.dims(3, nx, ny, nz);
    n.i16(70, int16_t(datatype));
    n.i16(72, int16_t(bitpix));
    for (size_t k = 0; k < 8; ++k) n.f32(76 + 4 * k, 1.0f);
    n.f32(108, 352.0f);
    std::memcpy(n.h.data() + 344, "n+1\0", 4);
    return n;
  }
  void srow(int r, float a, float b, float c, float d) {
    f32(280 + 16 * size_t(r), a);
    f32(284 + 16 * size_t(r), b);
    f32(288 + 16 * size_t(r), c);
    f32(292 + 16 * size_t(r), d);
  }
};

// Sum and count of value() over all voxels, read row by row through the view.
inline double sum_volume(const airtree::VolumeView& v) {
  std::vector<float> row(size_t(v.geometry.dims[0]));
  double s = 0;
  for (int64_t k = 0; k < v.geometry.dims[2]; ++k)
    for (int64_t j = 0; j < v.geometry.dims[1]; ++j) {
      v.read_row(j, k, row.data());
      for (float x : row) s += double(x);
    }
  return s;
}

}  // namespace io_test
