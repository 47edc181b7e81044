// airtree — command-line entry point: dispatches to the commands in cmd_*.cpp.
#include <cstdio>
#include <cstring>
#include <string>

#include "airtree/version.h"
#include "cli.h"

namespace {

const char kUsage[] =
    "airtree — 3D airway tree meshes from chest CT (Delaunay carving of topological core points)\n"
    "\n"
    "usage:\n"
    "  airtree reconstruct INPUT -o MESH.{ply,stl,obj,vtk,vtp} [--space world|ijk] [--mask "
    "MASK.{nii.gz,nrrd,seg.nrrd,mha}]\n"
    "          [--smooth N] [--report REPORT.json] [--dump DIR] [--seed N] [--threads N] [--memory-mb N]\n"
    "          [--seed-point X,Y,Z]... [--seed-space world|ijk] [--quiet] [tuning options]\n"
    "          [--tree TREE.json] [--tree-csv BRANCHES.csv] [--tree-vtk LINES.vtk]\n"
    "  airtree info INPUT [--json] [--series UID]\n"
    "  airtree core-points INPUT -o CORE.ply [--threads N] [tuning options]\n"
    "  airtree wall-points INPUT -o WALL.ply [--filtered FILTERED.ply] [--seed N] [--threads N]\n"
    "  airtree phantom OUT.nii.gz --truth TRUTH.json [--dims I,J,K] [--spacing MM] [--seed N]\n"
    "          [--generations N] [--noise HU] [--no-vessels] [--no-esophagus]\n"
    "  airtree render MESH.{ply,stl,obj,vtk,vtp} -o VIEWS.png [--size PX] [--tree]   (anterior, left, "
    "superior)\n"
    "  airtree analyze MESH.{ply,stl,obj,vtk,vtp}|INPUT -o TREE.json [--csv BRANCHES.csv] [--vtk "
    "LINES.vtk]\n"
    "          [--grid MM] [--bin MM] [--spur-factor F] [--merge-factor F] [--quiet] [engine "
    "options]\n"
    "  airtree params [--markdown]   (every tuning option with its default and range)\n"
    "  airtree help | version\n"
    "\n"
    "INPUT: .nii .nii.gz .hdr/.img .mhd .mha .nrrd .nhdr, a DICOM file or folder (the largest CT\n"
    "  series; --series UID picks another, `info` lists them).\n"
    "tuning options: --NAME VALUE for every parameter 'airtree params' lists, e.g. --rays 200,\n"
    "  --airway-max-hu -500, --seed-count 100, --no-equalize (booleans: --NAME 0|1 or --no-NAME)\n"
    "input options (info, reconstruct, core-points, wall-points): --memory-mb N (also bounds the\n"
    "  inflated copy of a compressed input)  --allow-external-data (detached data files outside\n"
    "  the header's folder)\n"
    "exit codes: 0 ok, 1 failure writing outputs or internal error, 2 usage, 3 unreadable or\n"
    "  invalid input, 4 no airway found, 5 memory or size limit reached, 129/130/143 hangup,\n"
    "  interrupt, terminate (temporary files removed)\n";

}  // namespace

int main(int argc, char** argv) {
  using namespace airtree::cli;
  install_signal_cleanup();
  if (argc < 2) return usage_error("no command given");
  const std::string cmd = argv[1];
  Args args(argc, argv, 2);
  if (cmd == "help" || cmd == "--help" || cmd == "-h") {
    std::fputs(kUsage, stdout);
    return kExitOk;
  }
  if (cmd == "version" || cmd == "--version") {
    std::printf("airtree %s\n", AIRTREE_VERSION_STRING);
    return kExitOk;
  }
  if (cmd == "info") return cmd_info(args);
  if (cmd == "reconstruct") return cmd_reconstruct(args);
  if (cmd == "core-points") return cmd_core_points(args);
  if (cmd == "wall-points") return cmd_wall_points(args);
  if (cmd == "phantom") return cmd_phantom(args);
  if (cmd == "render") return cmd_render(args);
  if (cmd == "analyze") return cmd_analyze(args);
  if (cmd == "params") return cmd_params(args);
  return usage_error("unknown command '" + cmd + "'");
}
