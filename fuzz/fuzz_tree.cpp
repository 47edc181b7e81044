// libFuzzer target for `airtree analyze MESH` / `render --tree`: a mesh file (first byte picks PLY,
// STL or OBJ, as fuzz_mesh) that parses is analysed as an airway tree on a coarse grid. Any mesh
// must give either a tree whose branches are consistent or a one-line refusal; never a crash.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "airtree/io/mesh_io.h"
#include "airtree/tree.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const airtree::io::MeshFormat format = data[0] % 3 == 0   ? airtree::io::MeshFormat::kPly
                                         : data[0] % 3 == 1 ? airtree::io::MeshFormat::kStl
                                                            : airtree::io::MeshFormat::kObj;
  airtree::TriMesh mesh;
  if (!airtree::io::parse_mesh(data + 1, size - 1, format, "fuzz.input", &mesh).ok()) return 0;
  // The vertices as world mm on an identity grid; the analysis grid coarse enough to stay fast.
  airtree::VolumeGeometry g;
  double lo = INFINITY, hi = -INFINITY;
  for (float x : mesh.vertices) lo = std::min(lo, double(x)), hi = std::max(hi, double(x));
  airtree::TreeParams tp;
  tp.grid_mm = std::isfinite(hi - lo) && hi > lo ? std::max((hi - lo) / 40.0, 1e-3) : 1.0;
  tp.max_grid_voxels = uint64_t(1) << 18;
  airtree::AirwayTree tree;
  const airtree::Status st = airtree::analyze_tree(mesh, g, tp, &tree);
  if (st.ok()) {
    if (tree.branches.empty() || tree.branches[0].parent != -1) __builtin_trap();
    for (const airtree::TreeBranch& b : tree.branches) {
      if (b.parent >= int32_t(tree.branches.size()) || b.points_mm.size() != b.radius_mm.size())
        __builtin_trap();
      if (b.parent >= 0 && b.generation != tree.branches[size_t(b.parent)].generation + 1)
        __builtin_trap();
    }
  } else if (st.detail.empty() || st.detail.find('\n') != std::string::npos ||
             !tree.branches.empty()) {
    __builtin_trap();
  }
  return 0;
}
