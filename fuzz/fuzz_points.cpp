// libFuzzer target for the point-cloud PLY reader (`airtree wall-points --filtered FILE` reads
// core points a user hands it). A refusal must be a one-line message and leave no points.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "airtree/io/point_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::vector<airtree::CorePoint> points;
  const airtree::Status st =
      airtree::io::parse_core_points_ply(data, size, "fuzz.input", &points, size_t(1) << 20);
  if (st.ok()) {
    if (points.size() > (size_t(1) << 20)) __builtin_trap();
  } else if (st.detail.empty() || st.detail.find('\n') != std::string::npos || !points.empty()) {
    __builtin_trap();
  }
  return 0;
}
