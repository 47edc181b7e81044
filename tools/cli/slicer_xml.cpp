// airtree reconstruct --xml: the 3D Slicer CLI-module description (SlicerExecutionModel's
// ModuleDescription format), so that Slicer lists airtree in its Modules menu and builds its
// panel. Slicer runs the executable with `--xml`, then with `--flag value` for every scalar,
// `--flag` alone for a checked boolean (nothing for an unchecked one) and the index arguments
// last (the input volume). docs/cli.md says how to install it.
#include <cmath>
#include <cstdio>
#include <string>

#include "airtree/parameters.h"
#include "airtree/version.h"
#include "cli.h"

namespace airtree::cli {
namespace {

std::string xml_escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

std::string number(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

// "max_tet_radius_mm" -> "Max tet radius (mm)", "airway_max_hu" -> "Airway max HU".
std::string label_of(const std::string& name) {
  std::string s, word;
  auto flush = [&]() {
    if (word == "hu") word = "HU";
    if (word == "mm" || word == "mm2" || word == "ml") word = "(" + word + ")";
    s += (s.empty() ? "" : " ") + word;
    word.clear();
  };
  for (char c : name) c == '_' ? flush() : void(word += c);
  flush();
  if (!s.empty() && s[0] >= 'a' && s[0] <= 'z') s[0] = char(s[0] - 'a' + 'A');
  return s;
}

std::string flag_of(const std::string& name) {
  std::string s = name;
  for (char& c : s) c = c == '_' ? '-' : c;
  return s;
}

// Slicer's spin boxes and sliders take their increment and decimals from <step>: a power of ten
// three digits below the default (or a hundredth of the range for a zero default), so the
// default is shown exactly.
double step_for(const ParamInfo& p, double def) {
  if (p.kind == ParamKind::kInteger) return 1;
  const double range = p.max - p.min;
  double step = def != 0 ? std::pow(10.0, std::floor(std::log10(std::fabs(def))) - 3)
                         : std::pow(10.0, std::floor(std::log10(range / 100)));
  if (!(step > 0) || !std::isfinite(step)) step = 1e-3;
  return step;
}

struct Group {
  const char* stage;
  const char* label;
  const char* description;
};

const Group kGroups[] = {
    {"equalize", "Equalization", "Slice intensity equalization (paper IV)."},
    {"core_points", "Core points", "Core points from slice topology (paper III-A)."},
    {"filter", "Filter", "Streak filter of the core points (paper III-B)."},
    {"wall_points", "Wall points", "Rays from the core points to the airway wall (paper III-C)."},
    {"decimate", "Decimation", "Voxel-hash decimation of the wall points."},
    {"carve", "Carving", "Delaunay carving from seeds (paper III-D) and the output surface."},
    {"check", "Self-check", "Measurements that refuse a result that is not an airway tree."},
    {nullptr, "Other", "Further method parameters."},  // a stage not listed above
};

bool listed(const char* stage) {
  for (const Group& g : kGroups)
    if (g.stage != nullptr && std::string(g.stage) == stage) return true;
  return false;
}

void element(const char* tag, const std::string& text, int indent) {
  std::printf("%*s<%s>%s</%s>\n", indent, "", tag, xml_escape(text).c_str(), tag);
}

}  // namespace

int print_slicer_xml() {
  std::printf("<?xml version=\"1.0\" encoding=\"utf-8\"?>\n<executable>\n");
  element("category", "Segmentation", 2);
  element("title", "Airway tree (airtree)", 2);
  element("description",
          "Reconstructs the airway tree (trachea and bronchi) of a chest CT as a closed triangle "
          "mesh: topological core points in every slice, rays to the airway wall, Delaunay "
          "tetrahedralization carved from seeds in the lumen. Writes the model, optionally the "
          "airway as a label map and a JSON report.",
          2);
  element("version", AIRTREE_VERSION_STRING, 2);
  element("documentation-url", "docs/cli.md (in the airtree distribution)", 2);
  element("license",
          "MIT (LICENSE); links Qhull (Qhull licence) and zlib (zlib licence): THIRD_PARTY_NOTICES",
          2);
  element("contributor", "the airtree developers", 2);

  // Inputs and outputs. The input volume is the one index argument (Slicer appends it last).
  std::printf(
      "  <parameters>\n"
      "    <label>Input and outputs</label>\n"
      "    <description>The CT volume, the airway model and the optional outputs.</description>\n"
      "    <image>\n"
      "      <name>inputVolume</name>\n"
      "      <label>Input CT</label>\n"
      "      <description>Chest CT in Hounsfield units.</description>\n"
      "      <channel>input</channel>\n"
      "      <index>0</index>\n"
      "    </image>\n"
      "    <geometry type=\"model\" fileExtensions=\".ply\">\n"
      "      <name>outputModel</name>\n"
      "      <label>Airway model</label>\n"
      "      <description>The airway surface, closed and manifold, in LPS millimetres (the mesh's "
      "SPACE=LPS header token).</description>\n"
      "      <longflag>output</longflag>\n"
      "      <channel>output</channel>\n"
      "    </geometry>\n"
      "    <image type=\"label\" fileExtensions=\".nrrd\">\n"
      "      <name>outputMask</name>\n"
      "      <label>Airway label map</label>\n"
      "      <description>The inside of the model on the input grid (1 = airway).</description>\n"
      "      <longflag>mask</longflag>\n"
      "      <channel>output</channel>\n"
      "    </image>\n"
      "    <file fileExtensions=\".json\">\n"
      "      <name>outputReport</name>\n"
      "      <label>Report</label>\n"
      "      <description>JSON report: input geometry, parameters, per-stage times and counts, "
      "mesh statistics.</description>\n"
      "      <longflag>report</longflag>\n"
      "      <channel>output</channel>\n"
      "    </file>\n"
      "    <point multiple=\"true\" coordinateSystem=\"lps\">\n"
      "      <name>seedPoints</name>\n"
      "      <label>Seed points</label>\n"
      "      <description>Points known to be in the airway lumen (e.g. the trachea); they replace "
      "the automatic seeds. Leave empty for automatic seeds.</description>\n"
      "      <longflag>seed-point</longflag>\n"
      "    </point>\n"
      "    <boolean>\n"
      "      <name>force</name>\n"
      "      <label>Keep a refused result</label>\n"
      "      <description>Write a result that the self-check refuses, with a "
      "warning.</description>\n"
      "      <longflag>force</longflag>\n"
      "      <default>false</default>\n"
      "    </boolean>\n"
      "    <boolean hidden=\"true\">\n"
      "      <name>slicerProgress</name>\n"
      "      <label>Progress for Slicer</label>\n"
      "      <description>Report progress in Slicer's protocol on stdout.</description>\n"
      "      <longflag>slicer-progress</longflag>\n"
      "      <default>true</default>\n"
      "    </boolean>\n"
      "  </parameters>\n");

  // Execution options (results depend on the seed only, never on the thread count).
  std::printf(
      "  <parameters advanced=\"true\">\n"
      "    <label>Execution</label>\n"
      "    <description>How the reconstruction runs.</description>\n"
      "    <integer>\n"
      "      <name>seed</name>\n"
      "      <label>Random seed</label>\n"
      "      <description>Seed of every random choice: the same seed gives the same "
      "result.</description>\n"
      "      <longflag>seed</longflag>\n"
      "      <default>%llu</default>\n"
      "      <constraints>\n"
      "        <minimum>0</minimum>\n"
      "        <maximum>2147483647</maximum>\n"
      "        <step>1</step>\n"
      "      </constraints>\n"
      "    </integer>\n"
      "    <integer>\n"
      "      <name>threads</name>\n"
      "      <label>Threads</label>\n"
      "      <description>Worker threads (0: every core).</description>\n"
      "      <longflag>threads</longflag>\n"
      "      <default>0</default>\n"
      "      <constraints>\n"
      "        <minimum>0</minimum>\n"
      "        <maximum>256</maximum>\n"
      "        <step>1</step>\n"
      "      </constraints>\n"
      "    </integer>\n"
      "  </parameters>\n",
      (unsigned long long)Execution{}.seed);

  // Every method parameter of the registry, grouped by stage. A boolean whose default is on
  // appears as its --no-NAME spelling (unchecked by default): Slicer can only add a flag. The
  // tree's parameters are left out: the module has no tree output for them to shape.
  const ReconstructParams defaults;
  for (const Group& grp : kGroups) {
    auto in_group = [&](const ParamInfo& p) {
      if (std::string(p.stage) == "tree") return false;
      return grp.stage != nullptr ? std::string(p.stage) == grp.stage : !listed(p.stage);
    };
    size_t members = 0;
    for (size_t i = 0; i < parameter_count(); ++i) members += in_group(*parameter_info(i));
    if (members == 0) continue;
    std::printf("  <parameters advanced=\"true\">\n");
    element("label", grp.label, 4);
    element("description", grp.description, 4);
    for (size_t i = 0; i < parameter_count(); ++i) {
      const ParamInfo& p = *parameter_info(i);
      if (!in_group(p)) continue;
      double def = 0;
      get_parameter(defaults, p.name, &def);
      std::string help = p.help;
      if (p.unit[0] != '\0') help += " (" + std::string(p.unit) + ")";
      if (p.paper_value) help += "; the paper: " + std::string(p.paper_value);
      if (p.kind == ParamKind::kBoolean) {
        const bool on = def != 0;
        std::printf("    <boolean>\n");
        element("name", p.name, 6);
        element("label", on ? "Turn off: " + label_of(p.name) : label_of(p.name), 6);
        element("description", on ? "Turns this off: " + help : help, 6);
        element("longflag", on ? "no-" + flag_of(p.name) : flag_of(p.name), 6);
        element("default", "false", 6);
        std::printf("    </boolean>\n");
        continue;
      }
      const bool integer = p.kind == ParamKind::kInteger;
      const char* tag = integer ? "integer" : "double";
      // Qt's integer spin boxes hold 32-bit values.
      const double max = integer ? std::min(p.max, 2147483647.0) : p.max;
      std::printf("    <%s>\n", tag);
      element("name", p.name, 6);
      element("label", label_of(p.name), 6);
      element("description", help, 6);
      element("longflag", flag_of(p.name), 6);
      element("default", number(def), 6);
      std::printf(
          "      <constraints>\n        <minimum>%s</minimum>\n        <maximum>%s</maximum>\n"
          "        <step>%s</step>\n      </constraints>\n",
          number(p.min).c_str(), number(max).c_str(), number(step_for(p, def)).c_str());
      std::printf("    </%s>\n", tag);
    }
    std::printf("  </parameters>\n");
  }
  std::printf("</executable>\n");
  return kExitOk;
}

}  // namespace airtree::cli
