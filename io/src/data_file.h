// Private: the detached data file of a volume header (NIfTI .img, MetaImage ElementDataFile,
// NRRD "data file"), mapped once, in one place: name resolution against the header's folder,
// confinement to that folder, the non-blocking regular-file check, and one message shape.
#pragma once

#include <string>

#include "airtree/io/mapped_file.h"
#include "readers_internal.h"

namespace airtree::io::detail {

// Maps the data file `name` that the header at header_path refers to. `label` is how the header
// calls it ("ElementDataFile", "data file", "image file"); `ctx` is "PATH: FORMAT".
// - options.allow_external_files == false (fuzzing): kUnsupported "CTX: LABEL 'NAME' is not
//   allowed here".
// - A name that leaves the header's folder (absolute, or with a ".." component) without
//   options.read.allow_external_data: kInvalidInput "CTX: LABEL 'NAME' is outside the header's
//   folder (...)". `confine` = false skips this (the NIfTI .img is derived, not read from the file).
// - Cannot open / not a regular file: kIoError "CTX: LABEL 'NAME' cannot be opened: <why>".
// On success the resolved path is added to out_volume's source paths.
Status map_data_file(const std::string& header_path, const std::string& name, const char* label,
                     const std::string& ctx, const DecodeOptions& options, bool confine,
                     MappedFile* out, VolumeFile* out_volume);

// True when a relative name stays inside its base folder: not absolute, no ".." component.
bool stays_inside_folder(const std::string& name);

}  // namespace airtree::io::detail
