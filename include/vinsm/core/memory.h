#pragma once

namespace vinsm {

/// Keeps large freed blocks (images, pyramids, OpenCV's per-call scratch such as the corner
/// response of goodFeaturesToTrack) in the heap instead of returning them to the kernel.
/// glibc serves blocks above 128 KiB with mmap and unmaps them on free, so every frame would
/// fault its buffers in again (~14 us per page here: 21 ms instead of 6 ms per 640x480 frame in
/// bench_frontend). Process-wide: executables call it once at start-up; the library never does.
void TuneAllocatorForLargeBuffers();

}  // namespace vinsm
