// airtree — progress and cancel checks inside a long single-threaded loop (carving, Delaunay
// bookkeeping): cheap to call on every iteration, it looks at the clock every 1024 calls and
// calls the host's progress function at most every 50 ms, so a cancel is honoured within about
// 50 ms of loop time and the host sees at most ~20 calls per second (progress.h contract).
#pragma once

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

#include "airtree/progress.h"
#include "airtree/status.h"

namespace airtree::detail {

class StageTicker {
 public:
  StageTicker(const Progress& progress, Stage stage) : progress_(progress), stage_(stage) {
    last_ = Clock::now();
  }
  // Reports (done, total) when due; returns kCancelled when the host asked to stop.
  Status tick(uint64_t done, uint64_t total) {
    if ((++calls_ & 1023u) != 0) return Status::Ok();
    const Clock::time_point now = Clock::now();
    if (now - last_ < std::chrono::milliseconds(50)) return Status::Ok();
    last_ = now;
    return report(done, total);
  }
  // Reports when 50 ms have passed since the last report, whatever the call count (between
  // large pieces of work).
  Status report_if_due(uint64_t done, uint64_t total) {
    const Clock::time_point now = Clock::now();
    if (now - last_ < std::chrono::milliseconds(50)) return Status::Ok();
    last_ = now;
    return report(done, total);
  }
  // Reports now (phase boundaries).
  Status report(uint64_t done, uint64_t total) const {
    if (progress_.report(stage_, done, total)) return Status::Ok();
    return Status::Error(StatusCode::kCancelled, std::string(stage_name(stage_)) + ": cancelled");
  }

 private:
  using Clock = std::chrono::steady_clock;
  const Progress& progress_;
  Stage stage_;
  uint32_t calls_ = 0;
  Clock::time_point last_;
};

// A stable sort of v that ticks between pieces of work: stable-sorted runs of 2^16 elements, then
// bottom-up stable merges, so no single uninterruptible step handles more than one merge of two
// runs. The result is std::stable_sort's (stable merges of stable runs). Progress reports `done`.
template <typename T, typename Less>
Status sort_with_ticks(std::vector<T>* v, Less less, StageTicker* ticker, uint64_t done,
                       uint64_t total) {
  constexpr size_t kRun = size_t(1) << 16;
  const size_t n = v->size();
  for (size_t b = 0; b < n; b += kRun) {
    std::stable_sort(v->begin() + std::ptrdiff_t(b),
                     v->begin() + std::ptrdiff_t(std::min(n, b + kRun)), less);
    AIRTREE_TRY(ticker->report_if_due(done, total));
  }
  for (size_t width = kRun; width < n; width *= 2)
    for (size_t b = 0; b + width < n; b += 2 * width) {
      const auto first = v->begin() + std::ptrdiff_t(b);
      std::inplace_merge(first, first + std::ptrdiff_t(width),
                         v->begin() + std::ptrdiff_t(std::min(n, b + 2 * width)), less);
      AIRTREE_TRY(ticker->report_if_due(done, total));
    }
  return Status::Ok();
}

}  // namespace airtree::detail
