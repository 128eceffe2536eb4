#include "vinsm/core/memory.h"

#include <cstdlib>  // defines __GLIBC__ on glibc systems

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace vinsm {

void TuneAllocatorForLargeBuffers() {
#if defined(__GLIBC__)
  // glibc caps the threshold at 32 MiB on 64-bit (larger values are refused): well above any
  // image or pyramid buffer.
  constexpr int kMmapThreshold = 32 << 20;
  constexpr int kTrimThreshold = 512 << 20;
  mallopt(M_MMAP_THRESHOLD, kMmapThreshold);
  mallopt(M_TRIM_THRESHOLD, kTrimThreshold);
#endif
}

}  // namespace vinsm
