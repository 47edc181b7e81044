// airtree reconstruct / core-points / wall-points: open the volume, run the engine, write outputs.
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <limits>
#include <string>
#include <thread>
#include <vector>

#include "airtree/io/mesh_io.h"
#include "airtree/io/point_io.h"
#include "airtree/io/tree_io.h"
#include "airtree/io/volume_file.h"
#include "airtree/io/volume_writers.h"
#include "airtree/pipeline.h"
#include "cli.h"
#include "json_writer.h"

namespace airtree::cli {
namespace {

// Options shared by every command that runs the engine.
struct EngineOptions {
  ReconstructParams params;
  std::string input;
};

bool parse_engine_options(Args& a, EngineOptions* o, std::string* err) {
  ReconstructParams& p = o->params;
  std::string v;
  int64_t n = 0;
  double d = 0;
  auto bad = [&](const std::string& what) {
    *err = "invalid value for " + what + ": '" + v + "'";
    return false;
  };
  if (a.take("--seed", &v)) {
    if (!parse_int(v, 0, INT64_MAX, &n)) return bad("--seed");
    p.seed = uint64_t(n);
  }
  if (a.take("--threads", &v)) {
    if (!parse_int(v, 1, 256, &n)) return bad("--threads");
    p.threads = int(n);
  }
  if (a.take("--memory-mb", &v)) {
    if (!parse_int(v, 16, int64_t(1) << 30, &n)) return bad("--memory-mb");
    p.memory_limit_bytes = uint64_t(n) << 20;
    // The slab budget of the core-point stage follows the limit (a quarter of it, at most 64 MB).
    p.core.memory_budget_bytes = std::min<size_t>(p.core.memory_budget_bytes, size_t(p.memory_limit_bytes / 4));
  }
  if (a.take("--airway-max-hu", &v)) {
    if (!parse_double(v, &d) || d < -1100 || d > 3000) return bad("--airway-max-hu");
    p.core.airway_upper_hu = float(d);
  }
  if (a.flag("--no-equalize")) p.equalize.enabled = false;
  if (a.take("--selected", &v)) {
    if (!parse_int(v, 1, 100000000, &n)) return bad("--selected");
    p.filter.selected_count = n;
  }
  if (a.take("--directions", &v)) {
    if (!parse_int(v, 1, 100000, &n)) return bad("--directions");
    p.filter.directions = int(n);
  }
  if (a.take("--rays", &v)) {
    if (!parse_int(v, 1, 100000, &n)) return bad("--rays");
    p.wall.rays = int(n);
  }
  if (a.take("--ray-length", &v)) {
    if (!parse_double(v, &d) || d < 0 || d > 1000) return bad("--ray-length");
    p.wall.max_length_factor = d;
  }
  if (a.take("--stop-hu", &v)) {
    if (v == "inf" || v == "off") {
      p.core.stop_above_hu = std::numeric_limits<float>::infinity();
    } else {
      if (!parse_double(v, &d)) return bad("--stop-hu");
      p.core.stop_above_hu = float(d);
    }
  }
  if (a.take("--decimate", &v)) {
    if (!parse_double(v, &d) || d <= 0 || d > 100) return bad("--decimate");
    p.decimate.radius = d;
  }
  if (a.take("--edge-window", &v)) {
    if (!parse_double(v, &d) || d < 0 || d > 100) return bad("--edge-window");
    p.wall.edge_window = d;
  }
  if (a.take("--decimate-feature", &v)) {
    if (!parse_double(v, &d) || d < 0 || d > 100) return bad("--decimate-feature");
    p.decimate.feature_fraction = d;
  }
  if (a.take("--cavity-ratio", &v)) {
    if (!parse_double(v, &d) || d < 0 || d > 1e6) return bad("--cavity-ratio");
    p.carve.max_cavity_ratio = d;
  }
  if (a.take("--max-tet-radius", &v)) {
    if (!parse_double(v, &d) || d < 0) return bad("--max-tet-radius");
    p.carve.max_airway_tet_radius_mm = d;
  }
  if (a.take("--max-area", &v)) {
    if (!parse_double(v, &d) || d < 0) return bad("--max-area");
    p.core.max_component_area_mm2 = d;
  }
  if (a.take("--size-limit", &v)) {
    if (!parse_int(v, 0, UINT32_MAX, &n)) return bad("--size-limit");
    p.carve.max_unclassified_merge = uint32_t(n);
  }
  if (a.take("--seeds", &v)) {
    if (!parse_int(v, 1, 1000000, &n)) return bad("--seeds");
    p.seed_count = int(n);
  }
  if (!a.error().empty()) {
    *err = a.error();
    return false;
  }
  return true;
}

int open_input(Args& a, EngineOptions* o, io::VolumeFile* file, std::vector<std::string>* rest) {
  std::string err;
  if (!parse_engine_options(a, o, &err)) return usage_error(err);
  if (!a.positionals(rest, &err)) return usage_error(err);
  if (rest->size() != 1) return usage_error("expected exactly one INPUT");
  o->input = (*rest)[0];
  Status s = io::open_volume(o->input, io::ReadOptions{}, file);
  if (!s.ok()) return fail(s);
  return -1;
}

// Removes every file written so far when a later output fails: no partial result is left.
class OutputSet {
 public:
  void add(const std::string& path) { paths_.push_back(path); }
  uint64_t count() const { return paths_.size(); }
  void discard() {
    for (const std::string& p : paths_) ::unlink(p.c_str());
    paths_.clear();
  }

 private:
  std::vector<std::string> paths_;
};

bool make_dir(const std::string& dir, std::string* err) {
  std::string cur;
  for (size_t i = 0; i <= dir.size(); ++i) {
    if (i == dir.size() || dir[i] == '/') {
      if (!cur.empty() && ::mkdir(cur.c_str(), 0755) != 0 && errno != EEXIST) {
        *err = cur + ": cannot create directory: " + std::strerror(errno);
        return false;
      }
    }
    if (i < dir.size()) cur += dir[i];
  }
  return true;
}

void geometry_json(JsonWriter& w, const io::VolumeFile& file, const std::string& path) {
  const VolumeView& v = file.view();
  const VolumeGeometry& g = v.geometry;
  w.begin_object();
  w.key("path").value(path);
  w.key("format").value(file.format());
  w.key("dims").array(g.dims, 3);
  w.key("spacing").array(g.spacing, 3);
  w.key("origin").array(g.origin, 3);
  w.key("direction").array(g.direction, 9);
  w.key("type").value(voxel_type_name(v.type));
  w.key("rescale").begin_object().key("slope").value(v.slope).key("intercept").value(v.intercept).end_object();
  w.end_object();
}

void params_json(JsonWriter& w, const ReconstructParams& p, int threads) {
  w.begin_object();
  w.key("seed").value(p.seed);
  w.key("threads").value(threads);
  w.key("memory_limit_bytes").value(p.memory_limit_bytes);
  w.key("equalize").value(p.equalize.enabled);
  w.key("airway_upper_hu").value(double(p.core.airway_upper_hu));
  w.key("core_memory_budget_bytes").value(uint64_t(p.core.memory_budget_bytes));
  w.key("filter").begin_object()
      .key("selected_count").value(p.filter.selected_count)
      .key("directions").value(p.filter.directions)
      .key("length").value(p.filter.length)
      .key("epsilon").value(p.filter.epsilon)
      .key("min_count").value(p.filter.min_count)
      .end_object();
  w.key("wall").begin_object()
      .key("rays").value(p.wall.rays)
      .key("step").value(p.wall.step)
      .key("tolerance").value(p.wall.tolerance)
      .key("max_length_factor").value(p.wall.max_length_factor)
      .key("edge_window").value(p.wall.edge_window)
      .end_object();
  w.key("decimate_radius").value(p.decimate.radius);
  w.key("decimate_feature_fraction").value(p.decimate.feature_fraction);
  w.key("carve_size_limit").value(uint64_t(p.carve.max_unclassified_merge));
  w.key("carve_max_tet_radius_mm").value(p.carve.max_airway_tet_radius_mm);
  w.key("carve_max_cavity_ratio").value(p.carve.max_cavity_ratio);
  w.key("core_max_component_area_mm2").value(p.core.max_component_area_mm2);
  w.key("core_stop_above_hu").value(double(p.core.stop_above_hu));
  w.key("seed_count").value(p.seed_count);
  w.key("user_seed_points").value(uint64_t(p.seed_points_ijk.size() / 3));
  w.end_object();
}

Status write_text_file(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp-airtree";
  FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f) return Status::Error(StatusCode::kIoError, path + ": cannot write: " + std::strerror(errno));
  const bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size();
  const bool closed = std::fclose(f) == 0;
  if (!ok || !closed || std::rename(tmp.c_str(), path.c_str()) != 0) {
    ::unlink(tmp.c_str());
    return Status::Error(StatusCode::kIoError, path + ": cannot write");
  }
  return Status::Ok();
}

std::string count_note(uint64_t in, uint64_t out, const char* what) {
  return std::to_string(in) + " -> " + std::to_string(out) + " " + what;
}

int resolved_threads(const ReconstructParams& p) {
  return p.threads > 0 ? p.threads : int(std::max(1u, std::thread::hardware_concurrency()));
}

// The input view with the slice gains of [IV] attached (gains owned by the caller).
Status equalized_view(const io::VolumeFile& file, const ReconstructParams& p, ProgressDisplay& display,
                      std::vector<float>* gains, VolumeView* view) {
  AIRTREE_TRY(compute_slice_gains(file.view(), p.equalize, display.progress(), gains));
  *view = file.view();
  view->slice_gain = gains->data();
  return Status::Ok();
}

}  // namespace

int cmd_core_points(Args& a) {
  std::string out;
  if (!a.take("-o", &out) && !a.take("--output", &out)) return usage_error("core-points needs -o CORE.ply");
  const bool quiet = a.flag("--quiet");
  EngineOptions o;
  io::VolumeFile file;
  std::vector<std::string> rest;
  if (int rc = open_input(a, &o, &file, &rest); rc >= 0) return rc;
  ProgressDisplay display(quiet);
  std::vector<float> gains;
  VolumeView v;
  Status s = equalized_view(file, o.params, display, &gains, &v);
  if (!s.ok()) return fail(s);
  CorePointParams cp = o.params.core;
  cp.threads = resolved_threads(o.params);
  std::vector<CorePoint> core;
  const double t0 = now_seconds();
  s = compute_core_points(v, cp, display.progress(), &core);
  if (!s.ok()) return fail(s);
  display.stage_done(Stage::kCorePoints, now_seconds() - t0, std::to_string(core.size()) + " core points");
  s = io::write_core_points_ply(out, core);
  if (!s.ok()) return fail_output(s);
  return kExitOk;
}

int cmd_wall_points(Args& a) {
  std::string out, filtered_out;
  if (!a.take("-o", &out) && !a.take("--output", &out)) return usage_error("wall-points needs -o WALL.ply");
  a.take("--filtered", &filtered_out);
  const bool quiet = a.flag("--quiet");
  EngineOptions o;
  io::VolumeFile file;
  std::vector<std::string> rest;
  if (int rc = open_input(a, &o, &file, &rest); rc >= 0) return rc;
  ProgressDisplay display(quiet);
  const ReconstructParams& p = o.params;
  const int threads = resolved_threads(p);
  std::vector<float> gains;
  VolumeView v;
  Status s = equalized_view(file, p, display, &gains, &v);
  if (!s.ok()) return fail(s);
  // The same stages and derived seeds as reconstruct(), stopped after decimation.
  std::vector<CorePoint> core, filtered;
  std::vector<WallPoint> wall, decimated;
  CorePointParams cp = p.core;
  cp.threads = threads;
  double t0 = now_seconds();
  if (!(s = compute_core_points(v, cp, display.progress(), &core)).ok()) return fail(s);
  display.stage_done(Stage::kCorePoints, now_seconds() - t0, std::to_string(core.size()) + " core points");
  CoreFilterParams fp = p.filter;
  fp.threads = threads;
  fp.seed = derive_stage_seed(p.seed, 1);
  t0 = now_seconds();
  if (!(s = filter_core_points(core, v.geometry, fp, display.progress(), &filtered)).ok()) return fail(s);
  display.stage_done(Stage::kFilter, now_seconds() - t0, count_note(core.size(), filtered.size(), "core points"));
  WallPointParams wp = p.wall;
  wp.threads = threads;
  wp.seed = derive_stage_seed(p.seed, 2);
  t0 = now_seconds();
  if (!(s = compute_wall_points(v, filtered, wp, display.progress(), &wall)).ok()) return fail(s);
  display.stage_done(Stage::kWallPoints, now_seconds() - t0, std::to_string(wall.size()) + " wall points");
  t0 = now_seconds();
  if (!(s = decimate_points(wall, v.geometry, p.decimate, &decimated)).ok()) return fail(s);
  display.stage_done(Stage::kDecimate, now_seconds() - t0, count_note(wall.size(), decimated.size(), "wall points"));
  OutputSet outputs;
  if (!(s = io::write_wall_points_ply(out, decimated)).ok()) return fail_output(s);
  outputs.add(out);
  if (!filtered_out.empty() && !(s = io::write_core_points_ply(filtered_out, filtered)).ok()) {
    outputs.discard();
    return fail_output(s);
  }
  return kExitOk;
}

int cmd_reconstruct(Args& a) {
  std::string out, space = "world", mask_path, report_path, dump_dir, seed_space = "world";
  if (!a.take("-o", &out) && !a.take("--output", &out)) return usage_error("reconstruct needs -o MESH.{ply,stl,obj}");
  a.take("--space", &space);
  a.take("--mask", &mask_path);
  a.take("--report", &report_path);
  a.take("--dump", &dump_dir);
  a.take("--seed-space", &seed_space);
  std::string tree_path, tree_csv, tree_vtk;
  a.take("--tree", &tree_path);
  a.take("--tree-csv", &tree_csv);
  a.take("--tree-vtk", &tree_vtk);
  const std::vector<std::string> seed_points = a.take_all("--seed-point");
  const bool quiet = a.flag("--quiet");
  if (space != "world" && space != "ijk") return usage_error("--space must be world or ijk");
  if (seed_space != "world" && seed_space != "ijk") return usage_error("--seed-space must be world or ijk");
  io::MeshSpace mesh_space = space == "world" ? io::MeshSpace::kWorld : io::MeshSpace::kIjk;
  {
    // Refuse an unsupported mesh extension before any work is done.
    const std::string ext = out.size() >= 4 ? out.substr(out.size() - 4) : "";
    if (ext != ".ply" && ext != ".stl" && ext != ".obj") return usage_error("-o must end in .ply, .stl or .obj");
  }
  EngineOptions o;
  io::VolumeFile file;
  std::vector<std::string> rest;
  const double t_read = now_seconds();
  if (int rc = open_input(a, &o, &file, &rest); rc >= 0) return rc;
  const double read_seconds = now_seconds() - t_read;
  const VolumeView& view = file.view();
  const VolumeGeometry& g = view.geometry;
  for (const std::string& sp : seed_points) {
    double p[3], ijk[3];
    if (!parse_triple(sp, p)) return usage_error("--seed-point needs X,Y,Z, got '" + sp + "'");
    if (seed_space == "world") {
      if (!g.world_to_index(p, ijk)) return fail(Status::Error(StatusCode::kInvalidInput, o.input + ": singular direction matrix"));
    } else {
      ijk[0] = p[0], ijk[1] = p[1], ijk[2] = p[2];
    }
    for (double c : ijk) o.params.seed_points_ijk.push_back(float(c));
  }
  o.params.keep_intermediates = !dump_dir.empty();
  o.params.analyze_tree = !tree_path.empty() || !tree_csv.empty() || !tree_vtk.empty();
  // Once the wall points are cast the voxels are no longer needed (outputs use the geometry
  // only): unmapping them before the Delaunay stage lowers the run's peak memory by the volume.
  o.params.volume_done = [](void* f) { static_cast<io::VolumeFile*>(f)->release_voxels(); };
  o.params.volume_done_user = &file;
  const int threads = resolved_threads(o.params);

  ProgressDisplay display(quiet);
  display.stage_done(Stage::kRead, read_seconds,
                     std::to_string(g.dims[0]) + "x" + std::to_string(g.dims[1]) + "x" +
                         std::to_string(g.dims[2]) + " " + file.format());
  ReconstructResult r;
  Status s = reconstruct(view, o.params, display.progress(), &r);
  const StageRecord* st = r.stages;
  for (int i = int(Stage::kEqualize); i <= int(Stage::kTree); ++i) {
    if (st[i].seconds == 0 && st[i].items_in == 0) continue;
    display.stage_done(Stage(i), st[i].seconds, count_note(st[i].items_in, st[i].items_out, ""));
  }
  if (!s.ok()) return fail(s);

  OutputSet outputs;
  const double t_out = now_seconds();
  if (!(s = io::write_mesh(out, r.mesh, g, mesh_space)).ok()) return fail_output(s);
  outputs.add(out);
  if (!mask_path.empty()) {
    std::vector<uint8_t> mask;
    if (!(s = rasterize_mesh(r.mesh, g, &mask)).ok() ||
        !(s = io::write_nifti(mask_path, g, VoxelType::kU8, mask.data(), 1.0, 0.0)).ok()) {
      outputs.discard();
      return fail_output(s);
    }
    outputs.add(mask_path);
  }
  if (o.params.analyze_tree) {
    for (const auto& [path, write] : {std::pair{tree_path, &io::write_tree_json}, std::pair{tree_csv, &io::write_tree_csv},
                                      std::pair{tree_vtk, &io::write_tree_vtk}}) {
      if (path.empty()) continue;
      if (!(s = write(path, r.tree)).ok()) {
        outputs.discard();
        return fail_output(s);
      }
      outputs.add(path);
    }
  }
  if (!dump_dir.empty()) {
    std::string err;
    if (!make_dir(dump_dir, &err)) {
      outputs.discard();
      return fail_output(Status::Error(StatusCode::kIoError, err));
    }
    std::vector<WallPoint> seeds;
    for (size_t i = 0; i + 2 < r.seeds_ijk.size(); i += 3) seeds.push_back({r.seeds_ijk[i], r.seeds_ijk[i + 1], r.seeds_ijk[i + 2], 0.0f});
    const std::string d = dump_dir + "/";
    Status ws;
    if (!(ws = io::write_core_points_ply(d + "core.ply", r.core_points)).ok() ||
        !(ws = io::write_core_points_ply(d + "filtered.ply", r.filtered_points)).ok() ||
        !(ws = io::write_wall_points_ply(d + "wall.ply", r.wall_points)).ok() ||
        !(ws = io::write_wall_points_ply(d + "decimated.ply", r.decimated_points)).ok() ||
        !(ws = io::write_wall_points_ply(d + "seeds.ply", seeds)).ok()) {
      outputs.discard();
      return fail_output(ws);
    }
    for (const char* n : {"core.ply", "filtered.ply", "wall.ply", "decimated.ply", "seeds.ply"}) outputs.add(d + n);
  }
  const double output_seconds = now_seconds() - t_out;
  display.stage_done(Stage::kOutput, output_seconds, out);

  double total = read_seconds + output_seconds;
  for (int i = int(Stage::kEqualize); i <= int(Stage::kTree); ++i) total += st[i].seconds;
  const MeshStats& ms = r.mesh_stats;
  display.message("mesh: " + std::to_string(ms.triangle_count) + " triangles, " +
                  std::to_string(ms.volume_ml).substr(0, 6) + " mL, " +
                  std::to_string(r.carve_stats.components) + " components (1 kept)");

  if (!report_path.empty()) {
    JsonWriter w;
    w.begin_object();
    w.key("airtree_version").value("0.1.0");
    w.key("input");
    geometry_json(w, file, o.input);
    w.key("parameters");
    params_json(w, o.params, threads);
    w.key("stages").begin_array();
    auto stage = [&](Stage sg, double sec, uint64_t in, uint64_t outn) {
      w.begin_object().key("name").value(stage_name(sg)).key("seconds").value(sec)
          .key("items_in").value(in).key("items_out").value(outn).end_object();
    };
    stage(Stage::kRead, read_seconds, 0, g.voxel_count());
    for (int i = int(Stage::kEqualize); i <= int(Stage::kTree); ++i)
      stage(Stage(i), st[i].seconds, st[i].items_in, st[i].items_out);
    stage(Stage::kOutput, output_seconds, r.mesh.triangle_count(), outputs.count());
    w.end_array();
    w.key("total_seconds").value(total);
    w.key("peak_rss_bytes").value(peak_rss_bytes());
    w.key("volume_bytes").value(g.voxel_count() * voxel_type_size(view.type));
    w.key("counts").begin_object()
        .key("core_points").value(st[int(Stage::kCorePoints)].items_out)
        .key("filtered_points").value(st[int(Stage::kFilter)].items_out)
        .key("wall_points").value(st[int(Stage::kWallPoints)].items_out)
        .key("decimated_points").value(st[int(Stage::kDecimate)].items_out)
        .key("tetrahedra").value(uint64_t(r.tet_count))
        .key("seeds").value(uint64_t(r.seeds_ijk.size() / 3))
        .end_object();
    w.key("carve").begin_object()
        .key("seed_tets").value(uint64_t(r.carve_stats.seed_tets))
        .key("boundary_tets").value(uint64_t(r.carve_stats.boundary_tets))
        .key("initial_triangles").value(uint64_t(r.carve_stats.initial_triangles))
        .key("components").value(uint64_t(r.carve_stats.components))
        .key("components_kept").value(uint64_t(r.carve_stats.components > 0 ? 1 : 0))
        .key("components_dropped").value(uint64_t(r.carve_stats.components > 0 ? r.carve_stats.components - 1 : 0))
        .key("kept_triangles").value(uint64_t(r.carve_stats.kept_triangles))
        .key("oversized_tets").value(uint64_t(r.carve_stats.oversized_tets))
        .key("cavities").value(uint64_t(r.carve_stats.cavities))
        .key("cavity_tets").value(uint64_t(r.carve_stats.cavity_tets))
        .end_object();
    w.key("mesh").begin_object()
        .key("path").value(out)
        .key("space").value(space == "world" ? "LPS mm" : "ijk")
        .key("triangles").value(uint64_t(ms.triangle_count))
        .key("vertices").value(uint64_t(ms.vertex_count))
        .key("volume_ml").value(ms.volume_ml)
        .key("area_mm2").value(ms.area_mm2)
        .key("closed").value(ms.closed)
        .key("manifold").value(ms.manifold)
        .end_object();
    if (!mask_path.empty()) w.key("mask").value(mask_path);
    if (o.params.analyze_tree) {
      std::vector<int64_t> counts(r.tree.generation_counts.begin(), r.tree.generation_counts.end());
      w.key("tree").begin_object()
          .key("branch_count").value(uint64_t(r.tree.branches.size()))
          .key("generation_counts").array(counts.data(), counts.size())
          .key("total_length_mm").value(r.tree.total_length_mm)
          .key("spurs_pruned").value(uint64_t(r.tree.spurs_pruned))
          .end_object();
    }
    w.end_object();
    if (!(s = write_text_file(report_path, w.str())).ok()) {
      outputs.discard();
      return fail_output(s);
    }
  }
  return kExitOk;
}

int reconstruct_for_tree(Args& a, bool quiet, const TreeParams& tree, ReconstructResult* r, VolumeGeometry* g) {
  EngineOptions o;
  io::VolumeFile file;
  std::vector<std::string> rest;
  if (int rc = open_input(a, &o, &file, &rest); rc >= 0) return rc;
  *g = file.view().geometry;
  o.params.analyze_tree = true;
  o.params.tree = tree;
  o.params.volume_done = [](void* f) { static_cast<io::VolumeFile*>(f)->release_voxels(); };
  o.params.volume_done_user = &file;
  ProgressDisplay display(quiet);
  Status s = reconstruct(file.view(), o.params, display.progress(), r);
  for (int i = int(Stage::kEqualize); i <= int(Stage::kTree); ++i)
    if (r->stages[i].seconds != 0 || r->stages[i].items_in != 0)
      display.stage_done(Stage(i), r->stages[i].seconds, count_note(r->stages[i].items_in, r->stages[i].items_out, ""));
  if (!s.ok()) return fail(s);
  return -1;
}

}  // namespace airtree::cli
