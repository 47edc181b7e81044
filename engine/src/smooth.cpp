// Taubin lambda/mu smoothing of a triangle mesh (smooth.h).
#include "airtree/smooth.h"

#include <algorithm>
#include <new>
#include <string>
#include <vector>

namespace airtree {

namespace {

// One Laplacian step x += factor * (mean of neighbours - x) for every vertex, from `from` into
// `to` (Jacobi: every vertex sees its neighbours' positions before the step).
void laplacian_step(const std::vector<uint32_t>& start, const std::vector<uint32_t>& adj,
                    double factor, const std::vector<float>& from, std::vector<float>* to) {
  const size_t nv = start.size() - 1;
  for (size_t v = 0; v < nv; ++v) {
    const uint32_t b = start[v], e = start[v + 1];
    if (b == e) {
      for (int a = 0; a < 3; ++a) (*to)[3 * v + a] = from[3 * v + a];
      continue;
    }
    double mean[3] = {0, 0, 0};
    for (uint32_t k = b; k < e; ++k)
      for (int a = 0; a < 3; ++a) mean[a] += from[3 * size_t(adj[k]) + a];
    const double inv = 1.0 / double(e - b);
    for (int a = 0; a < 3; ++a) {
      const double x = from[3 * v + a];
      (*to)[3 * v + a] = float(x + factor * (mean[a] * inv - x));
    }
  }
}

}  // namespace

Status smooth_mesh(TriMesh* mesh, const SmoothParams& p, const Progress& progress,
                   SmoothStats* stats) {
  if (stats) *stats = SmoothStats{};
  AIRTREE_FAIL_IF(mesh == nullptr, StatusCode::kInvalidArgument, "smooth: null mesh");
  AIRTREE_FAIL_IF(p.smooth_iterations < 0, StatusCode::kInvalidArgument,
                  "smooth: smooth_iterations must be at least 0");
  AIRTREE_FAIL_IF(!(p.smooth_lambda > 0 && p.smooth_lambda <= 1), StatusCode::kInvalidArgument,
                  "smooth: smooth_lambda must be in (0, 1]");
  AIRTREE_FAIL_IF(!(p.smooth_mu >= -1 && p.smooth_mu < 0), StatusCode::kInvalidArgument,
                  "smooth: smooth_mu must be in [-1, 0)");
  if (p.smooth_iterations == 0) return Status::Ok();
  const size_t nv = mesh->vertex_count(), nt = mesh->triangle_count();
  for (uint32_t idx : mesh->triangles)
    AIRTREE_FAIL_IF(idx >= nv, StatusCode::kInvalidArgument,
                    "smooth: triangle index " + std::to_string(idx) + " out of range");
  try {
    // Edge neighbours in CSR form: every directed edge of every triangle, both ways, sorted and
    // made unique per vertex (an interior edge is seen from its two triangles).
    std::vector<uint64_t> edges;
    edges.reserve(6 * nt);
    for (size_t t = 0; t < nt; ++t)
      for (int c = 0; c < 3; ++c) {
        const uint64_t a = mesh->triangles[3 * t + c], b = mesh->triangles[3 * t + (c + 1) % 3];
        if (a == b) continue;
        edges.push_back(a << 32 | b);
        edges.push_back(b << 32 | a);
      }
    std::sort(edges.begin(), edges.end());
    edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
    std::vector<uint32_t> start(nv + 1, 0), adj(edges.size());
    for (size_t k = 0; k < edges.size(); ++k) {
      ++start[size_t(edges[k] >> 32) + 1];
      adj[k] = uint32_t(edges[k] & 0xffffffffu);
    }
    for (size_t v = 0; v < nv; ++v) start[v + 1] += start[v];
    std::vector<uint64_t>().swap(edges);

    std::vector<float> tmp(mesh->vertices.size());
    const uint64_t total = uint64_t(p.smooth_iterations);
    for (int it = 0; it < p.smooth_iterations; ++it) {
      laplacian_step(start, adj, p.smooth_lambda, mesh->vertices, &tmp);
      laplacian_step(start, adj, p.smooth_mu, tmp, &mesh->vertices);
      if (stats) stats->iterations = it + 1;
      if (!progress.report(Stage::kCarve, uint64_t(it + 1), total))
        return Status::Error(StatusCode::kCancelled, "carve: cancelled");
    }
  } catch (const std::bad_alloc&) {
    return Status::Error(StatusCode::kLimitExceeded, "smooth: out of memory");
  }
  return Status::Ok();
}

}  // namespace airtree
