// The issmpc executable's malloc, calloc and realloc: they take precedence over libc's for every
// module of the process (libissmpc.so and the plugins too) and forward to glibc's (__libc_malloc &
// co.), counting while a CountHeapAllocations is running. The cost outside a count is one relaxed
// atomic load per allocation. Not with sanitizers, which bring their own malloc: the count is then −1.
// The tests have the same counter (tests/support/malloc_counter.h).
#include "malloc_counter.h"

#include <atomic>
#include <cstddef>

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define ISSMPC_CLI_NO_MALLOC_COUNTER 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer) || __has_feature(memory_sanitizer)
#define ISSMPC_CLI_NO_MALLOC_COUNTER 1
#endif
#endif

namespace {
std::atomic<bool> g_counting{false};
std::atomic<long> g_count{0};
}  // namespace

#if !defined(ISSMPC_CLI_NO_MALLOC_COUNTER) && defined(__GLIBC__)
#define ISSMPC_CLI_MALLOC_COUNTER 1
extern "C" {
// glibc's own allocator entry points, which the counting replacements below forward to.
void* __libc_malloc(std::size_t);               // NOLINT(bugprone-reserved-identifier)
void* __libc_calloc(std::size_t, std::size_t);  // NOLINT(bugprone-reserved-identifier)
void* __libc_realloc(void*, std::size_t);       // NOLINT(bugprone-reserved-identifier)
static void Counted() {
  if (g_counting.load(std::memory_order_relaxed)) g_count.fetch_add(1, std::memory_order_relaxed);
}
void* malloc(std::size_t n) { return Counted(), __libc_malloc(n); }
void* calloc(std::size_t n, std::size_t s) { return Counted(), __libc_calloc(n, s); }
void* realloc(void* p, std::size_t n) { return Counted(), __libc_realloc(p, n); }
}
#endif

namespace issmpc_cli {

long CountHeapAllocations(const std::function<void()>& f) {
#ifdef ISSMPC_CLI_MALLOC_COUNTER
  g_count = 0;
  g_counting = true;
  try {
    f();
  } catch (...) {
    g_counting = false;
    throw;
  }
  g_counting = false;
  return g_count.load();
#else
  f();
  return -1;
#endif
}

}  // namespace issmpc_cli
