// airtree io — private: from parsed DICOM files to a volume. Phases, each a function:
//   1. select_series: group by Series Instance UID, pick one (dicom.h for the rule);
//   2. check_series: one slice size, pixel format, orientation, spacing and rescale;
//   3. slice_geometry: sort frames along the normal, uniform step, no tilt -> VolumeGeometry;
//   4. the pixels: viewed in place in the mapped files (uncompressed Little Endian) or decoded in
//      parallel into one anonymous mapping (dicom_pixels.h).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "airtree/io/dicom.h"
#include "airtree/io/mapped_file.h"
#include "airtree/io/volume_file.h"
#include "airtree/status.h"
#include "dicom_parse.h"

namespace airtree::io::dicom_detail {

struct DicomFile {
  std::string path;
  MappedFile map;
  DicomHeader h;
  std::vector<FragmentRange> ranges;  // encapsulated: the fragments of each frame
};

// One slice of the volume: frame `index` of file `file`.
struct DicomFrame {
  size_t file = 0;
  int64_t index = 0;
  PlaneAttributes plane;
  double z = 0;  // Image Position projected on the slice normal
};

// Largest inflated data set accepted for a Deflated file, from the voxel limit.
uint64_t max_inflated_bytes(const ReadOptions& options);

// True for the files whose frames are candidates (images that are not localizers).
bool is_localizer(const DicomHeader& h);

// Groups the files by series and returns in *chosen the indices of the files of the selected
// series (in file order). summary (optional) receives the list of series. where names the folder
// (or is empty for a list of files) in messages. Returns kOk or kInvalidInput (no such series).
Status select_series(const std::vector<DicomFile>& files, const ReadOptions& options,
                     const std::string& where, std::vector<size_t>* chosen, DicomSummary* summary);

// Builds the volume from the files of one series, each already validated (validate_image) and
// with its fragment ranges computed. Takes the mappings it views over. where as above.
Status assemble_series(std::vector<DicomFile>* files, const std::string& where,
                       const ReadOptions& options, VolumeFile* out);

}  // namespace airtree::io::dicom_detail
