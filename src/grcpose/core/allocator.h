#pragma once

namespace grcpose {

// Makes glibc keep freed memory in the process instead of handing it back to the kernel.
//
// By default glibc serves every block of 128 KiB or more (each full-frame or 512 px crop image)
// with a fresh mmap and unmaps it on free, and trims the heap top; the next frame then
// page-faults all of it back in. On virtual machines a page fault costs microseconds: the
// descriptor extraction of one frame spent 13 of its 20 ms faulting in its scratch images.
// With a 32 MiB mmap threshold and a 1 GiB trim threshold, freed blocks are reused. Call once at
// the start of main (the grcpose executable and the benchmarks do); results are unaffected.
// Returns false when the C library refused a setting (non-glibc builds do nothing).
bool KeepFreedMemoryInProcess();

}  // namespace grcpose
