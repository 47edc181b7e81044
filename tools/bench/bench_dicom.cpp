// Benchmark: reading a DICOM series folder, uncompressed (viewed in place) or compressed (decoded
// in parallel), with 1..N threads. Each run opens the folder and then reads every voxel once
// (one pass of read_row), so the lazily paged uncompressed read and the eager decode are compared
// on the same work. Prints one line per run; measures, never asserts.
//
// Usage: bench_dicom FOLDER [FOLDER...] [--threads 1,2] [--repeat 3]
// Series for it: tools/bench/make_dicom_series.py (and dcmcjpeg/dcmcrle for compressed copies).
#include <sys/resource.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "airtree/io/dicom.h"
#include "airtree/io/volume_file.h"

namespace {

double now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// CPU seconds of this process (all threads): on a loaded machine a steadier measure of the work
// than wall time.
double cpu_seconds() {
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  return double(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) +
         1e-6 * double(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec);
}

double peak_rss_mb() {
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  return double(ru.ru_maxrss) / 1024.0;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> folders;
  std::vector<int> threads = {1, 2};
  int repeat = 3;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--threads" && i + 1 < argc) {
      threads.clear();
      std::string v = argv[++i];
      size_t s = 0;
      while (s < v.size()) {
        size_t e = v.find(',', s);
        if (e == std::string::npos) e = v.size();
        threads.push_back(std::atoi(v.substr(s, e - s).c_str()));
        s = e + 1;
      }
    } else if (a == "--repeat" && i + 1 < argc) {
      repeat = std::atoi(argv[++i]);
    } else {
      folders.push_back(a);
    }
  }
  if (folders.empty()) {
    std::fprintf(stderr, "usage: bench_dicom FOLDER... [--threads 1,2] [--repeat 3]\n");
    return 2;
  }
  for (const std::string& f : folders) {
    airtree::io::DicomSummary sum;
    std::string ts = "?";
    if (airtree::io::describe_dicom(f, airtree::io::ReadOptions{}, &sum).ok())
      for (const auto& s : sum.series)
        if (s.selected) ts = s.transfer_syntax;
    for (int t : threads) {
      double best_open = 1e30, best_total = 1e30, best_cpu = 1e30;
      double checksum = 0;
      long long dims[3] = {0, 0, 0};
      for (int r = 0; r < repeat; ++r) {
        airtree::io::ReadOptions opt;
        opt.threads = t;
        airtree::io::VolumeFile v;
        const double c0 = cpu_seconds();
        const double t0 = now();
        const airtree::Status st = airtree::io::read_dicom_folder(f, opt, &v);
        const double t1 = now();
        const double c1 = cpu_seconds();
        if (!st.ok()) {
          std::fprintf(stderr, "%s\n", st.detail.c_str());
          return 1;
        }
        const auto& g = v.view().geometry;
        std::vector<float> row(size_t(g.dims[0]));
        double sum_hu = 0;
        for (int64_t k = 0; k < g.dims[2]; ++k)
          for (int64_t j = 0; j < g.dims[1]; ++j) {
            v.view().read_row(j, k, row.data());
            for (float x : row) sum_hu += x;
          }
        const double t2 = now();
        best_open = std::min(best_open, t1 - t0);
        best_cpu = std::min(best_cpu, c1 - c0);
        best_total = std::min(best_total, t2 - t0);
        checksum = sum_hu;
        for (int a = 0; a < 3; ++a) dims[a] = g.dims[a];
      }
      std::printf(
          "%-12s %lldx%lldx%lld  threads %d  open %.3f s (cpu %.3f s)  open+read %.3f s  "
          "peak RSS %.0f MB  sum %.0f  (%s)\n",
          f.c_str(), dims[0], dims[1], dims[2], t, best_open, best_cpu, best_total, peak_rss_mb(),
          checksum, ts.c_str());
    }
  }
  return 0;
}
