#include <dirent.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <climits>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>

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

namespace {
std::string& command_slot() {
  static std::string name;
  return name;
}
}  // namespace

void set_command(const std::string& name) { command_slot() = name; }
const std::string& current_command() { return command_slot(); }

int usage_error(const std::string& message) {
  const std::string& cmd = current_command();
  const std::string pointer = cmd.empty() ? "airtree help" : "airtree " + cmd + " --help";
  std::fprintf(stderr, "airtree: %s (run '%s' for usage)\n", printable(message).c_str(),
               printable(pointer).c_str());
  return kExitUsage;
}

namespace {
// Optimal string alignment distance (Levenshtein plus transposition of neighbours).
size_t edit_distance(const std::string& a, const std::string& b) {
  const size_t n = a.size(), m = b.size();
  std::vector<std::vector<size_t>> d(n + 1, std::vector<size_t>(m + 1));
  for (size_t i = 0; i <= n; ++i) d[i][0] = i;
  for (size_t j = 0; j <= m; ++j) d[0][j] = j;
  for (size_t i = 1; i <= n; ++i)
    for (size_t j = 1; j <= m; ++j) {
      const size_t cost = a[i - 1] == b[j - 1] ? 0 : 1;
      d[i][j] = std::min({d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + cost});
      if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1])
        d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
    }
  return d[n][m];
}
}  // namespace

std::string closest_match(const std::string& word, const std::vector<std::string>& candidates) {
  if (word.size() > 200) return std::string();
  std::string best;
  size_t best_d = SIZE_MAX;
  for (const std::string& c : candidates) {
    const size_t d = edit_distance(word, c);
    if (d < best_d) best_d = d, best = c;
  }
  // Likely a misspelling: at most 2 edits, and fewer than a third of the word's letters
  // (not counting a leading "--").
  const size_t letters =
      word.size() > 2 && word[0] == '-' && word[1] == '-' ? word.size() - 2 : word.size();
  if (best_d == 0 || best_d > 2 || best_d * 3 > letters + 1) return std::string();
  return best;
}

bool has_extension(const std::string& path, const std::string& ext) {
  if (path.size() <= ext.size()) return false;
  for (size_t i = 0; i < ext.size(); ++i)
    if (std::tolower(static_cast<unsigned char>(path[path.size() - ext.size() + i])) !=
        std::tolower(static_cast<unsigned char>(ext[i])))
      return false;
  const char before = path[path.size() - ext.size() - 1];
  return before != '/';  // ".ply" alone is a hidden file without a name, not a PLY
}

namespace {
std::string folder_of(const std::string& path) {
  const size_t slash = path.rfind('/');
  return slash == std::string::npos ? "." : slash == 0 ? "/" : path.substr(0, slash);
}

// "" when dir is an existing folder this process may create files in, else why not.
std::string folder_problem(const std::string& dir) {
  struct stat st;
  if (::stat(dir.c_str(), &st) != 0)
    return "folder '" + dir + "' " + (errno == ENOENT ? "does not exist" : std::strerror(errno));
  if (!S_ISDIR(st.st_mode)) return "'" + dir + "' is not a folder";
  // Tried, not deduced from the mode bits (root, read-only mounts, ACLs): a probe file created
  // exclusively and removed at once.
  std::string probe = dir + "/.airtree-probe-XXXXXX";
  const int fd = ::mkstemp(&probe[0]);
  if (fd < 0) return "folder '" + dir + "' is not writable (" + std::strerror(errno) + ")";
  ::close(fd);
  ::unlink(probe.c_str());
  return std::string();
}

std::string join_extensions(const std::vector<std::string>& e) {
  std::string s;
  for (size_t i = 0; i < e.size(); ++i)
    s += (i == 0 ? "" : i + 1 == e.size() ? " or " : ", ") + e[i];
  return s;
}
}  // namespace

int check_output_path(const std::string& option, const std::string& path,
                      const std::vector<std::string>& extensions) {
  auto say = [&](const std::string& why, int code) {
    std::fprintf(stderr, "airtree: %s '%s': %s\n", option.c_str(), printable(path).c_str(),
                 printable(why).c_str());
    return code;
  };
  if (path.empty()) return say("empty path", kExitUsage);
  if (!extensions.empty()) {
    bool ok = false;
    for (const std::string& e : extensions) ok = ok || has_extension(path, e);
    if (!ok) {
      const int rc = say("must end in " + join_extensions(extensions), kExitUsage);
      return rc;
    }
  }
  struct stat st;
  if (::stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode))
    return say("is a folder, not a file", kExitUsage);
  const std::string why = folder_problem(folder_of(path));
  if (!why.empty()) return say(why, kExitFailure);
  return -1;
}

int check_output_dir(const std::string& option, const std::string& dir) {
  std::string d = dir;
  while (d.size() > 1 && d.back() == '/') d.pop_back();
  struct stat st;
  // The folder itself, or its nearest existing parent (make_dir creates the rest).
  while (::stat(d.c_str(), &st) != 0 && d != "." && d != "/") d = folder_of(d);
  const std::string why = folder_problem(d);
  if (why.empty()) return -1;
  std::fprintf(stderr, "airtree: %s '%s': %s\n", option.c_str(), printable(dir).c_str(),
               printable(why).c_str());
  return kExitFailure;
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

void Args::learn(const std::string& name) {
  if (name.size() > 1 && name[0] == '-' &&
      std::find(known_.begin(), known_.end(), name) == known_.end())
    known_.push_back(name);
}

bool Args::wants_help() const {
  for (const std::string& a : args_)
    if (a == "--help" || a == "-h") return true;
  return false;
}

bool Args::take(const std::string& name, std::string* value) {
  learn(name);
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

bool Args::take_bool(const std::string& name, std::string* value) {
  learn(name);
  for (size_t i = 0; i < args_.size(); ++i) {
    if (used_[i]) continue;
    if (args_[i] == name) {
      used_[i] = true;
      // A number after it is its value ("--equalize 2" is then refused by range); anything else
      // (an option, the INPUT, nothing) is not.
      double number = 0;
      const bool valued =
          i + 1 < args_.size() && !used_[i + 1] && parse_double(args_[i + 1], &number);
      *value = valued ? args_[i + 1] : "1";
      if (valued) used_[i + 1] = true;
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
  learn(name);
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
      const std::string bare = args_[i].substr(0, args_[i].find('='));
      const std::string near = closest_match(bare, known_);
      if (!near.empty()) *error += " (did you mean '" + near + "'?)";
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

namespace {
// "elapsed" counts from the start of the process (static initialisation), whichever display
// prints it.
const double kProcessStart =
    std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}  // namespace

ProgressDisplay::ProgressDisplay(bool quiet)
    : quiet_(quiet), tty_(::isatty(2) != 0), start_(kProcessStart) {}

ProgressDisplay::~ProgressDisplay() {
  clear_bar();
  if (slicer_) {
    std::printf(
        "<filter-end>\n<filter-name>airtree</filter-name>\n<filter-time>%.2f</filter-time>\n"
        "</filter-end>\n",
        now_seconds() - start_);
    std::fflush(stdout);
  }
}

void ProgressDisplay::slicer_protocol(bool on) {
  if (on && !slicer_) {
    std::printf(
        "<filter-start>\n<filter-name>airtree</filter-name>\n"
        "<filter-comment>airway reconstruction</filter-comment>\n</filter-start>\n");
    std::fflush(stdout);
  }
  slicer_ = on;
}

void ProgressDisplay::set_plan(const std::vector<Stage>& plan) { plan_ = plan; }

Progress ProgressDisplay::progress() {
  Progress p;
  p.fn = &ProgressDisplay::callback;
  p.user = this;
  return p;
}

std::string ProgressDisplay::prefix(Stage stage) const {
  char buf[64];
  const auto it = std::find(plan_.begin(), plan_.end(), stage);
  if (it == plan_.end())
    std::snprintf(buf, sizeof buf, "%-12s", stage_name(stage));
  else
    std::snprintf(buf, sizeof buf, "[%d/%d] %-12s", int(it - plan_.begin()) + 1, int(plan_.size()),
                  stage_name(stage));
  return buf;
}

void ProgressDisplay::clear_bar() {
  if (!bar_open_) return;
  std::fputs("\r\033[K", stderr);
  std::fflush(stderr);
  bar_open_ = false;
}

// The summary line of a watched stage, from the record reconstruct() wrote when it ended.
void ProgressDisplay::summary(Stage stage) {
  if (records_ == nullptr || printed_[int(stage)]) return;
  const StageRecord& r = records_[int(stage)];
  if (r.seconds == 0 && r.items_in == 0 && r.items_out == 0) return;  // not run (yet)
  stage_done(stage, r.seconds, std::to_string(r.items_in) + " -> " + std::to_string(r.items_out));
}

bool ProgressDisplay::callback(void* user, Stage stage, uint64_t done, uint64_t total) {
  auto* self = static_cast<ProgressDisplay*>(user);
  if (!self->quiet_ && int(stage) != self->last_stage_) {
    // A new stage: the ones before it have ended and have their records.
    for (int s = 0; s < int(stage); ++s) self->summary(Stage(s));
    self->last_stage_ = int(stage);
    self->last_percent_ = -1;
  }
  if (self->slicer_) {
    // The whole run's fraction: the stages before this one in the plan, plus this one's share.
    const auto it = std::find(self->plan_.begin(), self->plan_.end(), stage);
    const double n = double(std::max<size_t>(1, self->plan_.size()));
    const double index = it == self->plan_.end() ? 0 : double(it - self->plan_.begin());
    const double f = total == 0 ? 0 : std::min(1.0, double(done) / double(total));
    const int permille = int(1000 * (index + f) / n);
    if (int(stage) != self->slicer_stage_)
      std::printf("<filter-comment>[%d/%d] %s</filter-comment>\n", int(index) + 1, int(n),
                  stage_name(stage));
    if (int(stage) != self->slicer_stage_ || permille != self->slicer_permille_) {
      std::printf("<filter-progress>%.3f</filter-progress>\n", permille / 1000.0);
      std::printf("<filter-stage-progress>%.3f</filter-stage-progress>\n", f);
      std::fflush(stdout);
    }
    self->slicer_stage_ = int(stage);
    self->slicer_permille_ = permille;
  }
  if (self->quiet_) return true;
  if (!self->tty_) return true;  // logs: one line per stage, when it ends
  const int percent = total == 0 ? 0 : int(std::min<uint64_t>(100, done * 100 / total));
  const double now = now_seconds();
  if (percent == self->last_percent_ && now - self->last_draw_ < 0.5) return true;
  const int width = 30, filled = percent * width / 100;
  std::fprintf(stderr, "\r\033[K%s [%.*s%*s] %3d %%  %.1f s", self->prefix(stage).c_str(), filled,
               "##############################", width - filled, "", percent, now - self->start_);
  std::fflush(stderr);
  self->bar_open_ = true;
  self->last_percent_ = percent;
  self->last_draw_ = now;
  return true;
}

void ProgressDisplay::stage_done(Stage stage, double seconds, const std::string& note) {
  if (quiet_ || printed_[int(stage)]) return;
  printed_[int(stage)] = true;
  clear_bar();
  std::fprintf(stderr, "%s %7.2f s  %s(elapsed %.1f s)\n", prefix(stage).c_str(), seconds,
               note.empty() ? "" : printable(note + " ").c_str(), now_seconds() - start_);
  last_percent_ = -1;
}

void ProgressDisplay::finish_watched() {
  if (quiet_) return;
  for (int s = 0; s < int(Stage::kCount_); ++s) summary(Stage(s));
}

void ProgressDisplay::message(const std::string& line) {
  if (quiet_) return;
  clear_bar();
  std::fprintf(stderr, "%s\n", printable(line).c_str());  // paths as typed, escaped
}

std::vector<Stage> planned_stages(const ReconstructParams& p) {
  std::vector<Stage> plan{Stage::kRead};
  for (int s = int(Stage::kEqualize); s <= int(p.last_stage) && s <= int(Stage::kCarve); ++s)
    plan.push_back(Stage(s));
  if (p.last_stage >= Stage::kCheck) {
    if (p.check.enabled) plan.push_back(Stage::kCheck);
    if (p.analyze_tree) plan.push_back(Stage::kTree);
  }
  plan.push_back(Stage::kOutput);
  return plan;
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
