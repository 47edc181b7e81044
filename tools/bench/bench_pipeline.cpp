// Benchmark of the whole pipeline (measures, never asserts): per-stage wall time (median of N runs),
// points in and out, peak resident memory per stage, share of the total; scaling over phantom
// sizes and the real LIDC-IDRI-0001 series; 1 vs 2 threads; our Qhull call against Qhull's own
// `qdelaunay` (Debian qhull-bin) on the same decimated wall points.
//
// Every run is a fresh child process (fork) that maps the input file, so peak RSS is that run's
// alone. Per-stage peak RSS: the progress callback resets the kernel's high-water mark
// (/proc/self/clear_refs = 5) when a stage starts and reads VmHWM when the next one starts.
//
// usage: bench_pipeline [--runs N] [--sizes 25,50,105] [--threads 1,2] [--lidc DIR|none]
//                       [--work DIR] [--no-qdelaunay] [--gzip]
#include <fcntl.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "airtree/io/mesh_io.h"
#include "airtree/io/point_io.h"
#include "airtree/io/volume_file.h"
#include "airtree/io/volume_writers.h"
#include "airtree/pipeline.h"
#include "phantom/phantom.h"

using namespace airtree;

namespace {

double now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

uint64_t vm_hwm_bytes() {
  std::ifstream f("/proc/self/status");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind("VmHWM:", 0) == 0) return std::stoull(line.substr(6)) * 1024;
  return 0;
}
uint64_t vm_rss_bytes() {
  std::ifstream f("/proc/self/status");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind("VmRSS:", 0) == 0) return std::stoull(line.substr(6)) * 1024;
  return 0;
}
void reset_hwm() {
  int fd = ::open("/proc/self/clear_refs", O_WRONLY);
  if (fd >= 0) {
    (void)!::write(fd, "5", 1);
    ::close(fd);
  }
}

constexpr int kStages = int(Stage::kCount_);

// What one child run reports back through a pipe.
struct RunRecord {
  bool ok = false;
  char error[256] = {0};
  double seconds[kStages] = {0};
  uint64_t in[kStages] = {0}, out[kStages] = {0};
  uint64_t stage_peak[kStages] = {0};  // VmHWM during the stage
  uint64_t peak = 0;                   // peak RSS of the whole run
  uint64_t volume_bytes = 0;
  uint64_t voxels = 0;
};

struct StageWatch {
  int current = -1;
  RunRecord* rec = nullptr;
  void enter(int stage) {
    if (stage == current) return;
    if (current >= 0) rec->stage_peak[current] = std::max(rec->stage_peak[current], vm_hwm_bytes());
    reset_hwm();
    current = stage;
  }
};

bool on_progress(void* user, Stage stage, uint64_t, uint64_t) {
  static_cast<StageWatch*>(user)->enter(int(stage));
  return true;
}

void child_run(const std::string& input, int threads, const std::string& dump_points, int fd) {
  RunRecord rec;
  StageWatch watch;
  watch.rec = &rec;
  watch.enter(int(Stage::kRead));
  double t0 = now();
  io::VolumeFile file;
  Status s = io::open_volume(input, io::ReadOptions{}, &file);
  if (s.ok()) {
    // Touch the mapped voxels once, so that "read" includes paging the file in (as any first
    // pass would) and the stages that follow are not charged for it.
    const VolumeView& v = file.view();
    std::vector<float> row(size_t(v.geometry.dims[0]));
    double sum = 0;
    for (int64_t k = 0; k < v.geometry.dims[2]; ++k)
      for (int64_t j = 0; j < v.geometry.dims[1]; ++j) {
        v.read_row(j, k, row.data());
        sum += row[0];
      }
    if (sum == 1e300) std::fprintf(stderr, " ");
    rec.voxels = v.geometry.voxel_count();
    rec.volume_bytes = rec.voxels * voxel_type_size(v.type);
  }
  rec.seconds[int(Stage::kRead)] = now() - t0;
  rec.out[int(Stage::kRead)] = rec.voxels;
  ReconstructResult r;
  if (s.ok()) {
    ReconstructParams p;
    Execution exec;
    exec.threads = threads;
    p.keep_intermediates = !dump_points.empty();
    // As the CLI does: the voxels are unmapped once the wall points are cast.
    p.volume_done = [](void* f) { static_cast<io::VolumeFile*>(f)->release_voxels(); };
    p.volume_done_user = &file;
    exec.progress.fn = &on_progress;
    exec.progress.user = &watch;
    s = reconstruct(file.view(), p, exec, &r);
  }
  if (s.ok()) {
    for (int i = int(Stage::kEqualize); i <= int(Stage::kCheck); ++i) {
      rec.seconds[i] = r.stages[i].seconds;
      rec.in[i] = r.stages[i].items_in;
      rec.out[i] = r.stages[i].items_out;
    }
    watch.enter(int(Stage::kOutput));
    t0 = now();
    char path[64];
    std::snprintf(path, sizeof path, "/tmp/airtree-bench-%d.ply", int(::getpid()));
    s = io::write_mesh(path, r.mesh, file.view().geometry, io::MeshSpace::kWorld);
    ::unlink(path);
    rec.seconds[int(Stage::kOutput)] = now() - t0;
    rec.in[int(Stage::kOutput)] = r.mesh.triangle_count();
    rec.out[int(Stage::kOutput)] = r.mesh.triangle_count();
    watch.enter(-2);
    if (s.ok() && !dump_points.empty())
      s = io::write_wall_points_ply(dump_points, r.decimated_points);
  }
  rec.ok = s.ok();
  if (!s.ok()) std::snprintf(rec.error, sizeof rec.error, "%s", s.detail.c_str());
  struct rusage ru;
  getrusage(RUSAGE_SELF, &ru);
  // Resetting the high-water mark per stage (clear_refs) also resets what ru_maxrss reports,
  // so the run's peak is the largest stage peak.
  rec.peak = uint64_t(ru.ru_maxrss) * 1024;
  for (int i = 0; i < kStages; ++i) rec.peak = std::max(rec.peak, rec.stage_peak[i]);
  (void)!::write(fd, &rec, sizeof rec);
}

bool run_once(const std::string& input, int threads, const std::string& dump_points,
              RunRecord* rec) {
  int fds[2];
  if (::pipe(fds) != 0) return false;
  pid_t pid = ::fork();
  if (pid == 0) {
    ::close(fds[0]);
    child_run(input, threads, dump_points, fds[1]);
    ::close(fds[1]);
    ::_exit(0);
  }
  ::close(fds[1]);
  size_t got = 0;
  char* p = reinterpret_cast<char*>(rec);
  while (got < sizeof *rec) {
    ssize_t n = ::read(fds[0], p + got, sizeof *rec - got);
    if (n <= 0) break;
    got += size_t(n);
  }
  ::close(fds[0]);
  int status = 0;
  ::waitpid(pid, &status, 0);
  return got == sizeof *rec;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

struct Summary {
  std::string name;
  int threads = 0;
  bool ok = false;
  std::string error;
  double seconds[kStages] = {0};
  uint64_t in[kStages] = {0}, out[kStages] = {0};
  uint64_t stage_peak[kStages] = {0};
  uint64_t peak = 0, volume_bytes = 0, voxels = 0;
  double total = 0;
};

Summary summarise(const std::string& name, int threads, const std::vector<RunRecord>& runs) {
  Summary s;
  s.name = name;
  s.threads = threads;
  for (const RunRecord& r : runs)
    if (!r.ok) {
      s.error = r.error;
      return s;
    }
  if (runs.empty()) return s;
  s.ok = true;
  std::vector<double> totals;
  for (const RunRecord& r : runs) {
    double t = 0;
    for (double x : r.seconds) t += x;
    totals.push_back(t);
  }
  s.total = median(totals);
  for (int i = 0; i < kStages; ++i) {
    std::vector<double> v;
    uint64_t pk = 0;
    for (const RunRecord& r : runs) v.push_back(r.seconds[i]), pk = std::max(pk, r.stage_peak[i]);
    s.seconds[i] = median(v);
    s.stage_peak[i] = pk;
    s.in[i] = runs[0].in[i];
    s.out[i] = runs[0].out[i];
  }
  std::vector<double> peaks;
  for (const RunRecord& r : runs) peaks.push_back(double(r.peak));
  s.peak = uint64_t(median(peaks));
  s.volume_bytes = runs[0].volume_bytes;
  s.voxels = runs[0].voxels;
  return s;
}

void print_stage_table(const Summary& s) {
  std::printf("\n### %s, %d thread%s (median of the runs)\n\n", s.name.c_str(), s.threads,
              s.threads > 1 ? "s" : "");
  if (!s.ok) {
    std::printf("failed: %s\n", s.error.c_str());
    return;
  }
  std::printf(
      "| stage | wall s | share | in | out | peak RSS MB |\n|---|---:|---:|---:|---:|---:|\n");
  for (int i = 0; i < kStages; ++i) {
    // A stage that reports no progress (decimation) is measured together with the one before it.
    char peak[32] = "with the previous";
    if (s.stage_peak[i] > 0)
      std::snprintf(peak, sizeof peak, "%.0f", double(s.stage_peak[i]) / 1048576.0);
    std::printf("| %s | %.3f | %.1f %% | %llu | %llu | %s |\n", stage_name(Stage(i)), s.seconds[i],
                100.0 * s.seconds[i] / std::max(1e-9, s.total), (unsigned long long)s.in[i],
                (unsigned long long)s.out[i], peak);
  }
  std::printf(
      "| **total** | **%.3f** | | | | **%.0f** (mapped volume %.0f MB; peak − volume %.0f MB) |\n",
      s.total, double(s.peak) / 1048576.0, double(s.volume_bytes) / 1048576.0,
      (double(s.peak) - double(s.volume_bytes)) / 1048576.0);
}

// Runs `cmd` (argv) with stdin from `in_path`, stdout discarded; wall seconds and peak RSS.
bool time_command(const std::vector<std::string>& argv, const std::string& in_path, double* seconds,
                  uint64_t* peak) {
  double t0 = now();
  pid_t pid = ::fork();
  if (pid == 0) {
    int in = ::open(in_path.c_str(), O_RDONLY);
    int out = ::open("/dev/null", O_WRONLY);
    if (in < 0 || out < 0) ::_exit(127);
    ::dup2(in, 0);
    ::dup2(out, 1);
    ::dup2(out, 2);
    std::vector<char*> a;
    for (const std::string& s : argv) a.push_back(const_cast<char*>(s.c_str()));
    a.push_back(nullptr);
    ::execvp(a[0], a.data());
    ::_exit(127);
  }
  int status = 0;
  struct rusage ru;
  if (::wait4(pid, &status, 0, &ru) < 0) return false;
  *seconds = now() - t0;
  *peak = uint64_t(ru.ru_maxrss) * 1024;
  return WIFEXITED(status) && WEXITSTATUS(status) == 0;
}

// Our Delaunay call vs qdelaunay on the same points (physical coordinates), in a child each.
void delaunay_side_by_side(const std::string& name, const std::string& ply, const double spacing[3],
                           int runs) {
  std::vector<WallPoint> pts;
  Status s = io::read_wall_points_ply(ply, &pts);
  if (!s.ok() || pts.size() < 4) {
    std::printf("\n(delaunay comparison skipped for %s: %s)\n", name.c_str(), s.detail.c_str());
    return;
  }
  const std::string txt = ply + ".qhull.txt";
  {
    FILE* f = std::fopen(txt.c_str(), "w");
    std::fprintf(f, "3\n%zu\n", pts.size());
    for (const WallPoint& p : pts)
      std::fprintf(f, "%.6f %.6f %.6f\n", p.x * spacing[0], p.y * spacing[1], p.z * spacing[2]);
    std::fclose(f);
  }
  std::vector<double> ours, theirs;
  uint64_t ours_peak = 0, theirs_peak = 0;
  size_t tets = 0;
  bool have_qdelaunay = true;
  for (int r = 0; r < runs; ++r) {
    int fds[2];
    if (::pipe(fds) != 0) return;
    pid_t pid = ::fork();
    if (pid == 0) {
      ::close(fds[0]);
      std::vector<float> xyz;
      for (const WallPoint& p : pts) xyz.insert(xyz.end(), {p.x, p.y, p.z});
      const uint64_t before = vm_rss_bytes();
      reset_hwm();
      double t0 = now();
      Tetrahedralization t;
      Status st =
          delaunay_tetrahedralize(xyz.data(), pts.size(), spacing, airtree::Execution{}, &t);
      double rec[3] = {now() - t0, double(vm_hwm_bytes() - std::min(before, vm_hwm_bytes())),
                       st.ok() ? double(t.tet_count()) : -1};
      (void)!::write(fds[1], rec, sizeof rec);
      ::_exit(0);
    }
    ::close(fds[1]);
    double rec[3] = {0, 0, 0};
    (void)!::read(fds[0], rec, sizeof rec);
    ::close(fds[0]);
    ::waitpid(pid, nullptr, 0);
    ours.push_back(rec[0]);
    ours_peak = std::max(ours_peak, uint64_t(rec[1]));
    tets = size_t(rec[2]);
    double sec = 0;
    uint64_t pk = 0;
    if (have_qdelaunay && time_command({"qdelaunay", "Qt", "i"}, txt, &sec, &pk)) {
      theirs.push_back(sec);
      theirs_peak = std::max(theirs_peak, pk);
    } else {
      have_qdelaunay = false;
    }
  }
  ::unlink(txt.c_str());
  std::printf("\n### Delaunay side by side: %s, %zu decimated wall points (median of %d)\n\n",
              name.c_str(), pts.size(), runs);
  std::printf("| | wall s | points/s | memory MB | tetrahedra |\n|---|---:|---:|---:|---:|\n");
  std::printf("| airtree (libqhull_r call, incl. adjacency) | %.3f | %.0f | %.0f (added) | %zu |\n",
              median(ours), double(pts.size()) / std::max(1e-9, median(ours)),
              double(ours_peak) / 1048576.0, tets);
  if (have_qdelaunay)
    std::printf(
        "| qdelaunay Qt i (incl. text parse and print) | %.3f | %.0f | %.0f (process) | |\n",
        median(theirs), double(pts.size()) / std::max(1e-9, median(theirs)),
        double(theirs_peak) / 1048576.0);
  else
    std::printf("| qdelaunay | not installed (apt-get install qhull-bin) | | | |\n");
}

std::vector<int> parse_list(const std::string& s) {
  std::vector<int> v;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) v.push_back(std::atoi(item.c_str()));
  return v;
}

}  // namespace

int main(int argc, char** argv) {
  int runs = 3;
  std::vector<int> sizes = {25, 50, 105}, threads = {1, 2};
  std::string lidc = "../shared/data/lidc-idri-0001/dicom", work = "/tmp/airtree-bench";
  bool qd = true, gzip = false;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    auto next = [&]() { return i + 1 < argc ? std::string(argv[++i]) : std::string(); };
    if (a == "--runs")
      runs = std::max(1, std::atoi(next().c_str()));
    else if (a == "--sizes")
      sizes = parse_list(next());
    else if (a == "--threads")
      threads = parse_list(next());
    else if (a == "--lidc")
      lidc = next();
    else if (a == "--work")
      work = next();
    else if (a == "--no-qdelaunay")
      qd = false;
    else if (a == "--gzip")
      gzip = true;
    else {
      std::fprintf(stderr,
                   "usage: bench_pipeline [--runs N] [--sizes 25,50,105] [--threads 1,2] [--lidc "
                   "DIR|none] [--work DIR] [--no-qdelaunay] [--gzip]\n");
      return 2;
    }
  }
  ::mkdir(work.c_str(), 0755);
  char host[256] = {0};
  ::gethostname(host, sizeof host - 1);
  std::string cpu = "unknown CPU";
  {
    std::ifstream f("/proc/cpuinfo");
    std::string line;
    while (std::getline(f, line))
      if (line.rfind("model name", 0) == 0) {
        cpu = line.substr(line.find(':') + 2);
        break;
      }
  }
  std::printf(
      "# airtree pipeline benchmark\n\nmachine: %s, %u hardware threads, host %s; %d runs per "
      "configuration\n",
      cpu.c_str(), std::thread::hardware_concurrency(), host, runs);

  struct Input {
    std::string name, path;
  };
  std::vector<Input> inputs;
  for (int mv : sizes) {
    // Phantom grids with the default field of view and about mv million voxels (aspect 1:1:0.78).
    const double n = std::cbrt(double(mv) * 1e6 / 0.78);
    const int64_t nx = int64_t(std::lround(n)), nz = int64_t(std::lround(n * 0.78));
    // --gzip: the phantoms as users have them, gzip NIfTI (inflated inside every measured run).
    const std::string path =
        work + "/phantom_" + std::to_string(mv) + "M" + (gzip ? ".nii.gz" : ".nii");
    struct stat st;
    if (::stat(path.c_str(), &st) != 0) {
      PhantomParams pp = phantom_params_for_dims(nx, nx, nz);
      std::vector<int16_t> hu;
      VolumeGeometry g;
      PhantomTruth truth;
      if (!make_phantom(pp, &hu, &g, &truth).ok() ||
          !io::write_nifti(path, g, VoxelType::kI16, hu.data()).ok()) {
        std::fprintf(stderr, "cannot write phantom %s\n", path.c_str());
        return 1;
      }
    }
    inputs.push_back(
        {"phantom " + std::to_string(nx) + "x" + std::to_string(nx) + "x" + std::to_string(nz) +
             (gzip ? " (.nii.gz)" : ""),
         path});
  }
  struct stat st;
  if (lidc != "none" && ::stat(lidc.c_str(), &st) == 0)
    inputs.push_back({"LIDC-IDRI-0001 DICOM 512x512x133", lidc});

  std::vector<Summary> all;
  std::map<std::string, std::string> dumped;
  for (const Input& in : inputs)
    for (int t : threads) {
      std::vector<RunRecord> recs;
      for (int r = 0; r < runs; ++r) {
        RunRecord rec;
        if (run_once(in.path, t, "", &rec)) recs.push_back(rec);
        std::fprintf(stderr, "%s, %d threads, run %d: %s\n", in.name.c_str(), t, r + 1,
                     rec.ok ? "ok" : rec.error);
      }
      if (t == threads.back()) {
        // One more, unmeasured run keeps the intermediates to dump the decimated points for the
        // Delaunay comparison (keeping them changes memory, not results).
        RunRecord rec;
        const std::string dump = work + "/decimated_" + std::to_string(all.size()) + ".ply";
        if (run_once(in.path, t, dump, &rec) && rec.ok) dumped[in.name] = dump;
      }
      all.push_back(summarise(in.name, t, recs));
      print_stage_table(all.back());
      std::fflush(stdout);
    }

  std::printf(
      "\n### Scaling\n\n| input | threads | voxels (M) | total s | ns per voxel | core points s | "
      "core voxels/s/core (M) | peak RSS − volume MB "
      "|\n|---|---:|---:|---:|---:|---:|---:|---:|\n");
  for (const Summary& s : all) {
    if (!s.ok) continue;
    const double core = s.seconds[int(Stage::kCorePoints)];
    std::printf("| %s | %d | %.1f | %.2f | %.1f | %.2f | %.2f | %.0f |\n", s.name.c_str(),
                s.threads, double(s.voxels) / 1e6, s.total,
                1e9 * s.total / double(std::max<uint64_t>(1, s.voxels)), core,
                double(s.voxels) * 3.0 / std::max(1e-9, core) / double(s.threads) / 1e6,
                (double(s.peak) - double(s.volume_bytes)) / 1048576.0);
  }
  std::printf(
      "\n(core voxels/s/core counts every voxel three times: once per slice orientation.)\n");
  if (qd)
    for (const Input& in : inputs) {
      if (!dumped.count(in.name)) continue;
      io::VolumeFile f;
      if (!io::open_volume(in.path, io::ReadOptions{}, &f).ok()) continue;
      delaunay_side_by_side(in.name, dumped[in.name], f.view().geometry.spacing, runs);
    }
  return 0;
}
