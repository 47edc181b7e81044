// Private: a chunked parallel loop for the point stages (filter, wall points).
//
// Work items are independent and each writes only its own output slot, so results do not depend
// on the thread count. Progress is reported from the calling thread only (progress.h contract),
// which also works on chunks; workers never call back into the host.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <new>
#include <thread>
#include <vector>

#include "airtree/progress.h"
#include "airtree/status.h"

namespace airtree {
namespace detail {

// Runs fn(begin, end) over [0, count) in chunks on `threads` threads (the caller included).
// fn must not throw except std::bad_alloc. Returns kOk, kCancelled, kLimitExceeded (bad_alloc)
// or kInternal (a thread could not be started).
template <typename Fn>
Status parallel_chunks(size_t count, int threads, Stage stage, const Progress& progress,
                       const char* what, Fn&& fn) {
  if (count == 0)
    return progress.report(stage, 0, 0)
               ? Status::Ok()
               : Status::Error(StatusCode::kCancelled, std::string(what) + ": cancelled");
  // At most ~256 chunks keeps progress calls within "a few hundred"; at least 16 items per chunk.
  const size_t chunk = std::max<size_t>(16, (count + 255) / 256);
  const size_t chunk_count = (count + chunk - 1) / chunk;
  std::atomic<size_t> next{0}, done{0};
  std::atomic<bool> stop{false}, oom{false};
  auto work = [&]() {
    for (;;) {
      if (stop.load(std::memory_order_relaxed)) return;
      const size_t c = next.fetch_add(1, std::memory_order_relaxed);
      if (c >= chunk_count) return;
      const size_t b = c * chunk, e = std::min(count, b + chunk);
      try {
        fn(b, e);
      } catch (const std::bad_alloc&) {
        oom.store(true);
        stop.store(true);
        return;
      } catch (...) {
        oom.store(true);
        stop.store(true);
        return;
      }
      done.fetch_add(e - b, std::memory_order_release);
    }
  };
  const int extra =
      std::max(0, std::min<int>(threads, int(std::min<size_t>(chunk_count, 256))) - 1);
  std::vector<std::thread> pool;
  bool spawn_failed = false;
  try {
    pool.reserve(size_t(extra));
    for (int t = 0; t < extra; ++t) pool.emplace_back(work);
  } catch (...) {
    spawn_failed = true;
    stop.store(true);
  }
  bool cancelled = false;
  // The calling thread works chunk by chunk and reports between chunks.
  while (!spawn_failed && !stop.load(std::memory_order_relaxed)) {
    const size_t c = next.fetch_add(1, std::memory_order_relaxed);
    if (c >= chunk_count) break;
    const size_t b = c * chunk, e = std::min(count, b + chunk);
    try {
      fn(b, e);
    } catch (...) {
      oom.store(true);
      stop.store(true);
      break;
    }
    done.fetch_add(e - b, std::memory_order_release);
    if (!progress.report(stage, done.load(std::memory_order_acquire), count)) {
      cancelled = true;
      stop.store(true);
    }
  }
  for (auto& t : pool) t.join();
  if (spawn_failed)
    return Status::Error(StatusCode::kInternal, std::string(what) + ": cannot start a thread");
  if (oom.load())
    return Status::Error(StatusCode::kLimitExceeded, std::string(what) + ": out of memory");
  if (cancelled) return Status::Error(StatusCode::kCancelled, std::string(what) + ": cancelled");
  if (!progress.report(stage, count, count))
    return Status::Error(StatusCode::kCancelled, std::string(what) + ": cancelled");
  return Status::Ok();
}

}  // namespace detail
}  // namespace airtree
