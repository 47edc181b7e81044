/* The C API from an installed airtree (find_package or pkg-config). */
#include <stdio.h>

#include "airtree/airtree.h"

int main(int argc, char** argv) {
  airtree_ctx* ctx = airtree_ctx_new();
  int rc;
  if (argc != 2 || ctx == NULL) return 2;
  rc = airtree_open_volume(ctx, argv[1]);
  if (rc == AIRTREE_OK) rc = airtree_reconstruct(ctx);
  if (rc != AIRTREE_OK)
    fprintf(stderr, "%s: %s\n", airtree_status_name(rc), airtree_ctx_detail(ctx));
  else
    printf("airtree %s: %zu triangles, %.2f mL\n", airtree_version(),
           airtree_mesh_triangle_count(ctx), airtree_mesh_volume_ml(ctx));
  airtree_ctx_free(ctx);
  return rc == AIRTREE_OK ? 0 : 1;
}
