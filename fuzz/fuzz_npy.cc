// The .npy reader (io/npy.cc), in memory, and the element conversion.
#include <cstddef>
#include <cstdint>

#include "fuzz/fuzz_util.h"
#include "grcpose/core/error.h"
#include "grcpose/io/npy.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    const grcpose::NpyArray array =
        grcpose::ParseNpy(grcpose::fuzz::AsView(data, size), "input.npy");
    (void)array.NumElements();
    (void)array.AsFloat();
  } catch (const grcpose::InputError&) {
  }
  return 0;
}
