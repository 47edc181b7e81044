// airtree — Delaunay tetrahedralization of the wall points through Qhull (paper III-D).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "airtree/execution.h"
#include "airtree/mesh.h"
#include "airtree/points.h"
#include "airtree/status.h"
#include "airtree/volume.h"

namespace airtree {

// Delaunay of points (3*count floats, caller-owned, only read) scaled per axis by scale[3] (pass
// spacing for physical ijk). Qhull's reentrant API ("d Qbb Qt Qz Q5", points pre-sorted along a Morton curve), inside its error window;
// its messages are captured in memory and the first line goes into the detail (nothing is
// printed, the host never exits). Vertex indices refer to the input points. Exact duplicates keep the lowest index; duplicates, and
// points Qhull finds within its precision of another vertex, are not vertices of any tet: such
// an index simply appears in no tet_v (the tetrahedralization of the remaining points covers the
// same hull). On failure *out is empty.
// Returns kOk; kInvalidArgument (fewer than 4 points, a non-finite coordinate or scale, all points
// coplanar / degenerate input: the detail carries Qhull's message); kLimitExceeded (out of memory,
// more points than Qhull's int index allows); kInternal (any other Qhull error, with its text).
// Safe on untrusted point values.
// Progress: Stage::kDelaunay before, during (about every 0.1 s, from Qhull's own progress
// messages) and after the Qhull call; a cancel returns kCancelled within about 0.1 s.
Status delaunay_tetrahedralize(const float* xyz, size_t count, const double scale[3],
                               const Execution& exec, Tetrahedralization* out);

// Ours, beyond the paper (issue 12; docs/delaunay.md): the block-parallel Delaunay.
struct DelaunayParams {
  // > 0: split the points into blocks (a k-d split balanced by point count), triangulate each
  // block with its own Qhull on its points plus every point within block_margin_mm (physical
  // ijk) of it, on exec.thread_count() threads, and keep each tetrahedron from the one block
  // holding its circumcentre when its circumradius is at most block_margin_mm. Wider
  // tetrahedra are left out: out->omitted_radius_mm = block_margin_mm and faces toward them
  // carry kOmittedTet (mesh.h). Ties between cospherical points are broken by moving each point
  // by at most 2e-8 of the input's extent along a direction hashed from its coordinates (the
  // same in every block), so neighbouring blocks agree; the kept tetrahedra are then exactly
  // those of one Qhull call on the moved points whose circumradius is at most the margin.
  // 0 = one Qhull call on the unmoved points (complete, the default).
  double block_margin_mm = 0;
  // Number of blocks; 0 = automatic: below kDelaunayBlockPathPoints distinct points one plain
  // Qhull call on the unmoved points (complete, as with block_margin_mm = 0); from there on the
  // block path with a multiple of exec.thread_count() blocks of at most about
  // kDelaunayBlockTarget own points each, split further while exec.memory_limit_bytes would
  // hold back a thread. An explicit 1 is one Qhull call on the moved points, narrow tetrahedra
  // only: the reference the blocks equal. On the block path the output (tetrahedra, their
  // order, vertex order and neighbours) is the same bit for bit for every block count, thread
  // count and memory limit: the sewn tetrahedra are put in a canonical order.
  int block_count = 0;
};
constexpr size_t kDelaunayBlockPoints = 80000;
// The block path from this many distinct points on (with any block count, 1 on one thread), one
// plain call below. Two blocks on two threads were 2.0-2.5 x faster than one call on every real
// scan here (65-144 k points: the bundled crop, the CTA crop, COPDGene, the hemithorax, LIDC
// ct_small and its 5 mm slabs), with the same carved meshes (docs/delaunay.md).
constexpr size_t kDelaunayBlockPathPoints = 20000;
constexpr size_t kDelaunayBlockTarget = 300000;
// Charged per point of a Qhull in flight: 1.84-1.93 KB measured (LIDC-IDRI-0001's wall points,
// uniform random points), 2 KB charged.
constexpr uint64_t kDelaunayBytesPerBlockPoint = 2048;
// Charged per input point for what the block path holds besides its Qhull calls: the kept
// tetrahedra, then their canonical order (about 6.3 tetrahedra per point on the scans, 72 bytes
// each while they are renumbered).
constexpr uint64_t kDelaunayBytesPerPoint = 512;

// The least memory (bytes) delaunay_tetrahedralize needs for `count` points with these params:
// the output and one Qhull in flight, of all the points (one call) or of one block of the
// finest automatic split (kDelaunayBlockPoints). Below it a memory limit fails at once; above
// it the call plans its blocks within the limit (and still fails, kLimitExceeded, when even
// its smallest block does not fit).
uint64_t delaunay_memory_floor(size_t count, const DelaunayParams& params);

struct DelaunayStats {
  size_t blocks = 0;              // Qhull calls made
  size_t max_block_points = 0;    // largest block including its margin
  size_t total_block_points = 0;  // sum over blocks (the margins' overhead)
  size_t omitted_faces = 0;       // faces with tet_n = kOmittedTet
  size_t blocks_in_flight = 0;    // blocks run at once (threads, bounded by the memory limit)
  bool fell_back = false;         // blocks disagreed (rounding), one plain Qhull call was made
  // Thread CPU time of the blocks (their Qhull and keep rule; not the split, the sewing or the
  // canonical order): all of them, and the largest one, which bounds the stage's wall time
  // on as many free cores as blocks.
  double blocks_cpu_seconds = 0;
  double largest_block_cpu_seconds = 0;
};

// As above, with blocks when params.block_margin_mm > 0 (and more than one block). Progress:
// Stage::kDelaunay at least every 0.1 s of Qhull work on the calling thread (Qhull reports its
// own progress through its message stream), and a cancel stops every running Qhull within
// about that time (Qhull's 'TA' stop, checked before each point it adds); then kCancelled.
// Memory: with exec.memory_limit_bytes, the one call needs kDelaunayBytesPerBlockPoint +
// kDelaunayBytesPerPoint per point (Qhull and the tetrahedra made from it), and the block path runs at once as many blocks as the limit
// holds after kDelaunayBytesPerPoint per point (kDelaunayBytesPerBlockPoint per point of the
// largest block each), splitting finer (automatic count) until one fits; kLimitExceeded when
// none does. stats may be null.
Status delaunay_tetrahedralize(const float* xyz, size_t count, const double scale[3],
                               const DelaunayParams& params, const Execution& exec,
                               Tetrahedralization* out, DelaunayStats* stats);

// The Delaunay input of reconstruct(): the wall points' ijk positions followed by 26 frame points
// on a box a margin outside the volume (its corners, edge midpoints and face centres; margin
// max(5, dims/10) voxels per axis). Ours, beyond the paper: rays that leave the volume put their
// wall points on its faces (paper III-C), so where the field of view cuts an airway (the trachea
// at the top slice) those exit points form a lid on the volume's face; without the frame that lid
// lies on the convex hull, every lumen tetrahedron touching it starts in B, and B eats the lumen
// from the cut end inwards (a fifth of the trachea on the phantom). With the frame the hull lies
// outside the volume and the lid separates the lumen from B like any other wall.
// *xyz is replaced (3 floats per point, wall points first, in order). Never fails except by
// std::bad_alloc, which it turns into kLimitExceeded.
constexpr size_t kFramePointCount = 26;
Status delaunay_input_points(const std::vector<WallPoint>& wall, const VolumeGeometry& geometry,
                             std::vector<float>* xyz);

}  // namespace airtree
