// Shared by the fuzz targets: read every voxel of a volume a reader accepted, so that a view
// reaching past its mapping is caught by AddressSanitizer; check a mesh a reader accepted.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "airtree/io/volume_file.h"
#include "airtree/mesh.h"
#include "airtree/status.h"
#include "airtree/volume.h"

inline void fuzz_touch_every_voxel(const airtree::VolumeView& v) {
  std::vector<float> row(size_t(v.geometry.dims[0]));
  volatile float sink = 0;
  for (int64_t k = 0; k < v.geometry.dims[2]; ++k)
    for (int64_t j = 0; j < v.geometry.dims[1]; ++j) {
      v.read_row(j, k, row.data());
      for (float x : row) sink = sink + x;
    }
}

// Every failure must carry a one-line message; every success must be readable to the end.
inline void fuzz_check(const airtree::Status& st, const airtree::io::VolumeFile& volume) {
  if (st.ok()) {
    fuzz_touch_every_voxel(volume.view());
  } else if (st.detail.empty() || st.detail.find('\n') != std::string::npos) {
    __builtin_trap();
  }
}

// An accepted mesh must index only its own vertices; a refusal must be a one-line message and
// leave the mesh empty.
inline void fuzz_check_mesh(const airtree::Status& st, const airtree::TriMesh& mesh) {
  if (st.ok()) {
    if (mesh.vertices.size() % 3 != 0 || mesh.triangles.size() % 3 != 0) __builtin_trap();
    for (uint32_t v : mesh.triangles)
      if (v >= mesh.vertex_count()) __builtin_trap();
  } else if (st.detail.empty() || st.detail.find('\n') != std::string::npos ||
             !mesh.vertices.empty() || !mesh.triangles.empty()) {
    __builtin_trap();
  }
}
