/* airtree — the C API: the whole reconstruction behind one opaque context.
 *
 * For hosts in C, or any language with a C FFI (Python ctypes, C#, Rust, Java). Plain C types
 * only; no C++ exception, no allocation crosses the boundary: everything airtree allocates is
 * owned by the context and freed by airtree_ctx_free (results stay valid until the next call
 * that replaces them, or the free). Never prints, never exits, never aborts.
 *
 * Every function that can fail returns an int status (0 = AIRTREE_OK); airtree_status_name()
 * names it and airtree_ctx_detail() gives the one-line detail of the last failure on that
 * context ("scan.nii: nifti: dim[3] = -5"). A context is not thread-safe: use one per thread.
 *
 *   airtree_ctx* ctx = airtree_ctx_new();
 *   if (airtree_open_volume(ctx, "chest.nii.gz") != AIRTREE_OK ||
 *       airtree_reconstruct(ctx) != AIRTREE_OK)
 *     fprintf(stderr, "%s\n", airtree_ctx_detail(ctx));
 *   else
 *     airtree_write_mesh(ctx, "airway.ply", AIRTREE_SPACE_WORLD);
 *   airtree_ctx_free(ctx);
 */
#ifndef AIRTREE_AIRTREE_H
#define AIRTREE_AIRTREE_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Status codes: the values of airtree::StatusCode (status.h), stable. */
enum {
  AIRTREE_OK = 0,
  AIRTREE_INVALID_ARGUMENT = 1, /* a parameter passed by the caller is out of range */
  AIRTREE_IO_ERROR = 2,         /* a file could not be opened, mapped, read or written */
  AIRTREE_INVALID_INPUT = 3,    /* a file is malformed (the detail names the field) */
  AIRTREE_UNSUPPORTED = 4,      /* well-formed but not supported */
  AIRTREE_LIMIT_EXCEEDED = 5,   /* the memory limit, a size limit, or out of memory */
  AIRTREE_NO_AIRWAY = 6,        /* the reconstruction found no airway (the detail says why) */
  AIRTREE_CANCELLED = 7,        /* the progress callback returned 0 */
  AIRTREE_INTERNAL = 8          /* a bug or a failure inside a dependency */
};

/* Stages, as passed to the progress callback (airtree::Stage). */
enum {
  AIRTREE_STAGE_READ = 0,
  AIRTREE_STAGE_EQUALIZE = 1,
  AIRTREE_STAGE_CORE_POINTS = 2,
  AIRTREE_STAGE_FILTER = 3,
  AIRTREE_STAGE_WALL_POINTS = 4,
  AIRTREE_STAGE_DECIMATE = 5,
  AIRTREE_STAGE_DELAUNAY = 6,
  AIRTREE_STAGE_CARVE = 7,
  AIRTREE_STAGE_CHECK = 8,
  AIRTREE_STAGE_TREE = 9,
  AIRTREE_STAGE_OUTPUT = 10
};

/* Coordinate spaces of mesh vertices. */
enum {
  AIRTREE_SPACE_WORLD = 0, /* LPS millimetres (DICOM, ITK, 3D Slicer's model files) */
  AIRTREE_SPACE_IJK = 1    /* voxel indices, voxel centres at integers */
};

typedef struct airtree_ctx airtree_ctx;

/* "0.2.0"; never null. */
const char* airtree_version(void);
/* Stable lower-case names ("no_airway", "core_points"); never null ("unknown" out of range). */
const char* airtree_status_name(int status);
const char* airtree_stage_name(int stage);

/* A context with the default parameters (the paper's plus ours), all hardware threads, seed 1,
 * no memory limit. NULL when out of memory. */
airtree_ctx* airtree_ctx_new(void);
/* Frees the context and everything it owns (the volume, the results). Accepts NULL. */
void airtree_ctx_free(airtree_ctx* ctx);
/* The one-line detail of the last failed call on ctx ("" after a success); owned by ctx, valid
 * until the next call on ctx. Never null (for a NULL ctx: a fixed message). */
const char* airtree_ctx_detail(const airtree_ctx* ctx);

/* Method parameters by name, as `airtree params` lists them (e.g. "rays", "airway_max_hu",
 * "stop_above_hu" which also takes INFINITY; booleans 0 or 1). AIRTREE_INVALID_ARGUMENT for an
 * unknown name or an out-of-range value (the parameter is then unchanged). */
int airtree_set_param(airtree_ctx* ctx, const char* name, double value);
int airtree_get_param(const airtree_ctx* ctx, const char* name, double* value);
/* Execution: threads (0 = all hardware threads; results never depend on it), the seed of every
 * random choice, and a hard limit on the engine's allocations (0 = none; a compressed input's
 * inflated copy counts too when it is opened after the call). */
int airtree_set_threads(airtree_ctx* ctx, int threads);
int airtree_set_seed(airtree_ctx* ctx, uint64_t seed);
int airtree_set_memory_limit(airtree_ctx* ctx, uint64_t bytes);
/* With enabled != 0, the next reconstructions also analyse the airway tree (centrelines,
 * generations, calibres: docs/tree.md); its parameters are the registry's stage "tree"
 * (airtree_set_param "spur_factor", ...). A mesh without any bifurcation then gives
 * AIRTREE_NO_AIRWAY ("no branch point ..."). Off by default. */
int airtree_set_tree(airtree_ctx* ctx, int enabled);

/* Progress and cancellation: called from the thread running airtree_reconstruct, at most a few
 * dozen times a second; return 0 to cancel (airtree_reconstruct then returns AIRTREE_CANCELLED).
 * NULL removes the callback. */
typedef int (*airtree_progress_fn)(void* user, int stage, uint64_t done, uint64_t total);
int airtree_set_progress(airtree_ctx* ctx, airtree_progress_fn fn, void* user);

/* The input. airtree_open_volume reads any supported file or DICOM folder (NIfTI, MetaImage,
 * NRRD, DICOM; safe on untrusted files) and keeps it in ctx, replacing any earlier input and
 * result. airtree_set_volume_i16 borrows the caller's buffer instead (dims[0]*dims[1]*dims[2]
 * int16 values, i fastest, in HU) until the next input, airtree_reconstruct's return or the
 * free; spacing in mm (> 0), origin in LPS mm, direction row-major 3x3 (column c: the world
 * direction of index axis c; NULL for the identity). */
int airtree_open_volume(airtree_ctx* ctx, const char* path);
int airtree_set_volume_i16(airtree_ctx* ctx, const int16_t* voxels, const int64_t dims[3],
                           const double spacing[3], const double origin[3],
                           const double direction[9]);
/* The input's geometry (after a successful open or set); AIRTREE_INVALID_ARGUMENT without one. */
int airtree_volume_dims(const airtree_ctx* ctx, int64_t dims[3]);

/* Runs the whole reconstruction on the input. The mesh, its statistics and the stage timings
 * replace the previous result. Statuses: AIRTREE_OK, AIRTREE_NO_AIRWAY, AIRTREE_LIMIT_EXCEEDED,
 * AIRTREE_CANCELLED, AIRTREE_INVALID_ARGUMENT (no input), AIRTREE_INTERNAL. */
int airtree_reconstruct(airtree_ctx* ctx);

/* The result mesh: outward-oriented, closed triangle mesh with shared vertices. The arrays are
 * owned by ctx (3 floats per vertex in the space asked for, 3 indices per triangle) and valid
 * until the next airtree_reconstruct, input or free; NULL when there is no result. */
size_t airtree_mesh_vertex_count(const airtree_ctx* ctx);
size_t airtree_mesh_triangle_count(const airtree_ctx* ctx);
const float* airtree_mesh_vertices(airtree_ctx* ctx, int space);
const uint32_t* airtree_mesh_triangles(const airtree_ctx* ctx);
/* Enclosed volume (mL) and area (mm^2) in world space; 0 without a result. */
double airtree_mesh_volume_ml(const airtree_ctx* ctx);
double airtree_mesh_area_mm2(const airtree_ctx* ctx);
/* Wall time of one stage of the last reconstruction, in seconds (0 when it did not run). */
double airtree_stage_seconds(const airtree_ctx* ctx, int stage);

/* A measurement of the last airtree_reconstruct by name, the report's keys (docs/report.md):
 *   self-check: "self_check.ran", ".passed" (1/0), ".dark_share", ".lumen_share",
 *     ".bright_share", ".volume_ml", ".surface_to_volume_per_mm", ".edge_gap_mm",
 *     ".slice_spacing_mm", ".voxels";
 *   what was applied to the scan: "applied.upsample_factor", ".streak_min_count",
 *     ".continue_min_count", and 1/0 for ".min_area", ".refine", ".band", ".continuation",
 *     ".ridge_shift", ".lumen_seeds", ".limit_radius", ".wall_face", ".surface_offset";
 *   the carving: "carve.runs", "carve.kept_run", "carve.seeds_retried" (1/0).
 * Also after a reconstruction the self-check refused (AIRTREE_NO_AIRWAY "self-check: ..."), so
 * a host can show why; airtree_check_reason gives the reason ("" when passed). Returns
 * AIRTREE_INVALID_ARGUMENT for an unknown name or before any reconstruction ran. */
int airtree_result_value(const airtree_ctx* ctx, const char* name, double* value);
const char* airtree_check_reason(const airtree_ctx* ctx);

/* The airway tree of the last reconstruction (airtree_set_tree): its branch count and total
 * centreline length (0 without a tree), and a writer by extension: .json (the whole tree),
 * .csv (one row per branch), .vtk (the centrelines as legacy VTK polylines, for 3D Slicer,
 * ParaView and VTK). Written atomically; AIRTREE_INVALID_ARGUMENT without a tree or for another
 * extension. */
size_t airtree_tree_branch_count(const airtree_ctx* ctx);
double airtree_tree_length_mm(const airtree_ctx* ctx);
int airtree_write_tree(airtree_ctx* ctx, const char* path);

/* Writes the mesh (format from the extension: .ply, .stl, .obj) or the mask of its inside on the
 * input grid (.nii, .nii.gz, .mha, .mhd). Written under a temporary name and renamed: never a
 * partial file. AIRTREE_INVALID_ARGUMENT without a result. */
int airtree_write_mesh(airtree_ctx* ctx, const char* path, int space);
int airtree_write_mask(airtree_ctx* ctx, const char* path);

#ifdef __cplusplus
}
#endif

#endif /* AIRTREE_AIRTREE_H */
