// airtree render: a quick look at a mesh without a 3D viewer. Orthographic views (anterior,
// left lateral, superior) with a z-buffer and headlight Lambert shading, written as one PNG.
// The mesh coordinates are taken as they are (world LPS mm from `reconstruct`, or ijk).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "airtree/io/atomic_file.h"
#include "airtree/io/mesh_io.h"
#include "airtree/tree.h"
#include "cli.h"
#include "picture.h"

namespace airtree::cli {

int cmd_render(Args& a) {
  std::string out, v;
  a.take("-o", &out) || a.take("--output", &out);
  int64_t size = 600;
  if (a.take("--size", &v) && !parse_int(v, 64, 4096, &size))
    return usage_error("invalid --size '" + v + "'");
  const bool with_tree = a.flag("--tree");
  std::vector<std::string> pos;
  std::string err;
  if (!a.positionals(&pos, &err)) return usage_error(err);
  if (pos.empty()) return usage_error("render: missing MESH");
  if (pos.size() != 1) return usage_error("render: one MESH expected, also got '" + pos[1] + "'");
  if (out.empty()) return usage_error("render: missing -o VIEWS.png");
  if (int rc = check_output_path("-o", out, {".png"}); rc >= 0) return rc;
  if (std::string why = output_collision({{"input", pos[0]}}, {{"-o", out}}); !why.empty())
    return usage_error(why);
  TriMesh m;
  const std::string& in = pos[0];
  Status s = read_any_mesh(in, &m);  // by extension, PLY otherwise (cmd_analyze.cpp)
  if (!s.ok()) return fail(s);
  if (m.triangle_count() == 0)
    return fail(Status::Error(StatusCode::kInvalidInput, in + ": mesh has no triangles"));
  AirwayTree tree;
  if (with_tree && !(s = tree_of_mesh_file(in, 0, TreeParams{}, &tree)).ok()) return fail(s);
  Image im;
  render_mesh_views(m, int(size), with_tree ? &tree : nullptr, &im);
  if (!(s = write_png(out, im)).ok()) return fail_output(s);
  return kExitOk;
}

}  // namespace airtree::cli
