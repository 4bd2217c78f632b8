// The BOP19 results CSV reader (io/results_csv.cc), in memory.
#include <cstddef>
#include <cstdint>

#include "fuzz/fuzz_util.h"
#include "grcpose/core/error.h"
#include "grcpose/io/bop.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    (void)grcpose::ParseResultsCsv(grcpose::fuzz::AsView(data, size), "results.csv");
  } catch (const grcpose::InputError&) {
  }
  return 0;
}
