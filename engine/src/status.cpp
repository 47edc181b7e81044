#include "airtree/status.h"
#include "airtree/progress.h"

namespace airtree {

const char* status_code_name(StatusCode code) noexcept {
  switch (code) {
    case StatusCode::kOk:
      return "ok";
    case StatusCode::kInvalidArgument:
      return "invalid_argument";
    case StatusCode::kIoError:
      return "io_error";
    case StatusCode::kInvalidInput:
      return "invalid_input";
    case StatusCode::kUnsupported:
      return "unsupported";
    case StatusCode::kLimitExceeded:
      return "limit_exceeded";
    case StatusCode::kNoAirway:
      return "no_airway";
    case StatusCode::kCancelled:
      return "cancelled";
    case StatusCode::kInternal:
      return "internal";
  }
  return "unknown";
}

const char* stage_name(Stage stage) noexcept {
  static const char* const kNames[] = {"read",        "equalize", "core_points", "filter",
                                       "wall_points", "decimate", "delaunay",    "carve",
                                       "check",       "tree",     "output"};
  const int s = int(stage);
  return (s >= 0 && s < int(Stage::kCount_)) ? kNames[s] : "unknown";
}

}  // namespace airtree
