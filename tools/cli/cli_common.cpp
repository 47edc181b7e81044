#include <sys/resource.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "cli.h"

namespace airtree::cli {

int exit_code_for(const Status& s) {
  switch (s.code) {
    case StatusCode::kOk: return kExitOk;
    case StatusCode::kInvalidArgument: return kExitUsage;
    case StatusCode::kIoError:
    case StatusCode::kInvalidInput:
    case StatusCode::kUnsupported: return kExitBadInput;
    case StatusCode::kNoAirway: return kExitNoAirway;
    case StatusCode::kLimitExceeded: return kExitLimit;
    case StatusCode::kCancelled:
    case StatusCode::kInternal: return kExitFailure;
  }
  return kExitFailure;
}

int fail(const Status& s) {
  std::fprintf(stderr, "airtree: %s\n", s.detail.empty() ? status_code_name(s.code) : s.detail.c_str());
  return exit_code_for(s);
}

int fail_output(const Status& s) {
  fail(s);
  return s.code == StatusCode::kLimitExceeded ? kExitLimit : kExitFailure;
}

int usage_error(const std::string& message) {
  std::fprintf(stderr, "airtree: %s\n(run 'airtree help' for usage)\n", message.c_str());
  return kExitUsage;
}

Args::Args(int argc, char** argv, int first) {
  for (int i = first; i < argc; ++i) args_.emplace_back(argv[i]);
  used_.assign(args_.size(), false);
}

bool Args::take(const std::string& name, std::string* value) {
  for (size_t i = 0; i < args_.size(); ++i) {
    if (used_[i]) continue;
    if (args_[i] == name) {
      if (i + 1 >= args_.size()) {
        error_ = name + " needs a value";
        used_[i] = true;
        return false;
      }
      used_[i] = used_[i + 1] = true;
      *value = args_[i + 1];
      return true;
    }
    if (args_[i].rfind(name + "=", 0) == 0) {
      used_[i] = true;
      *value = args_[i].substr(name.size() + 1);
      return true;
    }
  }
  return false;
}

std::vector<std::string> Args::take_all(const std::string& name) {
  std::vector<std::string> out;
  std::string v;
  while (take(name, &v)) out.push_back(v);
  return out;
}

bool Args::flag(const std::string& name) {
  for (size_t i = 0; i < args_.size(); ++i)
    if (!used_[i] && args_[i] == name) {
      used_[i] = true;
      return true;
    }
  return false;
}

bool Args::positionals(std::vector<std::string>* out, std::string* error) {
  if (!error_.empty()) {
    *error = error_;
    return false;
  }
  for (size_t i = 0; i < args_.size(); ++i) {
    if (used_[i]) continue;
    if (args_[i].size() > 1 && args_[i][0] == '-') {
      *error = "unknown option " + args_[i];
      return false;
    }
    out->push_back(args_[i]);
  }
  return true;
}

bool parse_int(const std::string& s, int64_t lo, int64_t hi, int64_t* out) {
  if (s.empty()) return false;
  char* end = nullptr;
  errno = 0;
  long long v = std::strtoll(s.c_str(), &end, 10);
  if (errno != 0 || *end != '\0' || v < lo || v > hi) return false;
  *out = v;
  return true;
}

bool parse_double(const std::string& s, double* out) {
  if (s.empty()) return false;
  char* end = nullptr;
  double v = std::strtod(s.c_str(), &end);
  if (*end != '\0' || !std::isfinite(v)) return false;
  *out = v;
  return true;
}

bool parse_triple(const std::string& s, double out[3]) {
  size_t a = s.find(','), b = a == std::string::npos ? a : s.find(',', a + 1);
  if (a == std::string::npos || b == std::string::npos || s.find(',', b + 1) != std::string::npos) return false;
  return parse_double(s.substr(0, a), &out[0]) && parse_double(s.substr(a + 1, b - a - 1), &out[1]) &&
         parse_double(s.substr(b + 1), &out[2]);
}

ProgressDisplay::ProgressDisplay(bool quiet) : quiet_(quiet), tty_(::isatty(2) != 0) {}

ProgressDisplay::~ProgressDisplay() {
  if (bar_open_) std::fputc('\n', stderr);
}

Progress ProgressDisplay::progress() {
  Progress p;
  p.fn = &ProgressDisplay::callback;
  p.user = this;
  return p;
}

bool ProgressDisplay::callback(void* user, Stage stage, uint64_t done, uint64_t total) {
  auto* self = static_cast<ProgressDisplay*>(user);
  if (self->quiet_) return true;
  const int percent = total == 0 ? 100 : int(std::min<uint64_t>(100, done * 100 / total));
  if (self->tty_) {
    if (int(stage) != self->last_stage_ || percent != self->last_percent_) {
      const int width = 30, filled = percent * width / 100;
      std::fprintf(stderr, "\r%-12s [%.*s%*s] %3d%%", stage_name(stage), filled,
                   "##############################", width - filled, "", percent);
      std::fflush(stderr);
      self->bar_open_ = true;
    }
  } else if (int(stage) != self->last_stage_) {
    std::fprintf(stderr, "%s ...\n", stage_name(stage));
  }
  self->last_stage_ = int(stage);
  self->last_percent_ = percent;
  return true;
}

void ProgressDisplay::stage_done(Stage stage, double seconds, const std::string& note) {
  if (quiet_) return;
  if (bar_open_) {
    std::fputs("\r\033[K", stderr);
    bar_open_ = false;
  }
  std::fprintf(stderr, "%-12s %7.2f s  %s\n", stage_name(stage), seconds, note.c_str());
  last_stage_ = -1;
}

void ProgressDisplay::message(const std::string& line) {
  if (quiet_) return;
  if (bar_open_) {
    std::fputs("\r\033[K", stderr);
    bar_open_ = false;
  }
  std::fprintf(stderr, "%s\n", line.c_str());
}

uint64_t peak_rss_bytes() {
  struct rusage ru;
  if (::getrusage(RUSAGE_SELF, &ru) != 0) return 0;
  return uint64_t(ru.ru_maxrss) * 1024;  // Linux reports kilobytes
}

double now_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace airtree::cli
