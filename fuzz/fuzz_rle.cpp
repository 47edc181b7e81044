// Fuzz target: one input = 3 bytes of frame shape (bytes per sample selector, rows, columns, each
// 1..64) followed by one DICOM RLE Lossless frame (PS3.5 Annex G), decoded into an exactly sized
// buffer: ASan catches any write outside the frame.
#include <cstdint>
#include <string>
#include <vector>

#include "../io/src/dicom_rle.h"

namespace dd = airtree::io::dicom_detail;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 3) return 0;
  static const unsigned kBytes[4] = {1, 2, 4, 2};
  const unsigned bps = kBytes[data[0] & 3];
  const uint32_t rows = 1u + (data[1] & 63), cols = 1u + (data[2] & 63);
  std::vector<unsigned char> out(size_t(rows) * cols * bps);
  const airtree::Status st =
      dd::rle_decode_frame(data + 3, size - 3, rows, cols, bps, out.data(), out.size(), "fuzz");
  if (!st.ok() && (st.detail.empty() || st.detail.find('\n') != std::string::npos))
    __builtin_trap();
  return 0;
}
