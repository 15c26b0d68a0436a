#pragma once
// Parallel independent runs. Work items are identified by index; anything random inside an item
// must draw from an Rng seeded by that index (never from a shared generator), so results are the
// same for any number of threads.
#include <functional>

namespace issmpc {

/// Number of threads to use for `jobs` (0 = all hardware threads, at least 1).
int ResolveJobs(int jobs);
/// Runs fn(0..n-1) on up to `jobs` threads (0 = all). Rethrows the first exception (by index) after
/// all threads have stopped.
void ParallelFor(int n, int jobs, const std::function<void(int)>& fn);

}  // namespace issmpc
