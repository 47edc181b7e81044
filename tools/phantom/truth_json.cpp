// The phantom's ground truth as JSON: the only file io of the phantom library.
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>

#include "airtree/io/atomic_file.h"
#include "phantom/phantom.h"

namespace airtree {
namespace {

void put_number(std::string* out, double v) {
  char buf[40];
  // %.10g keeps sub-micrometre precision for mm values; JSON has no NaN/Inf, write null instead.
  if (std::isfinite(v))
    std::snprintf(buf, sizeof buf, "%.10g", v);
  else
    std::snprintf(buf, sizeof buf, "null");
  out->append(buf);
}

void put_array(std::string* out, const double* v, int n) {
  out->push_back('[');
  for (int i = 0; i < n; ++i) {
    if (i) out->push_back(',');
    put_number(out, v[i]);
  }
  out->push_back(']');
}

}  // namespace

Status write_truth_json(const std::string& path, const PhantomTruth& truth,
                        const VolumeGeometry& geometry) {
  std::string s;
  s += "{\n  \"convention\": \"LPS world mm; ijk voxel indices with voxel centres at integers, i "
       "fastest; "
       "k = dims[2]-1 is the most superior slice; generation 0 = trachea\",\n";
  s += "  \"geometry\": {\"dims\": ";
  const double dims[3] = {double(geometry.dims[0]), double(geometry.dims[1]),
                          double(geometry.dims[2])};
  put_array(&s, dims, 3);
  s += ", \"spacing\": ";
  put_array(&s, geometry.spacing, 3);
  s += ", \"origin\": ";
  put_array(&s, geometry.origin, 3);
  s += ", \"direction\": ";
  put_array(&s, geometry.direction, 9);
  s += "},\n  \"branches\": [\n";
  for (size_t b = 0; b < truth.branches.size(); ++b) {
    const PhantomBranch& br = truth.branches[b];
    s += "    {\"id\": " + std::to_string(br.id) + ", \"parent\": " + std::to_string(br.parent) +
         ", \"generation\": " + std::to_string(br.generation) + ", \"radius_mm\": ";
    put_number(&s, br.radius_mm);
    s += ", \"wall_mm\": ";
    put_number(&s, br.wall_mm);
    s += ", \"centreline_ijk\": [";
    for (size_t p = 0; p < br.centreline_mm.size(); ++p) {
      if (p) s += ", ";
      const std::array<double, 3> ijk = phantom_to_ijk(geometry, br.centreline_mm[p]);
      put_array(&s, ijk.data(), 3);
    }
    s += "], \"centreline_mm\": [";
    for (size_t p = 0; p < br.centreline_mm.size(); ++p) {
      if (p) s += ", ";
      put_array(&s, br.centreline_mm[p].data(), 3);
    }
    s += "]}";
    s += b + 1 < truth.branches.size() ? ",\n" : "\n";
  }
  s += "  ],\n  \"slice_gain\": [";
  for (size_t k = 0; k < truth.slice_gain.size(); ++k) {
    if (k) s += ",";
    put_number(&s, double(truth.slice_gain[k]));
  }
  s += "]";
  if (truth.has_esophagus_air) {
    s += ",\n  \"esophagus_air\": {\"a_mm\": ";
    put_array(&s, truth.esophagus_air_mm[0].data(), 3);
    s += ", \"b_mm\": ";
    put_array(&s, truth.esophagus_air_mm[1].data(), 3);
    s += ", \"radius_mm\": ";
    put_number(&s, truth.esophagus_air_radius_mm);
    s += "}";
  }
  s += "\n}\n";

  // One atomic write (an exclusive temporary beside the target, renamed over it), so a failure
  // never leaves a partial truth file.
  return io::write_file_atomic(path, "json", s.data(), s.size());
}

}  // namespace airtree
