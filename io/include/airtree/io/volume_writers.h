// airtree io — writing volumes (and masks) as NIfTI-1 or MetaImage, mainly for round trips and
// for exporting masks.
//
// Both writers are atomic: the data go to a temporary file in the destination folder, which is
// renamed over `path` only once everything has been written; on any failure the temporary file
// is removed and no partial file is left at `path`.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "airtree/status.h"
#include "airtree/volume.h"

namespace airtree::io {

// Writes a NIfTI-1 single file: ".nii" uncompressed, ".nii.gz" gzip (chosen by the extension of
// path, case-insensitive). `voxels` holds g.voxel_count() values of `type`, little endian, i
// fastest (borrowed, read only). The LPS geometry is stored as both sform and qform (codes 1,
// scanner), converted to NIfTI's RAS; slope/intercept go to scl_slope/scl_inter. A direction
// that is not a rotation (up to a reflection) is exact in the sform only.
// Returns kOk; kInvalidArgument (extension, dims < 1 or > 32767, spacing not finite and > 0,
// non-finite origin/direction/slope/intercept, slope 0, voxels null); kIoError
// ("PATH: cannot write: <errno text>").
Status write_nifti(const std::string& path, const VolumeGeometry& g, VoxelType type,
                   const void* voxels, double slope = 1.0, double intercept = 0.0);

// Writes a MetaImage: ".mha" (header and data in one file) or ".mhd" plus a data file beside it
// named like the header with ".raw" (".zraw" when compressed). With compress, the data are one
// zlib stream (CompressedData = True, CompressedDataSize set). Geometry as ITK writes it
// (TransformMatrix lists the direction of each index axis in turn). MetaImage has no rescale:
// voxels are stored as given. Same buffer contract and statuses as write_nifti (dims have no
// upper bound here).
Status write_metaimage(const std::string& path, const VolumeGeometry& g, VoxelType type,
                       const void* voxels, bool compress = false);

// Writes a NRRD (".nrrd": header and gzip data in one file) in LPS space: space directions are the
// columns of direction scaled by spacing, space origin the origin, so 3D Slicer and ITK place it
// exactly over the source scan. key_values become "key:=value" lines (NRRD custom fields; a key
// may not contain ":=" nor either a newline). Same buffer contract and statuses as write_nifti.
Status write_nrrd(const std::string& path, const VolumeGeometry& g, VoxelType type,
                  const void* voxels,
                  const std::vector<std::pair<std::string, std::string>>& key_values = {});

// Writes a one-segment 3D Slicer segmentation (".seg.nrrd"): mask (uint8, 0/1, voxel_count values)
// as a binary labelmap of label 1, with the Segment0_* and Segmentation_* fields Slicer's Segment
// Editor reads (name, color as RGB in [0, 1], extent, label value, layer, terminology "Tracheobronchial
// tree"). Statuses as write_nrrd.
Status write_segmentation_nrrd(const std::string& path, const VolumeGeometry& g,
                               const uint8_t* mask, const std::string& segment_name,
                               const double color[3]);

}  // namespace airtree::io
