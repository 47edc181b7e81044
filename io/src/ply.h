// Private: the one PLY module (binary little endian) shared by the mesh and the point-set io:
// the header parser, the scalar types, and the writing helpers.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "airtree/status.h"

namespace airtree::io::detail::ply {

enum class Type { kI8, kU8, kI16, kU16, kI32, kU32, kF32, kF64, kBad };

Type parse_type(const std::string& s);  // "char"/"int8" ... "double"/"float64"; kBad otherwise
size_t type_size(Type t);               // 0 for kBad
const char* type_name(Type t);
double load(const unsigned char* p, Type t);  // one little-endian scalar

struct Property {
  std::string name;
  Type type = Type::kBad;  // scalar type; for a list, the item type
  bool is_list = false;
  Type count_type = Type::kBad;  // lists only
  size_t offset = 0;             // within a fixed-size record (scalars of a list-free element)
};

struct Element {
  std::string name;
  uint64_t count = 0;
  std::vector<Property> properties;
  size_t stride = 0;  // bytes of the scalar properties (the record size when !has_list)
  bool has_list = false;
  const Property* find(const std::string& property_name) const;
};

struct Header {
  std::string format;  // "binary_little_endian"
  std::vector<Element> elements;
  size_t body = 0;  // offset of the first byte after "end_header\n"
};

constexpr size_t kMaxHeaderBytes = 65536;
constexpr size_t kMaxStride = 4096;

// Parses the header of a PLY file held in [data, data+size), bounded to its first
// kMaxHeaderBytes. Safe on untrusted bytes. Errors, all "NAME: ply: ...": kInvalidInput (bad
// magic, malformed line, unknown keyword or type, property before any element, no end_header,
// no format line, records wider than kMaxStride), kUnsupported (ascii or big-endian format).
// Bytes from the file are escaped in messages.
Status parse_header(const unsigned char* data, size_t size, const std::string& name, Header* out);

// Header text: "ply", the binary little-endian format line, one "comment" line per entry of
// comments, then the elements with their properties, and "end_header".
std::string write_header(const std::vector<std::string>& comments,
                         const std::vector<Element>& elements);

inline void put_u32(unsigned char* p, uint32_t v) noexcept {
  p[0] = uint8_t(v), p[1] = uint8_t(v >> 8), p[2] = uint8_t(v >> 16), p[3] = uint8_t(v >> 24);
}
inline void put_f32(unsigned char* p, float f) noexcept {
  uint32_t v;
  std::memcpy(&v, &f, 4);
  put_u32(p, v);
}
inline uint32_t get_u32(const unsigned char* p) noexcept {
  return uint32_t(p[0]) | uint32_t(p[1]) << 8 | uint32_t(p[2]) << 16 | uint32_t(p[3]) << 24;
}
inline float get_f32(const unsigned char* p) noexcept {
  const uint32_t v = get_u32(p);
  float f;
  std::memcpy(&f, &v, 4);
  return f;
}

}  // namespace airtree::io::detail::ply
