// airtree — wall points by ray casting (paper III-C).
#pragma once

#include <cstdint>
#include <vector>

#include "airtree/execution.h"
#include "airtree/points.h"
#include "airtree/status.h"
#include "airtree/volume.h"

namespace airtree {

struct WallPointParams {
  int rays = 200;         // R random unit directions per core point (uniform in physical space)
  double ray_step = 0.5;  // marching step, in mean spacings (see ray_fine_anisotropy)
  double ray_tolerance = 1e-3;  // bisection stops below this length (mean-spacing units)
  // Ours, beyond the paper: how the R directions of one core point are drawn. 0 = independent
  // uniform random directions (the paper). 1 = stratified: the R points of the spherical
  // Fibonacci lattice under one uniform random rotation per core point, so every core point's
  // rays cover the sphere evenly (no clusters, no gaps). Off by default: on the bundled crop it
  // kept 15 % more points after decimation (evenly spread rays merge less) for no measurable gain
  // in seed-to-seed stability over streak_refine alone (docs/stability.md).
  int ray_pattern = 0;
  // Empty-space skipping: per-8^3-block maxima (computed lazily where rays go) let a ray jump
  // over blocks entirely below its threshold. It never changes the output (the skipped samples
  // are provably below the threshold). 0: off, otherwise on. Off by default: on the benchmark
  // sets it was no faster (synthetic tubes) or 20% slower (the 512x512x400 phantom), since most
  // rays are short; it may pay off on scans where many rays cross large dark regions.
  int space_skipping = 0;
  // Ours, beyond the paper: after the threshold crossing, move the wall point out to the
  // half-maximum of the ray's own lumen-to-wall rise, searched up to edge_window mean spacings
  // past the crossing (see cast_ray in wall_points.cpp; the unit as for ray_step). 0 = the
  // paper's threshold crossing.
  double edge_window = 2.0;
  // Ours, beyond the paper (issue 17): on a grid whose largest spacing exceeds ray_fine_anisotropy
  // x its smallest (thick slices: 0.7 x 0.7 x 5 mm is 7.1), ray_step and edge_window are in units
  // of the smallest spacing instead of the mean, so a ray samples the fine in-plane structure at
  // the same density as on a thin-slice scan. In mean spacings (2.1 mm at 5 mm) the 1.1 mm step
  // and the 4.3 mm window skipped over the in-plane walls of the oblique left main bronchus of
  // LIDC-IDRI-0001 averaged to 5 mm, whose lumen then filled with wall points and was lost.
  // Every thin-slice scan here is below 4 (LIDC-IDRI-0001 at 2.5 mm: 3.6). 0 = always the mean
  // spacing (the paper).
  double ray_fine_anisotropy = 4.0;
  // Ours, beyond the paper (issue 17): on those grids the edge window is this many smallest
  // spacings instead of edge_window (0 = edge_window; none when edge_window is 0). A slab
  // averages the lumen-to-wall rise of a bronchus cut obliquely over millimetres, so two spacings
  // (1.4 mm at 0.7 mm) stopped on its slope: the phantom's lobar bronchi at 0.7 x 0.7 x 5 mm had
  // their wall points 1.7-2.0 mm inside the lumen and lost 0.3-0.7 of their centrelines. At 6
  // (4.2 mm; about the two mean spacings of the paper's unit at 5 mm) their offset is 0.4-1.0 mm,
  // Dice +0.01-0.05 on seeds 1-6, and LIDC-IDRI-0001 at 7.5 mm reaches the left hilum on four of
  // six seeds (none before); docs/thick_slices.md. Cost there: 28-31 % more time (more points
  // survive the decimation). Thin-slice scans are below the anisotropy bound and unchanged.
  double fine_edge_window = 6.0;
  // Ours, beyond the paper: where the ray's rise is a ridge (the intensity falls clearly after
  // its first maximum: a thin wall with lung beyond), move the half-maximum point this share of
  // the way to the ridge's crest, since blur puts the half maximum of a wall thinner than the
  // blur inside the lumen. 0 = the half maximum (needs edge_window > 0).
  double ridge_shift = 0.5;
  // The ridge shift applies only to thin-slice scans, whose largest spacing is at most this (mm):
  // on coarse or thick-slice scans the ridge within the window is often another structure; it
  // made the carving leak on the elastix hemithorax (2.7 x 5 mm: 60 -> 500 mL) and lost the right
  // middle lobe bronchus of LIDC-IDRI-0001 (0.7 x 0.7 x 2.5 mm).
  double ridge_max_spacing_mm = 1.25;
  // Ours, beyond the paper: a ray whose threshold crossing lies closer to its core point than
  // min_ray_length_factor * r (r as for ray_length_factor) is dropped. The wall of the core point's
  // own airway is at least about r away (r is the radius of the disk of the slice component's
  // area; an oblique cut only lengthens it), so such a crossing lies inside the lumen: in a
  // small bronchus, whose centre partial volume lifts to about the separating threshold, the
  // first brighter sample. Those points split the lumen's tetrahedra. 0 = keep every ray (the paper).
  double min_ray_length_factor = 0.0;
  // Ours, beyond the paper: a ray longer than ray_length_factor * r + 2 mean spacings, with r
  // the radius of the disk of the core point's component area (size pixels of its slice), is
  // dropped instead of marching on. Where an airway wall is thin or blurred below the threshold,
  // the paper's unbounded rays escape into the lung and scatter wall points over the lung
  // surface, and the carving then takes the whole lung as airway. 0 = unbounded (the paper).
  double ray_length_factor = 3.0;
};

// Casts params.rays rays from every core point; intensity by volume.sample() (trilinear, value()
// semantics). A ray stops where the intensity first reaches the point's threshold (bisection
// between the last two samples), or at its exit from [0, dims-1]^3; a ray longer than the
// ray_length_factor bound is dropped. With edge_window > 0 a threshold hit then moves out to the
// half maximum of the ray's own rise (see WallPointParams). Each wall point carries its core
// point's uncertainty and, as feature_mm, the radius of the disk of the core point's component
// (size pixels of its slice). Output: the kept rays per point in input order, identical
// for any thread count. Ray directions of core point i come from
// Rng(derive_stage_seed(exec.seed, 2), i) (engine/src/random.h), uniform in physical space.
// A core point that is outside the box, non-finite, or whose own sample is already >= its
// threshold emits no wall point (all its rays would stop at the point itself).
// The volume's slices are read, never retained. Returns kOk, kInvalidArgument (rays < 1,
// step outside [1e-3, 1e3], tolerance outside [1e-9, 1e3], ray_length_factor or edge_window
// out of range, no slices),
// kLimitExceeded (more than 2^40 rays or out of memory), kCancelled.
Status compute_wall_points(const VolumeView& volume, const std::vector<CorePoint>& cores,
                           const WallPointParams& params, const Execution& exec,
                           std::vector<WallPoint>* out);

}  // namespace airtree
