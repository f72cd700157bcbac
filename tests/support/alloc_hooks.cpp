#include "alloc_hooks.hpp"

#include <execinfo.h>

#include <atomic>
#include <cerrno>
#include <cstdlib>
#include <new>

extern "C" {
void* __libc_malloc(std::size_t size);
void* __libc_calloc(std::size_t n, std::size_t size);
void* __libc_realloc(void* p, std::size_t size);
void* __libc_memalign(std::size_t alignment, std::size_t size);
void __libc_free(void* p);
}

namespace {

std::atomic<std::uint64_t> g_news{0}, g_mallocs{0}, g_bytes{0};
std::atomic<trail::alloc_hooks::Tracer> g_tracer{nullptr};
thread_local bool t_in_tracer = false;

void trace(std::size_t bytes) {
  const trail::alloc_hooks::Tracer t = g_tracer.load(std::memory_order_relaxed);
  if (!t || t_in_tracer) return;
  t_in_tracer = true;
  t(bytes);
  t_in_tracer = false;
}

void note_malloc(std::size_t bytes) {
  g_mallocs.fetch_add(1, std::memory_order_relaxed);
  g_bytes.fetch_add(bytes, std::memory_order_relaxed);
  trace(bytes);
}

void* counted_new(std::size_t size, std::size_t alignment) {
  g_news.fetch_add(1, std::memory_order_relaxed);
  g_bytes.fetch_add(size, std::memory_order_relaxed);
  trace(size);
  if (size == 0) size = 1;
  void* p = alignment <= alignof(std::max_align_t) ? __libc_malloc(size) : __libc_memalign(alignment, size);
  if (!p) throw std::bad_alloc();
  return p;
}

}  // namespace

namespace trail::alloc_hooks {

Totals totals() { return {g_news.load(), g_mallocs.load(), g_bytes.load()}; }

void set_tracer(Tracer tracer) { g_tracer.store(tracer, std::memory_order_relaxed); }

void warm_up_backtrace() {
  void* frames[4];
  backtrace(frames, 4);
}

}  // namespace trail::alloc_hooks

extern "C" {
void* malloc(std::size_t size) noexcept {
  note_malloc(size);
  return __libc_malloc(size);
}
void* calloc(std::size_t n, std::size_t size) noexcept {
  note_malloc(n * size);
  return __libc_calloc(n, size);
}
void* realloc(void* p, std::size_t size) noexcept {
  note_malloc(size);
  return __libc_realloc(p, size);
}
void free(void* p) noexcept { __libc_free(p); }
int posix_memalign(void** out, std::size_t alignment, std::size_t size) noexcept {
  note_malloc(size);
  void* p = __libc_memalign(alignment, size);
  if (!p) return ENOMEM;
  *out = p;
  return 0;
}
void* aligned_alloc(std::size_t alignment, std::size_t size) noexcept {
  note_malloc(size);
  return __libc_memalign(alignment, size);
}
void* memalign(std::size_t alignment, std::size_t size) noexcept {
  note_malloc(size);
  return __libc_memalign(alignment, size);
}
void* valloc(std::size_t size) noexcept {
  note_malloc(size);
  return __libc_memalign(4096, size);
}
}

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
void operator delete(void* p) noexcept { __libc_free(p); }
void operator delete[](void* p) noexcept { __libc_free(p); }
void operator delete(void* p, std::size_t) noexcept { __libc_free(p); }
void operator delete[](void* p, std::size_t) noexcept { __libc_free(p); }
void operator delete(void* p, std::align_val_t) noexcept { __libc_free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { __libc_free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { __libc_free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { __libc_free(p); }
