// airtree — progress and cancel checks inside a long single-threaded loop (carving, Delaunay
// bookkeeping): cheap to call on every iteration, it looks at the clock every 1024 calls and
// calls the host's progress function at most every 50 ms, so a cancel is honoured within about
// 50 ms of loop time and the host sees at most ~20 calls per second (progress.h contract).
#pragma once

#include <chrono>
#include <cstdint>
#include <string>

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

}  // namespace airtree::detail
