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

  // --- for readers ---
  // Sets up a contiguous volume of dims[2] slices starting at base (within a mapping owned here).
  void set_contiguous(const unsigned char* base, const VolumeGeometry& g, VoxelType type,
                      bool big_endian, double slope, double intercept, std::string format);
  // Sets up a volume from one pointer per slice (each inside a mapping owned here).
  void set_slices(std::vector<const unsigned char*> slices, const VolumeGeometry& g,
                  VoxelType type, bool big_endian, double slope, double intercept,
                  std::string format);
  void add_mapping(MappedFile&& m) { mappings_.push_back(std::move(m)); }
  const MappedFile& mapping(size_t i) const { return mappings_[i]; }
  size_t mapping_count() const noexcept { return mappings_.size(); }
  void reset();

 private:
  std::vector<MappedFile> mappings_;
  std::vector<const unsigned char*> slice_ptrs_;
  VolumeView view_;
  std::string format_;
};

// Opens a volume; the format is chosen by extension (.nii, .nii.gz, .hdr, .img, .mhd, .mha,
// .nrrd, .nhdr) or, for a directory, as a DICOM series; a file without a known extension is
// sniffed (NIfTI magic, "NRRD", DICM preamble, MetaImage keys).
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
