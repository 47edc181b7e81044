// airtree — the airway tree's data types (the output of analyze_tree, airtree/tree.h), shared with
// the io writers (airtree/io/tree_io.h).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace airtree {

enum class TreeSide : int8_t { kCentre = 0, kRight = -1, kLeft = 1 };
// "centre", "right", "left".
inline const char* tree_side_name(TreeSide side) noexcept {
  return side == TreeSide::kRight ? "right" : side == TreeSide::kLeft ? "left" : "centre";
}

struct TreeBranch {
  int32_t id = 0;          // index in AirwayTree::branches; breadth first, parents before children
  int32_t parent = -1;     // -1 for the root (trachea)
  int32_t generation = 0;  // bifurcations counted from the trachea (0); all children of a
                           // trifurcation get the same generation
  TreeSide side = TreeSide::kCentre;  // the side of its main bronchus (LPS: +x is left)
  std::string label;  // stable name: "T", "R"/"L" (main bronchi), then PARENT.n with n = 1 for the
                      // widest child (by mean diameter), 2 for the next, ...
  std::vector<int32_t> children;  // ids, widest first
  // Centreline, world LPS mm, proximal to distal, every TreeParams::sample_mm. A child starts at its
  // parent's last point (the branch point). Per point: lumen cross-section area (mm^2) in the plane
  // normal to the centreline and its equivalent-circle radius (mm); NaN where the section is not
  // a closed curve around the point (at branch points, out of the mesh).
  std::vector<std::array<double, 3>> points_mm;
  std::vector<double> area_mm2;
  std::vector<double> radius_mm;
  double length_mm = 0;               // polyline length
  double chord_mm = 0;                // |last - first|
  double tortuosity = 1;              // length / chord (1 for a straight branch)
  std::array<double, 3> direction{};  // unit vector first -> last (world)
  // Over the samples at least one lumen radius away from both ends (all valid samples when none):
  double mean_diameter_mm = 0;  // mean equivalent-circle diameter
  double min_diameter_mm = 0;   // minimum equivalent-circle diameter
  double mean_area_mm2 = 0;
  bool terminal = true;  // no children
  // The same over the mesh sections only (equal to the above when no image was given).
  double mesh_mean_diameter_mm = 0;
};

struct AirwayTree {
  std::vector<TreeBranch> branches;        // branches[0] is the trachea
  std::vector<int32_t> generation_counts;  // branches per generation, index = generation
  double total_length_mm = 0;              // sum of branch lengths
  bool calibre_from_image = false;         // radius/area profiles from the CT (else the mesh)
  // Diagnostics.
  size_t grid_voxels = 0;      // cropped analysis grid
  size_t lumen_voxels = 0;     // voxels inside the mesh
  size_t reached_voxels = 0;   // of those, connected to the root
  size_t slab_count = 0;       // level-set pieces
  size_t spurs_pruned = 0;     // terminal pieces removed by the spur rule
  size_t segments_merged = 0;  // short middle segments removed (multifurcations)
};

}  // namespace airtree
