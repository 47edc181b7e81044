// Cancellation on the real LIDC-IDRI-0001 series (ISSUE 16 item 10): for every stage, a cancel
// requested 50 ms after the stage starts must make reconstruct() return kCancelled within 0.25 s
// of the request. The request comes from another thread (as from a host's "Stop" button), so a
// stage that does not poll its progress callback shows its full remaining time here.
//
// This is the one test with a time bound, because the bound is the contract (a workstation's
// cancel must feel immediate). What was
// measured (2026-12-16, LIDC, 2 threads, a loaded 2-core machine) before the stages polled: core
// points 2.3 s, decimation 1.9 s, Delaunay 66 s (one Qhull call), carving 3.3 s. Core points
// (between slices), decimation and carving (stage_ticker.h) now poll, and the Delaunay through
// Qhull's progress lines (delaunay.cpp).
#include <doctest/doctest.h>

#include <atomic>
#include <chrono>
#include <thread>

#include "airtree/io/volume_file.h"
#include "airtree/pipeline.h"
#include "test_util.h"

using namespace airtree;

namespace {

using Clock = std::chrono::steady_clock;

struct CancelProbe {
  Stage target = Stage::kCorePoints;
  std::atomic<bool> cancel{false};
  std::atomic<bool> started{false};
  Clock::time_point requested{};
  std::thread timer;

  static bool callback(void* user, Stage stage, uint64_t done, uint64_t total) {
    auto* self = static_cast<CancelProbe*>(user);
    // Decimation reports no progress: its start is the wall points' last report.
    const bool starts =
        stage == self->target || (self->target == Stage::kDecimate && stage == Stage::kWallPoints &&
                                  total > 0 && done == total);
    if (starts && !self->started.exchange(true)) {
      self->timer = std::thread([self] {
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
        self->requested = Clock::now();
        self->cancel.store(true);
      });
    }
    return !self->cancel.load();
  }
};

// Runs reconstruct() with a cancel requested 50 ms into `stage`; returns the seconds from the
// request to the return (negative when the stage was never reached).
double cancel_latency(const VolumeView& view, Stage stage, Status* status) {
  CancelProbe probe;
  probe.target = stage;
  Execution exec;
  exec.threads = 2;
  exec.progress.fn = &CancelProbe::callback;
  exec.progress.user = &probe;
  ReconstructResult result;
  *status = reconstruct(view, ReconstructParams{}, exec, &result);
  const Clock::time_point returned = Clock::now();
  if (probe.timer.joinable()) probe.timer.join();
  if (!probe.started) return -1;
  return std::chrono::duration<double>(returned - probe.requested).count();
}

void check_stage(Stage stage) {
  AIRTREE_REQUIRE_SHARED(dicom, "lidc-idri-0001/dicom");
  io::VolumeFile file;
  REQUIRE(io::open_volume(dicom, io::ReadOptions{}, &file).ok());
  Status st;
  const double latency = cancel_latency(file.view(), stage, &st);
  MESSAGE(std::string(stage_name(stage))
          << ": cancel honoured after " << latency << " s (" << st.detail << ")");
  REQUIRE(latency >= 0);
  CHECK(st.code == StatusCode::kCancelled);
  CHECK(latency <= 0.25);
}

}  // namespace

TEST_CASE("LIDC: a cancel during slice equalization returns within 0.25 s") {
  check_stage(Stage::kEqualize);
}
TEST_CASE("LIDC: a cancel during core points returns within 0.25 s") {
  check_stage(Stage::kCorePoints);  // polled between slices by the calling thread
}
TEST_CASE("LIDC: a cancel during the core filter returns within 0.25 s") {
  check_stage(Stage::kFilter);
}
TEST_CASE("LIDC: a cancel during wall points returns within 0.25 s") {
  check_stage(Stage::kWallPoints);
}
TEST_CASE("LIDC: a cancel during decimation returns within 0.25 s") {
  check_stage(Stage::kDecimate);
}
TEST_CASE("LIDC: a cancel during the Delaunay tetrahedralization returns within 0.25 s") {
  check_stage(Stage::kDelaunay);
}
TEST_CASE("LIDC: a cancel during carving returns within 0.25 s") { check_stage(Stage::kCarve); }
