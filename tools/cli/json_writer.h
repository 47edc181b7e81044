// A minimal streaming JSON writer for reports (tools only): correct escaping, no trailing commas,
// non-finite numbers written as null.
#pragma once

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

namespace airtree::cli {

class JsonWriter {
 public:
  std::string str() const { return out_; }

  JsonWriter& begin_object() {
    value_prefix();
    out_ += '{';
    stack_.push_back(true);
    return *this;
  }
  JsonWriter& end_object() {
    close('}');
    return *this;
  }
  JsonWriter& begin_array() {
    value_prefix();
    out_ += '[';
    stack_.push_back(true);
    return *this;
  }
  JsonWriter& end_array() {
    close(']');
    return *this;
  }
  JsonWriter& key(const std::string& k) {
    comma();
    newline();
    string_literal(k);
    out_ += ": ";
    after_key_ = true;
    return *this;
  }
  JsonWriter& value(const std::string& s) {
    value_prefix();
    string_literal(s);
    return *this;
  }
  JsonWriter& value(const char* s) { return value(std::string(s)); }
  JsonWriter& value(bool b) {
    value_prefix();
    out_ += b ? "true" : "false";
    return *this;
  }
  JsonWriter& value(double d) {
    value_prefix();
    if (!std::isfinite(d)) {
      out_ += "null";
    } else {
      char buf[64];
      std::snprintf(buf, sizeof buf, "%.10g", d + 0.0);  // + 0.0: no "-0"
      out_ += buf;
    }
    return *this;
  }
  JsonWriter& value(int v) { return integer(int64_t(v)); }
  JsonWriter& value(int64_t v) { return integer(v); }
  JsonWriter& value(uint64_t v) {
    value_prefix();
    out_ += std::to_string(v);
    return *this;
  }
  JsonWriter& value(unsigned long long v) { return value(uint64_t(v)); }
  template <typename T>
  JsonWriter& array(const T* v, size_t n) {
    begin_array();
    inline_ = true;
    for (size_t i = 0; i < n; ++i) value(v[i]);
    inline_ = false;
    return end_array_inline();
  }
  JsonWriter& null() {
    value_prefix();
    out_ += "null";
    return *this;
  }

 private:
  std::string out_;
  std::vector<bool> stack_;  // true = container is still empty
  bool after_key_ = false;
  bool inline_ = false;

  JsonWriter& integer(int64_t v) {
    value_prefix();
    out_ += std::to_string(v);
    return *this;
  }
  void comma() {
    if (!stack_.empty()) {
      if (!stack_.back()) out_ += ',';
      stack_.back() = false;
    }
  }
  void newline() {
    if (inline_) {
      out_ += ' ';
      return;
    }
    out_ += '\n';
    out_.append(stack_.size() * 2, ' ');
  }
  void value_prefix() {
    if (after_key_) {
      after_key_ = false;
      return;
    }
    if (!stack_.empty()) {
      comma();
      newline();
    }
  }
  void close(char c) {
    const bool empty = stack_.back();
    stack_.pop_back();
    if (!empty) newline();
    out_ += c;
    if (stack_.empty()) out_ += '\n';
  }
  JsonWriter& end_array_inline() {
    stack_.pop_back();
    out_ += " ]";
    if (stack_.empty()) out_ += '\n';
    return *this;
  }
  void string_literal(const std::string& s) {
    out_ += '"';
    for (unsigned char c : s) {
      switch (c) {
        case '"':
          out_ += "\\\"";
          break;
        case '\\':
          out_ += "\\\\";
          break;
        case '\n':
          out_ += "\\n";
          break;
        case '\r':
          out_ += "\\r";
          break;
        case '\t':
          out_ += "\\t";
          break;
        default:
          if (c < 0x20) {
            char buf[8];
            std::snprintf(buf, sizeof buf, "\\u%04x", c);
            out_ += buf;
          } else {
            out_ += char(c);
          }
      }
    }
    out_ += '"';
  }
};

}  // namespace airtree::cli
