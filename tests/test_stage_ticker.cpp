// The interruptible pieces the long single-threaded stages use (white-box: engine/src).
#include <doctest/doctest.h>

#include <algorithm>
#include <vector>

#include "../engine/src/random.h"
#include "../engine/src/stage_ticker.h"

using namespace airtree;

TEST_CASE("sort_with_ticks gives std::stable_sort's order, ties included") {
  for (size_t n :
       {size_t(0), size_t(1), size_t(1000), size_t(65536), size_t(65537), size_t(300001)}) {
    Rng rng(5, n);
    std::vector<std::pair<int, int>> v(n);
    for (size_t i = 0; i < n; ++i) v[i] = {int(rng.uniform() * 50), int(i)};  // many ties on .first
    auto want = v;
    const auto less = [](const std::pair<int, int>& a, const std::pair<int, int>& b) {
      return a.first < b.first;
    };
    std::stable_sort(want.begin(), want.end(), less);
    detail::StageTicker ticker(Progress{}, Stage::kCarve);
    REQUIRE(detail::sort_with_ticks(&v, less, &ticker, 0, 1).ok());
    CHECK(v == want);
  }
}

TEST_CASE("a cancel reaches sort_with_ticks between its runs and merges") {
  std::vector<int> v(2000000);
  for (size_t i = 0; i < v.size(); ++i) v[i] = int((i * 2654435761u) % 1000003u);
  int calls = 0;
  Progress stop{[](void* u, Stage, uint64_t, uint64_t) {
                  ++*static_cast<int*>(u);
                  return false;
                },
                &calls};
  detail::StageTicker ticker(stop, Stage::kDecimate);
  // The first report comes once 50 ms have passed: spin until then, as a long stage would.
  Status s = Status::Ok();
  while (s.ok()) s = detail::sort_with_ticks(&v, std::less<int>(), &ticker, 0, 1);
  CHECK(s.code == StatusCode::kCancelled);
  CHECK(s.detail == "decimate: cancelled");
  CHECK(calls == 1);
}
