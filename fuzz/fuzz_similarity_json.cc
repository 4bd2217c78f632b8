// The similarity JSON reader (mesh/onboarding.cc, ReadSimilarityJson).
#include <cstddef>
#include <cstdint>

#include "fuzz/fuzz_util.h"
#include "grcpose/core/error.h"
#include "grcpose/mesh/onboarding.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto path = grcpose::fuzz::WriteTemp("similarity.json", grcpose::fuzz::AsView(data, size));
  try {
    (void)grcpose::ReadSimilarityJson(path);
  } catch (const grcpose::InputError&) {
  }
  return 0;
}
