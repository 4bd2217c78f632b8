// The generic image readers (io/image_io.cc: completeness and size checks, then OpenCV; depth
// through DecodeGray16Png first): colour, mask and depth on the same file.
#include <cstddef>
#include <cstdint>

#include "fuzz/fuzz_util.h"
#include "grcpose/core/error.h"
#include "grcpose/io/image_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto path = grcpose::fuzz::WriteTemp("image.png", grcpose::fuzz::AsView(data, size));
  try {
    grcpose::ReadColorImage(path);
  } catch (const grcpose::InputError&) {
  }
  try {
    grcpose::ReadMaskImage(path);
  } catch (const grcpose::InputError&) {
  }
  try {
    grcpose::ReadDepthImage(path, 1.0);
  } catch (const grcpose::InputError&) {
  }
  return 0;
}
