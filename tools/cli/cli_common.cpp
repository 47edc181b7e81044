#include <dirent.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <climits>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>

#include "airtree/io/atomic_file.h"
#include "cli.h"

namespace airtree::cli {

int exit_code_for(const Status& s) {
  switch (s.code) {
    case StatusCode::kOk:
      return kExitOk;
    case StatusCode::kInvalidArgument:
      return kExitUsage;
    case StatusCode::kIoError:
    case StatusCode::kInvalidInput:
    case StatusCode::kUnsupported:
      return kExitBadInput;
    case StatusCode::kNoAirway:
      return kExitNoAirway;
    case StatusCode::kLimitExceeded:
      return kExitLimit;
    case StatusCode::kCancelled:
    case StatusCode::kInternal:
      return kExitFailure;
  }
  return kExitFailure;
}

int fail(const Status& s) {
  const std::string d =
      s.detail.empty() ? std::string(status_code_name(s.code)) : printable(s.detail);
  std::fprintf(stderr, "airtree: %s\n", d.c_str());
  return exit_code_for(s);
}

int fail_output(const Status& s) {
  fail(s);
  return s.code == StatusCode::kLimitExceeded ? kExitLimit : kExitFailure;
}

int usage_error(const std::string& message) {
  std::fprintf(stderr, "airtree: %s (run 'airtree help' for usage)\n", printable(message).c_str());
  return kExitUsage;
}

std::string printable(const std::string& s) {
  static const char kHex[] = "0123456789abcdef";
  std::string out;
  out.reserve(s.size());
  auto escape = [&](unsigned char c) {
    out += "\\x";
    out += kHex[c >> 4];
    out += kHex[c & 15];
  };
  const auto* p = reinterpret_cast<const unsigned char*>(s.data());
  const size_t n = s.size();
  for (size_t i = 0; i < n;) {
    const unsigned char c = p[i];
    if (c >= 0x20 && c < 0x7f) {
      out += char(c);
      ++i;
      continue;
    }
    // A well-formed UTF-8 sequence of 2-4 bytes (no overlong forms, no surrogates, no C1
    // controls U+0080..U+009F, which some terminals obey) passes; everything else is escaped.
    size_t len = c >= 0xc2 && c <= 0xdf   ? 2
                 : c >= 0xe0 && c <= 0xef ? 3
                 : c >= 0xf0 && c <= 0xf4 ? 4
                                          : 0;
    bool ok = len > 0 && i + len <= n;
    for (size_t k = 1; ok && k < len; ++k) ok = (p[i + k] & 0xc0) == 0x80;
    if (ok && len == 2 && c == 0xc2 && p[i + 1] < 0xa0) ok = false;   // C1 controls
    if (ok && len == 3 && c == 0xe0 && p[i + 1] < 0xa0) ok = false;   // overlong
    if (ok && len == 3 && c == 0xed && p[i + 1] >= 0xa0) ok = false;  // surrogates
    if (ok && len == 4 && c == 0xf0 && p[i + 1] < 0x90) ok = false;   // overlong
    if (ok && len == 4 && c == 0xf4 && p[i + 1] >= 0x90) ok = false;  // > U+10FFFF
    if (ok) {
      out.append(s, i, len);
      i += len;
    } else {
      escape(c);
      ++i;
    }
  }
  return out;
}

namespace {
extern "C" void on_fatal_signal(int sig) {
  // Async-signal-safe only: unlink(2) over fixed arrays, then _exit(2).
  io::remove_temporaries_signal_safe();
  io::remove_paths_signal_safe();
  ::_exit(128 + sig);
}
}  // namespace

void install_signal_cleanup() {
  for (int sig : {SIGINT, SIGTERM, SIGHUP}) {
    struct sigaction old {};
    if (::sigaction(sig, nullptr, &old) == 0 && old.sa_handler == SIG_IGN) continue;  // e.g. nohup
    struct sigaction sa {};
    sa.sa_handler = on_fatal_signal;
    sigemptyset(&sa.sa_mask);
    sigaddset(&sa.sa_mask, SIGINT);
    sigaddset(&sa.sa_mask, SIGTERM);
    sigaddset(&sa.sa_mask, SIGHUP);
    ::sigaction(sig, &sa, nullptr);
  }
}

namespace {

struct Identity {
  bool exists = false;
  dev_t dev = 0;
  ino_t ino = 0;
  std::string resolved;  // for a file not yet created
};

Identity identify(const std::string& path) {
  Identity id;
  struct stat st;
  if (::stat(path.c_str(), &st) == 0) {
    id.exists = true;
    id.dev = st.st_dev;
    id.ino = st.st_ino;
    return id;
  }
  const size_t slash = path.rfind('/');
  const std::string dir = slash == std::string::npos ? "."
                          : slash == 0               ? "/"
                                                     : path.substr(0, slash);
  const std::string base = slash == std::string::npos ? path : path.substr(slash + 1);
  char buf[PATH_MAX];
  id.resolved = ::realpath(dir.c_str(), buf) ? std::string(buf) + "/" + base : path;
  return id;
}

bool same(const Identity& a, const Identity& b) {
  if (a.exists != b.exists) return false;
  return a.exists ? a.dev == b.dev && a.ino == b.ino : a.resolved == b.resolved;
}

}  // namespace

std::string output_collision(const std::vector<NamedPath>& inputs,
                             const std::vector<NamedPath>& outputs) {
  std::vector<std::pair<const NamedPath*, Identity>> in;
  std::vector<NamedPath> listed;  // the files of a directory input
  for (const NamedPath& p : inputs) {
    struct stat st;
    if (::stat(p.second.c_str(), &st) == 0 && S_ISDIR(st.st_mode)) {
      if (DIR* d = ::opendir(p.second.c_str())) {
        while (const dirent* e = ::readdir(d)) {
          const std::string name = e->d_name;
          if (name == "." || name == "..") continue;
          listed.push_back({p.first, p.second + "/" + name});
        }
        ::closedir(d);
      }
    } else {
      in.push_back({&p, identify(p.second)});
    }
  }
  for (const NamedPath& p : listed) in.push_back({&p, identify(p.second)});
  std::vector<Identity> out;
  for (size_t i = 0; i < outputs.size(); ++i) {
    const Identity id = identify(outputs[i].second);
    for (const auto& [name, other] : in)
      if (same(id, other))
        return outputs[i].first + " '" + outputs[i].second + "' is the " + name->first + " file '" +
               name->second + "': refusing to overwrite it";
    for (size_t j = 0; j < out.size(); ++j)
      if (same(id, out[j]))
        return outputs[j].first + " '" + outputs[j].second + "' and " + outputs[i].first + " '" +
               outputs[i].second + "' are the same file";
    out.push_back(id);
  }
  return std::string();
}

OutputSet::~OutputSet() {
  for (int h : handles_) io::remove_cleanup_path(h);
}

void OutputSet::add(const std::string& path) {
  paths_.push_back(path);
  handles_.push_back(io::add_cleanup_path(path));
}

void OutputSet::discard() {
  for (int h : handles_) io::remove_cleanup_path(h);
  handles_.clear();
  for (const std::string& p : paths_) ::unlink(p.c_str());
  paths_.clear();
}

bool parse_input_options(Args& a, InputOptions* o, std::string* error) {
  o->allow_external_data = a.flag("--allow-external-data");
  std::string v;
  if (a.take("--memory-mb", &v)) {
    int64_t n = 0;
    if (!parse_int(v, 16, int64_t(1) << 30, &n)) {
      *error = "invalid value for --memory-mb: '" + v + "' (16 to 1073741824)";
      return false;
    }
    o->memory_limit_bytes = uint64_t(n) << 20;
  }
  if (!a.error().empty()) {
    *error = a.error();
    return false;
  }
  return true;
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
  if (a == std::string::npos || b == std::string::npos || s.find(',', b + 1) != std::string::npos)
    return false;
  return parse_double(s.substr(0, a), &out[0]) &&
         parse_double(s.substr(a + 1, b - a - 1), &out[1]) &&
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
