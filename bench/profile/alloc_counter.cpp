#include "alloc_counter.hpp"

#include "support/alloc_hooks.hpp"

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

namespace trail::bench {
namespace {

AllocGroup g_groups[] = {
    {"inside Solver::solve (evaluation, assembly, factorisation, solve)", "trail::solver::Solver::solve("},
    {"inside solver::Marginalizer::run (the marginalisation)", "trail::solver::Marginalizer::run("},
    {"inside LocalMap::associate", "trail::frontend::LocalMap::associate("},
    {"inside LocalMap::insert", "trail::frontend::LocalMap::insert("},
    {"inside frontend::preprocess", "trail::frontend::preprocess("},
    {"inside frontend::estimateScanNormals", "trail::frontend::estimateScanNormals("},
    {"inside estimator::make_*_factor (residual construction)", "trail::estimator::make_"},
};

// The tracer: counts the allocation for every group whose functions are on its call stack.
void trace_groups(std::size_t) {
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
}

}  // namespace

AllocGroup* alloc_groups() { return g_groups; }
std::size_t num_alloc_groups() { return std::size(g_groups); }

void set_alloc_tracing(bool on) { alloc_hooks::set_tracer(on ? trace_groups : nullptr); }

void resolve_alloc_groups() {
  alloc_hooks::warm_up_backtrace();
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
