// airtree — triangle mesh writers (PLY, STL, OBJ) and readers (for tests and round trips).
#pragma once

#include <string>

#include "airtree/mesh.h"
#include "airtree/status.h"
#include "airtree/volume.h"

namespace airtree {
namespace io {

// Coordinates written to a mesh file.
enum class MeshSpace {
  kWorld,  // LPS mm through geometry.index_to_world; header tag SPACE=LPS (the token 3D Slicer reads)
  kIjk,    // voxel index coordinates, voxel centres at integers; no SPACE tag (no patient space)
};

// Writes mesh (vertices in ijk, outward in ijk; see TriMesh) to path, format by extension
// (case-insensitive): ".ply" binary little endian (float x y z; face list uchar count + int
// indices; an "LPS"/"ijk" comment in the header), ".stl" binary (per-facet normal, no shared
// vertices), ".obj" text (1-based indices, "# ... SPACE=LPS" or "# ... ijk" header comment),
// ".vtk" legacy VTK polydata (BINARY, big endian, file version 4.2; SPACE=LPS in the title line)
// or ".vtp" XML PolyData (appended raw, little endian, UInt64 headers, Int64 connectivity; a
// string field array SPACE = "LPS", which 3D Slicer reads); both with area-weighted unit vertex
// normals as point data "Normals" (in the written coordinates, outward). With
// kWorld and a direction matrix of negative determinant, the winding is flipped so that normals
// stay outward in world space (kIjk never flips). The write is atomic: a temporary file in the
// same directory is renamed over path on success and removed on any failure, so no partial file
// is left. Returns kOk; kInvalidArgument (unknown extension, a triangle index out of range, more
// than 2^31-1 vertices for PLY/OBJ indices); kIoError ("PATH: ply: ..." with errno text).
Status write_mesh(const std::string& path, const TriMesh& mesh, const VolumeGeometry& geometry,
                  MeshSpace space = MeshSpace::kWorld);

// Readers return the coordinates exactly as stored in the file (no geometry transform). They
// check every size against the file's length before allocating and are safe on untrusted
// files. Errors: kIoError (cannot open/read), kInvalidInput ("PATH: ply: what is wrong"),
// kUnsupported (a PLY format other than the one write_mesh produces: binary little endian with
// float x y z vertex properties and a uchar/int face list of triangles; extra vertex properties are
// rejected). On failure *mesh is empty.
Status read_mesh_ply(const std::string& path, TriMesh* mesh);
// Binary STL; vertices with bit-identical coordinates are merged (first-occurrence order), so a
// write/read round trip of a mesh with distinct vertex positions gives back the same mesh.
Status read_mesh_stl(const std::string& path, TriMesh* mesh);
// OBJ "v x y z" and "f a b c" lines (1-based, "a/b/c" forms and negative indices accepted;
// polygons with more than 3 vertices are rejected); other lines are ignored.
Status read_mesh_obj(const std::string& path, TriMesh* mesh);
// Legacy VTK polydata as write_mesh writes it: BINARY, DATASET POLYDATA, POINTS n float,
// POLYGONS of triangles (anything after them, such as the normals, is ignored); ASCII files and
// other datasets are kUnsupported.
Status read_mesh_vtk(const std::string& path, TriMesh* mesh);
// XML PolyData as write_mesh writes it: one Piece, Float32 points and Int64 (or Int32)
// connectivity/offsets of triangles as appended raw arrays (UInt32 or UInt64 headers, little
// endian); inline, base64 or compressed arrays are kUnsupported.
Status read_mesh_vtp(const std::string& path, TriMesh* mesh);
enum class MeshFormat { kPly, kStl, kObj, kVtk, kVtp };
// Parses mesh bytes already in memory with the same rules as the readers above (`name` stands
// for PATH in messages). The fuzzing entry point.
Status parse_mesh(const unsigned char* data, size_t size, MeshFormat format,
                  const std::string& name, TriMesh* mesh);

}  // namespace io
}  // namespace airtree
