#include "grcpose/core/allocator.h"

#include <cstdlib>  // defines __GLIBC__ on glibc systems
#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace grcpose {

bool KeepFreedMemoryInProcess() {
#if defined(__GLIBC__)
  // 32 MiB is glibc's largest mmap threshold on 64-bit targets; setting it also stops glibc's
  // dynamic threshold adjustment.
  constexpr int kMmapThresholdBytes = 32 << 20;
  constexpr int kTrimThresholdBytes = 1 << 30;
  const bool mmap_ok = mallopt(M_MMAP_THRESHOLD, kMmapThresholdBytes) == 1;
  const bool trim_ok = mallopt(M_TRIM_THRESHOLD, kTrimThresholdBytes) == 1;
  return mmap_ok && trim_ok;
#else
  return true;
#endif
}

}  // namespace grcpose
