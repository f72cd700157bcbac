#pragma once
// Heap-allocation counting shared by test_solver_alloc and trail_bench_profile. Linking
// alloc_hooks.cpp into an executable interposes the malloc family (malloc, calloc, realloc,
// posix_memalign, aligned_alloc, memalign, valloc; free) and replaces the global operator new
// / delete. The dynamic linker resolves malloc to the executable's definition first, so every
// allocation of our libraries, Eigen (std::malloc), libstdc++ (operator new), CHOLMOD and
// TBB's own fallbacks is counted, on every thread. Not seen: memory TBB takes from
// libtbbmalloc (loaded with dlopen, backed by mmap) and direct mmap/brk calls. Counters are
// relaxed atomics; the numbers are exact once the threads that allocated have synchronised
// with the reader (a joined parallel loop, a finished solve).
//
// Not for sanitizer builds: their allocator forbids a replacement.
#include <cstddef>
#include <cstdint>

namespace trail::alloc_hooks {

struct Totals {
  std::uint64_t news = 0;     ///< operator new / new[] calls
  std::uint64_t mallocs = 0;  ///< malloc-family calls (operator new's storage not included)
  std::uint64_t bytes = 0;    ///< bytes requested by either
  std::uint64_t all() const { return news + mallocs; }
};

/// Counts since the program started, every thread.
Totals totals();

/// Called for every counted allocation while set (nullptr: none), on the allocating thread,
/// never re-entrantly: an allocation the tracer itself makes is counted but not traced.
using Tracer = void (*)(std::size_t bytes);
void set_tracer(Tracer tracer);

/// Loads the unwinder (backtrace's first call allocates), so that a tracer which walks the
/// stack does not see its own start-up.
void warm_up_backtrace();

}  // namespace trail::alloc_hooks
