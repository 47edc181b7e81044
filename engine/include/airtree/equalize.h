// airtree — slice intensity equalization (paper IV).
//
// The paper divides every voxel of a slice by the slice's mean intensity. Raw HU can be negative,
// so we equalize u = HU + 1024 (clamped at 0, so that -2048 field-of-view padding does not pull a
// mean down) and keep values in HU-like units:
//   value = (HU + 1024) * gain[k] - 1024,   gain[k] = mean_all(u) / mean_k(u)
// Slices are the k slices (axial for a standard chest CT). No copy of the volume is made: the
// gains are attached to a VolumeView through VolumeView::slice_gain.
#pragma once

#include <vector>

#include "airtree/execution.h"
#include "airtree/status.h"
#include "airtree/volume.h"

namespace airtree {

struct EqualizeParams {
  bool enabled = true;  // when false, every gain is 1
};

// Computes dims[2] gains into *gains (resized). One pass over the volume.
// Returns kOk, or kCancelled.
Status compute_slice_gains(const VolumeView& volume, const EqualizeParams& params,
                           const Execution& exec, std::vector<float>* gains);

}  // namespace airtree
