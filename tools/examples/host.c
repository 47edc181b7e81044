/* An example host of the C API (airtree/airtree.h), as a scanner-side program would embed it:
 * open a scan, set a few parameters, reconstruct with a progress callback that can cancel,
 * copy the mesh out, write it. Built and run by the tests (also under ASan/UBSan in CI).
 *
 *   airtree_example_host INPUT OUT.ply [--cancel-at STAGE] [--memory-mb N] [--threads N]
 *                        [--set NAME VALUE]... [--tree TREE.json|.csv|.vtk]... (up to 4)
 *
 * Exit codes: 0 success, 1 usage, 2 the reconstruction was cancelled, 3 a limit was reached,
 * 4 any other failure (the detail is printed on stderr). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "airtree/airtree.h"

struct progress_state {
  int cancel_stage; /* -1: never cancel */
  int calls;
  int last_stage;
};

static int on_progress(void* user, int stage, uint64_t done, uint64_t total) {
  struct progress_state* st = (struct progress_state*)user;
  ++st->calls;
  if (stage != st->last_stage) {
    fprintf(stderr, "  stage %s\n", airtree_stage_name(stage));
    st->last_stage = stage;
  }
  (void)done;
  (void)total;
  return stage == st->cancel_stage ? 0 : 1; /* 0 asks airtree to stop */
}

/* The self-check's verdict and what was applied, read back by name (also after a refusal). */
static void print_check(const airtree_ctx* ctx) {
  double passed = 0, dark = 0, volume = 0, runs = 0, upsample = 0;
  if (airtree_result_value(ctx, "self_check.passed", &passed) != AIRTREE_OK ||
      airtree_result_value(ctx, "self_check.dark_share", &dark) != AIRTREE_OK ||
      airtree_result_value(ctx, "self_check.volume_ml", &volume) != AIRTREE_OK ||
      airtree_result_value(ctx, "carve.runs", &runs) != AIRTREE_OK ||
      airtree_result_value(ctx, "applied.upsample_factor", &upsample) != AIRTREE_OK)
    return;
  printf("self-check: %s%s%s, dark share %.4f, %.3f mL, runs %g, upsample %g\n",
         passed != 0 ? "passed" : "refused", passed != 0 ? "" : ": ", airtree_check_reason(ctx),
         dark, volume, runs, upsample);
}

static int stage_by_name(const char* name) {
  int s;
  for (s = 0; s <= AIRTREE_STAGE_OUTPUT; ++s)
    if (strcmp(airtree_stage_name(s), name) == 0) return s;
  return -2;
}

int main(int argc, char** argv) {
  struct progress_state st = {-1, 0, -1};
  unsigned long long memory_mb = 0;
  int threads = 0, i, rc;
  const char* tree_paths[4];
  int tree_count = 0, t;
  airtree_ctx* ctx;
  size_t nv, nt;
  float* copy;
  double value = 0;
  if (argc < 3) {
    fprintf(stderr,
            "usage: %s INPUT OUT.ply [--cancel-at STAGE] [--memory-mb N] [--threads N] "
            "[--set NAME VALUE]... [--tree TREE.json|.csv|.vtk]... (up to 4)\n",
            argv[0]);
    return 1;
  }
  for (i = 3; i + 1 < argc; i += 2) {
    if (strcmp(argv[i], "--set") == 0 && i + 2 < argc) {
      ++i; /* applied after the context exists, below */
    } else if (strcmp(argv[i], "--tree") == 0 && tree_count < 4)
      tree_paths[tree_count++] = argv[i + 1];
    else if (strcmp(argv[i], "--cancel-at") == 0)
      st.cancel_stage = stage_by_name(argv[i + 1]);
    else if (strcmp(argv[i], "--memory-mb") == 0)
      memory_mb = strtoull(argv[i + 1], NULL, 10);
    else if (strcmp(argv[i], "--threads") == 0)
      threads = atoi(argv[i + 1]);
    else {
      fprintf(stderr, "unknown option %s\n", argv[i]);
      return 1;
    }
  }
  if (st.cancel_stage == -2) {
    fprintf(stderr, "unknown stage\n");
    return 1;
  }

  printf("airtree %s\n", airtree_version());
  ctx = airtree_ctx_new();
  if (ctx == NULL) return 4;
  /* Parameters by name, as `airtree params` lists them; a bad one is refused with a detail. */
  if (airtree_set_param(ctx, "rays", 0) != AIRTREE_INVALID_ARGUMENT) return 4;
  printf("refused: %s\n", airtree_ctx_detail(ctx));
  if (airtree_set_param(ctx, "seed_count", 100) != AIRTREE_OK ||
      airtree_get_param(ctx, "rays", &value) != AIRTREE_OK)
    return 4;
  printf("rays = %g\n", value);
  airtree_set_threads(ctx, threads);
  airtree_set_seed(ctx, 1);
  airtree_set_memory_limit(ctx, (uint64_t)memory_mb << 20);
  airtree_set_progress(ctx, on_progress, &st);
  if (tree_count > 0) airtree_set_tree(ctx, 1); /* the airway tree too, in the same run */
  for (i = 3; i + 1 < argc; i += 2)
    if (strcmp(argv[i], "--set") == 0) {
      if (airtree_set_param(ctx, argv[i + 1], atof(argv[i + 2])) != AIRTREE_OK) {
        fprintf(stderr, "airtree: %s\n", airtree_ctx_detail(ctx));
        airtree_ctx_free(ctx);
        return 1;
      }
      ++i;
    }

  rc = airtree_open_volume(ctx, argv[1]);
  if (rc == AIRTREE_OK) rc = airtree_reconstruct(ctx);
  print_check(ctx);
  if (rc != AIRTREE_OK) {
    fprintf(stderr, "airtree: %s: %s\n", airtree_status_name(rc), airtree_ctx_detail(ctx));
    airtree_ctx_free(ctx);
    return rc == AIRTREE_CANCELLED ? 2 : rc == AIRTREE_LIMIT_EXCEEDED ? 3 : 4;
  }
  /* The arrays belong to the context: a host that keeps the mesh copies it. */
  nv = airtree_mesh_vertex_count(ctx);
  nt = airtree_mesh_triangle_count(ctx);
  copy = (float*)malloc(3 * nv * sizeof(float));
  if (copy == NULL) return 4;
  memcpy(copy, airtree_mesh_vertices(ctx, AIRTREE_SPACE_WORLD), 3 * nv * sizeof(float));
  printf("mesh: %zu vertices, %zu triangles, %.2f mL, first vertex (%.1f, %.1f, %.1f) mm LPS\n", nv,
         nt, airtree_mesh_volume_ml(ctx), copy[0], copy[1], copy[2]);
  printf("delaunay %.2f s, carving %.2f s, progress calls %d\n",
         airtree_stage_seconds(ctx, AIRTREE_STAGE_DELAUNAY),
         airtree_stage_seconds(ctx, AIRTREE_STAGE_CARVE), st.calls);
  free(copy);
  rc = airtree_write_mesh(ctx, argv[2], AIRTREE_SPACE_WORLD);
  if (rc != AIRTREE_OK) fprintf(stderr, "airtree: %s\n", airtree_ctx_detail(ctx));
  if (rc == AIRTREE_OK && tree_count > 0)
    printf("tree: %zu branches, %.1f mm\n", airtree_tree_branch_count(ctx),
           airtree_tree_length_mm(ctx));
  for (t = 0; rc == AIRTREE_OK && t < tree_count; ++t) {
    rc = airtree_write_tree(ctx, tree_paths[t]);
    if (rc != AIRTREE_OK) fprintf(stderr, "airtree: %s\n", airtree_ctx_detail(ctx));
  }
  airtree_ctx_free(ctx);
  return rc == AIRTREE_OK ? 0 : 4;
}
