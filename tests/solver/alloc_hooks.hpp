#pragma once
// Heap-allocation counting for test_solver_alloc. Linking alloc_hooks.cpp interposes the
// malloc family (malloc, calloc, realloc, posix_memalign, aligned_alloc, memalign, valloc) and
// replaces the global operator new / delete for the whole executable. Because the test links
// statically against trail_solver, and the dynamic linker resolves malloc to the executable's
// definition first, every allocation of the solver, Eigen (std::malloc), libstdc++ (operator
// new), CHOLMOD and TBB's own fallbacks goes through the counter, on every thread. Not seen:
// memory TBB takes from libtbbmalloc (loaded with dlopen, backed by mmap) and direct mmap/brk.
//
// TRAIL_ALLOC_TRACE=1 prints the call stack of every counted allocation (addresses as
// module(+offset): resolve with addr2line -f -C -e <module> <offset>).
#include <utility>

namespace trail::testing {

struct AllocCount {
  long mallocs = 0;  ///< every allocation of the malloc family, operator new included
  long news = 0;     ///< of which through operator new
};

void begin_counting();
AllocCount end_counting();

/// Counts the allocations of f() on every thread.
template <class F>
AllocCount count_allocations(F&& f) {
  begin_counting();
  std::forward<F>(f)();
  return end_counting();
}

}  // namespace trail::testing
