#pragma once

#include <functional>

namespace grcpose {

// Runs fn(i) once for every i in [0, n) on up to num_threads threads, the calling thread
// included (num_threads <= 1 or n <= 1: in order on the calling thread). Indices are handed out
// one at a time, so a caller that writes only slot i of its outputs gets the same result for
// any thread count. The first exception thrown by fn is rethrown once every worker has stopped
// (later indices are not started after it).
void ParallelFor(int n, int num_threads, const std::function<void(int)>& fn);

}  // namespace grcpose
