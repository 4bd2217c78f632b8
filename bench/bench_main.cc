// main() of every benchmark program: the process allocator configured as in the grcpose
// executable (KeepFreedMemoryInProcess), so timings are those the command line gets.

#include <benchmark/benchmark.h>

#include <cstdio>

#include "grcpose/core/allocator.h"

int main(int argc, char** argv) {
  if (!grcpose::KeepFreedMemoryInProcess()) {
    std::fprintf(stderr, "warning: the allocator kept its default thresholds\n");
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
