// airtree — status codes returned by every public function.
//
// The library never throws across its boundary, never prints, never calls exit() or abort().
// Every failure is a StatusCode plus a one-line detail. For file problems the detail has the form
// "PATH: FORMAT: what is wrong" (for example "scan.nii: nifti: dim[3] = -5").
#pragma once

#include <string>
#include <utility>

namespace airtree {

enum class StatusCode : int {
  kOk = 0,
  kInvalidArgument,  // a parameter passed by the caller is out of range
  kIoError,          // a file could not be opened, mapped, read or written
  kInvalidInput,     // a file or data set is malformed (names the field)
  kUnsupported,      // well-formed but not supported (e.g. a compressed DICOM transfer syntax)
  kLimitExceeded,    // a memory budget, voxel-count or size limit would be exceeded
  kNoAirway,         // the pipeline ran but found no airway (detail gives the reason)
  kCancelled,        // the progress callback asked to stop
  kInternal,         // a bug or a failure inside a dependency (Qhull), with its message
};

// Stable lower-case name of a code, e.g. "invalid_input". Never null.
const char* status_code_name(StatusCode code) noexcept;

struct Status {
  StatusCode code = StatusCode::kOk;
  std::string detail;

  bool ok() const noexcept { return code == StatusCode::kOk; }
  static Status Ok() { return Status{}; }
  static Status Error(StatusCode c, std::string d) { return Status{c, std::move(d)}; }
};

// Error-path helpers for implementation files (zstd style): keep each check on one line.
#define AIRTREE_FAIL_IF(cond, code, detail_expr)                      \
  do {                                                                \
    if (cond) return ::airtree::Status::Error((code), (detail_expr)); \
  } while (0)
#define AIRTREE_TRY(expr)                                      \
  do {                                                         \
    ::airtree::Status airtree_try_status_ = (expr);            \
    if (!airtree_try_status_.ok()) return airtree_try_status_; \
  } while (0)

}  // namespace airtree
