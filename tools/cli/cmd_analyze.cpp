// airtree analyze: the airway tree (centrelines, branches, generations, calibres) of a mesh file
// or of a CT volume (reconstructed first), written as JSON, CSV and legacy VTK.
#include <unistd.h>

#include <cctype>
#include <string>
#include <vector>

#include "airtree/io/mesh_io.h"
#include "airtree/io/tree_io.h"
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
  if (!a.take("-o", &out) && !a.take("--output", &out))
    return usage_error("analyze needs -o TREE.json");
  a.take("--csv", &csv);
  a.take("--vtk", &vtk);
  const bool quiet = a.flag("--quiet");
  TreeParams tp;
  double grid = 0, d = 0;
  auto take_double = [&](const char* name, double lo, double hi, double* dst) {
    if (!a.take(name, &v)) return true;
    if (!parse_double(v, &d) || !(d >= lo && d <= hi)) return false;
    *dst = d;
    return true;
  };
  if (!take_double("--grid", 0.05, 10, &grid))
    return usage_error("invalid value for --grid: '" + v + "'");
  if (!take_double("--bin", 0.05, 20, &tp.bin_mm))
    return usage_error("invalid value for --bin: '" + v + "'");
  if (!take_double("--spur-factor", 0, 100, &tp.spur_factor))
    return usage_error("invalid value for --spur-factor: '" + v + "'");
  if (!take_double("--merge-factor", 0, 100, &tp.merge_factor))
    return usage_error("invalid value for --merge-factor: '" + v + "'");
  if (!a.error().empty()) return usage_error(a.error());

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
    Status s = tree_of_mesh_file(pos[0], grid, tp, &tree);
    if (!s.ok()) return fail(s);
    if (!quiet)
      ProgressDisplay(false).stage_done(Stage::kTree, now_seconds() - t0,
                                        std::to_string(tree.branches.size()) + " branches");
  } else {
    VolumeGeometry g;
    if (int rc = reconstruct_for_tree(a, quiet, tp, &r, &g); rc >= 0) return rc;
    tree = std::move(r.tree);
  }
  std::vector<std::string> written;
  for (const auto& [path, write] :
       {std::pair{out, &io::write_tree_json}, std::pair{csv, &io::write_tree_csv},
        std::pair{vtk, &io::write_tree_vtk}}) {
    if (path.empty()) continue;
    Status s = write(path, tree);
    if (!s.ok()) {
      for (const std::string& p : written) ::unlink(p.c_str());
      return fail_output(s);
    }
    written.push_back(path);
  }
  if (!quiet) {
    std::string gc;
    for (size_t g = 0; g < tree.generation_counts.size(); ++g)
      gc += (g ? " " : "") + std::to_string(tree.generation_counts[g]);
    ProgressDisplay(false).message("tree: " + std::to_string(tree.branches.size()) +
                                   " branches (per generation " + gc + "), total length " +
                                   std::to_string(int(tree.total_length_mm + 0.5)) + " mm");
  }
  return kExitOk;
}

}  // namespace airtree::cli
