// The heap-allocation counter at the malloc level.
// test_qp.cpp owns the global operator new/delete (one definition per binary);
// they call malloc, so counting malloc sees them and everything else. Without
// ASan, malloc/calloc/realloc are replaced by forwarders to glibc's own
// allocator (the documented way to replace malloc); under ASan its hooks count.
#include "alloc_counter.hpp"

#include <cstddef>

namespace vtvl_test {
std::atomic<bool> g_count_mallocs{false};
std::atomic<long> g_mallocs{0};
}  // namespace vtvl_test

namespace {
inline void note_malloc() {
  if (vtvl_test::g_count_mallocs.load(std::memory_order_relaxed))
    vtvl_test::g_mallocs.fetch_add(1, std::memory_order_relaxed);
}
}  // namespace

#if defined(__SANITIZE_ADDRESS__)
extern "C" int __sanitizer_install_malloc_and_free_hooks(void (*malloc_hook)(const volatile void*, size_t),
                                                         void (*free_hook)(const volatile void*));
namespace {
void asan_malloc_hook(const volatile void*, size_t) { note_malloc(); }
void asan_free_hook(const volatile void*) {}
const int g_hooks_installed = __sanitizer_install_malloc_and_free_hooks(asan_malloc_hook, asan_free_hook);
}  // namespace
#else
extern "C" {
void* __libc_malloc(size_t);
void* __libc_calloc(size_t, size_t);
void* __libc_realloc(void*, size_t);
void __libc_free(void*);
void* malloc(size_t n) {
  note_malloc();
  return __libc_malloc(n);
}
void* calloc(size_t n, size_t s) {
  note_malloc();
  return __libc_calloc(n, s);
}
void* realloc(void* p, size_t n) {
  note_malloc();
  return __libc_realloc(p, n);
}
void free(void* p) { __libc_free(p); }
}
#endif
