#include "text_header.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>

namespace airtree::io::detail {

std::string trim(const std::string& s) {
  size_t b = 0, e = s.size();
  while (b < e && (s[b] == ' ' || s[b] == '\t' || s[b] == '\r' || s[b] == '\n')) ++b;
  while (e > b && (s[e - 1] == ' ' || s[e - 1] == '\t' || s[e - 1] == '\r' || s[e - 1] == '\n'))
    --e;
  return s.substr(b, e - b);
}

std::string to_lower(std::string s) {
  for (char& c : s)
    if (c >= 'A' && c <= 'Z') c = char(c - 'A' + 'a');
  return s;
}

bool iequals(const std::string& a, const std::string& b) { return to_lower(a) == to_lower(b); }

bool ends_with_ci(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && iequals(s.substr(s.size() - suffix.size()), suffix);
}

std::vector<std::string> split_blanks(const std::string& s) {
  std::vector<std::string> out;
  size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && (s[i] == ' ' || s[i] == '\t' || s[i] == '\r')) ++i;
    size_t j = i;
    while (j < s.size() && s[j] != ' ' && s[j] != '\t' && s[j] != '\r') ++j;
    if (j > i) out.push_back(s.substr(i, j - i));
    i = j;
  }
  return out;
}

bool parse_int64(const std::string& s0, int64_t* out) {
  const std::string s = trim(s0);
  if (s.empty() || s.size() > 40) return false;
  errno = 0;
  char* end = nullptr;
  long long v = std::strtoll(s.c_str(), &end, 10);
  if (errno != 0 || end == s.c_str() || *end != '\0') return false;
  *out = int64_t(v);
  return true;
}

bool parse_double(const std::string& s0, double* out) {
  const std::string s = trim(s0);
  if (s.empty() || s.size() > 64) return false;
  char* end = nullptr;
  double v = std::strtod(s.c_str(), &end);
  if (end == s.c_str() || *end != '\0' || !std::isfinite(v)) return false;
  *out = v;
  return true;
}

bool parse_doubles(const std::string& s, size_t n, double* out) {
  const std::vector<std::string> t = split_blanks(s);
  if (t.size() != n) return false;
  for (size_t i = 0; i < n; ++i)
    if (!parse_double(t[i], &out[i])) return false;
  return true;
}

std::string dir_of(const std::string& path) {
  const size_t p = path.rfind('/');
  return p == std::string::npos ? std::string() : path.substr(0, p + 1);
}

namespace {
void append_escaped(std::string* out, unsigned char c) {
  static const char kHex[] = "0123456789abcdef";
  if (c < 32 || c >= 127) {
    out->append("\\x");
    out->push_back(kHex[c >> 4]);
    out->push_back(kHex[c & 15]);
  } else {
    out->push_back(char(c));
  }
}
}  // namespace

std::string quote(const std::string& s) {
  std::string out = "'";
  const size_t n = s.size() < 60 ? s.size() : 60;
  for (size_t i = 0; i < n; ++i) append_escaped(&out, static_cast<unsigned char>(s[i]));
  if (s.size() > n) out += "...";
  return out + "'";
}

std::string escape_bytes(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (char c : s) append_escaped(&out, static_cast<unsigned char>(c));
  return out;
}

Status next_header_line(const unsigned char* data, size_t n, size_t pos, const std::string& ctx,
                        int64_t line_no, size_t* end) {
  const size_t window = n - pos < kMaxHeaderLineBytes + 1 ? n - pos : kMaxHeaderLineBytes + 1;
  const void* nl = std::memchr(data + pos, '\n', window);
  AIRTREE_FAIL_IF(nl == nullptr && window > kMaxHeaderLineBytes, StatusCode::kInvalidInput,
                  ctx + ": header line " + std::to_string(line_no) + " is longer than " +
                      std::to_string(kMaxHeaderLineBytes) + " bytes");
  *end = nl ? size_t(static_cast<const unsigned char*>(nl) - data) : n;
  return Status::Ok();
}

}  // namespace airtree::io::detail
