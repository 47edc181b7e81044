// libFuzzer target for the mesh readers (PLY, STL, OBJ), which `airtree render` runs on files it
// is given: the first byte picks the format, the rest is the file; fuzz_check_mesh checks the
// result.
#include <cstddef>
#include <cstdint>
#include <string>

#include "airtree/io/mesh_io.h"
#include "fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const airtree::io::MeshFormat format = data[0] % 3 == 0   ? airtree::io::MeshFormat::kPly
                                         : data[0] % 3 == 1 ? airtree::io::MeshFormat::kStl
                                                            : airtree::io::MeshFormat::kObj;
  airtree::TriMesh mesh;
  const airtree::Status st =
      airtree::io::parse_mesh(data + 1, size - 1, format, "fuzz.input", &mesh);
  fuzz_check_mesh(st, mesh);
  return 0;
}
