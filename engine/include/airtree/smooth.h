// airtree — optional smoothing of the carved surface for CFD and 3D printing (ours, beyond the
// paper).
//
// The carved surface is a union of Delaunay triangles between wall points: faithful, but faceted
// at the scale of the wall-point spacing, which CFD meshers and printers reproduce as roughness.
// smooth_mesh applies G. Taubin's lambda/mu filter ("A signal processing approach to fair surface
// design", SIGGRAPH 1995): a Laplacian step with a positive factor lambda, then one with a
// negative factor mu (|mu| > lambda), N times. The pair is a low-pass filter that removes the
// facets without the shrinkage of plain Laplacian smoothing. Uniform (umbrella) weights: the
// operator is affine-invariant, so smoothing ijk vertices equals smoothing world vertices.
// Topology is unchanged: a closed manifold stays closed and manifold.
#pragma once

#include <cstddef>

#include "airtree/mesh.h"
#include "airtree/progress.h"
#include "airtree/status.h"

namespace airtree {

struct SmoothParams {
  // N, the number of lambda/mu pass pairs; 0 = no smoothing (the default: the carved surface).
  int smooth_iterations = 0;
  // lambda > 0, the shrinking step; mu < 0 with |mu| > lambda, the inflating step. Taubin's
  // pass-band frequency is 1/lambda + 1/mu (0.11 for the defaults).
  double smooth_lambda = 0.5;
  double smooth_mu = -0.53;
};

struct SmoothStats {
  int iterations = 0;  // pass pairs done
};

// Smooths *mesh in place: every vertex moves towards (lambda) then away from (mu) the mean of its
// edge neighbours; a vertex on no triangle stays. Triangles are unchanged. Reports progress as
// Stage::kCarve (the stage it runs in) after each pass pair and honours a cancel there.
// Returns kOk (also for iterations 0: mesh unchanged); kInvalidArgument (iterations < 0, lambda
// not in (0, 1], mu not in [-1, 0), a triangle index out of range); kCancelled; kLimitExceeded
// (out of memory).
Status smooth_mesh(TriMesh* mesh, const SmoothParams& params, const Progress& progress,
                   SmoothStats* stats);

}  // namespace airtree
