// DICOM entry points: which files make the series (a folder, its DICOMDIR, or a list of files),
// then series selection and assembly (dicom_series.h). Element parsing is in dicom_parse.cpp, the
// pixel decoders in dicom_pixels.cpp, jpeg_lossless.cpp and dicom_rle.cpp.
//
// A folder is read as it comes from a PACS export or a CD: every regular file in it (any name,
// with or without the 128-byte preamble) or, when it holds a DICOMDIR, the files that the
// DICOMDIR references (in subfolders). Files that are not DICOM, DICOM objects without pixels and
// localizer images are ignored; the rest are grouped by series and one is read (dicom.h).
#include <dirent.h>
#include <sys/stat.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <exception>
#include <new>
#include <string>
#include <utility>
#include <vector>

#include "airtree/io/dicom.h"
#include "airtree/io/volume_file.h"
#include "dicom_parse.h"
#include "dicom_series.h"

namespace airtree::io {
namespace {

using dicom_detail::DicomFile;
using dicom_detail::DicomHeader;

struct Scan {
  std::vector<DicomFile> files;  // images, not localizers
  uint64_t regular = 0, not_dicom = 0, no_pixels = 0, localizers = 0;
  bool from_dicomdir = false;
};

bool is_regular(const std::string& path) {
  struct stat st;
  return ::stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

// Maps and parses one file. *skip is set (and kOk returned) when a folder should ignore it: not
// DICOM (strict: a file list refuses it), or a file without the DICM magic whose header fails.
Status scan_file(const std::string& path, bool strict, const ReadOptions& options, Scan* scan,
                 bool* skip) {
  *skip = false;
  DicomFile f;
  f.path = path;
  AIRTREE_TRY(MappedFile::map_file(path, &f.map));
  if (!strict && !dicom_detail::looks_like_dicom(f.map.data(), f.map.size())) {
    ++scan->not_dicom;
    *skip = true;
    return Status::Ok();
  }
  std::vector<unsigned char> inflated;
  Status st = dicom_detail::parse_dicom_header(
      f.map.data(), f.map.size(), path, dicom_detail::max_inflated_bytes(options), &inflated, &f.h);
  if (!st.ok()) {
    // Without the magic the guess that this is DICOM may be wrong: a folder ignores it.
    if (!strict && !dicom_detail::has_dicm_magic(f.map.data(), f.map.size()) &&
        st.code == StatusCode::kInvalidInput) {
      ++scan->not_dicom;
      *skip = true;
      return Status::Ok();
    }
    return st;
  }
  if (!f.h.has_pixel_data || f.h.is_dicomdir) {  // DICOMDIR, reports, presentation states
    if (strict) return dicom_detail::validate_image(f.h, path);
    ++scan->no_pixels;
    *skip = true;
    return Status::Ok();
  }
  if (dicom_detail::is_localizer(f.h)) {
    ++scan->localizers;
    *skip = true;
    return Status::Ok();
  }
  scan->files.push_back(std::move(f));
  return Status::Ok();
}

// The files a DICOMDIR in the folder references, or false when there is none (or it lists none).
Status dicomdir_files(const std::string& prefix, const ReadOptions& options,
                      std::vector<std::string>* out, bool* found) {
  *found = false;
  std::string path;
  for (const char* name : {"DICOMDIR", "dicomdir"})
    if (is_regular(prefix + name)) {
      path = prefix + name;
      break;
    }
  if (path.empty()) return Status::Ok();
  MappedFile map;
  AIRTREE_TRY(MappedFile::map_file(path, &map));
  DicomHeader h;
  std::vector<unsigned char> inflated;
  AIRTREE_TRY(dicom_detail::parse_dicom_header(
      map.data(), map.size(), path, dicom_detail::max_inflated_bytes(options), &inflated, &h));
  if (h.referenced_files.empty()) return Status::Ok();
  for (const std::string& rel : h.referenced_files) {
    // File IDs are upper case (PS3.10 §8.5); a copy may have lowered them.
    std::string p = prefix + rel;
    if (!is_regular(p)) {
      std::string lower = rel;
      for (char& c : lower) c = char(std::tolower(static_cast<unsigned char>(c)));
      if (is_regular(prefix + lower)) p = prefix + lower;
    }
    out->push_back(p);
  }
  *found = true;
  return Status::Ok();
}

Status scan_folder(const std::string& folder, const ReadOptions& options, Scan* scan) {
  const std::string prefix = (!folder.empty() && folder.back() == '/') ? folder : folder + "/";
  std::vector<std::string> paths;
  bool dicomdir = false;
  AIRTREE_TRY(dicomdir_files(prefix, options, &paths, &dicomdir));
  if (!dicomdir) {
    DIR* dir = ::opendir(folder.c_str());
    if (!dir)
      return Status::Error(StatusCode::kIoError,
                           folder + ": dicom: cannot open folder: " + std::strerror(errno));
    std::vector<std::string> names;
    while (dirent* e = ::readdir(dir)) {
      const std::string name = e->d_name;
      if (name != "." && name != "..") names.push_back(name);
    }
    ::closedir(dir);
    std::sort(names.begin(), names.end());  // deterministic order, hence messages
    for (const std::string& name : names) paths.push_back(prefix + name);
  }
  scan->from_dicomdir = dicomdir;
  for (const std::string& path : paths) {
    if (!is_regular(path)) {
      if (dicomdir) ++scan->not_dicom;  // listed but missing: what is there is still read
      continue;
    }
    ++scan->regular;
    bool skip = false;
    AIRTREE_TRY(scan_file(path, false, options, scan, &skip));
  }
  if (scan->files.empty())
    return Status::Error(
        StatusCode::kInvalidInput,
        folder + ": dicom: no DICOM image files in the folder (" + std::to_string(scan->regular) +
            " files, " + std::to_string(scan->not_dicom) + " without DICM magic, " +
            std::to_string(scan->no_pixels) + " DICOM without Pixel Data" +
            (scan->localizers ? ", " + std::to_string(scan->localizers) + " localizers"
                              : std::string()) +
            ")");
  return Status::Ok();
}

Status scan_list(const std::vector<std::string>& list, const ReadOptions& options, Scan* scan) {
  AIRTREE_FAIL_IF(list.empty(), StatusCode::kInvalidArgument, "dicom: no files given");
  for (const std::string& path : list) {
    bool skip = false;
    ++scan->regular;
    AIRTREE_TRY(scan_file(path, true, options, scan, &skip));
  }
  if (scan->files.empty())
    return Status::Error(StatusCode::kInvalidInput,
                         list[0] + ": dicom: only localizer images among the files given");
  return Status::Ok();
}

// Keeps the selected series, validates each of its files and maps its fragments to frames.
Status select_and_read(Scan* scan, const std::string& where, const ReadOptions& options,
                       VolumeFile* out) {
  std::vector<size_t> chosen;
  AIRTREE_TRY(dicom_detail::select_series(scan->files, options, where, &chosen, nullptr));
  std::vector<DicomFile> series;
  series.reserve(chosen.size());
  for (size_t i : chosen) series.push_back(std::move(scan->files[i]));
  scan->files.clear();  // other series: unmapped
  for (DicomFile& f : series) {
    AIRTREE_TRY(dicom_detail::validate_image(f.h, f.path));
    if (f.h.encapsulated)
      AIRTREE_TRY(dicom_detail::frame_fragments(f.h, f.map.data(), &f.ranges, f.path));
  }
  return dicom_detail::assemble_series(&series, where, options, out);
}

template <typename F>
Status guarded(VolumeFile* out, const std::string& what, F&& f) {
  try {
    Status st = f();
    if (!st.ok() && out) out->reset();
    return st;
  } catch (const std::bad_alloc&) {
    if (out) out->reset();
    return Status::Error(StatusCode::kLimitExceeded, what + ": dicom: out of memory");
  } catch (const std::exception& e) {
    if (out) out->reset();
    return Status::Error(StatusCode::kInternal, what + ": dicom: " + e.what());
  }
}

}  // namespace

Status read_dicom_folder(const std::string& folder, const ReadOptions& options, VolumeFile* out) {
  return guarded(out, folder, [&] {
    Scan scan;
    AIRTREE_TRY(scan_folder(folder, options, &scan));
    return select_and_read(&scan, folder, options, out);
  });
}

Status read_dicom_files(const std::vector<std::string>& files, const ReadOptions& options,
                        VolumeFile* out) {
  return guarded(out, files.empty() ? std::string("(no files)") : files[0], [&] {
    Scan scan;
    AIRTREE_TRY(scan_list(files, options, &scan));
    return select_and_read(&scan, std::string(), options, out);
  });
}

Status describe_dicom(const std::string& path, const ReadOptions& options, DicomSummary* out) {
  *out = DicomSummary{};
  return guarded(nullptr, path, [&] {
    Scan scan;
    struct stat st;
    const bool folder = ::stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode);
    if (folder)
      AIRTREE_TRY(scan_folder(path, options, &scan));
    else
      AIRTREE_TRY(scan_list({path}, options, &scan));
    std::vector<size_t> chosen;
    Status sel = dicom_detail::select_series(scan.files, options, folder ? path : std::string(),
                                             &chosen, out);
    out->localizer_count = scan.localizers;
    out->non_image_count = scan.no_pixels;
    out->non_dicom_count = scan.not_dicom;
    out->from_dicomdir = scan.from_dicomdir;
    (void)sel;  // an unknown UID leaves every series unselected; the listing is still useful
    return Status::Ok();
  });
}

}  // namespace airtree::io
