// libFuzzer target for the VTK mesh readers (legacy .vtk and XML .vtp), which `airtree render`
// and `airtree analyze` run on files they are given: the first byte picks the format (even:
// legacy, odd: XML), the rest is the file. An accepted mesh must index only its own vertices; a
// refusal must be a one-line message and leave the mesh empty.
#include <cstddef>
#include <cstdint>
#include <string>

#include "airtree/io/mesh_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const airtree::io::MeshFormat format =
      data[0] % 2 == 0 ? airtree::io::MeshFormat::kVtk : airtree::io::MeshFormat::kVtp;
  airtree::TriMesh mesh;
  const airtree::Status st =
      airtree::io::parse_mesh(data + 1, size - 1, format, "fuzz.input", &mesh);
  if (st.ok()) {
    if (mesh.vertices.size() % 3 != 0 || mesh.triangles.size() % 3 != 0) __builtin_trap();
    for (uint32_t v : mesh.triangles)
      if (v >= mesh.vertex_count()) __builtin_trap();
  } else if (st.detail.empty() || st.detail.find('\n') != std::string::npos ||
             !mesh.vertices.empty() || !mesh.triangles.empty()) {
    __builtin_trap();
  }
  return 0;
}
