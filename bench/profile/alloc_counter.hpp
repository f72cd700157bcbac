#pragma once
// Heap-allocation counting for trail_bench_profile over tests/support/alloc_hooks (which
// interposes the malloc family and replaces operator new for the whole executable). While
// tracing is on, each allocation also walks its call stack and counts for every group of
// functions it passes through (needs the executable's symbols in the dynamic table:
// ENABLE_EXPORTS). The totals are alloc_hooks::totals().
#include <atomic>
#include <cstddef>
#include <cstdint>

namespace trail::bench {

/// All overloads of one function name; an allocation counts for the group when a return
/// address on its call stack lies inside one of them.
struct AllocGroup {
  struct Range {
    std::uintptr_t lo = 0, hi = 0;
  };
  const char* label;
  const char* prefix;  ///< demangled name prefix, e.g. "trail::solver::Solver::solve("
  Range ranges[8] = {};
  int n = 0;  ///< overloads resolved
  std::atomic<std::uint64_t> count{0};
};

/// The groups reported; kSolveGroup is Solver::solve (the "no allocation" goal).
AllocGroup* alloc_groups();
std::size_t num_alloc_groups();
constexpr std::size_t kSolveGroup = 0;

/// Call-stack attribution on or off (off: counting only).
void set_alloc_tracing(bool on);

/// Finds the address ranges of every group's functions: names from `nm -D` of this
/// executable, addresses and sizes from dlsym + dladdr1 (so a PIE's load address is
/// accounted for). Loads the unwinder too, so that counting does not see its first use.
void resolve_alloc_groups();

}  // namespace trail::bench
