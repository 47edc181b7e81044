#include "airtree/execution.h"

#include <algorithm>
#include <thread>

namespace airtree {

int Execution::thread_count() const noexcept {
  if (threads > 0) return std::min(threads, 1024);
  return int(std::min(1024u, std::max(1u, std::thread::hardware_concurrency())));
}

uint64_t derive_stage_seed(uint64_t seed, uint64_t stage) noexcept {
  // splitmix64 finaliser: different stages get unrelated streams from one user seed.
  uint64_t z = seed + 0x9e3779b97f4a7c15ull * (stage + 1);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

}  // namespace airtree
