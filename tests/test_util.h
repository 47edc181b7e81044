// Shared helpers for the test suites.
#pragma once

#include <sys/stat.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <mutex>
#include <stdexcept>
#include <string>
#include <system_error>
#include <vector>

#include "airtree/execution.h"
#include "airtree/points.h"

namespace airtree_test {

// Two core-point sets equal member by member, in order.
inline bool same_core_points(const std::vector<airtree::CorePoint>& a,
                             const std::vector<airtree::CorePoint>& b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i)
    if (a[i].x != b[i].x || a[i].y != b[i].y || a[i].z != b[i].z ||
        a[i].uncertainty != b[i].uncertainty || a[i].threshold != b[i].threshold ||
        a[i].size != b[i].size || a[i].orientation != b[i].orientation)
      return false;
  return true;
}

// An Execution with the given threads, seed and progress (the stage functions' last options).
inline airtree::Execution exec_with(int threads, uint64_t seed = 1,
                                    airtree::Progress progress = {}) {
  airtree::Execution e;
  e.threads = threads;
  e.seed = seed;
  e.progress = progress;
  return e;
}

// Path to a file under ../shared/data (the real CT scans), or "" when the folder is missing.
inline std::string shared_data(const std::string& rel) {
  std::string p = std::string(AIRTREE_SHARED_DATA) + "/" + rel;
  struct stat st;
  return ::stat(p.c_str(), &st) == 0 ? p : std::string();
}
inline std::string test_data(const std::string& rel) {
  return std::string(AIRTREE_TEST_DATA) + "/" + rel;
}
// The directories temp_dir() made, removed with what they hold when the test process ends
// (nothing cleans /tmp on a developer's machine or a CI runner; a crashed test leaves its own).
class TempDirs {
 public:
  ~TempDirs() {
    std::error_code ec;
    for (const std::string& d : dirs_) std::filesystem::remove_all(d, ec);
  }
  void add(std::string d) {
    std::lock_guard<std::mutex> lock(mutex_);
    dirs_.push_back(std::move(d));
  }

 private:
  std::mutex mutex_;
  std::vector<std::string> dirs_;
};
inline TempDirs& temp_dirs() {
  static TempDirs dirs;
  return dirs;
}
// A fresh temporary directory for a test, removed at the process's end.
inline std::string temp_dir() {
  char tmpl[] = "/tmp/airtree-test-XXXXXX";
  const char* d = ::mkdtemp(tmpl);
  if (!d) throw std::runtime_error("cannot make a temporary directory under /tmp");
  temp_dirs().add(d);
  return d;
}

}  // namespace airtree_test

// Skips the rest of a test case with a message when a shared data file is missing.
#define AIRTREE_REQUIRE_SHARED(var, rel)                   \
  std::string var = airtree_test::shared_data(rel);        \
  if (var.empty()) {                                       \
    MESSAGE("skipped: ../shared/data/" rel " is missing"); \
    return;                                                \
  }
