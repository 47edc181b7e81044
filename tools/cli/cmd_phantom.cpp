// airtree phantom: writes a synthetic chest CT with a known airway tree, and its ground truth.
#include <unistd.h>

#include <cstdio>
#include <string>
#include <vector>

#include "airtree/io/volume_writers.h"
#include "cli.h"
#include "phantom/phantom.h"

namespace airtree::cli {

int cmd_phantom(Args& a) {
  std::string truth_path, v;
  a.take("--truth", &truth_path);
  PhantomParams p;
  if (a.take("--dims", &v)) {
    double d[3];
    if (!parse_triple(v, d) || d[0] < 8 || d[1] < 8 || d[2] < 8 || d[0] > 4096 || d[1] > 4096 ||
        d[2] > 4096)
      return usage_error("--dims needs I,J,K between 8 and 4096, got '" + v + "'");
    p = phantom_params_for_dims(int64_t(d[0]), int64_t(d[1]), int64_t(d[2]));
  }
  if (a.take("--spacing", &v)) {
    double s = 0;
    if (!parse_double(v, &s) || s <= 0.05 || s > 20)
      return usage_error("--spacing needs a size in mm, got '" + v + "'");
    p.spacing[0] = p.spacing[1] = p.spacing[2] = s;
  }
  int64_t n = 0;
  if (a.take("--seed", &v)) {
    if (!parse_int(v, 0, INT64_MAX, &n)) return usage_error("invalid --seed '" + v + "'");
    p.seed = uint64_t(n);
  }
  if (a.take("--generations", &v)) {
    if (!parse_int(v, 0, 30, &n)) return usage_error("invalid --generations '" + v + "'");
    p.generations = int(n);
  }
  if (a.take("--noise", &v)) {
    double s = 0;
    if (!parse_double(v, &s) || s < 0 || s > 1000)
      return usage_error("invalid --noise '" + v + "'");
    p.noise_hu = s;
  }
  if (a.flag("--no-vessels")) p.vessels = false;
  if (a.flag("--no-esophagus")) p.esophagus = false;
  std::vector<std::string> pos;
  std::string err;
  if (!a.positionals(&pos, &err)) return usage_error(err);
  if (pos.empty()) return usage_error("phantom: missing OUT.nii[.gz]");
  if (pos.size() != 1)
    return usage_error("phantom: one OUT.nii[.gz] expected, also got '" + pos[1] + "'");
  if (int rc = check_output_path("OUT", pos[0], {".nii", ".nii.gz"}); rc >= 0) return rc;
  if (!truth_path.empty())
    if (int rc = check_output_path("--truth", truth_path, {".json"}); rc >= 0) return rc;
  if (!truth_path.empty())
    if (std::string why = output_collision({}, {{"OUT", pos[0]}, {"--truth", truth_path}});
        !why.empty())
      return usage_error(why);

  std::vector<int16_t> hu;
  VolumeGeometry g;
  PhantomTruth truth;
  Status s = make_phantom(p, &hu, &g, &truth);
  if (!s.ok()) return fail(s);
  OutputSet outputs;
  if (!(s = io::write_nifti(pos[0], g, VoxelType::kI16, hu.data())).ok()) return fail_output(s);
  outputs.add(pos[0]);
  int rc = kExitOk;
  if (!truth_path.empty() && !(s = write_truth_json(truth_path, truth, g)).ok()) {
    // The volume stays: only the truth failed (one line naming it, exit 1).
    std::fprintf(stderr, "airtree: --truth not written: %s\n", printable(s.detail).c_str());
    rc = kExitFailure;
  }
  std::fprintf(stderr, "phantom: %lldx%lldx%lld voxels of %.3gx%.3gx%.3g mm, %zu branches\n",
               (long long)g.dims[0], (long long)g.dims[1], (long long)g.dims[2], g.spacing[0],
               g.spacing[1], g.spacing[2], truth.branches.size());
  std::fprintf(
      stderr, "wrote %s\n",
      printable(pos[0] + (rc == kExitOk && !truth_path.empty() ? ", " + truth_path : "")).c_str());
  return rc;
}

}  // namespace airtree::cli
