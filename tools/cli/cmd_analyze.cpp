// airtree analyze: the airway tree (centrelines, branches, generations, calibres) of a mesh file
// or of a CT volume (reconstructed first), written as JSON, CSV and legacy VTK.
#include <unistd.h>

#include <cctype>
#include <cstdio>
#include <string>
#include <tuple>
#include <vector>

#include "airtree/io/mesh_io.h"
#include "airtree/io/tree_io.h"
#include "airtree/parameters.h"
#include "airtree/tree.h"
#include "cli.h"

namespace airtree::cli {

bool is_mesh_path(const std::string& p) {
  std::string ext = p.size() >= 4 ? p.substr(p.size() - 4) : "";
  for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
  return ext == ".ply" || ext == ".stl" || ext == ".obj" || ext == ".vtk" || ext == ".vtp";
}

Status read_any_mesh(const std::string& in, TriMesh* m) {
  std::string ext = in.size() >= 4 ? in.substr(in.size() - 4) : "";
  for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
  return ext == ".stl"   ? io::read_mesh_stl(in, m)
         : ext == ".obj" ? io::read_mesh_obj(in, m)
         : ext == ".vtk" ? io::read_mesh_vtk(in, m)
         : ext == ".vtp" ? io::read_mesh_vtp(in, m)
                         : io::read_mesh_ply(in, m);
}

Status tree_of_mesh_file(const std::string& in, double grid_mm, const TreeParams& tp,
                         AirwayTree* tree) {
  TriMesh world, ijk;
  AIRTREE_TRY(read_any_mesh(in, &world));
  if (world.triangle_count() == 0)
    return Status::Error(StatusCode::kInvalidInput, in + ": mesh has no triangles");
  VolumeGeometry g;
  AIRTREE_TRY(tree_grid_for_mesh(world, grid_mm, &g, &ijk));
  Status s = analyze_tree(ijk, g, tp, tree);
  if (!s.ok() && (s.code == StatusCode::kInvalidInput || s.code == StatusCode::kNoAirway))
    s.detail = in + ": " + s.detail;
  if (!s.ok() && s.code == StatusCode::kInvalidArgument)
    s = Status::Error(StatusCode::kInvalidInput, in + ": " + s.detail);
  return s;
}

int cmd_analyze(Args& a) {
  std::string out, csv, vtk, v;
  a.take("-o", &out) || a.take("--output", &out);
  a.take("--csv", &csv);
  a.take("--vtk", &vtk);
  const bool quiet = a.flag("--quiet");
  // The tree's parameters under their registry names (--spur-factor, --grid-mm, ...: `airtree
  // params`); --grid and --bin are the short spellings of --grid-mm and --bin-mm.
  ReconstructParams rp;
  static const char* const kAliases[][2] = {{"--grid", "grid_mm"}, {"--bin", "bin_mm"}};
  for (const auto& alias : kAliases) {
    if (!a.take(alias[0], &v)) continue;
    double d = 0;
    if (!parse_double(v, &d) || !set_parameter(&rp, alias[1], d).ok())
      return usage_error(std::string("invalid value for ") + alias[0] + ": '" + v + "'");
  }
  std::string bad;
  if (!take_method_params(a, "tree", &rp, &bad)) return usage_error(bad);
  const TreeParams tp = rp.tree;
  const double grid = tp.grid_mm;
  if (!a.error().empty()) return usage_error(a.error());
  std::vector<NamedPath> planned{{"-o", out}};
  if (!csv.empty()) planned.push_back({"--csv", csv});
  if (!vtk.empty()) planned.push_back({"--vtk", vtk});
  auto check_outputs = [&]() {
    if (out.empty()) return usage_error("analyze: missing -o TREE.json");
    for (const auto& [option, path, ext] :
         {std::tuple{"-o", out, ".json"}, std::tuple{"--csv", csv, ".csv"},
          std::tuple{"--vtk", vtk, ".vtk"}})
      if (!path.empty())
        if (int rc = check_output_path(option, path, {ext}); rc >= 0) return rc;
    return -1;
  };

  AirwayTree tree;
  ReconstructResult r;
  const double t0 = now_seconds();
  // A mesh file is recognised by its extension; anything else is a volume for reconstruct.
  std::string err;
  bool mesh_input = false;
  // The mesh route accepts no engine options: its positionals must be exactly one mesh.
  {
    Args copy = a;
    std::vector<std::string> pos;
    std::string e;
    if (copy.positionals(&pos, &e) && pos.size() == 1 && is_mesh_path(pos[0])) mesh_input = true;
  }
  if (mesh_input) {
    std::vector<std::string> pos;
    a.positionals(&pos, &err);
    if (int rc = check_outputs(); rc >= 0) return rc;
    if (std::string why = output_collision({{"input", pos[0]}}, planned); !why.empty())
      return usage_error(why);
    Status s = tree_of_mesh_file(pos[0], grid, tp, &tree);
    if (!s.ok()) return fail(s);
    ProgressDisplay(quiet).stage_done(Stage::kTree, now_seconds() - t0,
                                      std::to_string(tree.branches.size()) + " branches");
  } else {
    VolumeGeometry g;
    // Usage first (a missing INPUT, an unknown option), then the outputs, then the work.
    if (int rc = reconstruct_for_tree(a, quiet, tp, &r, &g, planned, check_outputs); rc >= 0)
      return rc;
    tree = std::move(r.tree);
  }
  // The tree JSON first (when it fails nothing is kept); a failing CSV or VTK is named on its
  // own line and the rest stays (exit 1).
  if (Status s = io::write_tree_json(out, tree); !s.ok()) return fail_output(s);
  std::string written = out;
  int rc = kExitOk;
  for (const auto& [option, path, write] : {std::tuple{"--csv", csv, &io::write_tree_csv},
                                            std::tuple{"--vtk", vtk, &io::write_tree_vtk}}) {
    if (path.empty()) continue;
    if (Status s = write(path, tree); !s.ok()) {
      std::fprintf(stderr, "airtree: %s not written: %s\n", option, printable(s.detail).c_str());
      rc = kExitFailure;
    } else {
      written += ", " + path;
    }
  }
  if (!quiet) {
    std::string gc;
    for (size_t g = 0; g < tree.generation_counts.size(); ++g)
      gc += (g ? " " : "") + std::to_string(tree.generation_counts[g]);
    ProgressDisplay(false).message("tree: " + std::to_string(tree.branches.size()) +
                                   " branches (per generation " + gc + "), total length " +
                                   std::to_string(int(tree.total_length_mm + 0.5)) + " mm");
    ProgressDisplay(false).message("wrote " + written);
  }
  return rc;
}

}  // namespace airtree::cli
