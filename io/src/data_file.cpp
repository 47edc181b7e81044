#include "data_file.h"

#include "text_header.h"

namespace airtree::io::detail {

bool stays_inside_folder(const std::string& name) {
  if (name.empty() || name[0] == '/') return false;
  size_t i = 0;
  while (i <= name.size()) {
    size_t j = name.find('/', i);
    if (j == std::string::npos) j = name.size();
    if (name.compare(i, j - i, "..") == 0 && j - i == 2) return false;
    i = j + 1;
  }
  return true;
}

Status map_data_file(const std::string& header_path, const std::string& name, const char* label,
                     const std::string& ctx, const DecodeOptions& options, bool confine,
                     MappedFile* out, VolumeFile* out_volume) {
  const std::string what = ctx + ": " + label + " " + quote(name);
  AIRTREE_FAIL_IF(!options.allow_external_files, StatusCode::kUnsupported,
                  what + " is not allowed here");
  AIRTREE_FAIL_IF(confine && !options.read.allow_external_data && !stays_inside_folder(name),
                  StatusCode::kInvalidInput,
                  what +
                      " is outside the header's folder (absolute or '..'; allow it with "
                      "ReadOptions::allow_external_data, CLI --allow-external-data)");
  const std::string file = name[0] == '/' ? name : dir_of(header_path) + name;
  Status st = MappedFile::map_file(file, out);
  if (!st.ok()) {
    std::string why = st.detail;
    if (why.compare(0, file.size() + 2, file + ": ") == 0) why = why.substr(file.size() + 2);
    if (why.compare(0, 13, "cannot open: ") == 0) why = why.substr(13);
    return Status::Error(st.code == StatusCode::kLimitExceeded ? st.code : StatusCode::kIoError,
                         what + " cannot be opened: " + why);
  }
  out_volume->add_source_path(file);
  return Status::Ok();
}

}  // namespace airtree::io::detail
