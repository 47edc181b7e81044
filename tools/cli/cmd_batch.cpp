// airtree batch: many scans, one output folder each, a summary CSV. Each scan is one run of this
// same binary (`airtree reconstruct`, fork/exec), so a scan that crashes, runs out of memory or
// is refused is recorded and the others carry on, and N scans run at a time with --jobs N.
// Re-runnable: a scan whose report.json exists (reconstruct writes it last, atomically) is done
// and skipped.
#include <dirent.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "airtree/io/atomic_file.h"
#include "cli.h"

namespace airtree::cli {

std::string scan_name(std::string path);  // cmd_qc.cpp

namespace {

struct Scan {
  std::string name, input, dir;
  std::string status;  // "done", "skipped" (done by an earlier run), "failed"
  int exit_code = -1;
  std::string message;
  double seconds = -1;
  double volume_ml = -1;
  int64_t branches = -1;
  std::string per_generation;
  // From the report: the largest spacing (thick slices), the resampling factor of the core
  // points' slices and the runs combined (ReconstructResult::applied, ::runs).
  double slice_spacing_mm = -1, upsample_factor = -1, runs = -1;
};

bool ends_with(const std::string& s, const std::string& e) {
  if (s.size() < e.size()) return false;
  for (size_t i = 0; i < e.size(); ++i)
    if (std::tolower(static_cast<unsigned char>(s[s.size() - e.size() + i])) != e[i]) return false;
  return true;
}

// A volume file by its extension (data files of detached headers, .img and .raw, are not scans).
bool is_volume_file(const std::string& n) {
  for (const char* e : {".nii", ".nii.gz", ".hdr", ".mhd", ".mha", ".nrrd", ".nhdr"})
    if (ends_with(n, e)) return true;
  return false;
}

bool is_dir(const std::string& p) {
  struct stat st;
  return ::stat(p.c_str(), &st) == 0 && S_ISDIR(st.st_mode);
}

std::string join(const std::string& dir, const std::string& name) {
  if (name.empty() || name[0] == '/' || dir.empty()) return name;
  return dir.back() == '/' ? dir + name : dir + "/" + name;
}

std::string folder_of(const std::string& p) {
  const size_t s = p.find_last_of('/');
  return s == std::string::npos ? "." : p.substr(0, s == 0 ? 1 : s);
}

// A name usable as a folder: letters, digits, '.', '-', '_' (anything else becomes '_').
std::string safe_name(std::string n) {
  for (char& c : n)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '-' || c == '_')) c = '_';
  if (n.empty() || n == "." || n == "..") n = "scan";
  return n;
}

// The scans of a list file (one path a line, '#' comments, relative to the list's folder) or a
// folder (volume files and subfolders, a subfolder being a DICOM series). "" or the error.
std::string find_scans(const std::string& src, const std::string& outdir,
                       std::vector<std::string>* inputs) {
  struct stat st;
  if (::stat(src.c_str(), &st) != 0) return src + ": " + std::strerror(errno);
  if (S_ISDIR(st.st_mode)) {
    struct stat out;
    const bool have_out = ::stat(outdir.c_str(), &out) == 0;
    DIR* d = ::opendir(src.c_str());
    if (!d) return src + ": " + std::strerror(errno);
    std::vector<std::string> names;
    while (dirent* e = ::readdir(d)) names.push_back(e->d_name);
    ::closedir(d);
    std::sort(names.begin(), names.end());
    for (const std::string& n : names) {
      if (n.empty() || n[0] == '.') continue;
      const std::string p = join(src, n);
      struct stat e;
      if (::stat(p.c_str(), &e) != 0) continue;
      if (S_ISDIR(e.st_mode)) {
        if (have_out && e.st_dev == out.st_dev && e.st_ino == out.st_ino) continue;  // OUTDIR
        inputs->push_back(p);
      } else if (S_ISREG(e.st_mode) && is_volume_file(n)) {
        inputs->push_back(p);
      }
    }
    if (inputs->empty()) return src + ": no scans (volume files or DICOM folders) in the folder";
    return "";
  }
  std::ifstream in(src);
  if (!in) return src + ": " + std::strerror(errno);
  std::string line;
  int64_t lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (line.size() > 4096) return src + ": line " + std::to_string(lineno) + " is too long";
    const size_t b = line.find_first_not_of(" \t\r");
    if (b == std::string::npos || line[b] == '#') continue;
    const size_t e = line.find_last_not_of(" \t\r");
    const std::string p = line.substr(b, e - b + 1);
    if (p.find('\0') != std::string::npos)
      return src + ": a NUL byte in line " + std::to_string(lineno);
    inputs->push_back(join(folder_of(src), p));
  }
  if (inputs->empty()) return src + ": no scans listed (one input path a line, # comments)";
  return "";
}

bool read_text(const std::string& path, std::string* out, size_t limit = 16u << 20) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  std::ostringstream ss;
  ss << in.rdbuf();
  *out = ss.str();
  if (out->size() > limit) out->resize(limit);
  return true;
}

// The number after "key": at or after position from in a JSON text (our own report's layout);
// npos-safe. Returns false when absent.
bool json_number(const std::string& j, const std::string& key, size_t from, double* v) {
  const size_t k = j.find("\"" + key + "\"", from);
  if (k == std::string::npos) return false;
  size_t p = j.find(':', k);
  if (p == std::string::npos) return false;
  ++p;
  while (p < j.size() && std::isspace(static_cast<unsigned char>(j[p]))) ++p;
  char* end = nullptr;
  *v = std::strtod(j.c_str() + p, &end);
  if (end == j.c_str() + p) return false;
  return true;
}

// Volume, branch counts and time from a scan's report.json.
void read_report(const std::string& path, Scan* s) {
  std::string j;
  if (!read_text(path, &j)) return;
  double v = 0;
  const size_t mesh = j.find("\"mesh\"");
  if (mesh != std::string::npos && json_number(j, "volume_ml", mesh, &v)) s->volume_ml = v;
  if (s->seconds < 0 && json_number(j, "total_seconds", 0, &v)) s->seconds = v;
  if (json_number(j, "branch_count", 0, &v)) s->branches = int64_t(v);
  const size_t check = j.find("\"self_check\"");
  if (check != std::string::npos && json_number(j, "slice_spacing_mm", check, &v))
    s->slice_spacing_mm = v;
  if (json_number(j, "upsample_factor", 0, &v)) s->upsample_factor = v;
  const size_t carve = j.find("\"carve\"");
  if (carve != std::string::npos && json_number(j, "runs", carve, &v)) s->runs = v;
  const size_t k = j.find("\"generation_counts\"");
  const size_t a = j.find('[', k == std::string::npos ? j.size() : k);
  const size_t b = a == std::string::npos ? a : j.find(']', a);
  if (k != std::string::npos && a != std::string::npos && b != std::string::npos) {
    std::string list;  // "1;2;4;..." (one CSV field)
    for (size_t p = a + 1; p < b; ++p)
      if (std::isdigit(static_cast<unsigned char>(j[p])))
        list += j[p];
      else if (j[p] == ',')
        list += ';';
    s->per_generation = list;
  }
}

// The last line of a log starting with "airtree: " (the error of a failed run), else its last
// non-empty line.
std::string last_message(const std::string& log) {
  std::string text;
  if (!read_text(log, &text)) return "";
  std::istringstream in(text);
  std::string line, last, last_any;
  while (std::getline(in, line)) {
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
    const size_t cr = line.find_last_of('\r');  // a progress bar's rewrites
    if (cr != std::string::npos) line = line.substr(cr + 1);
    if (line.empty()) continue;
    last_any = line;
    if (line.rfind("airtree: ", 0) == 0) last = line.substr(9);
  }
  return printable(last.empty() ? last_any : last);
}

std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\n\r") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) {
    if (c == '"') q += '"';
    q += (c == '\n' || c == '\r') ? ' ' : c;
  }
  return q + "\"";
}

std::string number(double v, const char* f) {
  if (v < 0) return "";
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

Status write_summary(const std::string& path, const std::vector<Scan>& scans) {
  std::string csv =
      "name,input,status,exit_code,message,volume_ml,branches,branches_per_generation,seconds,"
      "slice_spacing_mm,upsample_factor,runs\n";
  for (const Scan& s : scans) {
    if (s.status.empty()) continue;
    csv += csv_field(s.name) + "," + csv_field(s.input) + "," + s.status + "," +
           (s.exit_code >= 0 ? std::to_string(s.exit_code) : "") + "," + csv_field(s.message) +
           "," + number(s.volume_ml, "%.3f") + "," +
           (s.branches >= 0 ? std::to_string(s.branches) : "") + "," + s.per_generation + "," +
           number(s.seconds, "%.2f") + "," + number(s.slice_spacing_mm, "%.4g") + "," +
           number(s.upsample_factor, "%.4g") + "," + number(s.runs, "%.0f") + "\n";
  }
  return io::write_file_atomic(path, "csv", csv.data(), csv.size());
}

// Running children, for forwarding SIGINT/SIGTERM/SIGHUP (async-signal-safe: a fixed array).
constexpr int kMaxJobs = 256;
volatile sig_atomic_t g_children[kMaxJobs];
struct sigaction g_previous[65];

void forward_signal(int sig) {
  for (int i = 0; i < kMaxJobs; ++i)
    if (g_children[i] > 0) ::kill(pid_t(g_children[i]), sig);
  const struct sigaction& p = g_previous[sig];
  if (p.sa_handler != SIG_DFL && p.sa_handler != SIG_IGN && !(p.sa_flags & SA_SIGINFO))
    p.sa_handler(sig);
  ::_exit(128 + sig);
}

void install_forwarding() {
  for (int sig : {SIGINT, SIGTERM, SIGHUP}) {
    struct sigaction sa;
    std::memset(&sa, 0, sizeof sa);
    sa.sa_handler = forward_signal;
    sigemptyset(&sa.sa_mask);
    ::sigaction(sig, &sa, &g_previous[sig]);
  }
}

// Starts `airtree ARGS...` with stdout to /dev/null and stderr to log; the child's pid or -1.
pid_t spawn(const std::string& self, const std::vector<std::string>& args, const std::string& log) {
  std::vector<char*> argv;
  argv.push_back(const_cast<char*>(self.c_str()));
  for (const std::string& s : args) argv.push_back(const_cast<char*>(s.c_str()));
  argv.push_back(nullptr);
  const int err = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (err < 0) return -1;
  const pid_t pid = ::fork();
  if (pid == 0) {
    const int null = ::open("/dev/null", O_RDWR);
    if (null >= 0) ::dup2(null, 0), ::dup2(null, 1);
    ::dup2(err, 2);
    ::execv(self.c_str(), argv.data());
    ::_exit(127);
  }
  ::close(err);
  return pid;
}

int code_of(int status) {
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  if (WIFSIGNALED(status)) return 128 + WTERMSIG(status);
  return kExitFailure;
}

}  // namespace

int cmd_batch(int argc, char** argv) {
  // batch LIST_OR_FOLDER first, then our options; everything else goes to `reconstruct`.
  if (argc < 1 || argv[0][0] == '-')
    return usage_error("batch needs LIST_OR_FOLDER as its first argument");
  const std::string src = argv[0];
  std::string outdir;
  int64_t jobs = 1;
  bool qc = false, quiet = false, user_threads = false;
  std::vector<std::string> pass;
  static const std::set<std::string> kOwnOutputs = {
      "--mask", "--report", "--tree", "--tree-csv", "--tree-vtk", "--dump", "--output"};
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i], value;
    const size_t eq = a.find('=');
    const std::string key = a.rfind("--", 0) == 0 && eq != std::string::npos ? a.substr(0, eq) : a;
    auto take = [&](std::string* v) {
      if (eq != std::string::npos && a.rfind("--", 0) == 0) return *v = a.substr(eq + 1), true;
      if (i + 1 >= argc) return false;
      *v = argv[++i];
      return true;
    };
    if (key == "-o") {
      if (!take(&outdir)) return usage_error("-o needs a value");
    } else if (key == "--jobs") {
      if (!take(&value) || !parse_int(value, 1, kMaxJobs, &jobs))
        return usage_error("invalid value for --jobs: '" + value + "' (1 to 256)");
    } else if (key == "--qc") {
      qc = true;
    } else if (key == "--quiet") {
      quiet = true;
    } else if (kOwnOutputs.count(key)) {
      return usage_error("batch names each scan's outputs itself; " + key +
                         " is not a batch option");
    } else {
      if (key == "--threads") user_threads = true;
      pass.push_back(a);
    }
  }
  if (outdir.empty()) return usage_error("batch needs -o OUTDIR");
  if (::mkdir(outdir.c_str(), 0755) != 0 && errno != EEXIST)
    return fail_output(Status::Error(StatusCode::kIoError, outdir + ": " + std::strerror(errno)));
  if (!is_dir(outdir))
    return fail_output(Status::Error(StatusCode::kIoError, outdir + ": not a folder"));

  std::vector<std::string> inputs;
  if (std::string why = find_scans(src, outdir, &inputs); !why.empty())
    return fail(Status::Error(StatusCode::kInvalidInput, why));
  std::vector<Scan> scans;
  std::map<std::string, int> used;
  for (const std::string& in : inputs) {
    Scan s;
    s.input = in;
    std::string n = safe_name(scan_name(in));
    if (int k = ++used[n]; k > 1) n += "-" + std::to_string(k);
    s.name = n;
    s.dir = join(outdir, n);
    scans.push_back(s);
  }
  char self[4096];
  const ssize_t len = ::readlink("/proc/self/exe", self, sizeof self - 1);
  if (len <= 0)
    return fail(Status::Error(StatusCode::kInternal, "batch: cannot find its own binary"));
  self[len] = '\0';
  const int hw = std::max(1, int(std::thread::hardware_concurrency()));
  const std::string threads = std::to_string(std::max<int64_t>(1, hw / jobs));
  const std::string summary = join(outdir, "summary.csv");
  install_forwarding();

  // Each scan: reconstruct (unless done), then qc when asked and missing.
  struct Job {
    size_t scan;
    bool is_qc;
    double t0;
  };
  std::map<pid_t, Job> running;
  size_t next = 0, finished = 0;
  std::vector<size_t> qc_queue;
  auto say = [&](const std::string& line) {
    if (!quiet) std::fprintf(stderr, "%s\n", line.c_str());
  };
  auto report_path = [&](const Scan& s) { return join(s.dir, "report.json"); };
  auto start_qc = [&](size_t i) {
    Scan& s = scans[i];
    const std::vector<std::string> args = {
        "qc", s.input, join(s.dir, "airway.ply"), "-o", join(s.dir, "qc.png"), "--name", s.name};
    const pid_t pid = spawn(self, args, join(s.dir, "qc.log"));
    if (pid > 0) running[pid] = {i, true, now_seconds()};
  };
  int usage_abort = -1;
  auto finish_scan = [&](size_t i) {
    ++finished;
    const Scan& s = scans[i];
    std::string line = "[" + std::to_string(finished) + "/" + std::to_string(scans.size()) + "] " +
                       s.name + ": " + s.status;
    if (s.status == "failed")
      line += " (exit " + std::to_string(s.exit_code) + "): " + s.message;
    else if (s.volume_ml >= 0)
      line += ", " + number(s.volume_ml, "%.1f") + " mL";
    say(line);
    if (usage_abort >= 0) return;
    if (Status st = write_summary(summary, scans); !st.ok()) say("airtree: " + st.detail);
  };
  while ((next < scans.size() && usage_abort < 0) || !running.empty() || !qc_queue.empty()) {
    // Fill the free slots: pending qc first (its scan is otherwise complete), then new scans.
    while (int64_t(running.size()) < jobs && !qc_queue.empty()) {
      const size_t i = qc_queue.back();
      qc_queue.pop_back();
      start_qc(i);
    }
    while (int64_t(running.size()) < jobs && next < scans.size() && usage_abort < 0) {
      const size_t i = next++;
      Scan& s = scans[i];
      if (::mkdir(s.dir.c_str(), 0755) != 0 && errno != EEXIST) {
        s.status = "failed", s.exit_code = kExitFailure;
        s.message = s.dir + ": " + std::strerror(errno);
        finish_scan(i);
        continue;
      }
      struct stat st;
      if (::stat(report_path(s).c_str(), &st) == 0) {
        s.status = "skipped", s.exit_code = 0;
        read_report(report_path(s), &s);
        if (qc && ::stat(join(s.dir, "qc.png").c_str(), &st) != 0) {
          start_qc(i);
          continue;
        }
        finish_scan(i);
        continue;
      }
      std::vector<std::string> args = {"reconstruct", s.input,
                                       "-o",          join(s.dir, "airway.ply"),
                                       "--mask",      join(s.dir, "airway_mask.nii.gz"),
                                       "--report",    report_path(s),
                                       "--tree",      join(s.dir, "tree.json")};
      if (!user_threads) args.insert(args.end(), {"--threads", threads});
      args.insert(args.end(), pass.begin(), pass.end());
      const pid_t pid = spawn(self, args, join(s.dir, "log.txt"));
      if (pid < 0) {
        s.status = "failed", s.exit_code = kExitFailure;
        s.message = "cannot start a process: " + std::string(std::strerror(errno));
        finish_scan(i);
        continue;
      }
      running[pid] = {i, false, now_seconds()};
      for (int k = 0; k < kMaxJobs; ++k)
        if (g_children[k] == 0) {
          g_children[k] = pid;
          break;
        }
    }
    if (running.empty()) continue;
    int status = 0;
    const pid_t pid = ::waitpid(-1, &status, 0);
    if (pid < 0) {
      if (errno == EINTR) continue;
      break;
    }
    for (int k = 0; k < kMaxJobs; ++k)
      if (g_children[k] == pid) g_children[k] = 0;
    auto it = running.find(pid);
    if (it == running.end()) continue;
    const Job job = it->second;
    running.erase(it);
    Scan& s = scans[job.scan];
    const int code = code_of(status);
    if (job.is_qc) {
      if (code != 0) {
        if (s.status != "skipped") s.status = "done";
        s.message =
            "qc failed (exit " + std::to_string(code) + "): " + last_message(join(s.dir, "qc.log"));
      }
      finish_scan(job.scan);
      continue;
    }
    s.seconds = now_seconds() - job.t0;
    s.exit_code = code;
    if (code == kExitOk) {
      s.status = "done";
      s.message = last_message(join(s.dir, "log.txt"));
      if (s.message.rfind("warning", 0) != 0) s.message.clear();  // keep warnings only
      read_report(report_path(s), &s);
      if (qc) {
        qc_queue.push_back(job.scan);
        continue;
      }
    } else if (code == kExitUsage) {
      // The options are wrong for every scan: stop starting scans, record nothing (the summary
      // of the previous run stays), report the reason once.
      s.message = last_message(join(s.dir, "log.txt"));
      if (usage_abort < 0) usage_abort = int(job.scan);
      continue;
    } else {
      s.status = "failed";
      s.message = last_message(join(s.dir, "log.txt"));
    }
    finish_scan(job.scan);
  }
  if (usage_abort >= 0) {
    std::string m = scans[size_t(usage_abort)].message;
    const size_t hint = m.find(" (run 'airtree help'");
    if (hint != std::string::npos) m.resize(hint);
    return usage_error("batch stopped: reconstruct refused its options: " + m);
  }
  if (Status st = write_summary(summary, scans); !st.ok()) return fail_output(st);
  size_t failed = 0, done = 0, skipped = 0;
  for (const Scan& s : scans) {
    failed += s.status == "failed";
    done += s.status == "done";
    skipped += s.status == "skipped";
  }
  say("batch: " + std::to_string(done) + " done, " + std::to_string(skipped) + " skipped, " +
      std::to_string(failed) + " failed; summary " + summary);
  return failed ? kExitFailure : kExitOk;
}

}  // namespace airtree::cli
