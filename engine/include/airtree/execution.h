// airtree — how a stage runs: threads, the user's seed, the memory limit and progress/cancel.
//
// Every stage function takes one Execution; the pipeline passes the same one to each stage, so a
// host that calls the stages one by one with the same Execution gets exactly reconstruct()'s
// result. None of these fields changes a result except `seed`.
#pragma once

#include <cstdint>

#include "airtree/progress.h"

namespace airtree {

struct Execution {
  // Worker threads; 0 = all hardware threads (resolved by thread_count()). Results never depend
  // on it.
  int threads = 0;
  // The one seed of every random choice. A stage derives its own stream from it with
  // derive_stage_seed(seed, stage), so stages never share a stream.
  uint64_t seed = 1;
  // Hard limit on the engine's own allocations, in bytes; 0 = none. The pipeline checks its
  // estimate before each stage and returns kLimitExceeded instead of running it. The caller's
  // mapped volume is not counted.
  uint64_t memory_limit_bytes = 0;
  // Progress and cancellation (see progress.h).
  Progress progress;

  // threads, or the number of hardware threads when threads <= 0 (at least 1, at most 1024).
  int thread_count() const noexcept;
};

// The seed of one stage derived from the user's seed (splitmix64 finaliser): 1 = core filter,
// 2 = wall points. Stages call it themselves; exposed for tests and for hosts that want to know.
uint64_t derive_stage_seed(uint64_t seed, uint64_t stage) noexcept;

}  // namespace airtree
