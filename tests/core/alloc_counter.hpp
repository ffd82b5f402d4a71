// The heap-allocation counter at the malloc level (alloc_counter.cpp), shared
// by the tests that check a step allocates nothing (test_nmpc.cpp,
// test_flight_software.cpp).
#pragma once
#include <atomic>

namespace vtvl_test {
extern std::atomic<bool> g_count_mallocs;  // count while true
extern std::atomic<long> g_mallocs;        // mallocs counted

// Counts the mallocs of f().
template <class F>
long mallocs_of(F&& f) {
  g_mallocs = 0;
  g_count_mallocs = true;
  f();
  g_count_mallocs = false;
  return g_mallocs.load();
}
}  // namespace vtvl_test
