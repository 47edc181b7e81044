// airtree io — the library boundary guard: runs a callable that returns a Status and turns any
// exception escaping it into a Status, so that nothing is thrown across the boundary
// (STYLE.md "Embedding"). Every public io entry point that may allocate runs through it.
//
//   std::bad_alloc, std::length_error  -> kLimitExceeded "CONTEXT: out of memory"
//   any other exception                -> kInternal "CONTEXT: internal error: <what()>"
//
// `on_failure` (optional) runs when the result is not ok — for resetting the caller's outputs —
// whether the callable returned an error or threw. If even the message cannot be allocated, the
// Status carries the code with an empty detail. Header-only; depends on airtree/status.h only
// (so it can move there for the engine's own copies).
#pragma once

#include <exception>
#include <new>
#include <stdexcept>
#include <string>
#include <utility>

#include "airtree/status.h"

namespace airtree::io {

namespace boundary_detail {
inline Status make(StatusCode code, const std::string& context, const char* what,
                   const char* extra) noexcept {
  try {
    std::string d = context;
    d += ": ";
    d += what;
    if (extra != nullptr && *extra != '\0') {
      d += ": ";
      d += extra;
    }
    return Status::Error(code, std::move(d));
  } catch (...) {
    Status s;
    s.code = code;  // the detail stays empty: there was no memory left for it
    return s;
  }
}
struct NoCleanup {
  void operator()() const noexcept {}
};
}  // namespace boundary_detail

template <typename F, typename OnFailure = boundary_detail::NoCleanup>
Status guarded(const std::string& context, F&& fn, OnFailure&& on_failure = OnFailure{}) noexcept {
  Status s;
  try {
    s = std::forward<F>(fn)();
  } catch (const std::bad_alloc&) {
    s = boundary_detail::make(StatusCode::kLimitExceeded, context, "out of memory", nullptr);
  } catch (const std::length_error&) {
    s = boundary_detail::make(StatusCode::kLimitExceeded, context, "out of memory", nullptr);
  } catch (const std::exception& e) {
    s = boundary_detail::make(StatusCode::kInternal, context, "internal error", e.what());
  } catch (...) {
    s = boundary_detail::make(StatusCode::kInternal, context, "internal error", nullptr);
  }
  if (!s.ok()) {
    try {
      on_failure();
    } catch (...) {}
  }
  return s;
}

}  // namespace airtree::io
