// airtree-diagnose: per-generation, per-stage diagnosis of the pipeline on the phantom (issue 10).
//
//   airtree-diagnose [--seed N] [--spacing X,Y,Z] [--generations N] [--noise HU] [--blur-mm S]
//                    [--upsample F] [--threads N]
// --upsample F renders the phantom at the spacing, then resamples its image trilinearly to the
// spacing / F (same field of view, same tree; the truth and the scores on the finer grid): the
// reconstruction of an interpolated scan, an experiment on where depth is lost.
//                    [--run-seed N] [--set NAME=VALUE]... [--branches G] [--slab N]
//   (--run-seed: the pipeline's seed; --branches G: also list generation G branch by branch;
//   --slab N: average every N consecutive slices into one N times thicker, as a thick-slice
//   reconstruction does and tests/make_thick.py does to a real series: --spacing 0.7,0.7,1
//   --slab 5 is test_e2e_thick's 0.7 x 0.7 x 5 mm phantom)
//
// Generates the phantom (default: 0.65 x 0.65 x 0.8 mm, noise 40 HU, generations 0-10), runs the
// whole pipeline keeping every intermediate point set, scan-converts the mesh and prints the table
// of tools/phantom/include/phantom/diagnose.h (markdown) plus the totals. --set changes one engine
// parameter by its registry name (airtree params), so that a change can be measured against its "off".
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include "airtree/core_filter.h"
#include "airtree/parameters.h"
#include "airtree/pipeline.h"
#include "airtree/rasterize.h"
#include "phantom/diagnose.h"
#include "phantom/phantom.h"
#include "phantom/score.h"

using namespace airtree;

namespace {

// NAME=VALUE with a parameter name of the registry (airtree params), e.g. ridge_shift=0.
bool set_param(ReconstructParams* p, const std::string& kv) {
  const size_t eq = kv.find('=');
  if (eq == std::string::npos) return false;
  const std::string value = kv.substr(eq + 1);
  const double v = value == "inf" ? HUGE_VAL : std::atof(value.c_str());
  return set_parameter(p, kv.substr(0, eq).c_str(), v).ok();
}

int usage() {
  std::fputs(
      "usage: airtree-diagnose [--seed N] [--spacing X,Y,Z] [--generations N] [--noise HU]\n"
      "                        [--blur-mm S] [--upsample F] [--threads N] [--run-seed N] [--set "
      "NAME=VALUE]... "
      "[--branches G] [--slab N]\n",
      stderr);
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  PhantomParams pp;
  ReconstructParams rp;
  rp.check.enforce = false;  // measure whatever comes out
  Execution exec;
  exec.threads = 1;
  double spacing[3] = {pp.spacing[0], pp.spacing[1], pp.spacing[2]};
  int list_generation = -1;
  double blur_mm = -1;  // the partial-volume blur in mm instead of PhantomParams' voxels
  double upsample = 1;  // resample the phantom's image to spacing / upsample (trilinear)
  int slab = 1;         // average this many consecutive slices into one
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (i + 1 >= argc) return usage();
    const char* v = argv[++i];
    if (a == "--seed")
      pp.seed = std::strtoull(v, nullptr, 10);
    else if (a == "--spacing") {
      if (std::sscanf(v, "%lf,%lf,%lf", &spacing[0], &spacing[1], &spacing[2]) != 3) return usage();
    } else if (a == "--generations")
      pp.generations = std::atoi(v);
    else if (a == "--noise")
      pp.noise_hu = std::atof(v);
    else if (a == "--blur-mm")
      blur_mm = std::atof(v);
    else if (a == "--upsample")
      upsample = std::atof(v);
    else if (a == "--slab")
      slab = std::atoi(v);
    else if (a == "--threads")
      exec.threads = std::atoi(v);
    else if (a == "--branches")
      list_generation = std::atoi(v);
    else if (a == "--run-seed")
      exec.seed = std::strtoull(v, nullptr, 10);
    else if (a == "--set") {
      if (!set_param(&rp, v)) {
        std::fprintf(stderr, "airtree-diagnose: unknown or malformed --set '%s'\n", v);
        return 2;
      }
    } else
      return usage();
  }
  for (int d = 0; d < 3; ++d) {
    pp.spacing[d] = spacing[d];
    pp.dims[d] = int64_t(kPhantomFieldOfViewMm[d] / spacing[d] + 0.5);
  }
  // One sigma in voxels serves every axis (PhantomParams): the mean spacing converts.
  if (blur_mm >= 0) pp.blur_sigma_vox = blur_mm * 3.0 / (spacing[0] + spacing[1] + spacing[2]);
  std::vector<int16_t> hu;
  VolumeGeometry g;
  PhantomTruth truth;
  Status s = make_phantom(pp, &hu, &g, &truth);
  if (!s.ok()) {
    std::fprintf(stderr, "airtree-diagnose: %s\n", s.detail.c_str());
    return 1;
  }
  if (upsample != 1) {
    if (!(upsample > 0.25 && upsample <= 4)) return usage();
    PhantomParams fine = pp;
    for (int d = 0; d < 3; ++d) {
      fine.spacing[d] = spacing[d] / upsample;
      fine.dims[d] = int64_t(kPhantomFieldOfViewMm[d] / fine.spacing[d] + 0.5);
    }
    VolumeGeometry fg;
    PhantomTruth ft;
    s = make_phantom_truth(fine, &ft, &fg);
    if (!s.ok()) {
      std::fprintf(stderr, "airtree-diagnose: %s\n", s.detail.c_str());
      return 1;
    }
    const int64_t nx = g.dims[0], ny = g.dims[1];
    std::vector<int16_t> out(size_t(fg.dims[0] * fg.dims[1] * fg.dims[2]));
    for (int64_t k = 0; k < fg.dims[2]; ++k)
      for (int64_t j = 0; j < fg.dims[1]; ++j)
        for (int64_t i = 0; i < fg.dims[0]; ++i) {
          const int64_t c[3] = {i, j, k};
          double f[3];
          int64_t b[3];
          for (int d = 0; d < 3; ++d) {
            const double x =
                (fg.origin[d] + fg.spacing[d] * double(c[d]) - g.origin[d]) / g.spacing[d];
            const double xc = std::fmin(std::fmax(x, 0.0), double(g.dims[d] - 1));
            b[d] = std::min<int64_t>(int64_t(xc), g.dims[d] - 2);
            f[d] = xc - double(b[d]);
          }
          double v = 0;
          for (int q = 0; q < 8; ++q) {
            const int64_t ii = b[0] + (q & 1), jj = b[1] + ((q >> 1) & 1), kk = b[2] + (q >> 2);
            const double w = ((q & 1) ? f[0] : 1 - f[0]) * (((q >> 1) & 1) ? f[1] : 1 - f[1]) *
                             ((q >> 2) ? f[2] : 1 - f[2]);
            v += w * double(hu[size_t((kk * ny + jj) * nx + ii)]);
          }
          out[size_t((k * fg.dims[1] + j) * fg.dims[0] + i)] = int16_t(std::lround(v));
        }
    hu.swap(out);
    g = fg;
    truth = std::move(ft);
  }
  if (slab != 1) {
    if (!(slab > 1 && slab <= g.dims[2] / 2 && upsample == 1)) return usage();
    // The truth stays in world mm; the thick grid's slice k is the mean of slices
    // k * slab ... k * slab + slab - 1, centred between them (identity direction).
    const size_t plane = size_t(g.dims[0] * g.dims[1]);
    VolumeGeometry thick = g;
    thick.dims[2] = g.dims[2] / slab;
    thick.spacing[2] = g.spacing[2] * slab;
    thick.origin[2] = g.origin[2] + 0.5 * (slab - 1) * g.spacing[2];
    std::vector<int16_t> out(plane * size_t(thick.dims[2]));
    for (size_t k = 0; k < size_t(thick.dims[2]); ++k)
      for (size_t p = 0; p < plane; ++p) {
        int sum = 0;
        for (int q = 0; q < slab; ++q) sum += hu[(k * size_t(slab) + size_t(q)) * plane + p];
        out[k * plane + p] = int16_t(std::lround(double(sum) / slab));
      }
    hu.swap(out);
    g = thick;
  }
  std::vector<const unsigned char*> slices(size_t(g.dims[2]));
  for (size_t k = 0; k < slices.size(); ++k)
    slices[k] =
        reinterpret_cast<const unsigned char*>(hu.data() + k * size_t(g.dims[0] * g.dims[1]));
  VolumeView view;
  view.geometry = g;
  view.type = VoxelType::kI16;
  view.slices = slices.data();
  rp.keep_intermediates = true;
  ReconstructResult r;
  const auto t0 = std::chrono::steady_clock::now();
  s = reconstruct(view, rp, exec, &r);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (!s.ok()) {
    std::fprintf(stderr, "airtree-diagnose: reconstruct: %s\n", s.detail.c_str());
    return 1;
  }
  // The filter's input: its selection C (the K lowest-uncertainty, with the size-band quota).
  std::vector<uint32_t> order;
  s = select_core_points(r.core_points, g, rp.filter, &order);
  if (!s.ok()) {
    std::fprintf(stderr, "airtree-diagnose: %s\n", s.detail.c_str());
    return 1;
  }
  std::vector<CorePoint> selected;
  for (uint32_t i : order) selected.push_back(r.core_points[i]);
  std::vector<uint8_t> mask;
  s = rasterize_mesh(r.mesh, g, &mask);
  if (!s.ok()) {
    std::fprintf(stderr, "airtree-diagnose: rasterize: %s\n", s.detail.c_str());
    return 1;
  }
  DiagnoseInputs in;
  in.core = &r.core_points;
  in.selected = &selected;
  in.filtered = &r.filtered_points;
  in.wall = &r.wall_points;
  in.mask = mask.data();
  Diagnosis d;
  s = diagnose_reconstruction(truth, g, in, ScoreParams{}, &d);
  if (!s.ok()) {
    std::fprintf(stderr, "airtree-diagnose: %s\n", s.detail.c_str());
    return 1;
  }
  std::printf(
      "phantom seed %llu, %lldx%lldx%lld voxels of %.3gx%.3gx%.3g mm, noise %.0f HU, %zu branches; "
      "reconstruct %.1f s (%d thread%s, with intermediates)\n",
      (unsigned long long)pp.seed, (long long)g.dims[0], (long long)g.dims[1], (long long)g.dims[2],
      g.spacing[0], g.spacing[1], g.spacing[2], pp.noise_hu, truth.branches.size(), secs,
      exec.thread_count(), exec.thread_count() == 1 ? "" : "s");
  std::printf(
      "core points %zu, selected %zu (%.1f %% off the airways), filtered %zu, wall %zu, decimated "
      "%zu\n",
      r.core_points.size(), selected.size(), 100 * d.selected_outside_share,
      r.filtered_points.size(), r.wall_points.size(), r.decimated_points.size());
  std::printf("carve: %zu lumen seed tetrahedra, %zu cavities (%zu tetrahedra)\n",
              r.carve_stats.lumen_seed_tets, r.carve_stats.cavities, r.carve_stats.cavity_tets);
  std::printf(
      "\n| gen | branches | (a) core | (b) selected | (c) filtered | (d) walled | (e) carved | "
      "detected | radius bias mm | wall offset mm | wall inside |\n");
  std::printf("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
  for (const GenerationDiagnosis& x : d.per_generation)
    std::printf(
        "| %d | %lld | %.2f | %.2f | %.2f | %.2f | %.2f | %lld (%.2f) | %+.2f | %+.2f | %.2f |\n",
        x.generation, (long long)x.branch_count, x.core, x.selected, x.filtered, x.walled, x.carved,
        (long long)x.branches_detected_count, x.branches_detected, x.radius_bias_mm,
        x.wall_offset_mm, x.wall_inside);
  if (list_generation >= 0) {
    std::printf(
        "\n| branch | gen | radius mm | length mm | (a) core | (b) selected | (c) filtered | "
        "(d) walled | (e) carved | detected |\n");
    std::printf("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|\n");
    for (size_t b = 0; b < d.per_branch.size(); ++b) {
      const BranchDiagnosis& x = d.per_branch[b];
      if (x.generation != list_generation) continue;
      std::printf("| %zu | %d | %.2f | %.1f | %.2f | %.2f | %.2f | %.2f | %.2f | %s |\n", b,
                  x.generation, x.radius_mm, x.length_mm, x.core, x.selected, x.filtered, x.walled,
                  x.carved, x.detected ? "yes" : "no");
    }
  }
  std::printf(
      "\ntree length %.3f, branches %.3f, leakage %.4f, Dice %.3f, mask %.1f mL of %.1f mL true "
      "lumen\n",
      d.score.tree_length_detected, d.score.branches_detected, d.score.leakage, d.dice,
      d.mask_volume_ml, d.lumen_volume_ml);
  return 0;
}
