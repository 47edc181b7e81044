// The report's identity fields (docs/report.md): when it was made and what input it describes.
#include <dirent.h>
#include <sys/stat.h>

#include <algorithm>
#include <ctime>
#include <string>

#include "airtree/io/dicom.h"
#include "cli.h"
#include "json_writer.h"

namespace airtree::cli {

void slice_fields_json(JsonWriter& w, const io::VolumeFile& file) {
  const VolumeGeometry& g = file.view().geometry;
  w.key("slice_spacing_mm").value(std::max({g.spacing[0], g.spacing[1], g.spacing[2]}));
  w.key("slice_thickness_mm");
  if (file.slice_thickness_mm() > 0)
    w.value(file.slice_thickness_mm());
  else
    w.null();
}

std::string utc_timestamp() {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

InputIdentity input_identity(const std::string& path, const io::VolumeFile& file,
                             const io::ReadOptions& options) {
  InputIdentity id;
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode)) {
    // A folder (DICOM): the regular files directly in it.
    id.kind = "folder";
    if (DIR* dir = ::opendir(path.c_str())) {
      while (dirent* e = ::readdir(dir)) {
        struct stat fs {};
        const std::string p = path + "/" + e->d_name;
        if (::stat(p.c_str(), &fs) == 0 && S_ISREG(fs.st_mode)) {
          id.size_bytes += uint64_t(fs.st_size);
          ++id.file_count;
        }
      }
      ::closedir(dir);
    }
  } else {
    // A file, and its detached data file (.raw, .img) when it has one.
    id.kind = "file";
    std::vector<std::string> paths = file.source_paths();
    if (paths.empty()) paths.push_back(path);
    bool has_path = false;
    for (const std::string& p : paths) has_path = has_path || p == path;
    if (!has_path) paths.push_back(path);
    for (const std::string& p : paths) {
      struct stat fs {};
      if (::stat(p.c_str(), &fs) == 0 && S_ISREG(fs.st_mode)) {
        id.size_bytes += uint64_t(fs.st_size);
        ++id.file_count;
      }
    }
  }
  if (file.format() == "dicom") {
    io::DicomSummary summary;
    if (io::describe_dicom(path, options, &summary).ok())
      for (const io::DicomSeriesInfo& s : summary.series)
        if (s.selected) {
          id.has_series_uid = true;
          id.series_uid = s.uid;
        }
  }
  return id;
}

}  // namespace airtree::cli
