#include "alloc_counter.hpp"

#include <dlfcn.h>
#include <execinfo.h>
#include <link.h>
#include <unistd.h>

#include <cxxabi.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iterator>
#include <new>
#include <string>

extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
}

namespace trail::bench {
namespace {

AllocGroup g_groups[] = {
    {"inside Solver::solve (evaluation, assembly, factorisation, solve)", "trail::solver::Solver::solve("},
    {"inside solver::marginalize", "trail::solver::marginalize("},
    {"inside LocalMap::associate", "trail::frontend::LocalMap::associate("},
    {"inside LocalMap::insert", "trail::frontend::LocalMap::insert("},
    {"inside frontend::preprocess", "trail::frontend::preprocess("},
    {"inside frontend::estimateScanNormals", "trail::frontend::estimateScanNormals("},
    {"inside estimator::make_*_factor (residual construction)", "trail::estimator::make_"},
};

std::atomic<std::uint64_t> g_new{0}, g_malloc{0}, g_bytes{0};
std::atomic<bool> g_trace{false};
thread_local bool t_in_hook = false;  // the backtrace itself may allocate

void trace_one() {
  if (!g_trace.load(std::memory_order_relaxed) || t_in_hook) return;
  t_in_hook = true;
  void* frames[64];
  const int n = backtrace(frames, 64);
  for (auto& g : g_groups) {
    bool hit = false;
    for (int i = 0; i < n && !hit; ++i) {
      const auto a = reinterpret_cast<std::uintptr_t>(frames[i]);
      for (int r = 0; r < g.n && !hit; ++r) hit = a > g.ranges[r].lo && a <= g.ranges[r].hi;
    }
    if (hit) g.count.fetch_add(1, std::memory_order_relaxed);
  }
  t_in_hook = false;
}

void count_malloc(std::size_t bytes) {
  g_malloc.fetch_add(1, std::memory_order_relaxed);
  g_bytes.fetch_add(bytes, std::memory_order_relaxed);
  trace_one();
}

void* counted_new(std::size_t n) {
  g_new.fetch_add(1, std::memory_order_relaxed);
  g_bytes.fetch_add(n, std::memory_order_relaxed);
  trace_one();
  void* p = __libc_malloc(n ? n : 1);
  if (!p) throw std::bad_alloc();
  return p;
}

void* counted_new_aligned(std::size_t n, std::size_t al) {
  g_new.fetch_add(1, std::memory_order_relaxed);
  g_bytes.fetch_add(n, std::memory_order_relaxed);
  trace_one();
  void* p = nullptr;
  if (posix_memalign(&p, std::max(al, sizeof(void*)), n ? n : 1) != 0) throw std::bad_alloc();
  return p;
}

}  // namespace

AllocGroup* alloc_groups() { return g_groups; }
std::size_t num_alloc_groups() { return std::size(g_groups); }

AllocTotals alloc_totals() { return {g_new.load(), g_malloc.load(), g_bytes.load()}; }

void set_alloc_tracing(bool on) { g_trace.store(on, std::memory_order_relaxed); }

void resolve_alloc_groups() {
  void* warm[4];
  backtrace(warm, 4);  // loads the unwinder before counting starts
  char exe[4096] = {0};
  const ssize_t len = readlink("/proc/self/exe", exe, sizeof exe - 1);
  if (len <= 0) return;
  exe[len] = 0;
  const std::string cmd = std::string("nm -D --defined-only '") + exe + "' 2>/dev/null";
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return;
  char line[4096];
  while (std::fgets(line, sizeof line, p)) {
    char type = 0;
    char name[4000];
    unsigned long long addr = 0;
    if (std::sscanf(line, "%llx %c %3999s", &addr, &type, name) != 3 || (type != 'T' && type != 't'))
      continue;
    int st = 0;
    char* dem = abi::__cxa_demangle(name, nullptr, nullptr, &st);
    if (st != 0 || !dem) continue;
    for (auto& g : g_groups) {
      if (std::strncmp(dem, g.prefix, std::strlen(g.prefix)) != 0 || g.n >= 8) continue;
      void* f = dlsym(RTLD_DEFAULT, name);
      Dl_info info;
      void* extra = nullptr;
      if (f && dladdr1(f, &info, &extra, RTLD_DL_SYMENT) && extra) {
        const auto* sym = static_cast<const ElfW(Sym)*>(extra);
        g.ranges[g.n].lo = reinterpret_cast<std::uintptr_t>(f);
        g.ranges[g.n].hi = g.ranges[g.n].lo + sym->st_size;
        ++g.n;
      }
    }
    std::free(dem);
  }
  pclose(p);
}

}  // namespace trail::bench

using trail::bench::count_malloc;
using trail::bench::counted_new;
using trail::bench::counted_new_aligned;

extern "C" {
void* malloc(std::size_t n) {
  count_malloc(n);
  return __libc_malloc(n);
}
void* calloc(std::size_t a, std::size_t b) {
  count_malloc(a * b);
  return __libc_calloc(a, b);
}
void* realloc(void* p, std::size_t n) {
  count_malloc(n);
  return __libc_realloc(p, n);
}
}

void* operator new(std::size_t n) { return counted_new(n); }
void* operator new[](std::size_t n) { return counted_new(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  try {
    return counted_new(n);
  } catch (...) {
    return nullptr;
  }
}
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept {
  try {
    return counted_new(n);
  } catch (...) {
    return nullptr;
  }
}
void* operator new(std::size_t n, std::align_val_t al) { return counted_new_aligned(n, std::size_t(al)); }
void* operator new[](std::size_t n, std::align_val_t al) { return counted_new_aligned(n, std::size_t(al)); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
