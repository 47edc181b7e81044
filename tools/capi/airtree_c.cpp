// The C API (airtree/airtree.h): a thin composer over io (open, write) and the pipeline. Every
// entry point catches everything: no C++ exception crosses into the host.
#include "airtree/airtree.h"

#include <cstring>
#include <new>
#include <string>
#include <vector>

#include "airtree/io/mesh_io.h"
#include "airtree/io/tree_io.h"
#include "airtree/io/volume_file.h"
#include "airtree/io/volume_writers.h"
#include "airtree/parameters.h"
#include "airtree/pipeline.h"
#include "airtree/rasterize.h"
#include "airtree/version.h"

using namespace airtree;

struct airtree_ctx {
  ReconstructParams params;
  Execution exec;
  airtree_progress_fn progress_fn = nullptr;
  void* progress_user = nullptr;
  io::VolumeFile file;                                // an opened input
  std::vector<const unsigned char*> borrowed_slices;  // a borrowed int16 input
  VolumeView view;
  bool has_input = false;
  ReconstructResult result;
  bool has_result = false;
  bool ran = false;  // an airtree_reconstruct got past its input check (result's fields are set)
  std::vector<float> world_vertices;  // the mesh in world space, made on request
  std::string detail;
};

// The C stage numbers are the engine's (progress.h): a stage added there must be added here.
static_assert(AIRTREE_STAGE_CHECK == int(airtree::Stage::kCheck), "C API stage numbers");
static_assert(AIRTREE_STAGE_TREE == int(airtree::Stage::kTree), "C API stage numbers");
static_assert(AIRTREE_STAGE_OUTPUT == int(airtree::Stage::kOutput), "C API stage numbers");
static_assert(AIRTREE_STAGE_OUTPUT + 1 == int(airtree::Stage::kCount_), "C API stage numbers");
namespace {

int fail(airtree_ctx* ctx, const Status& s) {
  ctx->detail = s.detail.empty() ? status_code_name(s.code) : s.detail;
  return int(s.code);
}

int done(airtree_ctx* ctx, const Status& s) {
  if (!s.ok()) return fail(ctx, s);
  ctx->detail.clear();
  return AIRTREE_OK;
}

// Runs fn, turning any exception into a status (bad_alloc: AIRTREE_LIMIT_EXCEEDED).
template <typename Fn>
int guarded(airtree_ctx* ctx, Fn fn) {
  if (ctx == nullptr) return AIRTREE_INVALID_ARGUMENT;
  try {
    return fn();
  } catch (const std::bad_alloc&) {
    return fail(ctx, Status::Error(StatusCode::kLimitExceeded, "out of memory"));
  } catch (...) {
    return fail(ctx, Status::Error(StatusCode::kInternal, "unexpected exception"));
  }
}

// Whether path p ends in e (an output's format is chosen by its extension).
bool ends_with(const std::string& p, const char* e) {
  const size_t n = std::strlen(e);
  return p.size() >= n && p.compare(p.size() - n, n, e) == 0;
}

int invalid(airtree_ctx* ctx, const char* why) {
  return fail(ctx, Status::Error(StatusCode::kInvalidArgument, why));
}

void drop_input(airtree_ctx* ctx) {
  ctx->file = io::VolumeFile{};
  ctx->borrowed_slices.clear();
  ctx->view = VolumeView{};
  ctx->has_input = false;
  ctx->result = ReconstructResult{};
  ctx->has_result = false;
  ctx->ran = false;
  ctx->world_vertices.clear();
}

bool progress_bridge(void* user, Stage stage, uint64_t done_count, uint64_t total) {
  const airtree_ctx* ctx = static_cast<const airtree_ctx*>(user);
  return ctx->progress_fn(ctx->progress_user, int(stage), done_count, total) != 0;
}

}  // namespace

extern "C" {

const char* airtree_version(void) { return AIRTREE_VERSION_STRING; }

const char* airtree_status_name(int status) {
  if (status < 0 || status > AIRTREE_INTERNAL) return "unknown";
  return status_code_name(StatusCode(status));
}

const char* airtree_stage_name(int stage) {
  if (stage < 0 || stage >= int(Stage::kCount_)) return "unknown";
  return stage_name(Stage(stage));
}

airtree_ctx* airtree_ctx_new(void) { return new (std::nothrow) airtree_ctx(); }

void airtree_ctx_free(airtree_ctx* ctx) { delete ctx; }

const char* airtree_ctx_detail(const airtree_ctx* ctx) {
  return ctx ? ctx->detail.c_str() : "airtree: null context";
}

int airtree_set_param(airtree_ctx* ctx, const char* name, double value) {
  return guarded(ctx, [&] { return done(ctx, set_parameter(&ctx->params, name, value)); });
}

int airtree_get_param(const airtree_ctx* ctx, const char* name, double* value) {
  if (ctx == nullptr || value == nullptr) return AIRTREE_INVALID_ARGUMENT;
  return int(get_parameter(ctx->params, name, value).code);
}

int airtree_set_threads(airtree_ctx* ctx, int threads) {
  return guarded(ctx, [&] {
    if (threads < 0 || threads > 1024) return invalid(ctx, "threads must be in [0, 1024]");
    ctx->exec.threads = threads;
    return done(ctx, Status::Ok());
  });
}

int airtree_set_seed(airtree_ctx* ctx, uint64_t seed) {
  return guarded(ctx, [&] {
    ctx->exec.seed = seed;
    return done(ctx, Status::Ok());
  });
}

int airtree_set_memory_limit(airtree_ctx* ctx, uint64_t bytes) {
  return guarded(ctx, [&] {
    ctx->exec.memory_limit_bytes = bytes;
    return done(ctx, Status::Ok());
  });
}

int airtree_set_progress(airtree_ctx* ctx, airtree_progress_fn fn, void* user) {
  return guarded(ctx, [&] {
    ctx->progress_fn = fn;
    ctx->progress_user = user;
    return done(ctx, Status::Ok());
  });
}

int airtree_open_volume(airtree_ctx* ctx, const char* path) {
  return guarded(ctx, [&] {
    drop_input(ctx);
    if (path == nullptr) return invalid(ctx, "open_volume: path is null");
    const Status s = io::open_volume(path, io::ReadOptions{}, &ctx->file);
    if (!s.ok()) return fail(ctx, s);
    ctx->view = ctx->file.view();
    ctx->has_input = true;
    return done(ctx, Status::Ok());
  });
}

int airtree_set_volume_i16(airtree_ctx* ctx, const int16_t* voxels, const int64_t dims[3],
                           const double spacing[3], const double origin[3],
                           const double direction[9]) {
  return guarded(ctx, [&] {
    drop_input(ctx);
    if (voxels == nullptr || dims == nullptr || spacing == nullptr || origin == nullptr)
      return invalid(ctx, "set_volume_i16: null argument");
    VolumeGeometry g;
    for (int a = 0; a < 3; ++a) {
      if (dims[a] < 1 || dims[a] > (int64_t(1) << 20))
        return invalid(ctx, "set_volume_i16: dims out of range");
      if (!(spacing[a] > 0 && spacing[a] < 1e6))
        return invalid(ctx, "set_volume_i16: spacing must be positive");
      g.dims[a] = dims[a];
      g.spacing[a] = spacing[a];
      g.origin[a] = origin[a];
    }
    if (direction) std::memcpy(g.direction, direction, sizeof g.direction);
    if (g.voxel_count() > (uint64_t(1) << 34))
      return invalid(ctx, "set_volume_i16: too many voxels");
    const size_t slice = size_t(g.dims[0]) * size_t(g.dims[1]);
    ctx->borrowed_slices.resize(size_t(g.dims[2]));
    for (size_t k = 0; k < ctx->borrowed_slices.size(); ++k)
      ctx->borrowed_slices[k] = reinterpret_cast<const unsigned char*>(voxels + k * slice);
    ctx->view.geometry = g;
    ctx->view.type = VoxelType::kI16;
    ctx->view.slices = ctx->borrowed_slices.data();
    ctx->has_input = true;
    return done(ctx, Status::Ok());
  });
}

int airtree_volume_dims(const airtree_ctx* ctx, int64_t dims[3]) {
  if (ctx == nullptr || dims == nullptr || !ctx->has_input) return AIRTREE_INVALID_ARGUMENT;
  for (int a = 0; a < 3; ++a) dims[a] = ctx->view.geometry.dims[a];
  return AIRTREE_OK;
}

int airtree_reconstruct(airtree_ctx* ctx) {
  return guarded(ctx, [&] {
    ctx->result = ReconstructResult{};
    ctx->has_result = false;
    ctx->ran = false;
    ctx->world_vertices.clear();
    if (!ctx->has_input) return invalid(ctx, "reconstruct: no input (airtree_open_volume first)");
    ctx->ran = true;
    Execution exec = ctx->exec;
    if (ctx->progress_fn) exec.progress = {progress_bridge, ctx};
    const Status s = reconstruct(ctx->view, ctx->params, exec, &ctx->result);
    if (!s.ok()) {
      ctx->result.mesh = TriMesh{};
      return fail(ctx, s);
    }
    ctx->has_result = true;
    return done(ctx, s);
  });
}

size_t airtree_mesh_vertex_count(const airtree_ctx* ctx) {
  return ctx && ctx->has_result ? ctx->result.mesh.vertex_count() : 0;
}

size_t airtree_mesh_triangle_count(const airtree_ctx* ctx) {
  return ctx && ctx->has_result ? ctx->result.mesh.triangle_count() : 0;
}

const float* airtree_mesh_vertices(airtree_ctx* ctx, int space) {
  if (ctx == nullptr || !ctx->has_result) return nullptr;
  if (space == AIRTREE_SPACE_IJK) return ctx->result.mesh.vertices.data();
  if (space != AIRTREE_SPACE_WORLD) return nullptr;
  try {
    if (ctx->world_vertices.empty()) {
      const std::vector<float>& v = ctx->result.mesh.vertices;
      ctx->world_vertices.resize(v.size());
      for (size_t i = 0; i + 2 < v.size(); i += 3) {
        const double ijk[3] = {v[i], v[i + 1], v[i + 2]};
        double w[3];
        ctx->view.geometry.index_to_world(ijk, w);
        for (int a = 0; a < 3; ++a) ctx->world_vertices[i + size_t(a)] = float(w[a]);
      }
    }
  } catch (...) {
    ctx->world_vertices.clear();
    ctx->detail = "out of memory";
    return nullptr;
  }
  return ctx->world_vertices.data();
}

const uint32_t* airtree_mesh_triangles(const airtree_ctx* ctx) {
  return ctx && ctx->has_result ? ctx->result.mesh.triangles.data() : nullptr;
}

double airtree_mesh_volume_ml(const airtree_ctx* ctx) {
  return ctx && ctx->has_result ? ctx->result.mesh_stats.volume_ml : 0.0;
}

double airtree_mesh_area_mm2(const airtree_ctx* ctx) {
  return ctx && ctx->has_result ? ctx->result.mesh_stats.area_mm2 : 0.0;
}

int airtree_set_tree(airtree_ctx* ctx, int enabled) {
  if (ctx == nullptr) return AIRTREE_INVALID_ARGUMENT;
  ctx->params.analyze_tree = enabled != 0;
  return AIRTREE_OK;
}

size_t airtree_tree_branch_count(const airtree_ctx* ctx) {
  return ctx && ctx->has_result ? ctx->result.tree.branches.size() : 0;
}

double airtree_tree_length_mm(const airtree_ctx* ctx) {
  return ctx && ctx->has_result ? ctx->result.tree.total_length_mm : 0.0;
}

int airtree_write_tree(airtree_ctx* ctx, const char* path) {
  return guarded(ctx, [&] {
    if (!ctx->has_result || ctx->result.tree.branches.empty())
      return invalid(ctx, "write_tree: no tree (airtree_set_tree, then airtree_reconstruct)");
    if (path == nullptr) return invalid(ctx, "write_tree: path is null");
    const std::string p = path;
    if (ends_with(p, ".json")) return done(ctx, io::write_tree_json(p, ctx->result.tree));
    if (ends_with(p, ".csv")) return done(ctx, io::write_tree_csv(p, ctx->result.tree));
    if (ends_with(p, ".vtk")) return done(ctx, io::write_tree_vtk(p, ctx->result.tree));
    return invalid(ctx, "write_tree: the path must end in .json, .csv or .vtk");
  });
}

int airtree_result_value(const airtree_ctx* ctx, const char* name, double* value) {
  if (ctx == nullptr || name == nullptr || value == nullptr) return AIRTREE_INVALID_ARGUMENT;
  if (!ctx->ran) return AIRTREE_INVALID_ARGUMENT;
  const ReconstructResult& r = ctx->result;
  const SelfCheck& c = r.check;
  const AppliedRules& a = r.applied;
  const struct {
    const char* name;
    double value;
  } values[] = {
      {"self_check.ran", c.ran ? 1.0 : 0.0},
      {"self_check.passed", c.passed ? 1.0 : 0.0},
      {"self_check.dark_share", c.dark_share},
      {"self_check.lumen_share", c.lumen_share},
      {"self_check.bright_share", c.bright_share},
      {"self_check.volume_ml", c.volume_ml},
      {"self_check.surface_to_volume_per_mm", c.surface_to_volume},
      {"self_check.edge_gap_mm", c.edge_gap_mm},
      {"self_check.slice_spacing_mm", c.slice_spacing_mm},
      {"self_check.voxels", double(c.voxels)},
      {"applied.upsample_factor", a.upsample_factor},
      {"applied.streak_min_count", double(a.streak_min_count)},
      {"applied.continue_min_count", double(a.continue_min_count)},
      {"applied.min_area", a.min_area ? 1.0 : 0.0},
      {"applied.refine", a.refine ? 1.0 : 0.0},
      {"applied.band", a.band ? 1.0 : 0.0},
      {"applied.continuation", a.continuation ? 1.0 : 0.0},
      {"applied.ridge_shift", a.ridge_shift ? 1.0 : 0.0},
      {"applied.lumen_seeds", a.lumen_seeds ? 1.0 : 0.0},
      {"applied.limit_radius", a.limit_radius ? 1.0 : 0.0},
      {"applied.wall_face", a.wall_face ? 1.0 : 0.0},
      {"applied.surface_offset", a.surface_offset ? 1.0 : 0.0},
      {"carve.runs", double(r.runs)},
      {"carve.kept_run", double(r.kept_run)},
      {"carve.seeds_retried", r.seeds_retried ? 1.0 : 0.0},
  };
  for (const auto& v : values)
    if (std::strcmp(v.name, name) == 0) {
      *value = v.value;
      return AIRTREE_OK;
    }
  return AIRTREE_INVALID_ARGUMENT;
}

const char* airtree_check_reason(const airtree_ctx* ctx) {
  return ctx != nullptr && ctx->ran ? ctx->result.check.reason.c_str() : "";
}

double airtree_stage_seconds(const airtree_ctx* ctx, int stage) {
  if (ctx == nullptr || stage < 0 || stage >= int(Stage::kCount_)) return 0.0;
  return ctx->result.stages[stage].seconds;
}

int airtree_write_mesh(airtree_ctx* ctx, const char* path, int space) {
  return guarded(ctx, [&] {
    if (!ctx->has_result) return invalid(ctx, "write_mesh: no result (airtree_reconstruct first)");
    if (path == nullptr) return invalid(ctx, "write_mesh: path is null");
    if (space != AIRTREE_SPACE_WORLD && space != AIRTREE_SPACE_IJK)
      return invalid(ctx, "write_mesh: unknown space");
    return done(ctx, io::write_mesh(path, ctx->result.mesh, ctx->view.geometry,
                                    space == AIRTREE_SPACE_WORLD ? io::MeshSpace::kWorld
                                                                 : io::MeshSpace::kIjk));
  });
}

int airtree_write_mask(airtree_ctx* ctx, const char* path) {
  return guarded(ctx, [&] {
    if (!ctx->has_result) return invalid(ctx, "write_mask: no result (airtree_reconstruct first)");
    if (path == nullptr) return invalid(ctx, "write_mask: path is null");
    std::vector<uint8_t> mask;
    const VolumeGeometry& g = ctx->view.geometry;
    Status s = rasterize_mesh(ctx->result.mesh, g, &mask);
    if (!s.ok()) return fail(ctx, s);
    const std::string p = path;
    if (ends_with(p, ".mha") || ends_with(p, ".mhd"))
      s = io::write_metaimage(p, g, VoxelType::kU8, mask.data());
    else
      s = io::write_nifti(p, g, VoxelType::kU8, mask.data(), 1.0, 0.0);
    return done(ctx, s);
  });
}

}  // extern "C"
