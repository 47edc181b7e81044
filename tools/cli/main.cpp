// airtree — command-line entry point: dispatches to the commands in cmd_*.cpp.
#include <cstdio>
#include <cstring>
#include <string>

#include "cli.h"

namespace {

const char kUsage[] =
    "airtree — 3D airway tree meshes from chest CT (Delaunay carving of topological core points)\n"
    "\n"
    "usage:\n"
    "  airtree reconstruct INPUT -o MESH.{ply,stl,obj} [--space world|ijk] [--mask MASK.nii.gz]\n"
    "          [--report REPORT.json] [--dump DIR] [--seed N] [--threads N] [--memory-mb N]\n"
    "          [--seed-point X,Y,Z]... [--seed-space world|ijk] [--quiet] [tuning options]\n"
    "          [--tree TREE.json] [--tree-csv BRANCHES.csv] [--tree-vtk LINES.vtk]\n"
    "  airtree info INPUT [--json]\n"
    "  airtree core-points INPUT -o CORE.ply [--threads N] [tuning options]\n"
    "  airtree wall-points INPUT -o WALL.ply [--filtered FILTERED.ply] [--seed N] [--threads N]\n"
    "  airtree phantom OUT.nii.gz --truth TRUTH.json [--dims I,J,K] [--spacing MM] [--seed N]\n"
    "          [--generations N] [--noise HU] [--no-vessels] [--no-esophagus]\n"
    "  airtree render MESH.{ply,stl,obj} -o VIEWS.png [--size PX] [--tree]   (anterior, left, superior)\n"
    "  airtree analyze MESH.{ply,stl,obj}|INPUT -o TREE.json [--csv BRANCHES.csv] [--vtk LINES.vtk]\n"
    "          [--grid MM] [--bin MM] [--spur-factor F] [--merge-factor F] [--quiet] [engine options]\n"
    "  airtree help | version\n"
    "\n"
    "INPUT: .nii .nii.gz .hdr/.img .mhd .mha .nrrd .nhdr, or a DICOM series folder.\n"
    "tuning options: --airway-max-hu HU (-500)  --no-equalize  --selected K (auto)\n"
    "  --directions D (100)  --rays R (200)  --size-limit N (100)  --seeds N (100)\n"
    "  --decimate SPACINGS (0.333)\n"
    "  beyond the paper (0 = the paper's rule; for --stop-hu, inf):\n"
    "  --max-area MM2 (1200)  --ray-length FACTOR (3)  --max-tet-radius MM (20)  --stop-hu HU (-400)\n"
    "  --edge-window SPACINGS (2)  --decimate-feature FRACTION (0.1)  --cavity-ratio R (3.5)\n"
    "exit codes: 0 ok, 1 failure writing outputs or internal error, 2 usage, 3 unreadable or\n"
    "  invalid input, 4 no airway found, 5 memory or size limit reached\n";

}  // namespace

int main(int argc, char** argv) {
  using namespace airtree::cli;
  if (argc < 2) {
    std::fputs(kUsage, stderr);
    return kExitUsage;
  }
  const std::string cmd = argv[1];
  Args args(argc, argv, 2);
  if (cmd == "help" || cmd == "--help" || cmd == "-h") {
    std::fputs(kUsage, stdout);
    return kExitOk;
  }
  if (cmd == "version" || cmd == "--version") {
    std::printf("airtree 0.1.0\n");
    return kExitOk;
  }
  if (cmd == "info") return cmd_info(args);
  if (cmd == "reconstruct") return cmd_reconstruct(args);
  if (cmd == "core-points") return cmd_core_points(args);
  if (cmd == "wall-points") return cmd_wall_points(args);
  if (cmd == "phantom") return cmd_phantom(args);
  if (cmd == "render") return cmd_render(args);
  if (cmd == "analyze") return cmd_analyze(args);
  return usage_error("unknown command '" + cmd + "'");
}
