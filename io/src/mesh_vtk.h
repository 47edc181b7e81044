// VTK polydata for triangle meshes (internal to io): the legacy binary format (.vtk, big endian
// as the legacy format requires, file version 4.2 as 3D Slicer writes it) and the XML PolyData
// format (.vtp, appended raw binary, little endian, 64-bit block headers), each with the vertex
// normals as point data "Normals". Readers take what the writers produce.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "airtree/mesh.h"
#include "airtree/status.h"

namespace airtree::io::detail::vtk {

// The mesh to serialise: positions (3 floats per vertex, output coordinates), triangles (3
// indices each, in range, the final winding) and unit normals (3 floats per vertex).
struct PolyData {
  const std::vector<float>* points;
  const std::vector<uint32_t>* triangles;
  const std::vector<float>* normals;
};

// Area-weighted vertex normals of the triangles (outward for an outward mesh); a vertex on no
// triangle, or on triangles of zero area only, gets (0, 0, 0).
std::vector<float> vertex_normals(const std::vector<float>& points,
                                  const std::vector<uint32_t>& triangles);

// Legacy: `title` is the header's second line (newlines replaced, cut to 255 bytes); 3D Slicer
// reads its coordinate system from a SPACE=LPS token there.
std::string legacy_bytes(const PolyData& mesh, const std::string& title);
// XML: `space` ("LPS", or empty for none) is written as the string field array "SPACE", which
// 3D Slicer reads; `comment` goes into an XML comment after the declaration.
std::string vtp_bytes(const PolyData& mesh, const std::string& space, const std::string& comment);

// Strict readers of the files above (coordinates as stored). Safe on untrusted bytes: every
// count is checked against the bytes present before anything is allocated. kInvalidInput
// ("NAME: vtk: what is wrong"), kUnsupported (another flavour: ASCII, other dataset or cell
// types, compressed or base64 XML data, ...).
Status parse_legacy(const std::string& name, const std::string& bytes, TriMesh* mesh);
Status parse_vtp(const std::string& name, const std::string& bytes, TriMesh* mesh);

}  // namespace airtree::io::detail::vtk
