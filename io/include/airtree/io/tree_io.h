// airtree — writers for the airway tree (engine/include/airtree/tree.h): JSON, CSV, legacy VTK.
#pragma once

#include <string>

#include "airtree/status.h"
#include "airtree/tree_types.h"

namespace airtree {
namespace io {

// Every writer is atomic (a temporary next to path, renamed over it; removed on any failure) and
// returns kOk or kIoError ("PATH: FORMAT: what failed: errno text"). Coordinates are world LPS mm
// as in the tree. Non-finite measurements are written as null (JSON) or empty fields (CSV).

// The whole tree: {"airtree_version", "space": "LPS mm", "summary": {"branch_count",
// "generation_counts": [...], "total_length_mm", "spurs_pruned", "segments_merged",
// "lumen_voxels"}, "branches": [{"id", "label", "parent", "children", "generation", "side",
// "terminal", "length_mm", "chord_mm", "tortuosity", "direction", "mean_diameter_mm",
// "min_diameter_mm", "mean_area_mm2", "centreline_mm": [[x,y,z],...], "radius_mm": [...],
// "area_mm2": [...]}]}. Columns and fields are described in docs/tree.md.
Status write_tree_json(const std::string& path, const AirwayTree& tree);

// One row per branch, header first; columns in docs/tree.md:
// id,label,parent,generation,side,children,terminal,length_mm,chord_mm,tortuosity,
// mean_diameter_mm,min_diameter_mm,mean_area_mm2,direction_x,direction_y,direction_z,
// start_x,start_y,start_z,end_x,end_y,end_z,points
Status write_tree_csv(const std::string& path, const AirwayTree& tree);

// Legacy VTK polydata (ASCII, "SPACE=LPS" in the header line, which 3D Slicer reads): one
// polyline per branch; point data: the scalars radius_mm (unknown samples take the nearest known
// radius of their branch, -1 when the branch has none) and the field arrays generation and
// branch_id; cell data (field arrays): generation, branch_id, side (-1 right, 0 centre, 1 left).
// ParaView, VTK and 3D Slicer open it.
Status write_tree_vtk(const std::string& path, const AirwayTree& tree);

}  // namespace io
}  // namespace airtree
