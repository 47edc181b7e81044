// airtree io — point sets as binary PLY (to look at core, filtered and wall points).
//
// Files are "binary_little_endian 1.0" with one `vertex` element. Coordinates are ijk.
//   core points: float x, float y, float z, float uncertainty, float threshold,
//                uchar orientation, uint size
//   wall points: float x, float y, float z, float uncertainty
// Writers are atomic: the data goes to a temporary file in the target's directory that is
// renamed over PATH only when complete; on any failure it is removed and PATH is untouched.
#pragma once

#include <string>
#include <vector>

#include "airtree/points.h"
#include "airtree/status.h"

namespace airtree::io {

// Writes core points. Returns kOk, or kIoError "PATH: ply: <what failed>: <errno text>".
Status write_core_points_ply(const std::string& path, const std::vector<CorePoint>& points);

// Writes wall points. Returns kOk, or kIoError "PATH: ply: <what failed>: <errno text>".
Status write_wall_points_ply(const std::string& path, const std::vector<WallPoint>& points);

// Reads a binary little-endian PLY point file (any writer): the `vertex` element's properties
// x, y, z (required) and uncertainty, threshold, orientation, size (optional, 0 when absent)
// of any PLY scalar type; other elements and properties are skipped (list properties are not
// supported in the vertex element). Safe on untrusted input: the header is bounded (64 KiB),
// every count and size is checked against the file size before allocation.
// Returns kOk, kIoError (cannot open/read), kInvalidInput "PATH: ply: <field>: <problem>",
// kUnsupported (ascii or big-endian format) or kLimitExceeded (more than max_points vertices).
Status read_core_points_ply(const std::string& path, std::vector<CorePoint>* out,
                            size_t max_points = size_t(1) << 28);

// As read_core_points_ply, keeping x, y, z and uncertainty.
Status read_wall_points_ply(const std::string& path, std::vector<WallPoint>* out,
                            size_t max_points = size_t(1) << 28);

// Parses PLY bytes already in memory (the same rules; `name` is used as PATH in messages).
// This is the fuzzing entry point.
Status parse_core_points_ply(const unsigned char* data, size_t size, const std::string& name,
                             std::vector<CorePoint>* out, size_t max_points = size_t(1) << 28);

}  // namespace airtree::io
