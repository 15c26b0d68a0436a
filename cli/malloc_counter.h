#pragma once
// The CLI's heap-allocation counter (malloc_counter.cpp), handed to the conformance checks as
// CheckTarget::count_allocations (issmpc/conformance.h).
#include <functional>

namespace issmpc_cli {

/// Heap allocations (malloc, calloc, realloc: operator new and Eigen go through them) made by f(),
/// in any thread; −1 when this build cannot count them (sanitizers bring their own malloc).
long CountHeapAllocations(const std::function<void()>& f);

}  // namespace issmpc_cli
