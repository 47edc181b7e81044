// Private helpers for the text headers of MetaImage and NRRD: strict number parsing (the whole
// token must be consumed, floats must be finite) and small string utilities.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "airtree/status.h"

namespace airtree::io::detail {

std::string trim(const std::string& s);
std::string to_lower(std::string s);
bool iequals(const std::string& a, const std::string& b);
bool ends_with_ci(const std::string& s, const std::string& suffix);
// Splits on blanks (space, tab); empty tokens are dropped.
std::vector<std::string> split_blanks(const std::string& s);
// Whole-token parses. parse_double accepts only finite values.
bool parse_int64(const std::string& s, int64_t* out);
bool parse_double(const std::string& s, double* out);
// Parses exactly n blank-separated finite doubles.
bool parse_doubles(const std::string& s, size_t n, double* out);
// Directory part of a path including the trailing '/', or "" when there is none.
std::string dir_of(const std::string& path);
// Quotes a header value for an error message, cut to a readable length; control characters
// and bytes >= 0x80 are written as \xNN so that the message stays one line of plain ASCII.
std::string quote(const std::string& s);
// Escapes control characters and bytes >= 0x80 as \xNN (no cut, no quotes).
std::string escape_bytes(const std::string& s);

// Text headers (MetaImage, NRRD): no line may be longer than this, so a hostile header cannot
// make a reader copy megabytes per line (the headers themselves are bounded to 1 MiB).
constexpr size_t kMaxHeaderLineBytes = size_t(1) << 16;
// The header line that starts at pos: *end = the index of its '\n', or n when the bytes end
// first. Looks at no more than kMaxHeaderLineBytes + 1 bytes. Returns kOk or kInvalidInput
// "CTX: header line N is longer than 65536 bytes".
Status next_header_line(const unsigned char* data, size_t n, size_t pos, const std::string& ctx,
                        int64_t line_no, size_t* end);

// Overflow-checked size arithmetic (STYLE.md "Reading hostile files" rule 4).
inline bool mul_overflows(uint64_t a, uint64_t b, uint64_t* out) {
  return __builtin_mul_overflow(a, b, out);
}
inline bool add_overflows(uint64_t a, uint64_t b, uint64_t* out) {
  return __builtin_add_overflow(a, b, out);
}

}  // namespace airtree::io::detail
