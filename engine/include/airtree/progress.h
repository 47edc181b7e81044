// airtree — progress reporting and cancellation (one small interface, polled in outer loops only).
#pragma once

#include <cstdint>

namespace airtree {

enum class Stage : int {
  kRead = 0,
  kEqualize,
  kCorePoints,
  kFilter,
  kWallPoints,
  kDecimate,
  kDelaunay,
  kCarve,
  kCheck,
  kTree,  // airway tree analysis (optional, ReconstructParams::analyze_tree)
  kOutput,
  kCount_
};

// Stable lower-case name, e.g. "core_points". Never null.
const char* stage_name(Stage stage) noexcept;

// Called from the thread that called the stage function (never from worker threads), at most a
// few hundred times per stage. Return false to cancel: the stage then returns kCancelled.
using ProgressFn = bool (*)(void* user, Stage stage, uint64_t done, uint64_t total);

struct Progress {
  ProgressFn fn = nullptr;
  void* user = nullptr;

  bool report(Stage stage, uint64_t done, uint64_t total) const {
    return fn == nullptr || fn(user, stage, done, total);
  }
};

}  // namespace airtree
