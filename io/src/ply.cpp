#include "ply.h"

#include "text_header.h"

namespace airtree::io::detail::ply {

Type parse_type(const std::string& s) {
  if (s == "char" || s == "int8") return Type::kI8;
  if (s == "uchar" || s == "uint8") return Type::kU8;
  if (s == "short" || s == "int16") return Type::kI16;
  if (s == "ushort" || s == "uint16") return Type::kU16;
  if (s == "int" || s == "int32") return Type::kI32;
  if (s == "uint" || s == "uint32") return Type::kU32;
  if (s == "float" || s == "float32") return Type::kF32;
  if (s == "double" || s == "float64") return Type::kF64;
  return Type::kBad;
}

size_t type_size(Type t) {
  switch (t) {
    case Type::kI8:
    case Type::kU8:
      return 1;
    case Type::kI16:
    case Type::kU16:
      return 2;
    case Type::kI32:
    case Type::kU32:
    case Type::kF32:
      return 4;
    case Type::kF64:
      return 8;
    case Type::kBad:
      return 0;
  }
  return 0;
}

const char* type_name(Type t) {
  switch (t) {
    case Type::kI8:
      return "char";
    case Type::kU8:
      return "uchar";
    case Type::kI16:
      return "short";
    case Type::kU16:
      return "ushort";
    case Type::kI32:
      return "int";
    case Type::kU32:
      return "uint";
    case Type::kF32:
      return "float";
    case Type::kF64:
      return "double";
    case Type::kBad:
      return "?";
  }
  return "?";
}

double load(const unsigned char* p, Type t) {
  uint64_t v = 0;
  const size_t n = type_size(t);
  for (size_t i = 0; i < n; ++i) v |= uint64_t(p[i]) << (8 * i);
  switch (t) {
    case Type::kI8:
      return double(int8_t(uint8_t(v)));
    case Type::kU8:
      return double(uint8_t(v));
    case Type::kI16:
      return double(int16_t(uint16_t(v)));
    case Type::kU16:
      return double(uint16_t(v));
    case Type::kI32:
      return double(int32_t(uint32_t(v)));
    case Type::kU32:
      return double(uint32_t(v));
    case Type::kF32: {
      const uint32_t u = uint32_t(v);
      float f;
      std::memcpy(&f, &u, 4);
      return f;
    }
    case Type::kF64: {
      double d;
      std::memcpy(&d, &v, 8);
      return d;
    }
    case Type::kBad:
      return 0;
  }
  return 0;
}

const Property* Element::find(const std::string& property_name) const {
  for (const Property& p : properties)
    if (p.name == property_name) return &p;
  return nullptr;
}

namespace {

bool parse_count(const std::string& s, uint64_t* out) {
  if (s.empty() || s.size() > 19) return false;
  uint64_t v = 0;
  for (char c : s) {
    if (c < '0' || c > '9') return false;
    v = v * 10 + uint64_t(c - '0');
  }
  *out = v;
  return true;
}

std::vector<std::string> split_words(const std::string& line) {
  std::vector<std::string> w;
  size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    size_t j = i;
    while (j < line.size() && line[j] != ' ' && line[j] != '\t') ++j;
    if (j > i) w.push_back(line.substr(i, j - i));
    i = j;
  }
  return w;
}

}  // namespace

Status parse_header(const unsigned char* data, size_t size, const std::string& name, Header* out) {
  *out = Header{};
  const std::string pre = name + ": ply: ";
  auto bad = [&](const std::string& what) {
    return Status::Error(StatusCode::kInvalidInput, pre + what);
  };
  auto q = [](const std::string& s) { return quote(s); };
  if (size < 4 || std::memcmp(data, "ply", 3) != 0 || (data[3] != '\n' && data[3] != '\r'))
    return bad("bad magic");
  const size_t limit = size < kMaxHeaderBytes ? size : kMaxHeaderBytes;
  size_t pos = 0;
  bool ended = false;
  for (int line_no = 0; pos < limit; ++line_no) {
    size_t e = pos;
    while (e < limit && data[e] != '\n') ++e;
    if (e >= limit) break;
    std::string line(reinterpret_cast<const char*>(data) + pos, e - pos);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    pos = e + 1;
    if (line_no == 0) continue;  // "ply"
    const std::vector<std::string> w = split_words(line);
    if (w.empty()) continue;
    if (w[0] == "end_header") {
      ended = true;
      break;
    }
    if (w[0] == "comment" || w[0] == "obj_info") continue;
    if (w[0] == "format") {
      if (w.size() != 3) return bad("format: malformed line");
      AIRTREE_FAIL_IF(w[1] == "ascii" || w[1] == "binary_big_endian", StatusCode::kUnsupported,
                      pre + "format " + w[1] + " is not supported");
      if (w[1] != "binary_little_endian") return bad("format: unknown " + q(w[1]));
      out->format = w[1];
    } else if (w[0] == "element") {
      if (w.size() != 3) return bad("element: malformed line");
      Element el;
      el.name = w[1];
      if (!parse_count(w[2], &el.count))
        return bad("element " + q(w[1]) + ": bad count " + q(w[2]));
      out->elements.push_back(el);
    } else if (w[0] == "property") {
      if (out->elements.empty()) return bad("property before any element");
      Element& el = out->elements.back();
      Property p;
      if (w.size() >= 2 && w[1] == "list") {
        if (w.size() != 5) return bad("property list: malformed line");
        p.is_list = true;
        p.count_type = parse_type(w[2]);
        p.type = parse_type(w[3]);
        p.name = w[4];
        if (p.count_type == Type::kBad || p.type == Type::kBad)
          return bad("property list " + q(w[4]) + ": unknown type " +
                     q(p.count_type == Type::kBad ? w[2] : w[3]));
        el.has_list = true;
      } else {
        if (w.size() != 3) return bad("property: malformed line");
        p.type = parse_type(w[1]);
        p.name = w[2];
        if (p.type == Type::kBad) return bad("property " + q(w[2]) + ": unknown type " + q(w[1]));
        p.offset = el.stride;
        el.stride += type_size(p.type);
        if (el.stride > kMaxStride) return bad("element " + q(el.name) + ": too many properties");
      }
      el.properties.push_back(p);
    } else {
      return bad("header: unknown keyword " + q(w[0]));
    }
  }
  if (!ended) return bad("header: no end_header in the first 64 KiB");
  if (out->format.empty()) return bad("format: missing");
  out->body = pos;
  return Status::Ok();
}

std::string write_header(const std::vector<std::string>& comments,
                         const std::vector<Element>& elements) {
  std::string h = "ply\nformat binary_little_endian 1.0\n";
  for (const std::string& c : comments) h += "comment " + c + "\n";
  for (const Element& el : elements) {
    h += "element " + el.name + " " + std::to_string(el.count) + "\n";
    for (const Property& p : el.properties) {
      if (p.is_list)
        h += std::string("property list ") + type_name(p.count_type) + " " + type_name(p.type) +
             " " + p.name + "\n";
      else
        h += std::string("property ") + type_name(p.type) + " " + p.name + "\n";
    }
  }
  return h + "end_header\n";
}

}  // namespace airtree::io::detail::ply
