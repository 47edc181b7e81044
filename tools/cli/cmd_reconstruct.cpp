// airtree reconstruct / core-points / wall-points: open the volume, run the engine, write outputs.
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <string>
#include <thread>
#include <vector>

#include "airtree/io/atomic_file.h"
#include "airtree/io/mesh_io.h"
#include "airtree/io/point_io.h"
#include "airtree/io/tree_io.h"
#include "airtree/io/volume_file.h"
#include "airtree/io/volume_writers.h"
#include "airtree/parameters.h"
#include "airtree/pipeline.h"
#include "airtree/rasterize.h"
#include "airtree/version.h"
#include "cli.h"
#include "json_writer.h"

namespace airtree::cli {
namespace {

// Options shared by every command that runs the engine.
struct EngineOptions {
  ReconstructParams params;
  Execution exec;
  InputOptions input_options;
  std::string input;
};

// CLI spellings renamed when every parameter got one name (parameters.h): a user of an old
// script is told the new one.
const char* renamed_flag(const std::string& flag) {
  static const char* const kRenamed[][2] = {
      {"--selected", "--selected-count"},
      {"--ray-length", "--ray-length-factor"},
      {"--stop-hu", "--stop-above-hu"},
      {"--decimate", "--decimate-radius"},
      {"--decimate-feature", "--feature-fraction"},
      {"--max-tet-radius", "--max-tet-radius-mm"},
      {"--max-area", "--max-component-area-mm2"},
      {"--seeds", "--seed-count"},
  };
  for (const auto& r : kRenamed)
    if (flag == r[0] || flag.rfind(std::string(r[0]) + "=", 0) == 0) return r[1];
  return nullptr;
}

bool parse_engine_options(Args& a, EngineOptions* o, std::string* err) {
  std::string v;
  int64_t n = 0;
  auto bad = [&](const std::string& what) {
    *err = "invalid value for " + what + ": '" + v + "'";
    return false;
  };
  if (a.take("--seed", &v)) {
    if (!parse_int(v, 0, INT64_MAX, &n)) return bad("--seed");
    o->exec.seed = uint64_t(n);
  }
  if (a.take("--threads", &v)) {
    if (!parse_int(v, 1, 256, &n)) return bad("--threads");
    o->exec.threads = int(n);
  }
  // Every method parameter under its one name: --name VALUE, booleans also --no-name.
  for (size_t i = 0; i < parameter_count(); ++i) {
    const ParamInfo& info = *parameter_info(i);
    std::string flag = std::string("--") + info.name;
    std::replace(flag.begin(), flag.end(), '_', '-');
    double d = 0;
    bool given = false;
    if (info.kind == ParamKind::kBoolean && a.flag("--no-" + flag.substr(2))) {
      d = 0, given = true;
    } else if (a.take(flag, &v)) {
      given = true;
      if (info.allows_infinity && (v == "inf" || v == "off"))
        d = std::numeric_limits<double>::infinity();
      else if (!parse_double(v, &d))
        return bad(flag);
    }
    if (!given) continue;
    const Status s = set_parameter(&o->params, info.name, d);
    if (!s.ok()) {  // s.detail: "NAME = VALUE: expected ..."
      const size_t colon = s.detail.find(": ");
      *err = "invalid value for " + flag + ": '" + v + "'" +
             (colon == std::string::npos ? "" : " (" + s.detail.substr(colon + 2) + ")");
      return false;
    }
  }
  if (!a.error().empty()) {
    *err = a.error();
    return false;
  }
  return true;
}

// Parses the options, refuses outputs that collide with each other or with the input, opens
// the input, and charges an inflated copy of it to --memory-mb. Returns -1 when the command may
// go on, else the exit code. `outputs` are the command's output paths, named by their option.
int open_input(Args& a, EngineOptions* o, io::VolumeFile* file, std::vector<std::string>* rest,
               const std::vector<NamedPath>& outputs) {
  std::string err;
  if (!parse_input_options(a, &o->input_options, &err)) return usage_error(err);
  std::string series;
  a.take("--series", &series);  // DICOM folder: Series Instance UID to read
  if (!parse_engine_options(a, o, &err)) return usage_error(err);
  if (!a.positionals(rest, &err)) {
    const std::string bad = err.rfind("unknown option ", 0) == 0 ? err.substr(15) : "";
    if (const char* now = renamed_flag(bad)) err += " (renamed " + std::string(now) + ")";
    return usage_error(err);
  }
  if (rest->size() != 1) return usage_error("expected exactly one INPUT");
  o->input = (*rest)[0];
  if (std::string why = output_collision({{"input", o->input}}, outputs); !why.empty())
    return usage_error(why);
  io::ReadOptions ro;
  ro.dicom_series = series;
  ro.allow_external_data = o->input_options.allow_external_data;
  const uint64_t limit = o->input_options.memory_limit_bytes;
  if (limit != 0) ro.max_inflated_bytes = limit;
  Status s = io::open_volume(o->input, ro, file);
  if (!s.ok()) return fail(s);
  // A detached data file (.raw, .img) is input too.
  std::vector<NamedPath> sources;
  for (const std::string& p : file->source_paths()) sources.push_back({"input", p});
  if (std::string why = output_collision(sources, outputs); !why.empty()) return usage_error(why);
  const VolumeView& v = file->view();
  if (v.type == VoxelType::kF32 || v.type == VoxelType::kF64) {
    io::VoxelStats vs;
    if (!(s = io::compute_voxel_stats(v, &vs)).ok()) return fail(s);
    if (vs.nan_count + vs.infinite_count > 0)
      return fail(
          Status::Error(StatusCode::kInvalidInput,
                        o->input + ": " + file->format() + ": " + std::to_string(vs.nan_count) +
                            " NaN and " + std::to_string(vs.infinite_count) +
                            " infinite voxels (the reconstruction needs finite intensities)"));
  }
  if (limit != 0) {
    // The inflated copy of a compressed input is this process's memory: it counts against the
    // limit, and the engine gets the rest (reconstruct() caps its core-point slab budget there).
    const uint64_t inflated = file->inflated_bytes();
    o->exec.memory_limit_bytes = limit > inflated ? limit - inflated : 1;
    const uint64_t need = estimate_reconstruct_memory(v.geometry, o->params, o->exec);
    auto mb = [](uint64_t b) {  // "0.3", "127": one decimal below 10 MB
      char buf[32];
      const double m = double(b) / 1048576.0;
      std::snprintf(buf, sizeof buf, m < 10 ? "%.1f" : "%.0f", m);
      return std::string(buf);
    };
    if (inflated > 0 && inflated + need > limit)
      return fail(Status::Error(StatusCode::kLimitExceeded,
                                o->input + ": needs about " + mb(inflated + need) + " MB (" +
                                    mb(inflated) + " MB inflated input + " + mb(need) +
                                    " MB engine), over --memory-mb " +
                                    std::to_string(limit >> 20)));
  }
  return -1;
}

// Every output path of a --dump DIR.
void add_dump_outputs(const std::string& dir, std::vector<NamedPath>* outputs) {
  if (dir.empty()) return;
  for (const char* n : {"core.ply", "filtered.ply", "wall.ply", "decimated.ply", "seeds.ply"})
    outputs->push_back({"--dump", dir + "/" + n});
}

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
  // Issue 17: the slice spacing (the largest spacing, as the self-check and `info` use it) and
  // the slice thickness the file states (DICOM Slice Thickness; null when unknown).
  w.key("slice_spacing_mm").value(std::max({g.spacing[0], g.spacing[1], g.spacing[2]}));
  w.key("slice_thickness_mm");
  if (file.slice_thickness_mm() > 0)
    w.value(file.slice_thickness_mm());
  else
    w.null();
  w.key("type").value(voxel_type_name(v.type));
  w.key("rescale")
      .begin_object()
      .key("slope")
      .value(v.slope)
      .key("intercept")
      .value(v.intercept)
      .end_object();
  w.end_object();
}

// The method parameters under their registry names, then the execution options.
void params_json(JsonWriter& w, const ReconstructParams& p, const Execution& exec) {
  w.begin_object();
  w.key("seed").value(exec.seed);
  w.key("threads").value(exec.thread_count());
  w.key("memory_limit_bytes").value(exec.memory_limit_bytes);
  for (size_t i = 0; i < parameter_count(); ++i) {
    const ParamInfo& info = *parameter_info(i);
    double v = 0;
    get_parameter(p, info.name, &v);
    w.key(info.name);
    if (info.kind == ParamKind::kBoolean)
      w.value(v != 0);
    else if (info.kind == ParamKind::kInteger)
      w.value(int64_t(v));
    else if (std::isinf(v))
      w.value("inf");
    else
      w.value(v);
  }
  w.key("seed_points").value(uint64_t(p.seed_points_ijk.size() / 3));
  w.end_object();
}

Status write_text_file(const std::string& path, const std::string& text) {
  return io::write_file_atomic(path, "json", text.data(), text.size());
}

std::string count_note(uint64_t in, uint64_t out, const char* what) {
  return std::to_string(in) + " -> " + std::to_string(out) + " " + what;
}

// Prints the stages that ran, as reconstruct() recorded them.
void show_stages(ProgressDisplay& display, const ReconstructResult& r) {
  for (int i = int(Stage::kEqualize); i <= int(Stage::kTree); ++i) {
    const StageRecord& st = r.stages[i];
    if (st.seconds == 0 && st.items_in == 0) continue;
    display.stage_done(Stage(i), st.seconds, count_note(st.items_in, st.items_out, ""));
  }
}

enum class MaskFormat { kNone, kNifti, kNrrd, kSegmentation, kMetaImage };

MaskFormat mask_format(const std::string& path) {
  std::string p = path;
  for (char& c : p) c = char(std::tolower(static_cast<unsigned char>(c)));
  const auto ends = [&](const char* e) {
    const size_t n = std::strlen(e);
    return p.size() > n && p.compare(p.size() - n, n, e) == 0;
  };
  if (ends(".seg.nrrd")) return MaskFormat::kSegmentation;
  if (ends(".nrrd")) return MaskFormat::kNrrd;
  if (ends(".nii") || ends(".nii.gz")) return MaskFormat::kNifti;
  if (ends(".mha") || ends(".mhd")) return MaskFormat::kMetaImage;
  return MaskFormat::kNone;
}

// The mask (uint8 0/1 on the input grid) in the format of its extension; a .seg.nrrd is a 3D
// Slicer segmentation with one segment, "airway".
Status write_mask(const std::string& path, const VolumeGeometry& g,
                  const std::vector<uint8_t>& mask) {
  switch (mask_format(path)) {
    case MaskFormat::kSegmentation: {
      const double airway_color[3] = {0.89, 0.68, 0.55};  // Slicer's "airway" tan
      return io::write_segmentation_nrrd(path, g, mask.data(), "airway", airway_color);
    }
    case MaskFormat::kNrrd:
      return io::write_nrrd(path, g, VoxelType::kU8, mask.data());
    case MaskFormat::kMetaImage:
      return io::write_metaimage(path, g, VoxelType::kU8, mask.data(), true);
    case MaskFormat::kNifti:
    case MaskFormat::kNone:
      break;
  }
  return io::write_nifti(path, g, VoxelType::kU8, mask.data(), 1.0, 0.0);
}

// One stderr line with the self-check's measurements.
std::string check_line(const SelfCheck& c) {
  char buf[256];
  std::snprintf(buf, sizeof buf,
                "self-check: %s (air %.0f %%, lumen %.0f %%, tissue %.0f %%, %.1f mL, "
                "surface/volume %.2f /mm, %.1f mm from the field's edge)",
                c.passed ? "passed" : "FAILED", 100 * c.dark_share, 100 * c.lumen_share,
                100 * c.bright_share, c.volume_ml, c.surface_to_volume, c.edge_gap_mm);
  return buf;
}

}  // namespace

int cmd_core_points(Args& a) {
  std::string out;
  if (!a.take("-o", &out) && !a.take("--output", &out))
    return usage_error("core-points needs -o CORE.ply");
  const bool quiet = a.flag("--quiet");
  EngineOptions o;
  io::VolumeFile file;
  std::vector<std::string> rest;
  if (int rc = open_input(a, &o, &file, &rest, {{"-o", out}}); rc >= 0) return rc;
  ProgressDisplay display(quiet);
  o.params.last_stage = Stage::kCorePoints;
  o.exec.progress = display.progress();
  ReconstructResult r;
  const Status s = reconstruct(file.view(), o.params, o.exec, &r);
  show_stages(display, r);
  if (!s.ok()) return fail(s);
  const Status w = io::write_core_points_ply(out, r.core_points);
  if (!w.ok()) return fail_output(w);
  return kExitOk;
}

int cmd_wall_points(Args& a) {
  std::string out, filtered_out;
  if (!a.take("-o", &out) && !a.take("--output", &out))
    return usage_error("wall-points needs -o WALL.ply");
  a.take("--filtered", &filtered_out);
  const bool quiet = a.flag("--quiet");
  EngineOptions o;
  io::VolumeFile file;
  std::vector<std::string> rest;
  std::vector<NamedPath> planned{{"-o", out}};
  if (!filtered_out.empty()) planned.push_back({"--filtered", filtered_out});
  if (int rc = open_input(a, &o, &file, &rest, planned); rc >= 0) return rc;
  ProgressDisplay display(quiet);
  // reconstruct() stopped after decimation: the same stages and seeds as a full run.
  o.params.last_stage = Stage::kDecimate;
  o.params.keep_intermediates = !filtered_out.empty();
  o.exec.progress = display.progress();
  ReconstructResult r;
  Status s = reconstruct(file.view(), o.params, o.exec, &r);
  show_stages(display, r);
  if (!s.ok()) return fail(s);
  OutputSet outputs;
  if (!(s = io::write_wall_points_ply(out, r.decimated_points)).ok()) return fail_output(s);
  outputs.add(out);
  if (!filtered_out.empty() &&
      !(s = io::write_core_points_ply(filtered_out, r.filtered_points)).ok()) {
    outputs.discard();
    return fail_output(s);
  }
  return kExitOk;
}

int cmd_reconstruct(Args& a) {
  std::string out, space = "world", mask_path, report_path, dump_dir, seed_space = "world";
  if (!a.take("-o", &out) && !a.take("--output", &out))
    return usage_error("reconstruct needs -o MESH.{ply,stl,obj}");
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
  const bool force = a.flag("--force");
  if (space != "world" && space != "ijk") return usage_error("--space must be world or ijk");
  if (seed_space != "world" && seed_space != "ijk")
    return usage_error("--seed-space must be world or ijk");
  io::MeshSpace mesh_space = space == "world" ? io::MeshSpace::kWorld : io::MeshSpace::kIjk;
  {
    // Refuse an unsupported mesh extension before any work is done.
    const std::string ext = out.size() >= 4 ? out.substr(out.size() - 4) : "";
    if (ext != ".ply" && ext != ".stl" && ext != ".obj")
      return usage_error("-o must end in .ply, .stl or .obj");
  }
  if (!mask_path.empty() && mask_format(mask_path) == MaskFormat::kNone)
    return usage_error("--mask must end in .nii, .nii.gz, .nrrd, .seg.nrrd, .mha or .mhd");
  EngineOptions o;
  io::VolumeFile file;
  std::vector<std::string> rest;
  std::vector<NamedPath> planned{{"-o", out}};
  if (!mask_path.empty()) planned.push_back({"--mask", mask_path});
  if (!report_path.empty()) planned.push_back({"--report", report_path});
  if (!tree_path.empty()) planned.push_back({"--tree", tree_path});
  if (!tree_csv.empty()) planned.push_back({"--tree-csv", tree_csv});
  if (!tree_vtk.empty()) planned.push_back({"--tree-vtk", tree_vtk});
  add_dump_outputs(dump_dir, &planned);
  const double t_read = now_seconds();
  if (int rc = open_input(a, &o, &file, &rest, planned); rc >= 0) return rc;
  const double read_seconds = now_seconds() - t_read;
  const VolumeView& view = file.view();
  const VolumeGeometry& g = view.geometry;
  for (const std::string& sp : seed_points) {
    double p[3], ijk[3];
    if (!parse_triple(sp, p)) return usage_error("--seed-point needs X,Y,Z, got '" + sp + "'");
    if (seed_space == "world") {
      if (!g.world_to_index(p, ijk))
        return fail(
            Status::Error(StatusCode::kInvalidInput, o.input + ": singular direction matrix"));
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
  ProgressDisplay display(quiet);
  o.exec.progress = display.progress();
  if (force) o.params.check.enforce = false;  // a failed self-check becomes a warning
  display.stage_done(Stage::kRead, read_seconds,
                     std::to_string(g.dims[0]) + "x" + std::to_string(g.dims[1]) + "x" +
                         std::to_string(g.dims[2]) + " " + file.format());
  ReconstructResult r;
  Status s = reconstruct(view, o.params, o.exec, &r);
  const StageRecord* st = r.stages;
  show_stages(display, r);
  if (r.check.ran) display.message(check_line(r.check));
  if (!s.ok()) return fail(s);
  if (r.check.ran && !r.check.passed)
    std::fprintf(stderr, "airtree: warning: self-check: %s (written anyway: --force)\n",
                 r.check.reason.c_str());

  OutputSet outputs;
  const double t_out = now_seconds();
  if (!(s = io::write_mesh(out, r.mesh, g, mesh_space)).ok()) return fail_output(s);
  outputs.add(out);
  if (!mask_path.empty()) {
    std::vector<uint8_t> mask;
    if (!(s = rasterize_mesh(r.mesh, g, &mask)).ok() ||
        !(s = write_mask(mask_path, g, mask)).ok()) {
      outputs.discard();
      return fail_output(s);
    }
    outputs.add(mask_path);
  }
  if (o.params.analyze_tree) {
    for (const auto& [path, write] :
         {std::pair{tree_path, &io::write_tree_json}, std::pair{tree_csv, &io::write_tree_csv},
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
    for (size_t i = 0; i + 2 < r.seeds_ijk.size(); i += 3)
      seeds.push_back({r.seeds_ijk[i], r.seeds_ijk[i + 1], r.seeds_ijk[i + 2], 0.0f});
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
    for (const char* n : {"core.ply", "filtered.ply", "wall.ply", "decimated.ply", "seeds.ply"})
      outputs.add(d + n);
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
    w.key("airtree_version").value(AIRTREE_VERSION_STRING);
    w.key("input");
    geometry_json(w, file, o.input);
    w.key("parameters");
    params_json(w, o.params, o.exec);
    w.key("stages").begin_array();
    auto stage = [&](Stage sg, double sec, uint64_t in, uint64_t outn) {
      w.begin_object()
          .key("name")
          .value(stage_name(sg))
          .key("seconds")
          .value(sec)
          .key("items_in")
          .value(in)
          .key("items_out")
          .value(outn)
          .end_object();
    };
    stage(Stage::kRead, read_seconds, 0, g.voxel_count());
    for (int i = int(Stage::kEqualize); i <= int(Stage::kTree); ++i)
      stage(Stage(i), st[i].seconds, st[i].items_in, st[i].items_out);
    stage(Stage::kOutput, output_seconds, r.mesh.triangle_count(), outputs.count());
    w.end_array();
    w.key("total_seconds").value(total);
    w.key("peak_rss_bytes").value(peak_rss_bytes());
    w.key("volume_bytes").value(g.voxel_count() * voxel_type_size(view.type));
    w.key("counts")
        .begin_object()
        .key("core_points")
        .value(st[int(Stage::kCorePoints)].items_out)
        .key("filtered_points")
        .value(st[int(Stage::kFilter)].items_out)
        .key("wall_points")
        .value(st[int(Stage::kWallPoints)].items_out)
        .key("decimated_points")
        .value(st[int(Stage::kDecimate)].items_out)
        .key("tetrahedra")
        .value(uint64_t(r.tet_count))
        .key("seeds")
        .value(uint64_t(r.seeds_ijk.size() / 3))
        .end_object();
    w.key("carve")
        .begin_object()
        .key("seed_tets")
        .value(uint64_t(r.carve_stats.seed_tets))
        .key("boundary_tets")
        .value(uint64_t(r.carve_stats.boundary_tets))
        .key("initial_triangles")
        .value(uint64_t(r.carve_stats.initial_triangles))
        .key("components")
        .value(uint64_t(r.carve_stats.components))
        .key("components_kept")
        .value(uint64_t(r.carve_stats.components > 0 ? 1 : 0))
        .key("components_dropped")
        .value(uint64_t(r.carve_stats.components > 0 ? r.carve_stats.components - 1 : 0))
        .key("kept_triangles")
        .value(uint64_t(r.carve_stats.kept_triangles))
        .key("oversized_tets")
        .value(uint64_t(r.carve_stats.oversized_tets))
        .key("cavities")
        .value(uint64_t(r.carve_stats.cavities))
        .key("seeds_retried")
        .value(r.seeds_retried)
        .key("cavity_tets")
        .value(uint64_t(r.carve_stats.cavity_tets))
        .end_object();
    if (r.check.ran) {
      const SelfCheck& c = r.check;
      w.key("self_check")
          .begin_object()
          .key("passed")
          .value(c.passed)
          .key("reason")
          .value(c.reason)
          .key("enforced")
          .value(o.params.check.enforce)
          .key("voxels")
          .value(c.voxels)
          .key("dark_share")
          .value(c.dark_share)
          .key("lumen_share")
          .value(c.lumen_share)
          .key("bright_share")
          .value(c.bright_share)
          .key("volume_ml")
          .value(c.volume_ml)
          .key("surface_to_volume_per_mm")
          .value(c.surface_to_volume)
          .key("edge_gap_mm")
          .value(c.edge_gap_mm)
          .key("slice_spacing_mm")
          .value(c.slice_spacing_mm)
          .end_object();
    }
    w.key("mesh")
        .begin_object()
        .key("path")
        .value(out)
        .key("space")
        .value(space == "world" ? "LPS mm" : "ijk")
        .key("triangles")
        .value(uint64_t(ms.triangle_count))
        .key("vertices")
        .value(uint64_t(ms.vertex_count))
        .key("volume_ml")
        .value(ms.volume_ml)
        .key("area_mm2")
        .value(ms.area_mm2)
        .key("closed")
        .value(ms.closed)
        .key("manifold")
        .value(ms.manifold)
        .key("nonmanifold_edges_split")
        .value(uint64_t(r.manifold_stats.nonmanifold_edges))
        .key("vertices_split")
        .value(uint64_t(r.manifold_stats.split_vertices))
        .end_object();
    if (!mask_path.empty()) w.key("mask").value(mask_path);
    if (o.params.analyze_tree) {
      std::vector<int64_t> counts(r.tree.generation_counts.begin(), r.tree.generation_counts.end());
      w.key("tree")
          .begin_object()
          .key("branch_count")
          .value(uint64_t(r.tree.branches.size()))
          .key("generation_counts")
          .array(counts.data(), counts.size())
          .key("total_length_mm")
          .value(r.tree.total_length_mm)
          .key("spurs_pruned")
          .value(uint64_t(r.tree.spurs_pruned))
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

int reconstruct_for_tree(Args& a, bool quiet, const TreeParams& tree, ReconstructResult* r,
                         VolumeGeometry* g) {
  EngineOptions o;
  io::VolumeFile file;
  std::vector<std::string> rest;
  if (int rc = open_input(a, &o, &file, &rest, {}); rc >= 0) return rc;
  *g = file.view().geometry;
  o.params.analyze_tree = true;
  o.params.tree = tree;
  o.params.volume_done = [](void* f) { static_cast<io::VolumeFile*>(f)->release_voxels(); };
  o.params.volume_done_user = &file;
  ProgressDisplay display(quiet);
  o.exec.progress = display.progress();
  Status s = reconstruct(file.view(), o.params, o.exec, r);
  show_stages(display, *r);
  if (!s.ok()) return fail(s);
  return -1;
}

}  // namespace airtree::cli
