#include "alloc_hooks.hpp"

#include <execinfo.h>

#include <atomic>
#include <cerrno>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <new>

extern "C" {
void* __libc_malloc(std::size_t size);
void* __libc_calloc(std::size_t n, std::size_t size);
void* __libc_realloc(void* p, std::size_t size);
void* __libc_memalign(std::size_t alignment, std::size_t size);
void __libc_free(void* p);
}

namespace {

std::atomic<bool> g_counting{false};
std::atomic<long> g_mallocs{0};  // every allocation of the malloc family, operator new included
std::atomic<long> g_news{0};     // of which through operator new
bool g_trace = false;
thread_local bool t_in_hook = false;

void note_allocation(std::size_t size) {
  if (!g_counting.load(std::memory_order_relaxed)) return;
  g_mallocs.fetch_add(1, std::memory_order_relaxed);
  if (g_trace && !t_in_hook) {
    t_in_hook = true;
    void* frames[24];
    const int n = backtrace(frames, 24);
    char line[64];
    const int len = std::snprintf(line, sizeof line, "--- allocation of %zu bytes\n", size);
    if (len > 0) (void)!fwrite(line, 1, static_cast<std::size_t>(len), stderr);
    backtrace_symbols_fd(frames, n, 2);
    t_in_hook = false;
  }
}

}  // namespace

extern "C" {
void* malloc(std::size_t size) noexcept {
  note_allocation(size);
  return __libc_malloc(size);
}
void* calloc(std::size_t n, std::size_t size) noexcept {
  note_allocation(n * size);
  return __libc_calloc(n, size);
}
void* realloc(void* p, std::size_t size) noexcept {
  note_allocation(size);
  return __libc_realloc(p, size);
}
void free(void* p) noexcept { __libc_free(p); }
int posix_memalign(void** out, std::size_t alignment, std::size_t size) noexcept {
  note_allocation(size);
  void* p = __libc_memalign(alignment, size);
  if (!p) return ENOMEM;
  *out = p;
  return 0;
}
void* aligned_alloc(std::size_t alignment, std::size_t size) noexcept {
  note_allocation(size);
  return __libc_memalign(alignment, size);
}
void* memalign(std::size_t alignment, std::size_t size) noexcept {
  note_allocation(size);
  return __libc_memalign(alignment, size);
}
void* valloc(std::size_t size) noexcept {
  note_allocation(size);
  return __libc_memalign(4096, size);
}
}

// Global operator new / delete: counted as "new", storage from the (counted) malloc above.
namespace {
void* counted_new(std::size_t size, std::size_t alignment) {
  if (g_counting.load(std::memory_order_relaxed)) g_news.fetch_add(1, std::memory_order_relaxed);
  if (size == 0) size = 1;
  void* p = nullptr;
  if (alignment <= alignof(std::max_align_t)) {
    p = std::malloc(size);
  } else if (posix_memalign(&p, alignment, size) != 0) {
    p = nullptr;
  }
  if (!p) throw std::bad_alloc();
  return p;
}
}  // namespace
void* operator new(std::size_t size) { return counted_new(size, 0); }
void* operator new[](std::size_t size) { return counted_new(size, 0); }
void* operator new(std::size_t size, std::align_val_t a) { return counted_new(size, static_cast<std::size_t>(a)); }
void* operator new[](std::size_t size, std::align_val_t a) { return counted_new(size, static_cast<std::size_t>(a)); }
void* operator new(std::size_t size, const std::nothrow_t&) noexcept {
  try {
    return counted_new(size, 0);
  } catch (...) {
    return nullptr;
  }
}
void* operator new[](std::size_t size, const std::nothrow_t&) noexcept {
  try {
    return counted_new(size, 0);
  } catch (...) {
    return nullptr;
  }
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }

namespace {

// Reads TRAIL_ALLOC_TRACE before any counting, and loads the unwinder, whose first use
// allocates.
struct TraceInit {
  TraceInit() {
    const char* e = std::getenv("TRAIL_ALLOC_TRACE");
    g_trace = e && *e && *e != '0';
    void* frames[4];
    backtrace(frames, 4);
  }
} trace_init;

}  // namespace

namespace trail::testing {

void begin_counting() {
  g_mallocs = 0;
  g_news = 0;
  g_counting = true;
}

AllocCount end_counting() {
  g_counting = false;
  return {g_mallocs.load(), g_news.load()};
}

}  // namespace trail::testing
