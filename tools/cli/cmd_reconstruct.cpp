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
#include <tuple>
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

bool take_method_params(Args& a, const char* stage, ReconstructParams* params, std::string* err) {
  std::string v;
  for (size_t i = 0; i < parameter_count(); ++i) {
    const ParamInfo& info = *parameter_info(i);
    if (stage != nullptr && std::string(info.stage) != stage) continue;
    std::string flag = std::string("--") + info.name;
    std::replace(flag.begin(), flag.end(), '_', '-');
    double d = 0;
    bool given = false;
    if (info.kind == ParamKind::kBoolean && a.flag("--no-" + flag.substr(2))) {
      d = 0, given = true;
    } else if (info.kind == ParamKind::kBoolean ? a.take_bool(flag, &v) : a.take(flag, &v)) {
      given = true;
      if (info.allows_infinity && (v == "inf" || v == "off"))
        d = std::numeric_limits<double>::infinity();
      else if (!parse_double(v, &d)) {
        *err = "invalid value for " + flag + ": '" + v + "'";
        return false;
      }
    }
    if (!given) continue;
    const Status s = set_parameter(params, info.name, d);
    if (!s.ok()) {  // s.detail: "NAME = VALUE: expected ..."
      const size_t colon = s.detail.find(": ");
      *err = "invalid value for " + flag + ": '" + v + "'" +
             (colon == std::string::npos ? "" : " (" + s.detail.substr(colon + 2) + ")");
      return false;
    }
  }
  return true;
}

namespace {

// The version of the report's layout (docs/report.schema.json, docs/report.md): the minor number
// grows when fields are added, the major one when a field changes meaning or goes away.
constexpr const char* kReportSchemaVersion = "1.2";

// Options shared by every command that runs the engine.
struct EngineOptions {
  ReconstructParams params;
  Execution exec;
  InputOptions input_options;
  std::string input;
  std::string series;
  io::ReadOptions read_options;  // as the input was opened (DICOM series)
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
    if (!parse_int(v, 0, 256, &n)) return bad("--threads");  // 0: every core (the default)
    o->exec.threads = int(n);
  }
  // --smooth N: the short spelling of --smooth-iterations N.
  if (a.take("--smooth", &v)) {
    if (!parse_int(v, 0, 1000, &n)) return bad("--smooth");
    o->params.smooth.smooth_iterations = int(n);
  }
  // Every method parameter under its one name: --name VALUE, booleans also --no-name.
  if (!take_method_params(a, nullptr, &o->params, err)) return false;
  if (!a.error().empty()) {
    *err = a.error();
    return false;
  }
  return true;
}

// Parses the input and engine options and the one INPUT (named "missing INPUT" when absent).
// Returns -1 when the command may go on, else the exit code (the message printed).
int parse_command(Args& a, EngineOptions* o) {
  std::string err;
  if (!parse_input_options(a, &o->input_options, &err)) return usage_error(err);
  a.take("--series", &o->series);  // DICOM folder: Series Instance UID to read
  if (!parse_engine_options(a, o, &err)) return usage_error(err);
  std::vector<std::string> rest;
  if (!a.positionals(&rest, &err)) {
    const std::string prefix = "unknown option ";
    if (err.rfind(prefix, 0) == 0) {
      const std::string bad =
          err.substr(prefix.size(), err.find(' ', prefix.size()) - prefix.size());
      if (const char* now = renamed_flag(bad))
        err = prefix + bad + " (renamed " + std::string(now) + ")";
    }
    return usage_error(err);
  }
  const std::string& cmd = current_command();
  if (rest.empty()) return usage_error(cmd + ": missing INPUT");
  if (rest.size() > 1) {
    std::string extra;
    for (size_t i = 1; i < rest.size(); ++i) extra += (i > 1 ? " " : "") + ("'" + rest[i] + "'");
    return usage_error(cmd + ": one INPUT expected, also got " + extra);
  }
  o->input = rest[0];
  return -1;
}

// After parse_command and the output checks: refuses outputs that collide with each other or
// with the input, opens the input, and charges an inflated copy of it to --memory-mb.
int open_input(EngineOptions* o, io::VolumeFile* file, const std::vector<NamedPath>& outputs) {
  if (std::string why = output_collision({{"input", o->input}}, outputs); !why.empty())
    return usage_error(why);
  io::ReadOptions ro;
  ro.dicom_series = o->series;
  ro.allow_external_data = o->input_options.allow_external_data;
  const uint64_t limit = o->input_options.memory_limit_bytes;
  if (limit != 0) ro.max_inflated_bytes = limit;
  o->read_options = ro;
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

void geometry_json(JsonWriter& w, const io::VolumeFile& file, const std::string& path,
                   const io::ReadOptions& read_options) {
  const VolumeView& v = file.view();
  const VolumeGeometry& g = v.geometry;
  const InputIdentity id = input_identity(path, file, read_options);
  w.begin_object();
  w.key("path").value(path);
  w.key("kind").value(id.kind);
  w.key("size_bytes").value(id.size_bytes);
  w.key("file_count").value(id.file_count);
  if (id.has_series_uid) w.key("dicom_series_uid").value(id.series_uid);
  w.key("format").value(file.format());
  w.key("dims").array(g.dims, 3);
  w.key("spacing").array(g.spacing, 3);
  w.key("origin").array(g.origin, 3);
  w.key("direction").array(g.direction, 9);
  slice_fields_json(w, file);  // issue 17: slice spacing and thickness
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

// The intensities of the input, sampled on a grid of at most about a million voxels, for the
// hint that comes with "no airway" (exit 4). Taken while the voxels are mapped: in the
// volume_done callback (just before the CLI unmaps them) or at the failure, whichever is first.
struct HuSample {
  bool taken = false;
  uint64_t count = 0;
  float min = 0, max = 0, p1 = 0, p99 = 0;
};

HuSample sample_hu(const VolumeView& v) {
  HuSample h;
  h.taken = true;
  const int64_t* d = v.geometry.dims;
  if (v.slices == nullptr || d[0] <= 0 || d[1] <= 0 || d[2] <= 0) return h;
  const double voxels = double(d[0]) * double(d[1]) * double(d[2]);
  const int64_t step = std::max<int64_t>(1, int64_t(std::ceil(std::cbrt(voxels / 1e6))));
  std::vector<float> values;
  for (int64_t k = step / 2 % d[2]; k < d[2]; k += step)
    for (int64_t j = step / 2 % d[1]; j < d[1]; j += step)
      for (int64_t i = step / 2 % d[0]; i < d[0]; i += step) {
        const float x = v.hu(i, j, k);
        if (std::isfinite(x)) values.push_back(x);
      }
  if (values.empty()) return h;
  h.count = values.size();
  auto at = [&](double q) {
    const size_t n = size_t(q * double(values.size() - 1));
    std::nth_element(values.begin(), values.begin() + std::ptrdiff_t(n), values.end());
    return values[n];
  };
  h.min = *std::min_element(values.begin(), values.end());
  h.max = *std::max_element(values.begin(), values.end());
  h.p1 = at(0.01);
  h.p99 = at(0.99);
  return h;
}

// The volume_done callback's state: the input file and the sample taken before unmapping it.
struct VolumeHolder {
  io::VolumeFile* file = nullptr;
  HuSample sample;
  static void done(void* user) {
    auto* self = static_cast<VolumeHolder*>(user);
    if (!self->sample.taken) self->sample = sample_hu(self->file->view());
    self->file->release_voxels();
  }
};

// The hint appended to a "no airway" message (exit 4), on the same line: the README promises
// one line per error, and scripts read that line. Says what intensities the volume holds,
// whether they look like CT in HU at all, and which options help.
std::string no_airway_hint(const Status& s, const HuSample& h, bool self_check) {
  char range[160] = "";
  if (h.count > 0)
    std::snprintf(range, sizeof range, "HU seen %.0f to %.0f, 1st-99th percentile %.0f to %.0f",
                  double(h.min), double(h.max), double(h.p1), double(h.p99));
  std::string hint = " (hint: ";
  if (h.count > 0 && h.min > -500)
    hint += std::string(range) +
            ": the volume does not look like CT in HU (air is about -1000, and nothing here is "
            "below -500; check the file's rescale slope and intercept), ";
  else if (h.count > 0)
    hint += std::string(range) + "; ";
  // Seeds only help once there are core points to cast rays from.
  if (s.detail.rfind("no core points", 0) != 0)
    hint += "--seed-point X,Y,Z (LPS mm) puts seeds in the trachea, ";
  hint += "--airway-max-hu N (default " + std::to_string(int(CorePointParams{}.airway_max_hu)) +
          ") changes what counts as lumen";
  if (self_check && s.detail.rfind("self-check:", 0) == 0)
    hint += ", --force writes the refused result anyway";
  return hint + ")";
}

// A failed reconstruct(): its one line, with the hint when no airway was found.
int fail_reconstruct(const Status& s, const VolumeView& v, VolumeHolder* holder) {
  if (s.code != StatusCode::kNoAirway) return fail(s);
  if (!holder->sample.taken) holder->sample = sample_hu(v);
  Status with_hint = s;
  with_hint.detail = (s.detail.empty() ? std::string("no airway found") : s.detail) +
                     no_airway_hint(s, holder->sample, true);
  return fail(with_hint);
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

// One stderr line on ReconstructParams::runs: which run was kept, and each run's air (the choice).
std::string runs_line(const ReconstructResult& r, uint64_t seed) {
  std::string s = "runs: " + std::to_string(r.runs) + " (thick slices), kept run " +
                  std::to_string(r.kept_run + 1) + " (seed " +
                  std::to_string(seed + uint64_t(r.kept_run)) + "); air per run:";
  for (const double ml : r.run_air_ml) {
    char buf[32];
    if (ml < 0)
      std::snprintf(buf, sizeof buf, " refused");
    else
      std::snprintf(buf, sizeof buf, " %.1f mL", ml);
    s += buf;
  }
  return s;
}

}  // namespace

const std::vector<std::string> kMeshExtensions = {".ply", ".stl", ".obj", ".vtk", ".vtp"};
const std::vector<std::string> kMaskExtensions = {".nii",      ".nii.gz", ".nrrd",
                                                  ".seg.nrrd", ".mha",    ".mhd"};

int cmd_core_points(Args& a) {
  std::string out;
  a.take("-o", &out) || a.take("--output", &out);
  const bool quiet = a.flag("--quiet");
  EngineOptions o;
  if (int rc = parse_command(a, &o); rc >= 0) return rc;
  if (out.empty()) return usage_error("core-points: missing -o CORE.ply");
  if (int rc = check_output_path("-o", out, {".ply"}); rc >= 0) return rc;
  io::VolumeFile file;
  if (int rc = open_input(&o, &file, {{"-o", out}}); rc >= 0) return rc;
  o.params.last_stage = Stage::kCorePoints;
  ReconstructResult r;
  ProgressDisplay display(quiet);
  display.set_plan(planned_stages(o.params));
  display.watch(r.stages);
  o.exec.progress = display.progress();
  VolumeHolder holder{&file, {}};
  const Status s = reconstruct(file.view(), o.params, o.exec, &r);
  display.finish_watched();
  if (!s.ok()) return fail_reconstruct(s, file.view(), &holder);
  const Status w = io::write_core_points_ply(out, r.core_points);
  if (!w.ok()) return fail_output(w);
  display.message("wrote " + out + " (" + std::to_string(r.core_points.size()) + " core points)");
  return kExitOk;
}

int cmd_wall_points(Args& a) {
  std::string out, filtered_out;
  a.take("-o", &out) || a.take("--output", &out);
  a.take("--filtered", &filtered_out);
  const bool quiet = a.flag("--quiet");
  EngineOptions o;
  if (int rc = parse_command(a, &o); rc >= 0) return rc;
  if (out.empty()) return usage_error("wall-points: missing -o WALL.ply");
  if (int rc = check_output_path("-o", out, {".ply"}); rc >= 0) return rc;
  if (!filtered_out.empty())
    if (int rc = check_output_path("--filtered", filtered_out, {".ply"}); rc >= 0) return rc;
  io::VolumeFile file;
  std::vector<NamedPath> planned{{"-o", out}};
  if (!filtered_out.empty()) planned.push_back({"--filtered", filtered_out});
  if (int rc = open_input(&o, &file, planned); rc >= 0) return rc;
  // reconstruct() stopped after decimation: the same stages and seeds as a full run.
  o.params.last_stage = Stage::kDecimate;
  o.params.keep_intermediates = !filtered_out.empty();
  ReconstructResult r;
  ProgressDisplay display(quiet);
  display.set_plan(planned_stages(o.params));
  display.watch(r.stages);
  o.exec.progress = display.progress();
  VolumeHolder holder{&file, {}};
  Status s = reconstruct(file.view(), o.params, o.exec, &r);
  display.finish_watched();
  if (!s.ok()) return fail_reconstruct(s, file.view(), &holder);
  OutputSet outputs;
  if (!(s = io::write_wall_points_ply(out, r.decimated_points)).ok()) return fail_output(s);
  outputs.add(out);
  int rc = kExitOk;
  if (!filtered_out.empty() &&
      !(s = io::write_core_points_ply(filtered_out, r.filtered_points)).ok()) {
    // The wall points stay: only this output failed.
    std::fprintf(stderr, "airtree: --filtered not written: %s\n", printable(s.detail).c_str());
    rc = kExitFailure;
  }
  display.message("wrote " + out +
                  (rc == kExitOk && !filtered_out.empty() ? ", " + filtered_out : ""));
  return rc;
}

int cmd_reconstruct(Args& a) {
  if (a.flag("--xml")) return print_slicer_xml();
  std::string out, space = "world", mask_path, report_path, dump_dir, seed_space = "world";
  a.take("-o", &out) || a.take("--output", &out);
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
  const bool slicer_progress = a.flag("--slicer-progress");
  std::string force_value;
  const bool force = a.take_bool("--force", &force_value) && force_value != "0";
  EngineOptions o;
  if (int rc = parse_command(a, &o); rc >= 0) return rc;
  if (!force_value.empty() && force_value != "0" && force_value != "1")
    return usage_error("invalid value for --force: '" + force_value + "' (0 or 1)");
  if (out.empty()) return usage_error("reconstruct: missing -o MESH.{ply,stl,obj,vtk,vtp}");
  if (space != "world" && space != "ijk") return usage_error("--space must be world or ijk");
  if (seed_space != "world" && seed_space != "ijk")
    return usage_error("--seed-space must be world or ijk");
  io::MeshSpace mesh_space = space == "world" ? io::MeshSpace::kWorld : io::MeshSpace::kIjk;
  // Every output path is checked before any work is done (extension, folder).
  struct Planned {
    const char* option;
    const std::string& path;
    std::vector<std::string> extensions;
  };
  const Planned checks[] = {
      {"-o", out, kMeshExtensions},         {"--mask", mask_path, kMaskExtensions},
      {"--report", report_path, {".json"}}, {"--tree", tree_path, {".json"}},
      {"--tree-csv", tree_csv, {".csv"}},   {"--tree-vtk", tree_vtk, {".vtk"}},
  };
  for (const Planned& c : checks)
    if (!c.path.empty())
      if (int rc = check_output_path(c.option, c.path, c.extensions); rc >= 0) return rc;
  if (!dump_dir.empty())
    if (int rc = check_output_dir("--dump", dump_dir); rc >= 0) return rc;
  io::VolumeFile file;
  std::vector<NamedPath> planned{{"-o", out}};
  if (!mask_path.empty()) planned.push_back({"--mask", mask_path});
  if (!report_path.empty()) planned.push_back({"--report", report_path});
  if (!tree_path.empty()) planned.push_back({"--tree", tree_path});
  if (!tree_csv.empty()) planned.push_back({"--tree-csv", tree_csv});
  if (!tree_vtk.empty()) planned.push_back({"--tree-vtk", tree_vtk});
  add_dump_outputs(dump_dir, &planned);
  const std::string created_utc = utc_timestamp();  // the run's start
  const double t_read = now_seconds();
  if (int rc = open_input(&o, &file, planned); rc >= 0) return rc;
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
  VolumeHolder holder{&file, {}};
  o.params.volume_done = &VolumeHolder::done;
  o.params.volume_done_user = &holder;
  ReconstructResult r;
  ProgressDisplay display(quiet);
  display.set_plan(planned_stages(o.params));
  display.watch(r.stages);
  display.slicer_protocol(slicer_progress);
  o.exec.progress = display.progress();
  if (force) o.params.check.enforce = false;  // a failed self-check becomes a warning
  display.stage_done(Stage::kRead, read_seconds,
                     std::to_string(g.dims[0]) + "x" + std::to_string(g.dims[1]) + "x" +
                         std::to_string(g.dims[2]) + " " + file.format());
  Status s = reconstruct(view, o.params, o.exec, &r);
  const StageRecord* st = r.stages;
  display.finish_watched();
  if (r.runs > 1) display.message(runs_line(r, o.exec.seed));
  if (r.check.ran) display.message(check_line(r.check));
  if (!s.ok()) return fail_reconstruct(s, view, &holder);
  if (r.check.ran && !r.check.passed)
    std::fprintf(stderr, "airtree: warning: self-check: %s (written anyway: --force)\n",
                 r.check.reason.c_str());

  // The mesh first: when it fails nothing is kept (exit 1). A secondary output that fails
  // (mask, tree files, dump, report) is named on its own line and the rest is still written:
  // exit 1, the mesh and the other outputs stay.
  OutputSet outputs;
  const double t_out = now_seconds();
  if (!(s = io::write_mesh(out, r.mesh, g, mesh_space)).ok()) return fail_output(s);
  outputs.add(out);
  std::vector<std::string> written{out + " (mesh)"};
  int rc = kExitOk;
  auto secondary = [&](const char* option, const std::string& path, const Status& ws,
                       const char* what) {
    if (ws.ok()) {
      outputs.add(path);
      written.push_back(path + " (" + what + ")");
      return;
    }
    std::fprintf(stderr, "airtree: %s not written: %s\n", option, printable(ws.detail).c_str());
    rc = kExitFailure;
  };
  if (!mask_path.empty()) {
    std::vector<uint8_t> mask;
    Status ms = rasterize_mesh(r.mesh, g, &mask);
    if (ms.ok()) ms = write_mask(mask_path, g, mask);
    secondary("--mask", mask_path, ms, "mask");
  }
  if (o.params.analyze_tree) {
    for (const auto& [option, path, write] :
         {std::tuple{"--tree", tree_path, &io::write_tree_json},
          std::tuple{"--tree-csv", tree_csv, &io::write_tree_csv},
          std::tuple{"--tree-vtk", tree_vtk, &io::write_tree_vtk}}) {
      if (path.empty()) continue;
      secondary(option, path, write(path, r.tree), "tree");
    }
  }
  if (!dump_dir.empty()) {
    std::string err;
    if (!make_dir(dump_dir, &err)) {
      secondary("--dump", dump_dir, Status::Error(StatusCode::kIoError, err), "");
    } else {
      std::vector<WallPoint> seeds;
      for (size_t i = 0; i + 2 < r.seeds_ijk.size(); i += 3)
        seeds.push_back({r.seeds_ijk[i], r.seeds_ijk[i + 1], r.seeds_ijk[i + 2], 0.0f});
      const std::string d = dump_dir + "/";
      secondary("--dump", d + "core.ply", io::write_core_points_ply(d + "core.ply", r.core_points),
                "core points");
      secondary("--dump", d + "filtered.ply",
                io::write_core_points_ply(d + "filtered.ply", r.filtered_points), "filtered");
      secondary("--dump", d + "wall.ply", io::write_wall_points_ply(d + "wall.ply", r.wall_points),
                "wall points");
      secondary("--dump", d + "decimated.ply",
                io::write_wall_points_ply(d + "decimated.ply", r.decimated_points), "decimated");
      secondary("--dump", d + "seeds.ply", io::write_wall_points_ply(d + "seeds.ply", seeds),
                "seeds");
    }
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
    // docs/report.schema.json describes this object; its schema_version changes with it.
    w.key("schema_version").value(kReportSchemaVersion);
    w.key("airtree_version").value(AIRTREE_VERSION_STRING);
    w.key("created_utc").value(created_utc);
    w.key("input");
    geometry_json(w, file, o.input, o.read_options);
    w.key("parameters");
    params_json(w, o.params, o.exec);
    const AppliedRules& ap = r.applied;
    w.key("applied")
        .begin_object()
        .key("upsample_factor")
        .value(ap.upsample_factor)
        .key("streak_min_count")
        .value(int64_t(ap.streak_min_count))
        .key("continue_min_count")
        .value(int64_t(ap.continue_min_count))
        .key("min_area")
        .value(ap.min_area)
        .key("refine")
        .value(ap.refine)
        .key("band")
        .value(ap.band)
        .key("continuation")
        .value(ap.continuation)
        .key("ridge_shift")
        .value(ap.ridge_shift)
        .key("lumen_seeds")
        .value(ap.lumen_seeds)
        .key("limit_radius")
        .value(ap.limit_radius)
        .key("wall_face")
        .value(ap.wall_face)
        .key("surface_offset")
        .value(ap.surface_offset)
        .end_object();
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
        .key("selected_count")
        .value(uint64_t(o.params.filter.selected_count > 0
                            ? o.params.filter.selected_count
                            : default_selected_count(g.voxel_count())))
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
        .key("runs")
        .value(uint64_t(r.runs))
        .key("kept_run")
        .value(uint64_t(r.kept_run))
        .key("run_air_ml")
        .begin_array();
    for (double ml : r.run_air_ml) w.value(ml);
    w.end_array().key("run_lumen_ml").begin_array();
    for (double ml : r.run_lumen_ml) w.value(ml);
    w.end_array()
        .key("cavity_tets")
        .value(uint64_t(r.carve_stats.cavity_tets))
        .key("cavity_splits")
        .value(uint64_t(r.carve_stats.cavity_splits))
        .key("split_kept_tets")
        .value(uint64_t(r.carve_stats.split_kept_tets))
        .key("wall_face_sets")
        .value(uint64_t(r.carve_stats.wall_face_sets))
        .key("wall_face_tets")
        .value(uint64_t(r.carve_stats.wall_face_tets))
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
        .key("smooth_iterations")
        .value(int64_t(r.smooth_stats.iterations));
    if (r.smooth_stats.iterations > 0) w.key("unsmoothed_volume_ml").value(r.unsmoothed_volume_ml);
    w.end_object();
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
    secondary("--report", report_path, write_text_file(report_path, w.str()), "report");
  }
  std::string list;
  for (size_t i = 0; i < written.size(); ++i) list += (i ? ", " : "") + written[i];
  display.message("wrote " + list);
  return rc;
}

int reconstruct_for_tree(Args& a, bool quiet, const TreeParams& tree, ReconstructResult* r,
                         VolumeGeometry* g, const std::vector<NamedPath>& outputs,
                         const std::function<int()>& check_outputs) {
  EngineOptions o;
  if (int rc = parse_command(a, &o); rc >= 0) return rc;
  if (int rc = check_outputs(); rc >= 0) return rc;
  io::VolumeFile file;
  if (int rc = open_input(&o, &file, outputs); rc >= 0) return rc;
  *g = file.view().geometry;
  o.params.analyze_tree = true;
  o.params.tree = tree;
  VolumeHolder holder{&file, {}};
  o.params.volume_done = &VolumeHolder::done;
  o.params.volume_done_user = &holder;
  ProgressDisplay display(quiet);
  display.set_plan(planned_stages(o.params));
  display.watch(r->stages);
  o.exec.progress = display.progress();
  Status s = reconstruct(file.view(), o.params, o.exec, r);
  display.finish_watched();
  if (!s.ok()) return fail_reconstruct(s, file.view(), &holder);
  return -1;
}

}  // namespace airtree::cli
