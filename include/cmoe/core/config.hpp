// SPDX-License-Identifier: BSD-3-Clause
#pragma once

/// \file
/// Library-wide macros: the real-time marker, debug assertions and feature switches.
///
/// Every macro is prefixed `CMOE_`. Users may predefine:
/// - `CMOE_ENABLE_ASSERTS` (1/0): keep `CMOE_ASSERT` in release builds (default: on iff !NDEBUG).
/// - `CMOE_NO_EXCEPTIONS`: forced automatically when the compiler has exceptions disabled.

#include <cstddef>  // size_t
#include <cstdio>   // fprintf
#include <cstdlib>  // abort

#define CMOE_VERSION_MAJOR 0
#define CMOE_VERSION_MINOR 1
#define CMOE_VERSION_PATCH 0
#define CMOE_VERSION_STRING "0.1.0"

// exceptions: the throwing convenience wrappers exist only when the compiler has exceptions.
#if !defined(CMOE_NO_EXCEPTIONS) && !(defined(__cpp_exceptions) || defined(__EXCEPTIONS))
#define CMOE_NO_EXCEPTIONS
#endif

// CMOE_REALTIME marks functions that, after their workspace is built, never allocate, lock,
// throw or block. It maps to clang's nonblocking attribute where the compiler has it (clang >= 20,
// checked by RealtimeSanitizer); elsewhere it is documentation that the allocation tests enforce.
#if defined(__clang__) && defined(__has_cpp_attribute)
#if __has_cpp_attribute(clang::nonblocking)
#define CMOE_REALTIME [[clang::nonblocking]]
#endif
#endif
#ifndef CMOE_REALTIME
#define CMOE_REALTIME
#endif

#ifndef CMOE_ENABLE_ASSERTS
#ifdef NDEBUG
#define CMOE_ENABLE_ASSERTS 0
#else
#define CMOE_ENABLE_ASSERTS 1
#endif
#endif

namespace cmoe::detail {

/// Called by a failed `CMOE_ASSERT`: prints the condition and location, then aborts.
[[noreturn]] inline void assert_fail(const char* cond, const char* msg, const char* file,
                                     int line) noexcept {
  std::fprintf(stderr, "cmoe: assertion failed: %s (%s) at %s:%d\n", cond, msg, file, line);
  std::abort();
}

}  // namespace cmoe::detail

/// Precondition check for hot paths (shapes, batch sizes). Compiled out unless
/// `CMOE_ENABLE_ASSERTS` is 1, like `eigen_assert`. Public entry points that take data from
/// outside the program (files, sensors) validate with `Status` instead.
#if CMOE_ENABLE_ASSERTS
#define CMOE_ASSERT(cond, msg)                                                \
  do {                                                                        \
    if (!(cond)) ::cmoe::detail::assert_fail(#cond, msg, __FILE__, __LINE__); \
  } while (false)
#else
// unevaluated: names used only in assertions still count as used
#define CMOE_ASSERT(cond, msg) \
  do {                         \
    (void)sizeof(cond);        \
  } while (false)
#endif

// CMOE_RESTRICT: the pointer is the only way to its data in its scope (kernels over raw arrays)
#if defined(__GNUC__) || defined(__clang__)
#define CMOE_RESTRICT __restrict__
#elif defined(_MSC_VER)
#define CMOE_RESTRICT __restrict
#else
#define CMOE_RESTRICT
#endif

namespace cmoe {
namespace detail {
/// Asks the cache to start loading the `bytes` bytes at `p`: a hint, no effect where the compiler
/// has no prefetch builtin. The vectorised environment gives it the next environment's state.
inline void prefetch_bytes(const void* p, std::size_t bytes) noexcept {
#if defined(__GNUC__) || defined(__clang__)
  const char* c = static_cast<const char*>(p);
  for (std::size_t o = 0; o < bytes; o += 64) __builtin_prefetch(c + o);
#else
  (void)p;
  (void)bytes;
#endif
}
}  // namespace detail
}  // namespace cmoe
