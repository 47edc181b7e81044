// Decoding the frames of a DICOM series into one volume buffer, in parallel. See dicom_pixels.h.
#include "dicom_pixels.h"

#include <algorithm>
#include <atomic>
#include <cstring>
#include <exception>
#include <mutex>
#include <new>
#include <thread>

#include "dicom_rle.h"
#include "jpeg_lossless.h"

namespace airtree::io::dicom_detail {
namespace {

// The bytes of frame `index` of an encapsulated Pixel Data: one fragment in place, several
// copied end to end into scratch (a frame spanning fragments, PS3.5 A.4).
Status frame_bytes(const DicomFile& file, const unsigned char* base, int64_t index,
                   std::vector<unsigned char>* scratch, const unsigned char** data, size_t* size) {
  const DicomHeader& h = file.h;
  if (index < 0 || size_t(index) >= file.ranges.size())
    return Status::Error(StatusCode::kInternal, file.path + ": dicom: frame index out of range");
  const FragmentRange& r = file.ranges[size_t(index)];
  if (r.end == r.first + 1) {
    *data = base + h.fragments[r.first].offset;
    *size = h.fragments[r.first].length;
    return Status::Ok();
  }
  size_t total = 0;
  for (size_t i = r.first; i < r.end; ++i) total += h.fragments[i].length;  // <= file size
  scratch->resize(total);
  size_t at = 0;
  for (size_t i = r.first; i < r.end; ++i) {
    std::memcpy(scratch->data() + at, base + h.fragments[i].offset, h.fragments[i].length);
    at += h.fragments[i].length;
  }
  *data = scratch->data();
  *size = total;
  return Status::Ok();
}

// JPEG decodes Bits Stored (or precision) wide values; sign-extend them like an uncompressed
// signed slice's high bits (dicom_series.cpp, known limits).
void sign_extend(unsigned char* dst, size_t samples, unsigned bytes, unsigned bits) {
  if (bits >= 8 * bytes || bits == 0) return;
  if (bytes == 2) {
    uint16_t* p = reinterpret_cast<uint16_t*>(dst);
    const uint16_t m = uint16_t(1u << (bits - 1)), keep = uint16_t((1u << bits) - 1);
    for (size_t i = 0; i < samples; ++i) {
      const uint16_t v = uint16_t(p[i] & keep);
      p[i] = uint16_t((v ^ m) - m);
    }
  } else {
    const uint8_t m = uint8_t(1u << (bits - 1)), keep = uint8_t((1u << bits) - 1);
    for (size_t i = 0; i < samples; ++i) {
      const uint8_t v = uint8_t(dst[i] & keep);
      dst[i] = uint8_t((v ^ m) - m);
    }
  }
}

}  // namespace

std::string frame_name(const DicomFile& f, int64_t index) {
  return f.h.frames > 1 ? f.path + " frame " + std::to_string(index + 1) : f.path;
}

bool viewable_in_place(const DicomHeader& h) {
  return h.pixel_encoding == PixelEncoding::kNative && !h.big_endian && !h.deflated;
}

Status decode_frame(const DicomFile& file, size_t file_index, int64_t index, unsigned char* dst,
                    size_t slice_bytes, const ReadOptions& options, DecodeScratch* scratch) {
  const DicomHeader* h = &file.h;
  const unsigned char* base = file.map.data();
  const std::string name = frame_name(file, index);
  if (h->deflated) {
    // The data set is inflated again (the header pass kept only the attributes); one file per
    // thread is kept for the next frames of a multi-frame file.
    if (scratch->inflated_file != file_index) {
      scratch->inflated_file = size_t(-1);
      AIRTREE_TRY(parse_dicom_header(file.map.data(), file.map.size(), file.path,
                                     max_inflated_bytes(options), &scratch->inflated,
                                     &scratch->inflated_header));
      scratch->inflated_file = file_index;
    }
    h = &scratch->inflated_header;
    base = scratch->inflated.data();
  }
  const unsigned bytes = h->bits_allocated / 8;
  const size_t samples = size_t(h->rows) * h->columns;
  if (samples * bytes != slice_bytes)
    return Status::Error(StatusCode::kInternal, name + ": dicom: slice size mismatch");
  switch (h->pixel_encoding) {
    case PixelEncoding::kNative: {
      const uint64_t start = uint64_t(index) * slice_bytes;
      if (start + slice_bytes > h->pixel_length)  // validate_image checked; kept as a guard
        return Status::Error(StatusCode::kInvalidInput, name + ": dicom: Pixel Data too short");
      const unsigned char* src = base + h->pixel_offset;
      if (!h->big_endian) {
        std::memcpy(dst, src + start, slice_bytes);
      } else if (bytes == 1) {
        // PS3.5 §7.3: OW is swapped as 16-bit words, OB is a byte stream.
        const bool ow = h->pixel_vr[0] == 'O' && h->pixel_vr[1] == 'W';
        for (size_t i = 0; i < slice_bytes; ++i) {
          const uint64_t q = ow ? ((start + i) ^ 1) : start + i;
          dst[i] = q < h->pixel_length ? src[q] : 0;
        }
      } else {
        for (size_t i = 0; i < samples; ++i)
          for (unsigned b = 0; b < bytes; ++b)
            dst[i * bytes + b] = src[start + i * bytes + (bytes - 1 - b)];
      }
      return Status::Ok();
    }
    case PixelEncoding::kEncapsulated: {
      const unsigned char* data;
      size_t size;
      AIRTREE_TRY(frame_bytes(file, base, index, &scratch->frame, &data, &size));
      if (size < slice_bytes)
        return Status::Error(StatusCode::kInvalidInput,
                             name + ": dicom: encapsulated frame has " + std::to_string(size) +
                                 " bytes, the slice needs " + std::to_string(slice_bytes));
      std::memcpy(dst, data, slice_bytes);
      return Status::Ok();
    }
    case PixelEncoding::kJpegLossless: {
      const unsigned char* data;
      size_t size;
      AIRTREE_TRY(frame_bytes(file, base, index, &scratch->frame, &data, &size));
      scratch->lines.resize(2 * size_t(h->columns));
      AIRTREE_TRY(jpeg_lossless_decode(data, size, h->columns, h->rows, bytes, dst, slice_bytes,
                                       scratch->lines.data(), name + ": dicom"));
      if (h->pixel_representation == 1 && h->has_bits_stored)
        sign_extend(dst, samples, bytes, h->bits_stored);
      return Status::Ok();
    }
    case PixelEncoding::kRle: {
      const unsigned char* data;
      size_t size;
      AIRTREE_TRY(frame_bytes(file, base, index, &scratch->frame, &data, &size));
      return rle_decode_frame(data, size, h->rows, h->columns, bytes, dst, slice_bytes,
                              name + ": dicom");
    }
    case PixelEncoding::kUnsupported:
      break;
  }
  return Status::Error(StatusCode::kUnsupported, name + ": dicom: unsupported pixel encoding");
}

Status decode_frames(std::vector<DicomFile>* files_in, const std::vector<DicomFrame>& frames,
                     size_t slice_bytes, unsigned char* dst, const ReadOptions& options) {
  std::vector<DicomFile>& files = *files_in;
  const size_t count = frames.size();
  unsigned threads = options.threads > 0 ? unsigned(options.threads)
                                         : std::max(1u, std::thread::hardware_concurrency());
  threads = unsigned(std::min<size_t>({size_t(threads), count, size_t(64)}));
  std::atomic<size_t> next{0};
  std::mutex mu;
  size_t first_bad = count;  // volume index of the first failing slice
  Status first_status;
  const auto record = [&](size_t k, Status st) {
    std::lock_guard<std::mutex> lock(mu);
    if (k < first_bad) first_bad = k, first_status = std::move(st);
  };
  const auto work = [&]() {
    DecodeScratch scratch;
    for (;;) {
      const size_t k = next.fetch_add(1);
      if (k >= count) return;
      {
        std::lock_guard<std::mutex> lock(mu);
        if (first_bad < k) return;  // a slice before this one failed: stop early
      }
      const DicomFrame& f = frames[k];
      try {
        Status st = decode_frame(files[f.file], f.file, f.index, dst + k * slice_bytes, slice_bytes,
                                 options, &scratch);
        if (!st.ok()) record(k, std::move(st));
        // A single-frame file is done: unmap its compressed bytes now (only this thread has it),
        // so resident memory stays at the volume plus the files being decoded.
        if (files[f.file].h.frames <= 1) files[f.file].map.reset();
      } catch (const std::bad_alloc&) {
        record(k, Status::Error(StatusCode::kLimitExceeded,
                                frame_name(files[f.file], f.index) + ": dicom: out of memory"));
      } catch (const std::exception& e) {
        record(k, Status::Error(StatusCode::kInternal,
                                frame_name(files[f.file], f.index) + ": dicom: " + e.what()));
      }
    }
  };
  std::vector<std::thread> pool;
  try {
    for (unsigned t = 1; t < threads; ++t) pool.emplace_back(work);
  } catch (const std::exception&) {
    // Fewer threads than asked (resource limits): the calling thread still does the work.
  }
  work();
  for (std::thread& t : pool) t.join();
  if (first_bad < count) return first_status;
  return Status::Ok();
}

}  // namespace airtree::io::dicom_detail
