// Fuzz target: one input = one JPEG Lossless stream (as a DICOM fragment holds it), decoded to the
// size its own frame header declares (bounded to 1 M samples), then once more to a size that
// differs, which must be refused without touching memory outside the output.
#include <cstdint>
#include <string>
#include <vector>

#include "../io/src/jpeg_lossless.h"

namespace dd = airtree::io::dicom_detail;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  dd::JpegLosslessFrame f;
  const airtree::Status st = dd::jpeg_lossless_frame(data, size, "fuzz", &f);
  if (!st.ok()) {
    if (st.detail.empty() || st.detail.find('\n') != std::string::npos) __builtin_trap();
    return 0;
  }
  if (uint64_t(f.width) * f.height > (uint64_t(1) << 20)) return 0;
  const unsigned bps = f.precision > 8 ? 2 : 1;
  std::vector<unsigned char> out(size_t(f.width) * f.height * bps);
  std::vector<uint16_t> scratch(2 * size_t(f.width) + 2);
  const airtree::Status d = dd::jpeg_lossless_decode(data, size, f.width, f.height, bps, out.data(),
                                                     out.size(), scratch.data(), "fuzz");
  if (!d.ok() && (d.detail.empty() || d.detail.find('\n') != std::string::npos)) __builtin_trap();
  std::vector<unsigned char> small(size_t(f.width) * f.height);
  (void)dd::jpeg_lossless_decode(data, size, f.width, f.height, 1, small.data(), small.size(),
                                 scratch.data(), "fuzz");
  return 0;
}
