// airtree io — DICOM specifics beyond open_volume: which series a folder holds and which one is
// read. Reading itself is read_dicom_folder / read_dicom_files (volume_file.h).
//
// Series selection (read_dicom_folder, read_dicom_files, open_volume on a folder): files are
// grouped by Series Instance UID; localizer/scout images (Image Type containing LOCALIZER) and
// objects without Pixel Data (DICOMDIR, reports, presentation states, ...) are ignored. With
// ReadOptions::dicom_series empty, the series with the most frames among the CT series is read
// (among all image series when none is CT); otherwise the series with that UID.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "airtree/io/volume_file.h"
#include "airtree/status.h"

namespace airtree::io {

struct DicomSeriesInfo {
  std::string uid;              // Series Instance UID (0020,000E), "" when absent
  std::string modality;         // (0008,0060)
  std::string description;      // Series Description (0008,103E)
  std::string manufacturer;     // (0008,0070)
  std::string transfer_syntax;  // name of the first file's transfer syntax (PS3.6 Annex A)
  std::string transfer_syntax_uid;
  uint64_t file_count = 0;
  uint64_t frame_count = 0;  // slices: one per single-frame file, Number of Frames otherwise
  bool selected = false;     // the series a read with the same options opens
};

struct DicomSummary {
  std::vector<DicomSeriesInfo> series;  // in order of first file name
  uint64_t localizer_count = 0;         // localizer images ignored
  uint64_t non_image_count = 0;         // DICOM objects without Pixel Data ignored
  uint64_t non_dicom_count = 0;         // files that are not DICOM (folders only)
  bool from_dicomdir = false;           // the folder's DICOMDIR listed the files
};

// Lists the series of a DICOM folder (or of one DICOM file) without decoding pixels, marking the
// one a read with these options selects (none when options.dicom_series names no series).
// Returns kOk, kIoError, kInvalidInput (a malformed file, no DICOM image), kUnsupported.
Status describe_dicom(const std::string& path, const ReadOptions& options, DicomSummary* out);

}  // namespace airtree::io
