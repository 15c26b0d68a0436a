#pragma once
// Heap allocation counter for the "does not allocate" contracts (observer.h, plant.h, mpc.h). Include
// it in exactly one source of a test executable: it defines that executable's malloc, calloc and
// realloc, which take precedence over libc's for every module (Eigen allocates with std::malloc;
// operator new goes through malloc too), count while counting is on and forward to glibc
// (__libc_malloc & co.). Not with sanitizers, which bring their own malloc: there
// ISSMPC_MALLOC_COUNTER stays undefined and the counts are −1.
#include <atomic>
#include <cstddef>

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define ISSMPC_NO_MALLOC_COUNTER 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer) || __has_feature(memory_sanitizer)
#define ISSMPC_NO_MALLOC_COUNTER 1
#endif
#endif
#if !defined(ISSMPC_NO_MALLOC_COUNTER) && defined(__GLIBC__)
#define ISSMPC_MALLOC_COUNTER 1
#endif

namespace issmpc::test {
inline std::atomic<bool> g_counting_allocations{false};
inline std::atomic<long> g_allocations{0};
}  // namespace issmpc::test

#ifdef ISSMPC_MALLOC_COUNTER
extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
inline void IssmpcCountAllocation() {
  if (issmpc::test::g_counting_allocations.load(std::memory_order_relaxed)) {
    issmpc::test::g_allocations.fetch_add(1, std::memory_order_relaxed);
  }
}
void* malloc(std::size_t n) {
  IssmpcCountAllocation();
  return __libc_malloc(n);
}
void* calloc(std::size_t n, std::size_t s) {
  IssmpcCountAllocation();
  return __libc_calloc(n, s);
}
void* realloc(void* p, std::size_t n) {
  IssmpcCountAllocation();
  return __libc_realloc(p, n);
}
}
#endif

namespace issmpc::test {

/// Counts heap allocations from construction to Stop() (−1 when the counter is unavailable).
class AllocationScope {
 public:
  AllocationScope() {
    g_allocations = 0;
    g_counting_allocations = true;
  }
  ~AllocationScope() { g_counting_allocations = false; }
  long Stop() {
    g_counting_allocations = false;
#ifdef ISSMPC_MALLOC_COUNTER
    return g_allocations.load();
#else
    return -1;
#endif
  }
};

/// Heap allocations made by f() (−1 when the counter is unavailable).
template <class F>
long CountAllocations(F&& f) {
  AllocationScope scope;
  f();
  return scope.Stop();
}

}  // namespace issmpc::test
