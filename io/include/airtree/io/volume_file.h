// airtree io — opening a CT volume from any supported format into the engine's VolumeView.
//
// Formats: NIfTI-1 (.nii, .nii.gz, .hdr/.img), MetaImage (.mhd + raw, .mha), NRRD (.nrrd, .nhdr),
// DICOM series (a folder, or a list of files). All readers are safe on untrusted input: every
// failure is a Status with detail "PATH: FORMAT: what is wrong"; nothing is allocated or mapped
// before the header has been validated and the declared data is known to fit in the file.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "airtree/io/mapped_file.h"
#include "airtree/status.h"
#include "airtree/volume.h"

namespace airtree::io {

struct ReadOptions {
  uint64_t max_voxels = uint64_t(1) << 31;  // larger volumes are refused with kLimitExceeded
  // DICOM: Series Instance UID to read from a folder; empty: the largest CT series (dicom.h).
  std::string dicom_series;
  // Threads decoding compressed DICOM slices; 0: one per hardware thread.
  int threads = 0;
  // Largest inflated copy of a compressed input (.nii.gz, gzip NRRD, zlib MetaImage): the copy
  // lives in this process's memory, so it is the caller's to bound. Checked against the size the
  // header declares before anything is inflated; kLimitExceeded when over. 0 = no limit.
  uint64_t max_inflated_bytes = uint64_t(2) << 30;
  // A detached data file (MetaImage ElementDataFile, NRRD "data file") must be a relative name
  // inside the header's folder (no absolute path, no ".." component) unless this is set: a
  // header from an untrusted source must not make the reader open /etc/passwd. The name is
  // checked as written; a symbolic link inside the folder is followed. NIfTI .hdr/.img pairs are
  // always side by side.
  bool allow_external_data = false;
};

// A volume opened from a file: owns the mappings the view points into. Move-only.
class VolumeFile {
 public:
  VolumeFile() = default;
  VolumeFile(VolumeFile&&) noexcept = default;
  VolumeFile& operator=(VolumeFile&&) noexcept = default;
  VolumeFile(const VolumeFile&) = delete;
  VolumeFile& operator=(const VolumeFile&) = delete;

  const VolumeView& view() const noexcept { return view_; }
  // "nifti", "metaimage", "nrrd", "dicom", or "" when nothing is open.
  const std::string& format() const noexcept { return format_; }
  // Unmaps the voxels (file mappings and inflated copies) but keeps the view's geometry, type
  // and rescale; view().slices becomes null, so the view must not be read any more. For a host
  // that is done with the voxels (ReconstructParams::volume_done) and wants the memory back.
  void release_voxels() noexcept;
  bool has_voxels() const noexcept { return view_.slices != nullptr; }
  // Bytes of inflated copies held (the decoded voxels of a compressed input); 0 when the voxels
  // are read in place from file mappings.
  uint64_t inflated_bytes() const noexcept;
  // The files this volume was read from: a detached data file if any, then the header (empty
  // for a DICOM series). For a host that must not overwrite its input.
  const std::vector<std::string>& source_paths() const noexcept { return sources_; }
  // The nominal slice thickness the file states (DICOM Slice Thickness (0018,0050) of the first
  // slice), in mm; 0 when the format or the file does not say. Not the slice spacing, which is in
  // the geometry: a 5 mm thick series may be reconstructed every 2.5 mm.
  double slice_thickness_mm() const noexcept { return slice_thickness_mm_; }

  // --- for readers ---
  // Sets up a contiguous volume of dims[2] slices starting at base (within a mapping owned here).
  void set_contiguous(const unsigned char* base, const VolumeGeometry& g, VoxelType type,
                      bool big_endian, double slope, double intercept, std::string format);
  // Sets up a volume from one pointer per slice (each inside a mapping owned here).
  void set_slices(std::vector<const unsigned char*> slices, const VolumeGeometry& g, VoxelType type,
                  bool big_endian, double slope, double intercept, std::string format);
  void add_mapping(MappedFile&& m) { mappings_.push_back(std::move(m)); }
  void add_source_path(std::string p) { sources_.push_back(std::move(p)); }
  void set_slice_thickness_mm(double t) noexcept { slice_thickness_mm_ = t; }
  const MappedFile& mapping(size_t i) const { return mappings_[i]; }
  size_t mapping_count() const noexcept { return mappings_.size(); }
  void reset();

 private:
  std::vector<MappedFile> mappings_;
  std::vector<std::string> sources_;
  std::vector<const unsigned char*> slice_ptrs_;
  VolumeView view_;
  std::string format_;
  double slice_thickness_mm_ = 0;
};

// Opens a volume; the format is chosen by extension (.nii, .nii.gz, .hdr, .img, .mhd, .mha,
// .nrrd, .nhdr) or, for a directory, as a DICOM series; a file without a known extension is
// sniffed (NIfTI magic, "NRRD", DICM preamble, MetaImage keys).
// Besides each format's own checks, the geometry must be physically plausible (every reader):
// spacing in [0.001, 100] mm, |origin| <= 1e6 mm, direction columns of unit length and pairwise
// orthogonal within 0.01, all finite; kInvalidInput otherwise.
// Returns kOk, kIoError, kInvalidInput, kUnsupported, kLimitExceeded.
Status open_volume(const std::string& path, const ReadOptions& options, VolumeFile* out);

// Per-format entry points (open_volume dispatches to these).
Status read_nifti(const std::string& path, const ReadOptions& options, VolumeFile* out);
Status read_metaimage(const std::string& path, const ReadOptions& options, VolumeFile* out);
Status read_nrrd(const std::string& path, const ReadOptions& options, VolumeFile* out);
// A DICOM series from a folder (every regular file in it, non-DICOM files ignored) ...
Status read_dicom_folder(const std::string& folder, const ReadOptions& options, VolumeFile* out);
// ... or from an explicit list of files (all must be DICOM).
Status read_dicom_files(const std::vector<std::string>& files, const ReadOptions& options,
                        VolumeFile* out);

}  // namespace airtree::io

namespace airtree::io {

// Intensity statistics of a volume over its finite values (HU after the rescale), and the count
// of values that are NaN or infinite (a float volume may hold them; an integer one only through
// an absurd rescale). min/max/mean are NaN when no value is finite. One streaming pass, a row at
// a time (memory: one row). airtree's engine needs finite intensities: the CLI refuses a volume
// with non-finite values (exit 3) rather than guess what they mean.
struct VoxelStats {
  double min = 0, max = 0, mean = 0;
  uint64_t finite_count = 0;
  uint64_t nan_count = 0;
  uint64_t infinite_count = 0;
};
// Returns kOk, kInvalidArgument (a view without voxels) or kLimitExceeded (no memory for a row).
Status compute_voxel_stats(const VolumeView& view, VoxelStats* out);

}  // namespace airtree::io
