// SPDX-License-Identifier: BSD-3-Clause
#include "alloc_counter.hpp"

#include <cstddef>

#if defined(CMOE_NO_ALLOC_COUNTER) || !defined(__GLIBC__)

namespace cmoe::test {
bool alloc_counting_available() noexcept {
  return false;
}
AllocationWindow::AllocationWindow() noexcept = default;
AllocationWindow::~AllocationWindow() = default;
long AllocationWindow::count() const noexcept {
  return 0;
}
}  // namespace cmoe::test

#else

#include <cerrno>

namespace {
thread_local long g_count = 0;
thread_local int g_depth = 0;
inline void note() noexcept {
  if (g_depth > 0) ++g_count;
}
}  // namespace

extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);

void* malloc(std::size_t n) {
  note();
  return __libc_malloc(n);
}
void* calloc(std::size_t n, std::size_t s) {
  note();
  return __libc_calloc(n, s);
}
void* realloc(void* p, std::size_t n) {
  note();
  return __libc_realloc(p, n);
}
void* memalign(std::size_t a, std::size_t n) {
  note();
  return __libc_memalign(a, n);
}
void* aligned_alloc(std::size_t a, std::size_t n) {
  note();
  return __libc_memalign(a, n);
}
int posix_memalign(void** out, std::size_t a, std::size_t n) {
  note();
  void* p = __libc_memalign(a, n);
  if (p == nullptr && n != 0) return ENOMEM;
  *out = p;
  return 0;
}
}

namespace cmoe::test {
bool alloc_counting_available() noexcept {
  return true;
}
AllocationWindow::AllocationWindow() noexcept {
  g_count = 0;
  ++g_depth;
}
AllocationWindow::~AllocationWindow() {
  --g_depth;
}
long AllocationWindow::count() const noexcept {
  return g_count;
}
}  // namespace cmoe::test

#endif
