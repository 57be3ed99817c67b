// SPDX-License-Identifier: BSD-3-Clause
#pragma once

// Counts heap allocations made by the calling thread inside a window. The test binary replaces
// malloc, calloc, realloc, posix_memalign, aligned_alloc and memalign (operator new goes through
// malloc), forwarding to glibc. Sanitizer builds intercept malloc themselves, so there the
// counter is unavailable and allocation tests report that they were skipped; the
// EIGEN_RUNTIME_NO_MALLOC target (tests/realtime/) covers Eigen in every build.

namespace cmoe::test {

/// True when this binary counts allocations.
bool alloc_counting_available() noexcept;

/// Counts allocations on this thread between construction and `count()`.
class AllocationWindow {
 public:
  AllocationWindow() noexcept;
  ~AllocationWindow();
  /// Allocations so far in the window.
  long count() const noexcept;

  AllocationWindow(const AllocationWindow&) = delete;
  AllocationWindow& operator=(const AllocationWindow&) = delete;
};

}  // namespace cmoe::test
