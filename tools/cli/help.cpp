// airtree help, `airtree COMMAND --help`: each command's usage and options.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>

#include "airtree/parameters.h"
#include "cli.h"

namespace airtree::cli {
namespace {

struct Help {
  const char* command;
  const char* usage;    // the usage line(s), as in the README
  const char* options;  // one option a line
};

const char kInputOptions[] =
    "  --series UID              DICOM folder: the series to read (default: the largest CT "
    "series)\n"
    "  --memory-mb N             hard limit on the engine's memory and the inflated copy of a\n"
    "                            compressed input (16 to 1073741824)\n"
    "  --allow-external-data     let a detached data file (.mhd/.nhdr) lie outside the header's "
    "folder\n";

const char kEngineOptions[] =
    "  --seed N                  seed of the random choices (default 1; same seed, same result)\n"
    "  --threads N               worker threads (1 to 256; 0, the default: every core)\n";

const Help kHelp[] = {
    {
        "reconstruct",
        "airtree reconstruct INPUT -o MESH.{ply,stl,obj,vtk,vtp} [options]\n",
        "  -o, --output MESH         the airway surface (.ply binary, .stl binary, .obj, .vtk "
        "legacy\n"
        "                            binary, .vtp XML PolyData)\n"
        "  --smooth N                N volume-preserving Taubin passes (--smooth-iterations)\n"
        "  --space world|ijk         mesh coordinates: LPS mm (default, SPACE=LPS) or voxel "
        "indices\n"
        "  --mask MASK               the inside of the mesh on the input grid (.nii, .nii.gz, "
        ".nrrd,\n"
        "                            .seg.nrrd for 3D Slicer's Segment Editor, .mha, .mhd)\n"
        "  --report REPORT.json      geometry, parameters, per-stage times and counts, mesh "
        "statistics\n"
        "  --tree TREE.json          the airway tree (also --tree-csv BRANCHES.csv, --tree-vtk "
        "LINES.vtk)\n"
        "  --dump DIR                every intermediate point set as PLY\n"
        "  --seed-point X,Y,Z        a carving seed known to be in the airway (repeatable; "
        "replaces\n"
        "                            the automatic seeds), LPS mm or with --seed-space ijk voxels\n"
        "  --seed-space world|ijk    coordinates of --seed-point (default world)\n"
        "  --force                   write a result the self-check refuses (with a warning)\n"
        "  --quiet                   no progress on stderr\n"
        "  --xml                     print the 3D Slicer CLI-module description and exit\n"
        "  --slicer-progress         progress in 3D Slicer's protocol on stdout "
        "(<filter-progress>)\n",
    },
    {"info", "airtree info INPUT [--json] [--series UID] [--memory-mb N] [--allow-external-data]\n",
     "  --json                    one JSON object instead of text\n"},
    {"core-points", "airtree core-points INPUT -o CORE.ply [options]\n",
     "  -o, --output CORE.ply     core points (ijk) with uncertainty, threshold, orientation, "
     "size\n"
     "  --quiet                   no progress on stderr\n"},
    {"wall-points", "airtree wall-points INPUT -o WALL.ply [--filtered FILTERED.ply] [options]\n",
     "  -o, --output WALL.ply     decimated wall points (ijk) with uncertainty\n"
     "  --filtered FILTERED.ply   also the filtered core points\n"
     "  --quiet                   no progress on stderr\n"},
    {"phantom", "airtree phantom OUT.nii[.gz] [--truth TRUTH.json] [options]\n",
     "  --truth TRUTH.json        the ground truth: every branch's centreline, radius, generation\n"
     "  --dims I,J,K              voxels (8 to 4096 each; the anatomy stays in mm)\n"
     "  --spacing MM              isotropic voxel size\n"
     "  --seed N                  seed of the anatomy and the noise\n"
     "  --generations N           deepest generation (0 to 30, default 10)\n"
     "  --noise HU                noise standard deviation (default 40)\n"
     "  --no-vessels              no pulmonary vessels\n"
     "  --no-esophagus            no esophagus\n"},
    {"render", "airtree render MESH.{ply,stl,obj,vtk,vtp} -o VIEWS.png [--size PX] [--tree]\n",
     "  -o VIEWS.png              views from the front, the left and below, side by side\n"
     "  --size PX                 size of each view (64 to 4096, default 600)\n"
     "  --tree                    draw the airway tree's centrelines over the faded mesh\n"},
    {"analyze", "airtree analyze MESH.{ply,stl,obj,vtk,vtp}|INPUT -o TREE.json [options]\n",
     "  -o, --output TREE.json    the airway tree: branches, generations, lengths, diameters\n"
     "  --csv BRANCHES.csv        one row per branch\n"
     "  --vtk LINES.vtk           centrelines as legacy VTK polylines (radius, generation)\n"
     "  --grid MM                 analysis grid spacing (--grid-mm; 0 to 10, 0: automatic)\n"
     "  --bin MM                  width of a level set of the distance from the root (--bin-mm)\n"
     "  --spur-factor F           prune a terminal branch shorter than F x its parent's radius\n"
     "  --merge-factor F          join the branch points of a branch shorter than F x its radius\n"
     "  --stub-fold-factor F      fold a middle branch beside a stub when shorter than F x the\n"
     "                            parent's radius (0: off)\n"
     "  --child-axis-min-span S   widen a child's axis window spanning less than S x its radius\n"
     "                            (0: off)\n"
     "  --NAME VALUE              any tree parameter of 'airtree params' (reconstruct and the\n"
     "                            report use the same names)\n"
     "  --quiet                   no progress on stderr\n"
     "  (a CT INPUT is reconstructed first and takes the engine options of reconstruct)\n"},
    {"qc", "airtree qc INPUT MESH_OR_MASK -o QC.png [--size PX] [--name TEXT] [--label N]\n",
     "  -o QC.png                 axial, coronal and sagittal slices (lung window) with the "
     "airway\n"
     "                            outline, plus the 3D views, labelled\n"
     "  --size PX                 size of each panel\n"
     "  --name TEXT               the scan's name in the title (default: from INPUT)\n"
     "  --label N                 of a label-map MESH_OR_MASK, outline only label N\n"},
    {"batch", "airtree batch LIST_OR_FOLDER -o OUTDIR [--jobs N] [--qc] [reconstruct options]\n",
     "  -o OUTDIR                 one folder per scan (mesh, mask, report, tree, log) and\n"
     "                            summary.csv (one row per scan)\n"
     "  --jobs N                  scans in parallel\n"
     "  --qc                      also a QC picture per scan\n"
     "  --quiet                   no progress on stderr\n"
     "  (every other option is passed to each reconstruct run; scans already done are skipped)\n"},
    {"params", "airtree params [--markdown]\n",
     "  --markdown                the table of the README\n"},
};

const Help* find_help(const std::string& command) {
  for (const Help& h : kHelp)
    if (command == h.command) return &h;
  return nullptr;
}

bool takes_input_options(const std::string& c) {
  return c == "reconstruct" || c == "info" || c == "core-points" || c == "wall-points" ||
         c == "analyze";
}

bool runs_engine(const std::string& c) {
  return c == "reconstruct" || c == "core-points" || c == "wall-points" || c == "analyze";
}

std::string number(double v) {
  if (std::isinf(v)) return "inf";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

}  // namespace

bool print_command_help(const std::string& command) {
  const Help* h = find_help(command);
  if (h == nullptr) return false;
  std::printf("usage: %soptions:\n%s", h->usage, h->options);
  if (takes_input_options(command)) std::fputs(kInputOptions, stdout);
  if (runs_engine(command)) {
    std::fputs(kEngineOptions, stdout);
    std::printf(
        "method parameters (--NAME VALUE; booleans also --NAME alone for 1, --no-NAME for 0;\n"
        "'airtree params' gives ranges, units and help):\n");
    const ReconstructParams defaults;
    for (size_t i = 0; i < parameter_count(); ++i) {
      const ParamInfo& p = *parameter_info(i);
      double v = 0;
      get_parameter(defaults, p.name, &v);
      std::string flag = std::string("--") + p.name;
      for (char& c : flag) c = c == '_' ? '-' : c;
      std::printf("  %-30s %-8s %s\n", flag.c_str(), number(v).c_str(), p.unit);
    }
  }
  if (takes_input_options(command))
    std::printf("INPUT: .nii .nii.gz .hdr/.img .mhd .mha .nrrd .nhdr, a DICOM file or folder\n");
  if (command == "params") return true;
  std::printf(
      "exit codes: 0 ok, 1 an output could not be written, 2 usage, 3 bad input, 4 no airway,\n"
      "  5 a memory or size limit\n");
  return true;
}

void print_usage() {
  std::printf(
      "airtree — 3D airway tree meshes from chest CT (Delaunay carving of topological core "
      "points)\n\nusage:\n");
  for (const Help& h : kHelp) std::printf("  %s", h.usage);
  std::printf(
      "  airtree help [COMMAND] | version\n"
      "\n"
      "'airtree COMMAND --help' lists a command's options.\n"
      "INPUT: .nii .nii.gz .hdr/.img .mhd .mha .nrrd .nhdr, a DICOM file or folder (the largest "
      "CT\n"
      "  series; --series UID picks another, `info` lists them).\n"
      "tuning options: --NAME VALUE for every parameter 'airtree params' lists, e.g. --rays 200,\n"
      "  --airway-max-hu -500, --seed-count 100, --no-equalize (booleans: --NAME 0|1 or "
      "--no-NAME)\n"
      "exit codes: 0 ok, 1 failure writing outputs or internal error, 2 usage, 3 unreadable or\n"
      "  invalid input, 4 no airway found, 5 memory or size limit reached, 129/130/143 hangup,\n"
      "  interrupt, terminate (temporary files removed)\n");
}

}  // namespace airtree::cli
