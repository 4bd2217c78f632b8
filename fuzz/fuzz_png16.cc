// The own 16-bit grey PNG decoder (io/png_gray16.cc), in memory. It reports damage as nullopt.
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "fuzz/fuzz_util.h"
#include "grcpose/io/png_gray16.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto image = grcpose::DecodeGray16Png(grcpose::fuzz::AsView(data, size));
  if (image && (image->empty() || image->type() != CV_16UC1)) std::abort();
  return 0;
}
