// Writers for the airway tree: JSON (everything), CSV (one row per branch), legacy VTK polydata.
#include "airtree/io/tree_io.h"

#include "airtree/io/atomic_file.h"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

namespace airtree {
namespace io {
namespace {

// Every tree output goes through the project's one atomic writer (atomic_file.h).
Status write_atomic(const std::string& path, const std::string& fmt, const std::string& bytes) {
  return write_file_atomic(path, fmt, bytes.data(), bytes.size());
}

std::string num(double v, const char* fmt = "%.6g") {
  if (!std::isfinite(v)) return "null";
  char buf[64];
  std::snprintf(buf, sizeof buf, fmt, v + 0.0);
  return buf;
}
std::string csv_num(double v) { return std::isfinite(v) ? num(v) : std::string(); }

std::string json_string(const std::string& s) {
  std::string o = "\"";
  for (unsigned char c : s) {
    if (c == '"' || c == '\\')
      o += '\\', o += char(c);
    else if (c < 0x20) {
      char b[8];
      std::snprintf(b, sizeof b, "\\u%04x", c);
      o += b;
    } else
      o += char(c);
  }
  return o + "\"";
}

}  // namespace

Status write_tree_json(const std::string& path, const AirwayTree& t) {
  std::string o;
  o += "{\n  \"airtree_version\": \"0.1.0\",\n  \"space\": \"LPS mm\",\n  \"summary\": {\n";
  o += "    \"branch_count\": " + std::to_string(t.branches.size()) +
       ",\n    \"generation_counts\": [";
  for (size_t g = 0; g < t.generation_counts.size(); ++g)
    o += (g ? ", " : "") + std::to_string(t.generation_counts[g]);
  o += "],\n    \"total_length_mm\": " + num(t.total_length_mm) + ",\n";
  o += "    \"spurs_pruned\": " + std::to_string(t.spurs_pruned) + ",\n";
  o += "    \"segments_merged\": " + std::to_string(t.segments_merged) + ",\n";
  o += "    \"lumen_voxels\": " + std::to_string(t.lumen_voxels) + "\n  },\n  \"branches\": [";
  for (size_t i = 0; i < t.branches.size(); ++i) {
    const TreeBranch& b = t.branches[i];
    o += i ? ",\n    {" : "\n    {";
    o += "\"id\": " + std::to_string(b.id) + ", \"label\": " + json_string(b.label) +
         ", \"parent\": " + std::to_string(b.parent);
    o += ", \"children\": [";
    for (size_t c = 0; c < b.children.size(); ++c)
      o += (c ? ", " : "") + std::to_string(b.children[c]);
    o += "], \"generation\": " + std::to_string(b.generation) +
         ", \"side\": " + json_string(tree_side_name(b.side));
    o += std::string(", \"terminal\": ") + (b.terminal ? "true" : "false");
    o += ",\n     \"length_mm\": " + num(b.length_mm) + ", \"chord_mm\": " + num(b.chord_mm) +
         ", \"tortuosity\": " + num(b.tortuosity);
    o += ", \"direction\": [" + num(b.direction[0]) + ", " + num(b.direction[1]) + ", " +
         num(b.direction[2]) + "]";
    o += ",\n     \"mean_diameter_mm\": " + num(b.mean_diameter_mm) +
         ", \"min_diameter_mm\": " + num(b.min_diameter_mm) +
         ", \"mean_area_mm2\": " + num(b.mean_area_mm2);
    o += ",\n     \"centreline_mm\": [";
    for (size_t p = 0; p < b.points_mm.size(); ++p)
      o += (p ? ", [" : "[") + num(b.points_mm[p][0], "%.3f") + ", " +
           num(b.points_mm[p][1], "%.3f") + ", " + num(b.points_mm[p][2], "%.3f") + "]";
    o += "],\n     \"radius_mm\": [";
    for (size_t p = 0; p < b.radius_mm.size(); ++p)
      o += (p ? ", " : "") + num(b.radius_mm[p], "%.3f");
    o += "],\n     \"area_mm2\": [";
    for (size_t p = 0; p < b.area_mm2.size(); ++p)
      o += (p ? ", " : "") + num(b.area_mm2[p], "%.2f");
    o += "]}";
  }
  o += "\n  ]\n}\n";
  return write_atomic(path, "json", o);
}

Status write_tree_csv(const std::string& path, const AirwayTree& t) {
  std::string o =
      "id,label,parent,generation,side,children,terminal,length_mm,chord_mm,tortuosity,mean_"
      "diameter_mm,"
      "min_diameter_mm,mean_area_mm2,direction_x,direction_y,direction_z,start_x,start_y,start_z,"
      "end_x,end_y,"
      "end_z,points\n";
  for (const TreeBranch& b : t.branches) {
    std::string kids;
    for (size_t c = 0; c < b.children.size(); ++c)
      kids += (c ? ";" : "") + std::to_string(b.children[c]);
    o += std::to_string(b.id) + "," + b.label + "," + std::to_string(b.parent) + "," +
         std::to_string(b.generation) + "," + tree_side_name(b.side) + "," + kids + "," +
         (b.terminal ? "1" : "0") + "," + csv_num(b.length_mm) + "," + csv_num(b.chord_mm) + "," +
         csv_num(b.tortuosity) + "," + csv_num(b.mean_diameter_mm) + "," +
         csv_num(b.min_diameter_mm) + "," + csv_num(b.mean_area_mm2);
    for (int a = 0; a < 3; ++a) o += "," + csv_num(b.direction[size_t(a)]);
    const std::array<double, 3> s =
        b.points_mm.empty() ? std::array<double, 3>{NAN, NAN, NAN} : b.points_mm.front();
    const std::array<double, 3> e =
        b.points_mm.empty() ? std::array<double, 3>{NAN, NAN, NAN} : b.points_mm.back();
    for (int a = 0; a < 3; ++a) o += "," + csv_num(s[size_t(a)]);
    for (int a = 0; a < 3; ++a) o += "," + csv_num(e[size_t(a)]);
    o += "," + std::to_string(b.points_mm.size()) + "\n";
  }
  return write_atomic(path, "csv", o);
}

Status write_tree_vtk(const std::string& path, const AirwayTree& t) {
  size_t n = 0;
  for (const TreeBranch& b : t.branches) n += b.points_mm.size();
  std::string o =
      "# vtk DataFile Version 3.0\nairtree centrelines SPACE=LPS\nASCII\nDATASET POLYDATA\n";
  o += "POINTS " + std::to_string(n) + " float\n";
  for (const TreeBranch& b : t.branches)
    for (const auto& p : b.points_mm)
      o += num(p[0], "%.4f") + " " + num(p[1], "%.4f") + " " + num(p[2], "%.4f") + "\n";
  o += "LINES " + std::to_string(t.branches.size()) + " " + std::to_string(n + t.branches.size()) +
       "\n";
  size_t at = 0;
  for (const TreeBranch& b : t.branches) {
    o += std::to_string(b.points_mm.size());
    for (size_t p = 0; p < b.points_mm.size(); ++p) o += " " + std::to_string(at + p);
    at += b.points_mm.size();
    o += "\n";
  }
  o += "POINT_DATA " + std::to_string(n) + "\nSCALARS radius_mm float 1\nLOOKUP_TABLE default\n";
  for (const TreeBranch& b : t.branches) {
    // Unknown samples (at branch points) take the nearest known radius of the branch.
    const size_t m = b.radius_mm.size();
    for (size_t p = 0; p < b.points_mm.size(); ++p) {
      double r = p < m ? b.radius_mm[p] : NAN;
      for (size_t d = 1; !std::isfinite(r) && d < m; ++d) {
        if (p >= d && std::isfinite(b.radius_mm[p - d]))
          r = b.radius_mm[p - d];
        else if (p + d < m && std::isfinite(b.radius_mm[p + d]))
          r = b.radius_mm[p + d];
      }
      o += (std::isfinite(r) ? num(r, "%.4f") : std::string("-1")) + "\n";
    }
  }
  // The other arrays as a FIELD: VTK's legacy reader loads every field array by default, but only
  // the first SCALARS unless asked (ReadAllScalarsOn).
  o += "FIELD FieldData 2\ngeneration 1 " + std::to_string(n) + " int\n";
  for (const TreeBranch& b : t.branches)
    for (size_t p = 0; p < b.points_mm.size(); ++p) o += std::to_string(b.generation) + "\n";
  o += "branch_id 1 " + std::to_string(n) + " int\n";
  for (const TreeBranch& b : t.branches)
    for (size_t p = 0; p < b.points_mm.size(); ++p) o += std::to_string(b.id) + "\n";
  const std::string nb = std::to_string(t.branches.size());
  o += "CELL_DATA " + nb + "\nFIELD FieldData 3\ngeneration 1 " + nb + " int\n";
  for (const TreeBranch& b : t.branches) o += std::to_string(b.generation) + "\n";
  o += "branch_id 1 " + nb + " int\n";
  for (const TreeBranch& b : t.branches) o += std::to_string(b.id) + "\n";
  o += "side 1 " + nb + " int\n";
  for (const TreeBranch& b : t.branches) o += std::to_string(int(b.side)) + "\n";
  return write_atomic(path, "vtk", o);
}

}  // namespace io
}  // namespace airtree
